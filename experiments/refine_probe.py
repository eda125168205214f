# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.
"""A pair-driven refinement of the polar grid's placement (issue 10; not in the node): each view's centre
and radius moved by Adam on the eq. 7 peak (a soft maximum at temperature TAU), pulled back to the
mask's own placement by LAM x the squared move (px, and 0.1 log radius).

    python3 scripts/refine_probe.py MODEL.pt STEPS TAU LAM LR    # the card's run: 20 0.02 0.01 0.3

Robot-level pairs of unseen COIL-20 objects 11-20 (seeds 0 and 1, 200 each; COIL-20 at
../shared/data/coil-20), eq. 7 as written, before and after the refinement.
"""

import sys
import time

import numpy as np
import torch

from ros2_circlat.angles import e_pi, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.model import circular_similarity
from ros2_circlat.preprocess import fit_image, to_tensor

torch.set_num_threads(2)
model, _ = load_checkpoint(sys.argv[1])
model.eval()
enc = model.encoder
for p in model.parameters():
    p.requires_grad_(False)
srcs = coil_sources("../shared/data/coil-20", objects=list(range(11, 21)))
bank = texture_bank("test")


def prep(ims):
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    with torch.no_grad():
        pf, c, r = enc.inference_placement(x)
        feat = enc._features(x, pf)
    return feat, c, r


def err(za, zb, alpha):
    yaw = wrap_pi(shift_to_angle(circular_similarity(za, zb, centre=False).detach().numpy().argmax(1), model.cfg.R))
    E = np.degrees(np.abs(wrap_pi(2 * (yaw - alpha))) / 2)
    return e_pi(alpha, yaw).mean(), E.mean(), (E > 10).mean()


steps = int(sys.argv[2])
tau = float(sys.argv[3])
lam = float(sys.argv[4])
lr = float(sys.argv[5])
for seed in [0, 1]:
    ps = coil_pairs(srcs, ROBOT, 200, seed, bank)
    (fa, ca, ra), (fb, cb, rb) = prep(ps.ref), prep(ps.cur)
    px = 2 / 64
    da = torch.zeros_like(ca, requires_grad=True)
    db = torch.zeros_like(cb, requires_grad=True)
    la = torch.zeros_like(ra, requires_grad=True)
    lb = torch.zeros_like(rb, requires_grad=True)
    opt = torch.optim.Adam([da, db, la, lb], lr=lr)
    t0 = time.time()
    for it in range(steps + 1):
        za = enc._polar_stack(fa, ca + da * px, ra * torch.exp(la * 0.1))
        zb = enc._polar_stack(fb, cb + db * px, rb * torch.exp(lb * 0.1))
        if it == 0 or it == steps:
            ep, mean, over = err(za, zb, ps.alpha)
            print(
                f"seed {seed} step {it}: E_pi {ep:.4f} mean {mean:.2f} >10 {over:.3f} "
                f"|d| {da.detach().norm(dim=1).mean():.2f} {db.detach().norm(dim=1).mean():.2f} "
                f"t {time.time() - t0:.1f}s",
                flush=True,
            )
        if it == steps:
            break
        s = circular_similarity(za, zb)
        obj = tau * torch.logsumexp(s / tau, 1)
        reg = lam * ((da**2).sum(1) + (db**2).sum(1) + la**2 + lb**2) / 4  # units: px^2 and (0.1 log r)^2
        loss = (-obj + reg).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
