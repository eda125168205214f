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

"""Would a second look, zoomed in on the object the first pass found, segment better? (issue 10.)

    python3 scripts/zoom_probe.py MODEL.pt COIL20_DIR [--pairs 200] [--seeds 0 1] [--k 3]

On the bench's robot-level pairs (unseen COIL-20 objects 11-20, test textures, 128 px frames), each
view is encoded once as the node does (the frame resized to the 64 px input), then again from a
square cut out of the 128 px frame about the first pass's mask centroid, ``k`` RMS radii to each side,
resized to 64 px (zoomed in at most ``--max-zoom`` times, never out). Prints eq. 7 as written, the mask
head's IoU against the true mask and its centre error in px of its own 64 px input (for the zoomed rows
the cut-out's px, smaller than the frame's).
"""

import argparse

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import angle_error_summary, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.model import circular_similarity, mask_moments
from ros2_circlat.preprocess import fit_image, to_tensor


@torch.no_grad()
def first_pass(model, ims):
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    pf, c, r = model.encoder.inference_placement(x)
    return x, pf, c.numpy(), r.numpy()


def zoom_affine(c, r, frame: int, size: int, k: float, max_zoom: float) -> np.ndarray:
    """2x3 affine from the frame to a size x size crop centred on c (grid units) of half-side k r."""
    cx, cy = (c[0] + 1) * frame / 2, (c[1] + 1) * frame / 2
    half = max(k * r * frame / 2, frame / (2 * max_zoom))
    half = min(half, frame / 2)
    s = size / (2 * half)
    return np.array([[s, 0, size / 2 - s * cx], [0, s, size / 2 - s * cy]], np.float64)


@torch.no_grad()
def encode_zoomed(model, ims, masks, k: float, max_zoom: float):
    """The second look: each frame cut about the first pass's centroid, ``k`` radii to each side,
    then the first pass again on the cut-outs; the true masks are cut alike (for the IoU)."""
    size, frame = model.cfg.image_size, ims.shape[1]
    _x, _pf, c, r = first_pass(model, ims)
    crops, cms = [], []
    for i, im in enumerate(ims):
        A = zoom_affine(c[i], r[i], frame, size, k, max_zoom)
        crop = cv2.warpAffine(
            np.ascontiguousarray(im), A, (size, size), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE
        )
        crops.append(crop if crop.ndim == 3 else crop[:, :, None])
        cms.append(cv2.warpAffine(masks[i].astype(np.float32), A, (size, size), flags=cv2.INTER_LINEAR))
    x, pf, c, r = first_pass(model, crops)
    return x, pf, torch.from_numpy(c), torch.from_numpy(r), np.stack(cms)


def geometry(pf, c, masks, size):
    t = torch.from_numpy(masks).float()[:, None]
    if t.shape[-1] != size:
        t = F.adaptive_avg_pool2d(t, size)
    ct, _ = mask_moments(F.avg_pool2d(t, 2))
    pm, tm = pf > 0.5, t > 0.5
    iou = (pm & tm).sum((1, 2, 3)).float() / (pm | tm).sum((1, 2, 3)).float().clamp_min(1)
    return iou.numpy(), ((torch.as_tensor(c) - ct).norm(dim=1) * size / 2).numpy()


@torch.no_grad()
def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("coil")
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--k", type=float, nargs="+", default=[3.0])
    ap.add_argument("--max-zoom", type=float, default=2.5)
    a = ap.parse_args()
    torch.set_num_threads(2)
    model, _ = load_checkpoint(a.model)
    enc = model.encoder
    srcs = coil_sources(a.coil, objects=list(range(11, 21)))
    bank = texture_bank("test")
    size = model.cfg.image_size
    print("| seed | input | E_2pi / E_pi | IoU median / p10 | centre err px median / p90 (of 64) |")
    print("|---|---|---|---|---|")
    for seed in a.seeds:
        ps = coil_pairs(srcs, ROBOT, a.pairs, seed, bank)
        rows = []
        xs, geo = [], []
        for ims, ms in ((ps.ref, ps.ref_mask), (ps.cur, ps.cur_mask)):
            x, pf, c, r = first_pass(model, ims)
            xs.append(enc._polar_latent(x, pf, torch.from_numpy(c), torch.from_numpy(r)))
            geo.append(geometry(pf, c, ms, size))
        rows.append(("frame (node today)", xs, geo))
        for k in a.k:
            xs, geo = [], []
            for ims, ms in ((ps.ref, ps.ref_mask), (ps.cur, ps.cur_mask)):
                x, pf, c, r, cm = encode_zoomed(model, ims, ms, k, a.max_zoom)
                xs.append(enc._polar_latent(x, pf, c, r))
                geo.append(geometry(pf, c, cm, size))
            rows.append((f"zoomed k={k}", xs, geo))
        for name, (zr, zc), geo in rows:
            yaw = wrap_pi(shift_to_angle(circular_similarity(zr, zc, centre=False).numpy().argmax(1), model.cfg.R))
            e = angle_error_summary(ps.alpha, yaw)
            iou = np.concatenate([g[0] for g in geo])
            ce = np.concatenate([g[1] for g in geo])
            print(
                f"| {seed} | {name} | {e['E_2pi']:.4f} / {e['E_pi']:.4f} | {np.median(iou):.3f} / "
                f"{np.percentile(iou, 10):.3f} | {np.median(ce):.2f} / {np.percentile(ce, 90):.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
