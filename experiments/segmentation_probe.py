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

"""Why the synthetic N5 test objects miss the robot-level goal: the mask head, by object (issue 10).

    python3 scripts/segmentation_probe.py MODEL.pt [MODEL.pt ...] --poseset runs/apc80/N5
        [--coil COIL20_DIR] [--pairs 400] [--seed 0]

On the bench's robot-level pairs of the pose set's test objects (``bench.robustness.poseset_pairs``,
the bench's test texture photographs; the renders that ``data.poseset.degenerate_objects`` finds
shapeless left out, as the bench does), each view is encoded with eq. 7 as written three ways: the
model's own one-pass mask and placement (the node), the view's true mask at the input's 64 px with its
moments, and the true mask pooled to the mask head's 32 x 32 output and upsampled back (what a
perfect head of this resolution would give). Per object: E_pi (eq. 9) of each, the median IoU of the
own mask against the true one (threshold 0.5) and the median centre error in px of the 64 px input.
Then the mask head's IoU (median / p10, 200 views each) on training and test objects against the
training and the test texture banks: fitting against generalisation. With ``--coil``, the same IoU on
unseen COIL-20 objects 11-20 (robot level, test bank).
"""

import argparse

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import e_pi, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs, poseset_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.poseset import degenerate_objects, load_poseset
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.model import circular_similarity, mask_moments
from ros2_circlat.preprocess import fit_image, to_tensor
from ros2_circlat.train import detect_pose_sign


def inputs(model, ims) -> torch.Tensor:
    """uint8 views -> the model's normalised input (b, c, size, size), as the node prepares them."""
    return model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))


@torch.no_grad()
def own_and_true(model, ims, masks):
    """The normalised input x, the own mask's placement (mask at the input's size, centre, radius) as
    the node places it, and the true mask at the input's size with its moments (mask, centre, radius)."""
    x = inputs(model, ims)
    pf, c, r = model.encoder.inference_placement(x)
    t = F.adaptive_avg_pool2d(torch.from_numpy(masks).float()[:, None], x.shape[-1])
    ct, rt = mask_moments(F.avg_pool2d(t, 2))
    return x, (pf, c, r), (t, ct, rt)


@torch.no_grad()
def encode(model, ims, masks):
    """Latents (own, true 64 px, true 32 px) and the own mask's IoU and centre error (px of the input)."""
    enc = model.encoder
    x, (pf, c, r), (t, ct, rt) = own_and_true(model, ims, masks)
    size = x.shape[-1]
    t32 = F.adaptive_avg_pool2d(t, size // 2)
    c32, r32 = mask_moments(t32)
    up = F.interpolate(t32, size=size, mode="bilinear", align_corners=False)
    latents = (enc._polar_latent(x, pf, c, r), enc._polar_latent(x, t, ct, rt), enc._polar_latent(x, up, c32, r32))
    return latents, mask_iou(pf, t), ((c - ct).norm(dim=1) * size / 2).numpy()


def mask_iou(pf, t) -> np.ndarray:
    """IoU (b,) of two (b, 1, h, w) mask probabilities, each thresholded at 0.5."""
    pm, tm = pf > 0.5, t > 0.5
    return ((pm & tm).sum((1, 2, 3)).float() / (pm | tm).sum((1, 2, 3)).float().clamp_min(1)).numpy()


def e_pi_of(model, zr, zc, alpha):
    sim = circular_similarity(zr, zc, centre=False).numpy()
    return e_pi(alpha, wrap_pi(shift_to_angle(sim.argmax(1), model.cfg.R)))


@torch.no_grad()
def iou_only(model, ims, masks):
    x = inputs(model, ims)
    pf = model.encoder.inference_placement(x)[0]
    iou = mask_iou(pf, F.adaptive_avg_pool2d(torch.from_numpy(masks).float()[:, None], x.shape[-1]))
    return f"{np.median(iou):.3f} / {np.percentile(iou, 10):.3f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--poseset", required=True)
    ap.add_argument("--coil", help="also the IoU on unseen COIL-20 objects 11-20")
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.set_num_threads(2)
    pset = load_poseset(a.poseset)
    train_idx, test_idx = pset.split(0)
    bad = degenerate_objects(pset)
    test_idx = np.array([i for i in test_idx if pset.objects[i] not in bad])
    sign = detect_pose_sign(pset, test_idx)
    banks = {"train": texture_bank("train"), "test": texture_bank("test")}
    ps = poseset_pairs(pset, test_idx, ROBOT, a.pairs, a.seed, banks["test"], sign)
    obj = ps.objects
    coil = None
    if a.coil:
        coil = coil_pairs(coil_sources(a.coil, objects=list(range(11, 21))), ROBOT, 200, a.seed, banks["test"])
    for path in a.models:
        model, _ = load_checkpoint(path)
        model.eval()
        (zr, tr, ur), ir, cr = encode(model, ps.ref, ps.ref_mask)
        (zc, tc, uc), ic, cc = encode(model, ps.cur, ps.cur_mask)
        own, true64, true32 = (e_pi_of(model, p, q, ps.alpha) for p, q in ((zr, zc), (tr, tc), (ur, uc)))
        n_obj = len(test_idx)
        print(f"\n{path}: robot level, {n_obj} synthetic test objects of {a.poseset}, {a.pairs} pairs, seed {a.seed}")
        print("(left out, shapeless renders: " + (", ".join(bad) or "none") + ")\n")
        print(
            "| object | pairs | E_pi own mask | E_pi true mask | E_pi true mask at 32 px | IoU median "
            "| centre err px median |"
        )
        print("|---|---|---|---|---|---|---|")
        for k in np.unique(obj):
            s = obj == k
            print(
                f"| {pset.objects[k]} | {s.sum()} | {own[s].mean():.4f} | {true64[s].mean():.4f} | "
                f"{true32[s].mean():.4f} | "
                f"{np.median(np.r_[ir[s], ic[s]]):.2f} | {np.median(np.r_[cr[s], cc[s]]):.2f} |"
            )
        print(
            f"| **all** | {a.pairs} | **{own.mean():.4f}** | {true64.mean():.4f} | {true32.mean():.4f} | "
            f"{np.median(np.r_[ir, ic]):.2f} | {np.median(np.r_[cr, cc]):.2f} |"
        )
        print("\n| mask head IoU (median / p10), robot level, 200 views | training bank | test bank |")
        print("|---|---|---|")
        for name, idx in (("synthetic training objects", train_idx), ("synthetic test objects", test_idx)):
            cells = []
            for b in ("train", "test"):
                q = poseset_pairs(pset, idx, ROBOT, 200, a.seed, banks[b], sign)
                cells.append(iou_only(model, q.ref, q.ref_mask))
            print(f"| {name} | {cells[0]} | {cells[1]} |")
        if coil is not None:
            print(f"| COIL-20 11-20 (unseen) | | {iou_only(model, coil.ref, coil.ref_mask)} |")


if __name__ == "__main__":
    main()
