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

"""Where the synthetic robot-level error lies, and whether a training-free mask refinement helps (issue 10).

    python3 scripts/mask_refine_probe.py MODEL.pt --poseset runs/apc80/N5 [--pairs 400] [--seed 0]
    python3 scripts/mask_refine_probe.py MODEL.pt --coil COIL20_DIR [--pairs 400] [--seed 0]

On the bench's robot-level pairs of the pose set's synthetic test objects (as
``scripts/segmentation_probe.py`` draws them), or of unseen COIL-20 objects 11-20 (real, grey), eq. 7 as
written on each view's latent:

1. **Anatomy**: the pairs binned by the worse of their two views' mask IoU (the model's own mask
   against the true one) and by the larger centre error (px of the 64 px input): how many, their E_pi
   (eq. 9), their share of the whole error, the share beyond 10 degrees.
2. **Refinements** of the own mask before the polar stack, each view on its own, the grid placed by
   the refined mask's moments: OpenCV's GrabCut seeded by the head's probabilities (sure background
   under ``lo``, sure object over ``hi``, probable either side of 0.5; 3 iterations), and keeping one
   connected component of the head's 32 x 32 mask (the largest, or the one of most mass weighted by a
   Gaussian of its distance from the frame's centre). GrabCut's own initialisation draws random
   numbers: ``cv2.setRNGSeed`` fixes them per run, and ``--gc-seeds`` repeats it.
"""

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from segmentation_probe import e_pi_of, mask_iou, own_and_true  # noqa: E402

from ros2_circlat.bench.robustness import coil_pairs, poseset_pairs  # noqa: E402
from ros2_circlat.checkpoint import load_checkpoint  # noqa: E402
from ros2_circlat.data.perturb import ROBOT  # noqa: E402
from ros2_circlat.data.poseset import degenerate_objects, load_poseset  # noqa: E402
from ros2_circlat.data.textures import coil_sources, texture_bank  # noqa: E402
from ros2_circlat.model import mask_moments  # noqa: E402
from ros2_circlat.preprocess import fit_image  # noqa: E402
from ros2_circlat.train import detect_pose_sign  # noqa: E402


def grabcut(img, p, lo=0.05, hi=0.95, iters=3):
    """(h, w, 3) uint8 and the head's (h, w) probabilities -> a 0/1 float mask (the head's own where
    GrabCut cannot start: too few sure pixels, or an OpenCV error)."""
    m = np.full(p.shape, cv2.GC_PR_BGD, np.uint8)
    m[p >= 0.5] = cv2.GC_PR_FGD
    m[p >= hi] = cv2.GC_FGD
    m[p < lo] = cv2.GC_BGD
    if (m == cv2.GC_FGD).sum() < 3 or (m == cv2.GC_BGD).sum() < 3:
        return p
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    try:
        cv2.grabCut(np.ascontiguousarray(img[:, :, :3]), m, None, bgd, fgd, iters, cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        return p
    return ((m == cv2.GC_FGD) | (m == cv2.GC_PR_FGD)).astype(np.float32)


def one_component(p, sigma=0.0):
    """The head's (32, 32) probabilities restricted to one connected component of p > 0.5 (grown by
    one cell): the one of most mass, times exp(-d^2 / 2 sigma^2) of its centroid's distance d from the
    centre (in frame sides) when sigma > 0."""
    n, lab, _st, cen = cv2.connectedComponentsWithStats((p > 0.5).astype(np.uint8), connectivity=8)
    if n <= 2:
        return p
    H = p.shape[0]
    scores = []
    for i in range(1, n):
        d = np.hypot(*(cen[i] - (H - 1) / 2)) / H
        scores.append(p[lab == i].sum() * (np.exp(-d * d / (2 * sigma * sigma)) if sigma > 0 else 1.0))
    keep = cv2.dilate((lab == 1 + int(np.argmax(scores))).astype(np.uint8), np.ones((3, 3), np.uint8))
    return p * keep


@torch.no_grad()
def views(model, ims, masks, gc_seed):
    """Each variant's latents (b, R) and mask IoU (b,), the own mask's centre error (b,) px, and
    GrabCut's time a view (ms)."""
    enc = model.encoder
    x, (pf, c, r), (t, ct, _) = own_and_true(model, ims, masks)
    size = x.shape[-1]
    out = {"own mask (the node)": (enc._polar_latent(x, pf, c, r), mask_iou(pf, t))}
    u8 = [fit_image(im, model.cfg) for im in ims]
    u8 = [u if u.ndim == 3 and u.shape[2] == 3 else np.repeat(u.reshape(size, size, 1), 3, 2) for u in u8]
    cv2.setRNGSeed(gc_seed)
    t0 = time.perf_counter()
    gc = torch.from_numpy(np.stack([grabcut(u, p.numpy()) for u, p in zip(u8, pf[:, 0])]))[:, None].float()
    gc_ms = (time.perf_counter() - t0) / len(u8) * 1e3
    cq, rq = mask_moments(F.avg_pool2d(gc, 2))
    out["GrabCut from the head's mask"] = (enc._polar_latent(x, gc, cq, rq), mask_iou(gc, t))
    p32 = torch.sigmoid(enc.mask(x))[:, 0].numpy()
    for name, sigma in (("largest component", 0.0), ("central component (sigma 0.25)", 0.25)):
        q = torch.from_numpy(np.stack([one_component(p, sigma) for p in p32]))[:, None].float()
        cq, rq = enc.placement(q)
        up = F.interpolate(q, size=size, mode="bilinear", align_corners=False)
        out[name] = (enc._polar_latent(x, up, cq, rq), mask_iou(up, t))
    return out, ((c - ct).norm(dim=1) * size / 2).numpy(), gc_ms


def deg_of(e):
    return np.degrees(np.arcsin(np.sqrt(np.clip(e, 0, 1))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--poseset", help="the pose set whose synthetic test objects are drawn")
    src.add_argument("--coil", help="instead: unseen COIL-20 objects 11-20 (real, grey) from this folder")
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gc-seeds", type=int, default=3, help="GrabCut runs (its random initialisation)")
    a = ap.parse_args()
    torch.set_num_threads(2)
    model, _ = load_checkpoint(a.model)
    model.eval()
    if a.coil:
        ps = coil_pairs(coil_sources(a.coil, objects=list(range(11, 21))), ROBOT, a.pairs, a.seed, texture_bank("test"))
        what = f"unseen COIL-20 objects 11-20 of {a.coil}"
    else:
        pset = load_poseset(a.poseset)
        _, test_idx = pset.split(0)
        bad = degenerate_objects(pset)
        test_idx = np.array([i for i in test_idx if pset.objects[i] not in bad])
        sign = detect_pose_sign(pset, test_idx)
        ps = poseset_pairs(pset, test_idx, ROBOT, a.pairs, a.seed, texture_bank("test"), sign)
        what = f"{len(test_idx)} synthetic test objects of {a.poseset}"
    runs = []
    for s in range(a.gc_seeds):
        (A, ca, gc_ms), (B, cb, _) = views(model, ps.ref, ps.ref_mask, s), views(model, ps.cur, ps.cur_mask, s)
        runs.append((A, B))
    A, B = runs[0]
    own = "own mask (the node)"
    e = e_pi_of(model, A[own][0], B[own][0], ps.alpha)
    worst_iou, worst_c = np.minimum(A[own][1], B[own][1]), np.maximum(ca, cb)
    print(f"{a.model}: robot level, {what}, {a.pairs} pairs, seed {a.seed}")
    print(f"eq. 7 as written, own mask: E_pi {e.mean():.4f}, beyond 10 deg {(deg_of(e) > 10).mean():.3f}\n")
    print("| pairs by their worse view | pairs | E_pi | share of the error | beyond 10 deg |")
    print("|---|---|---|---|---|")
    bins = [("mask IoU", worst_iou, ((0, 0.5), (0.5, 0.6), (0.6, 0.7), (0.7, 0.8), (0.8, 1.01)))]
    bins.append(("centre error px", worst_c, ((0, 1), (1, 2), (2, 3), (3, 1e9))))
    for what, v, edges in bins:
        for lo, hi in edges:
            s = (v >= lo) & (v < hi)
            if s.any():
                rng = f"{lo}-{hi}" if hi < 1e8 else f">= {lo}"
                print(
                    f"| {what} {rng} | {s.sum()} | {e[s].mean():.4f} | {e[s].sum() / e.sum():.2f} | "
                    f"{(deg_of(e[s]) > 10).mean():.2f} |"
                )
    print("\n| mask before the polar stack | E_pi (eq. 7 as written) | beyond 10 deg | IoU median / p10 |")
    print("|---|---|---|---|")
    for name in A:
        es, fs = [], []
        for Ar, Br in runs if name.startswith("GrabCut") else runs[:1]:
            ee = e_pi_of(model, Ar[name][0], Br[name][0], ps.alpha)
            es.append(ee.mean())
            fs.append((deg_of(ee) > 10).mean())
        iou = np.r_[A[name][1], B[name][1]]
        cell = f"{np.median(es):.4f}" + (f" (runs {', '.join(f'{x:.4f}' for x in es)})" if len(es) > 1 else "")
        label = f"{name} ({gc_ms:.1f} ms a view)" if name.startswith("GrabCut") else name
        print(f"| {label} | {cell} | {np.median(fs):.3f} | {np.median(iou):.3f} / {np.percentile(iou, 10):.3f} |")


if __name__ == "__main__":
    main()
