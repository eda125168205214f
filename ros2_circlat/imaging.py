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

"""Image geometry without ROS: crops around the object for the node's ``crop`` modes, and
rotation about the image centre (datasets and the classical peers), the object of a view on a black
background.

The default model finds the object anywhere in its frame, but it sees the frame at 64 px: on a
wide camera image the object must first be cut out. A region of interest (x, y, w, h) or a mask
gives the object's place; the crop is a square of ``scale`` times the object's longer side about
its centre (the ROI's centre, or the mask's centroid), zero-padded where it leaves the image.
"""

from __future__ import annotations

import cv2
import numpy as np

from .errors import CirclatError


def rotate_about_centre(img: np.ndarray, deg: float) -> np.ndarray:
    """Counter-clockwise (as displayed) rotation about the image centre, black fill."""
    h, w = img.shape[:2]
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), deg, 1.0)
    out = cv2.warpAffine(img, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out.reshape(img.shape)


def crop_square(img: np.ndarray, cx: float, cy: float, side: float) -> np.ndarray:
    """The square of ``side`` pixels centred on (cx, cy) (pixel-centre coordinates), zeros outside."""
    s = max(1, int(round(side)))
    x0 = int(round(cx - s / 2 + 0.5))
    y0 = int(round(cy - s / 2 + 0.5))
    h, w = img.shape[:2]
    out = np.zeros((s, s) + img.shape[2:], img.dtype)
    sx0, sy0 = max(0, x0), max(0, y0)
    sx1, sy1 = min(w, x0 + s), min(h, y0 + s)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = img[sy0:sy1, sx0:sx1]
    return out


def crop_roi(img: np.ndarray, x: int, y: int, w: int, h: int, scale: float = 2.0) -> np.ndarray:
    """Crop about a sensor_msgs/RegionOfInterest (x_offset, y_offset, width, height).
    A zero-size ROI (the message's 'full image' meaning) returns the image unchanged."""
    if w <= 0 or h <= 0:
        return img
    H, W = img.shape[:2]
    if x >= W or y >= H:
        raise CirclatError(f"ROI ({x}, {y}, {w}, {h}) lies outside the {W}x{H} image.")
    return crop_square(img, x + w / 2 - 0.5, y + h / 2 - 0.5, scale * max(w, h))


def _mask_square(mask: np.ndarray, scale: float) -> tuple[np.ndarray, float, float, float]:
    """(the mask as booleans, its centroid x, y, the crop's side: ``scale`` times the bounding box's
    longer side). Raises CirclatError for an empty mask."""
    on = (mask[:, :, 0] if mask.ndim == 3 else mask) > 0
    ys, xs = np.nonzero(on)
    if len(xs) == 0:
        raise CirclatError("mask is empty: no object pixel.")
    side = scale * max(xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
    return on, float(xs.mean()), float(ys.mean()), float(side)


def crop_mask(img: np.ndarray, mask: np.ndarray, scale: float = 2.0) -> np.ndarray:
    """Erase the background (mask == 0) and crop about the mask's centroid, side ``scale`` times the
    mask's bounding-box longer side. Raises CirclatError for an empty or mismatched mask."""
    if mask.shape[:2] != img.shape[:2]:
        raise CirclatError(f"mask is {mask.shape[1]}x{mask.shape[0]}, the image {img.shape[1]}x{img.shape[0]}.")
    on, cx, cy, side = _mask_square(mask, scale)
    erased = img * on.reshape(on.shape + (1,) * (img.ndim - 2)).astype(img.dtype)
    return crop_square(erased, cx, cy, side)


def crop_silhouette(mask: np.ndarray, scale: float = 2.0) -> np.ndarray:
    """The mask itself as an image (255 on the object, 0 off it), cropped as :func:`crop_mask` crops
    the image it cuts out: the object's silhouette, what the peer check correlates besides the colours."""
    on, cx, cy, side = _mask_square(mask, scale)
    return crop_square(on, cx, cy, side).astype(np.uint8) * np.uint8(255)


def level_range(img: np.ndarray) -> int:
    """max - min of a uint8 image's levels over every channel, on every second pixel each way: how far a
    view is from blank (a lens cap, the light off, a dark object on a dark background)."""
    v = np.asarray(img)[::2, ::2]
    return int(v.max()) - int(v.min()) if v.size else 0


def object_mask(img: np.ndarray, threshold: int = 12) -> np.ndarray:
    """Mask of an object on an erased (black) background: threshold, close, fill holes. (h, w) uint8 0/1."""
    g = img.max(axis=2) if img.ndim == 3 else img
    m = (g > threshold).astype(np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    filled = np.zeros_like(m)
    if cnts:
        big = [c for c in cnts if cv2.contourArea(c) >= 0.002 * m.size] or [max(cnts, key=cv2.contourArea)]
        cv2.drawContours(filled, big, -1, 1, thickness=-1)
    return filled
