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

"""Where a centred-preset model's error comes from: its own mask head, or the polar stack behind it.

    python3 scripts/teacher_probe.py MODEL.pt COIL20_DIR [--poseset runs/apc80/N5] [--pairs 200] [--seed 7]

On the bench's pairs (unseen COIL-20 objects 11-20, test textures), each level is scored twice with
eq. 7 as written: with the model's predicted mask, and with each view's true mask placed inside the
model instead (``teacher_weight`` 1). It also prints the mask head's centre error (px of the 64 px
input), radius ratio and IoU against the true mask.
"""

import argparse

import numpy as np
import torch

from ros2_circlat.angles import angle_error_summary, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs, poseset_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT, Perturbation
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.model import circular_similarity, mask_moments
from ros2_circlat.preprocess import fit_image, to_tensor

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("model")
ap.add_argument("coil")
ap.add_argument("--poseset", help="also the synthetic test objects of this pose set (their own poses)")
ap.add_argument("--pairs", type=int, default=200)
ap.add_argument("--seed", type=int, default=7)
a = ap.parse_args()
torch.set_num_threads(2)
model, _ = load_checkpoint(a.model)
srcs = coil_sources(a.coil, objects=list(range(11, 21)))
bank = texture_bank("test")


@torch.no_grad()
def encode(ims, masks, teacher: bool):
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    m = torch.nn.functional.adaptive_avg_pool2d(torch.from_numpy(masks).float()[:, None], model.cfg.image_size)
    z, logits, c, r = model.encoder(x, aux=True, teacher=m, teacher_weight=1.0 if teacher else 0.0)
    t = torch.nn.functional.adaptive_avg_pool2d(m, logits.shape[-2:])
    ct, rt = mask_moments(t)
    pm, tm = torch.sigmoid(logits) > 0.5, t > 0.5
    iou = (pm & tm).sum((1, 2, 3)).float() / (pm | tm).sum((1, 2, 3)).float().clamp_min(1)
    return z, ((c - ct).norm(dim=1) * model.cfg.image_size / 2).numpy(), (r / rt).numpy(), iou.numpy()


make = {"COIL-20 11-20": lambda p: coil_pairs(srcs, p, a.pairs, a.seed, bank)}
if a.poseset:
    from ros2_circlat.data.poseset import load_poseset
    from ros2_circlat.train import detect_pose_sign

    pset = load_poseset(a.poseset)
    _, test_idx = pset.split(0)
    sign = detect_pose_sign(pset, test_idx)
    make["synthetic test objects"] = lambda p: poseset_pairs(pset, test_idx, p, a.pairs, a.seed, bank, sign)
print(f"{a.model}: {a.pairs} pairs per level, seed {a.seed}, eq. 7, E_2pi / E_pi")
print(
    "| data | level | own mask | true mask inside | centre error px (median / p90) | radius ratio (median) "
    "| IoU (median / p10) |"
)
print("|---|---|---|---|---|---|---|")
for (data, mk), (name, p) in [
    (d, lv)
    for d in make.items()
    for lv in [("clean", Perturbation()), ("textured background", Perturbation(background="texture")), ("robot", ROBOT)]
]:
    ps = mk(p)
    cells = []
    for teacher in (False, True):
        (zr, ce, rr, iou), (zc, *_) = encode(ps.ref, ps.ref_mask, teacher), encode(ps.cur, ps.cur_mask, teacher)
        yaw = wrap_pi(shift_to_angle(circular_similarity(zr, zc, centre=False).numpy().argmax(1), model.cfg.R))
        e = angle_error_summary(ps.alpha, yaw)
        cells.append(f"{e['E_2pi']:.4f} / {e['E_pi']:.4f}")
        if not teacher:
            geo = (
                f"{np.median(ce):.2f} / {np.percentile(ce, 90):.2f} | {np.median(rr):.3f} | "
                f"{np.median(iou):.3f} / {np.percentile(iou, 10):.3f}"
            )
    print(f"| {data} | {name} | {cells[0]} | {cells[1]} | {geo} |")
