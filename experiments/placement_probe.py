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

"""Is a centred-preset model's error its mask's shape or its polar grid's placement? (issue 10.)

    python3 experiments/placement_probe.py MODEL.pt [MODEL.pt ...] --coil COIL20_DIR [--poseset runs/apc80/N5]
        [--pairs 200] [--seeds 0 1 2]

On the bench's robot-level pairs (unseen COIL-20 objects 11-20, test textures; with ``--poseset`` the
synthetic test objects of that pose set at their own poses instead), every view is encoded
with eq. 7 as written, with the features (the masked, normalised image and the mask) and the grid's
placement (centre, radius) each taken from the model's own one-pass mask or from the view's true mask:

- own mask, own placement: what the node does (one pass);
- own mask, true centre (own radius) / true centre and radius;
- true mask, true placement, its centre moved d px (of the 64 px input) in a random direction, each
  view on its own: the polar stack's sensitivity to a pure centre error.

Then the one-pass error binned by the worse of the two views' centre errors. Errors are pi-folded, in
degrees (mean, median, share over 10 deg), and E_pi (eq. 9: mean sin^2).
"""

import argparse

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs, poseset_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.metrics import e_pi
from ros2_circlat.model import circular_similarity, mask_moments
from ros2_circlat.preprocess import fit_image, to_tensor

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("models", nargs="+")
ap.add_argument("--coil", help="the COIL-20 folder (objects 11-20 are the unseen ones)")
ap.add_argument("--poseset", help="the synthetic test objects of this pose set instead of COIL-20")
ap.add_argument("--pairs", type=int, default=200)
ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
ap.add_argument("--offsets", type=float, nargs="+", default=[0.5, 1.0, 2.0, 3.0])
a = ap.parse_args()
if not a.coil and not a.poseset:
    ap.error("give --coil COIL20_DIR or --poseset POSESET")
torch.set_num_threads(2)
bank = texture_bank("test")
if a.poseset:
    from ros2_circlat.data.poseset import load_poseset
    from ros2_circlat.training.train import detect_pose_sign

    pset = load_poseset(a.poseset)
    _, test_idx = pset.split(0)
    sign = detect_pose_sign(pset, test_idx)
    data = f"synthetic test objects of {a.poseset}"
    sets = [poseset_pairs(pset, test_idx, ROBOT, a.pairs, s, bank, sign) for s in a.seeds]
else:
    srcs = coil_sources(a.coil, objects=list(range(11, 21)))
    data = "COIL-20 11-20"
    sets = [coil_pairs(srcs, ROBOT, a.pairs, s, bank) for s in a.seeds]


@torch.no_grad()
def views(model, ims, masks):
    """(x, own mask at input resolution, own centre, own radius, true mask, true centre, true radius)."""
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    pf, c, r = model.encoder.inference_placement(x)
    t = F.adaptive_avg_pool2d(torch.from_numpy(masks).float()[:, None], x.shape[-1])
    ct, rt = mask_moments(F.avg_pool2d(t, 2))
    return x, pf, c, r, t, ct, rt


def errors_deg(model, zr, zc, alpha):
    yaw = wrap_pi(shift_to_angle(circular_similarity(zr, zc, centre=False).numpy().argmax(1), model.cfg.R))
    return np.degrees(np.abs(wrap_pi(2 * (yaw - alpha))) / 2), e_pi(alpha, yaw)


def placement_variants(enc, g, offsets):
    """name -> (view -> latents) for the views of :func:`views`."""

    def moved(v, d):
        ang = torch.rand(len(v[0]), generator=g) * 2 * np.pi
        return v[5] + d * (2 / v[0].shape[-1]) * torch.stack([torch.cos(ang), torch.sin(ang)], 1)

    variants = {
        "own mask, own placement (one pass)": lambda v: enc._polar_latent(v[0], v[1], v[2], v[3]),
        "own mask, true centre": lambda v: enc._polar_latent(v[0], v[1], v[5], v[3]),
        "own mask, true centre and radius": lambda v: enc._polar_latent(v[0], v[1], v[5], v[6]),
    }
    for d in [0.0, *offsets]:
        variants[f"true mask, true placement, centre {d:g} px off"] = lambda v, d=d: enc._polar_latent(
            v[0], v[4], moved(v, d), v[6]
        )
    return variants


def row(name, err, ep):
    print(f"| {name} | {ep.mean():.4f} | {err.mean():.2f} | {np.median(err):.2f} | {(err > 10).mean():.3f} |")


for path in a.models:
    model, _ = load_checkpoint(path)
    model.eval()
    g = torch.Generator().manual_seed(0)
    rows: dict[str, list] = {}
    worst_centre, own_err = [], []
    for ps in sets:
        vr, vc = views(model, ps.ref, ps.ref_mask), views(model, ps.cur, ps.cur_mask)

        variants = placement_variants(model.encoder, g, a.offsets)
        with torch.no_grad():
            for name, f in variants.items():
                rows.setdefault(name, []).append(errors_deg(model, f(vr), f(vc), ps.alpha))
        worst_centre.append(
            (
                (torch.maximum((vr[2] - vr[5]).norm(dim=1), (vc[2] - vc[5]).norm(dim=1))) * (model.cfg.image_size / 2)
            ).numpy()
        )
        own_err.append(rows["own mask, own placement (one pass)"][-1][0])
    n = sum(len(ps.alpha) for ps in sets)
    print(f"\n{path}: robot level, {data}, {n} pairs (seeds {a.seeds}), eq. 7 as written\n")
    print("| features, placement | E_pi | mean deg | median deg | share > 10 deg |")
    print("|---|---|---|---|---|")
    for name, parts in rows.items():
        row(name, np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
    wc, oe = np.concatenate(worst_centre), np.concatenate(own_err)
    print("\n| one pass, worse view's centre error px | pairs | mean deg | median deg | share of the total error |")
    print("|---|---|---|---|---|")
    for lo, hi in [(0, 1), (1, 2), (2, 4), (4, 1e9)]:
        s = (wc >= lo) & (wc < hi)
        if s.any():
            print(
                f"| {lo}-{hi if hi < 1e9 else 'inf'} | {s.sum()} | {oe[s].mean():.2f} | {np.median(oe[s]):.2f} "
                f"| {oe[s].sum() / oe.sum():.3f} |"
            )
