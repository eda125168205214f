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
"""Do the one-pass mask's statistics predict a wrong estimate better than the published confidence?
(issue 10; not in the node.)

    python3 scripts/confidence_features_probe.py MODEL.pt

Robot-level pairs of unseen COIL-20 objects 11-20 (seeds 500-502, 200 each; COIL-20 at
../shared/data/coil-20): AUROC for "within 10 degrees" of the confidence, the peak, the margin, the
worse view's mask uncertainty and stray mass beyond 1.5 / 2 RMS radii, and of the confidence
combined with each of those.
"""

import sys

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import auroc, coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.inverse import inverse_estimate
from ros2_circlat.model import mask_moments
from ros2_circlat.preprocess import fit_image, to_tensor

torch.set_num_threads(1)
model, _ = load_checkpoint(sys.argv[1])
model.eval()
enc = model.encoder
srcs = coil_sources("../shared/data/coil-20", objects=list(range(11, 21)))
bank = texture_bank("test")


@torch.no_grad()
def view(ims):
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    p = torch.sigmoid(enc.mask(x))
    c, r = mask_moments(p)
    h, w = p.shape[-2:]
    ys = (2 * torch.arange(h) + 1) / h - 1
    xs = (2 * torch.arange(w) + 1) / w - 1
    d = ((xs[None, None, :] - c[:, 0, None, None]) ** 2 + (ys[None, :, None] - c[:, 1, None, None]) ** 2).sqrt() / r[
        :, None, None
    ]
    m = p[:, 0]
    tot = m.sum((1, 2))
    f = {
        "unc": (4 * m * (1 - m)).mean((1, 2)),
        "far2": (m * (d > 2)).sum((1, 2)) / tot,
        "far1.5": (m * (d > 1.5)).sum((1, 2)) / tot,
        "arearatio": (m > 0.5).float().sum((1, 2)) / tot,
        "unc_in": (4 * m * (1 - m) * (d < 2)).sum((1, 2)) / tot,
    }
    z = enc._polar_latent(x, F.interpolate(p, size=x.shape[-2:], mode="bilinear", align_corners=False), c, r)
    return z, {k: v.numpy() for k, v in f.items()}


rows = []
for seed in [0, 1, 2]:
    ps = coil_pairs(srcs, ROBOT, 200, seed + 500, bank)
    (za, fa), (zb, fb) = view(ps.ref), view(ps.cur)
    res = inverse_estimate(za, zb)
    ok = np.degrees(np.abs(wrap_pi(res.yaw - ps.alpha))) <= 10
    feats = {"confidence": res.confidence, "peak": res.peak, "margin": res.margin}
    for k in fa:
        feats["-max " + k] = -np.maximum(fa[k], fb[k])
    rows.append((ok, feats))
ok = np.concatenate([r[0] for r in rows])
print("ok share", ok.mean())
F_ = {k: np.concatenate([r[1][k] for r in rows]) for k in rows[0][1]}
for k, v in F_.items():
    print(f"{k:16s} AUROC {auroc(v, ok):.3f}")
for k in ["-max far2", "-max far1.5", "-max unc", "-max unc_in"]:
    for a in [2, 5, 10, 20, 50]:
        print(f"conf*exp({a}*{k[1:]}) AUROC {auroc(np.log(F_['confidence'] + 1e-9) + a * F_[k], ok):.3f}")
