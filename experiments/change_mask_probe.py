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

"""Can the pair find its object? What changed between the two views once the table is registered.

    python3 experiments/change_mask_probe.py SCENES_VAL [N]

A fixed camera (or one that moves a little) sees the table stay and the turned object change: view b
registered onto view a (ECC, affine, on gradient magnitudes, coarse to fine), the per-channel
gain-corrected difference thresholded (median + 6 MAD), the blob nearest the image centre, its convex
hull as the region, and GrabCut inside it (outside = background), its largest piece, for each view's own mask. The IoU of
each view's mask with the renderer's, and the time. On `circlat data scenes SCENES_VAL --scenes 400
--seed 1 --split val`, 100 pairs: IoU median 0.81, 43.5 % of the views below 0.5, 134 ms a pair
(docs/experiments.md). Not kept: the scenes change the light between views, and the registration
fails on repeating textures.
"""

import math
import sys
import time

import cv2
import numpy as np

from ros2_circlat.data.scenes import load_scenes, read_view


def gradient_magnitude(g: np.ndarray) -> np.ndarray:
    g = cv2.GaussianBlur(g.astype(np.float32) / 255, (5, 5), 1.0)
    m = np.hypot(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))
    return m / (m.mean() + 1e-6)


def register(a8: np.ndarray, b8: np.ndarray) -> np.ndarray:
    """3x3 H with a(u) ~ b(H^-1 u), or the identity where ECC does not converge."""
    ga, gb = gradient_magnitude(a8), gradient_magnitude(b8)
    w = np.eye(2, 3, dtype=np.float32)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6)
    try:
        for sc in (0.25, 0.5, 1.0):
            ws = w.copy()
            ws[:, 2] *= sc
            small = [cv2.resize(g, None, fx=sc, fy=sc, interpolation=cv2.INTER_AREA) for g in (ga, gb)]
            _, ws = cv2.findTransformECC(small[0], small[1], ws, cv2.MOTION_AFFINE, crit, None, 3)
            w = ws.copy()
            w[:, 2] /= sc
    except cv2.error:
        return np.eye(3)
    return np.linalg.inv(np.vstack([w, [0, 0, 1]]).astype(np.float64))


def change_masks(rgb_a: np.ndarray, rgb_b: np.ndarray):
    h, w = rgb_a.shape[:2]
    H = register(cv2.cvtColor(rgb_a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(rgb_b, cv2.COLOR_RGB2GRAY))
    wb = cv2.warpPerspective(rgb_b, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    valid = cv2.warpPerspective(np.ones((h, w), np.uint8), H, (w, h), flags=cv2.INTER_NEAREST)
    valid = cv2.erode(valid, np.ones((5, 5), np.uint8)) > 0
    fa = cv2.GaussianBlur(rgb_a.astype(np.float32), (5, 5), 1.2)
    fb = cv2.GaussianBlur(wb.astype(np.float32), (5, 5), 1.2)
    for ch in range(3):  # the light changes between the views: b's gain and offset fitted onto a's
        A = np.stack([fb[..., ch][valid], np.ones(valid.sum())], 1)
        coef = np.linalg.lstsq(A, fa[..., ch][valid], rcond=None)[0]
        fb[..., ch] = fb[..., ch] * coef[0] + coef[1]
    d = np.abs(fa - fb).max(2) / 255.0
    d[~valid] = 0
    med = np.median(d[valid])
    mad = np.median(np.abs(d[valid] - med)) + 1e-6
    m = (d > max(med + 6 * mad, 0.05)).astype(np.uint8)
    m = cv2.morphologyEx(
        cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)), cv2.MORPH_CLOSE, np.ones((7, 7), np.uint8)
    )
    n, lab, stats, cent = cv2.connectedComponentsWithStats(m)
    centre = np.array([w / 2, h / 2])
    blobs = [
        (math.log(stats[i, cv2.CC_STAT_AREA]) - 6 * np.linalg.norm(cent[i] - centre) / w, i)
        for i in range(1, n)
        if stats[i, cv2.CC_STAT_AREA] >= 20
    ]
    if not blobs:
        return None
    best = max(blobs)[1]  # large and near the centre
    region = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(region, cv2.convexHull(np.argwhere(lab == best)[:, ::-1].astype(np.int32)), 1)
    region = cv2.dilate(region, np.ones((5, 5), np.uint8))
    out = []
    for img, u in (
        (rgb_a, region),
        (rgb_b, cv2.warpPerspective(region, np.linalg.inv(H), (w, h), flags=cv2.INTER_NEAREST)),
    ):
        gm = np.where(u > 0, cv2.GC_PR_FGD, cv2.GC_BGD).astype(np.uint8)
        try:
            cv2.grabCut(img, gm, None, np.zeros((1, 65)), np.zeros((1, 65)), 3, cv2.GC_INIT_WITH_MASK)
            fg = np.isin(gm, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
        except cv2.error:
            fg = u
        k, lab2, st2, _ = cv2.connectedComponentsWithStats(fg)  # its largest piece
        out.append(lab2 == 1 + int(np.argmax(st2[1:, cv2.CC_STAT_AREA])) if k > 1 else fg > 0)
    return out


def main(src: str, n: int = 100) -> None:
    meta = load_scenes(src)
    ious, ms = [], []
    for s in meta["scenes"][:n]:
        (ra, _, ia), (rb, _, ib) = read_view(src, s["scene"], "a"), read_view(src, s["scene"], "b")
        t0 = time.perf_counter()
        masks = change_masks(ra, rb)
        ms.append((time.perf_counter() - t0) * 1e3)
        for m, inst in zip(masks or (np.zeros_like(ia, bool),) * 2, (ia, ib)):
            ious.append(float((m & (inst == 1)).sum() / max(1, (m | (inst == 1)).sum())))
    iou = np.array(ious)
    print(
        f"{len(iou) // 2} pairs: IoU median {np.median(iou):.3f}, below 0.5 {np.mean(iou < 0.5):.3f}, {np.median(ms):.0f} ms"
    )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 100)
