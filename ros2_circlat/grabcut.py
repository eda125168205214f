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

"""The object from a colour image and a box, without depth and without a learned part (``crop:=grabcut``).

GrabCut (OpenCV: colour models of object and background, a graph cut, a few rounds) inside a box:
the region of interest when one is given, else the frame less :data:`MARGIN` of its side on every
edge (an object near the image centre, as a robot looks at what it will grasp). Everything outside
the box is background. Of the pieces GrabCut keeps, the one at (or nearest to) the box's centre is
the object, its holes filled. The work is done at most :data:`WORK_SIDE` pixels a side, so a large
frame costs what a small one does.

Without a box, a mask head's probability seeds GrabCut instead (:func:`object_from_probability`;
the node's ``grabcut_seed``, by default the table-top model's head): the head knows roughly where
the object is, GrabCut draws its edge at the frame's resolution (the head's own mask is 32 px a
side). Without either, the frame's centre is the box.

On colour alone GrabCut sometimes takes a patch of the table with the object, so the node's peer
check also weighs how alike the two views' masks are in size (:func:`area_agreement`): a pair whose
object shrank or grew by a third is the kind that is wrong (docs/experiments.md, "GrabCut").
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from .errors import CirclatError

MARGIN = 0.2  # without a box: the share of the frame's side left out on each edge
WORK_SIDE = 160  # GrabCut runs at most this many pixels on the longer side
ITERATIONS = 4
MIN_PIECE = 0.005  # pieces smaller than this share of the box are never the object
SEED_ITERATIONS = 3  # object_from_probability: GrabCut's rounds (5 gave the same masks on validation scenes)
SEED_PROBABLE, SEED_SURE, SEED_NEAR = 0.5, 0.9, 0.2  # the head's probability: probable, sure object; near it
SEED_BAND = 15 / 160  # beyond this share of the work image's side from p > SEED_NEAR: sure background
AREA_POWER = 2  # the peer check's factor: (smaller mask / larger mask) ** AREA_POWER


class GrabCutError(CirclatError):
    """No object in the box (GrabCut kept nothing) or a box outside the image."""


def find_object(
    rgb: np.ndarray,
    box: tuple[int, int, int, int] | None = None,
    probability: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """``crop:=grabcut``'s object in one view, as the node, ``bag evaluate`` and the benches cut it:
    GrabCut in ``box`` where one is given (:func:`object_from_box`); else, where ``probability`` is
    given (the model's mask head: :meth:`~.estimator.Estimator.object_probability`), GrabCut seeded
    by it (:func:`object_from_probability`); else GrabCut in the frame's centre."""
    if box is None and probability is not None:
        return object_from_probability(rgb, probability(np.asarray(rgb)))
    return object_from_box(rgb, box)


def object_from_box(
    rgb: np.ndarray, box: tuple[int, int, int, int] | None = None, margin: float = MARGIN
) -> np.ndarray:
    """The object's mask (h, w) uint8 (255 on it) in an RGB (or grey) image: GrabCut inside ``box``
    (x, y, width, height; a sensor_msgs/RegionOfInterest, clipped to the image), or without one in
    the frame less ``margin`` of its side on every edge. Raises :class:`GrabCutError`."""
    img = _colour(rgb)
    H, W = img.shape[:2]
    if box is None or box[2] <= 0 or box[3] <= 0 or (box[2] >= W and box[3] >= H):
        # no box, a zero-size ROI (the whole image) or one that leaves no background: the centre
        box = (int(W * margin), int(H * margin), int(W * (1 - 2 * margin)), int(H * (1 - 2 * margin)))
    x0, y0 = max(0, int(box[0])), max(0, int(box[1]))
    x1, y1 = min(W, int(box[0] + box[2])), min(H, int(box[1] + box[3]))
    if x1 - x0 < 4 or y1 - y0 < 4:
        raise GrabCutError(f"box {tuple(box)} leaves under 4x4 pixels of the {W}x{H} image.")
    # the work region: the box and half its size around it (GrabCut learns the background there)
    bw, bh = x1 - x0, y1 - y0
    rx0, ry0 = max(0, x0 - bw // 2), max(0, y0 - bh // 2)
    rx1, ry1 = min(W, x1 + bw // 2), min(H, y1 + bh // 2)
    region = img[ry0:ry1, rx0:rx1]
    s = min(1.0, WORK_SIDE / max(region.shape[:2]))
    small = cv2.resize(region, None, fx=s, fy=s, interpolation=cv2.INTER_AREA) if s < 1 else region
    h, w = small.shape[:2]
    rect = (int((x0 - rx0) * s), int((y0 - ry0) * s), max(2, int(bw * s)), max(2, int(bh * s)))
    rect = (min(rect[0], w - 2), min(rect[1], h - 2), min(rect[2], w - rect[0]), min(rect[3], h - rect[1]))
    if rect[0] == 0 and rect[1] == 0 and rect[2] >= w and rect[3] >= h:  # no background left to learn
        rect = (1, 1, w - 2, h - 2)
    lab = np.zeros((h, w), np.uint8)
    bg, fg = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.setRNGSeed(0)  # GrabCut's colour models start from k-means: the same frame, the same mask
    try:
        cv2.grabCut(cv2.cvtColor(small, cv2.COLOR_RGB2BGR), lab, rect, bg, fg, ITERATIONS, cv2.GC_INIT_WITH_RECT)
    except cv2.error as e:  # e.g. a box of one colour: no model to learn
        raise GrabCutError(f"GrabCut failed: {str(e).strip().splitlines()[-1]}") from None
    keep = np.isin(lab, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    piece = _piece_nearest(keep, (rect[0] + rect[2] / 2, rect[1] + rect[3] / 2), MIN_PIECE * rect[2] * rect[3])
    if piece is None:
        raise GrabCutError("GrabCut found no object in the box.")
    piece = _fill_holes(piece)
    full = np.zeros((H, W), np.uint8)
    up = cv2.resize(piece * 255, (rx1 - rx0, ry1 - ry0), interpolation=cv2.INTER_LINEAR) if s < 1 else piece * 255
    full[ry0:ry1, rx0:rx1] = np.where(up > 127, 255, 0).astype(np.uint8)
    return full


def object_from_probability(rgb: np.ndarray, prob: np.ndarray, iterations: int = SEED_ITERATIONS) -> np.ndarray:
    """The object's mask (h, w) uint8 (255 on it): GrabCut over the whole frame seeded by ``prob``
    (h, w), the mask head's probability (:meth:`~.estimator.Estimator.object_probability`): probable
    object where p > 0.5, sure object where p > 0.9 (eroded by 2 px), sure background farther than
    :data:`SEED_BAND` of the side from p > 0.2, probable background elsewhere. The largest piece
    GrabCut keeps, its holes filled. Deterministic (OpenCV's random state is seeded each call).
    Raises :class:`GrabCutError` where the head found nothing."""
    img = _colour(rgb)
    H, W = img.shape[:2]
    p = np.asarray(prob, np.float32)
    if p.shape != (H, W):
        raise GrabCutError(f"the probability map is {p.shape[1]}x{p.shape[0]}, the image {W}x{H}.")
    s = min(1.0, WORK_SIDE / max(H, W))
    if s < 1:
        img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        p = np.asarray(cv2.resize(p, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_AREA), np.float32)
    h, w = img.shape[:2]
    lab = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    lab[p > SEED_PROBABLE] = cv2.GC_PR_FGD
    lab[cv2.erode((p > SEED_SURE).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0] = cv2.GC_FGD
    band = max(3, int(round(SEED_BAND * max(h, w))) | 1)
    lab[cv2.dilate((p > SEED_NEAR).astype(np.uint8), np.ones((band, band), np.uint8)) == 0] = cv2.GC_BGD
    if not np.isin(lab, (cv2.GC_FGD, cv2.GC_PR_FGD)).any():
        raise GrabCutError("the mask head found no object in the frame.")
    if not np.isin(lab, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        raise GrabCutError("the mask head left no background in the frame to learn.")
    bg, fg = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.setRNGSeed(0)  # GrabCut's colour models start from k-means: the same frame, the same mask
    try:
        # the rectangle is not read with GC_INIT_WITH_MASK
        cv2.grabCut(cv2.cvtColor(img, cv2.COLOR_RGB2BGR), lab, (0, 0, w, h), bg, fg, iterations, cv2.GC_INIT_WITH_MASK)
    except cv2.error as e:  # e.g. a frame of one colour: no model to learn
        raise GrabCutError(f"GrabCut failed: {str(e).strip().splitlines()[-1]}") from None
    keep = np.isin(lab, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(keep, connectivity=8)
    if n < 2:
        raise GrabCutError("GrabCut kept nothing of the mask head's object.")
    piece = _fill_holes((comp == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8))
    if s < 1:
        up = cv2.resize(piece * 255, (W, H), interpolation=cv2.INTER_LINEAR)
        return np.where(up > 127, 255, 0).astype(np.uint8)
    return piece * np.uint8(255)


def _colour(rgb: np.ndarray) -> np.ndarray:
    """An 8-bit RGB (or grey, or RGBA) image as contiguous (h, w, 3) uint8 for GrabCut."""
    img = np.asarray(rgb)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, 2)
    img = np.ascontiguousarray(img[:, :, :3])
    if img.dtype != np.uint8:
        raise GrabCutError(f"crop grabcut needs an 8-bit colour or grey image, not {img.dtype}.")
    return img


def _piece_nearest(keep: np.ndarray, centre: tuple[float, float], min_px: float) -> np.ndarray | None:
    """The connected piece (of at least ``min_px`` pixels) containing ``centre`` or nearest to it."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(keep, connectivity=8)
    best, best_d = 0, np.inf
    cx, cy = centre
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < min_px:
            continue
        ys, xs = np.nonzero(lab == i)
        d = float(np.min(np.hypot(xs - cx, ys - cy)))
        if d < best_d:
            best, best_d = i, d
    return (lab == best).astype(np.uint8) if best else None


def _fill_holes(m: np.ndarray) -> np.ndarray:
    """The piece with every hole inside it filled (flood fill of the background from outside)."""
    pad = np.pad(m, 1)
    outside = pad.copy()
    cv2.floodFill(outside, None, (0, 0), 1)
    return (pad | (1 - outside))[1:-1, 1:-1].astype(np.uint8)


def area_agreement(share_a: float, share_b: float) -> float:
    """How alike two views' objects are in size: (smaller share of its frame / larger) ** AREA_POWER,
    in [0, 1]; 0 where either is empty."""
    lo, hi = sorted((float(share_a), float(share_b)))
    return (lo / hi) ** AREA_POWER if lo > 0 else 0.0
