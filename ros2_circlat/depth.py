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

"""The object from an aligned depth image, without ROS and without camera intrinsics (``crop:=depth``).

The object is the connected blob that stands out of its supporting plane (a table, a bin's floor).
Under a pinhole camera the inverse depth of a plane is affine in the pixel coordinates,
``1/Z = a u + b v + c``, whatever the camera's intrinsics and tilt, so the plane is fitted by RANSAC
on inverse depth; a pixel belongs to something standing on it where it is closer to the camera than
the plane by more than ``min_height`` metres. Of the blobs, the one at (or nearest to) the region of
interest's centre, else the image centre, is the object.

Invalid depth (0, NaN, infinity: no return) is never object and never plane; a frame with too few
valid pixels, no plane or no blob raises :class:`DepthError` with the reason, which the node counts
under ``errors_depth``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import CirclatError

MIN_VALID = 0.2  # the share of valid pixels below which a frame says nothing about its plane
DEPTH_ENCODINGS = {"16UC1": ("u2", 1e-3), "mono16": ("u2", 1e-3), "32FC1": ("f4", 1.0)}


class DepthError(CirclatError):
    """A depth image that gives no object: too few valid pixels, no supporting plane, no blob."""


@dataclass
class DepthSegmentation:
    mask: np.ndarray  # (h, w) uint8, 255 on the object
    plane: tuple[float, float, float]  # (a, b, c): 1/Z = a u + b v + c on the supporting plane
    valid_share: float  # the share of pixels with a depth
    blobs: int  # the blobs standing out of the plane (the object is one of them)
    height: np.ndarray  # (h, w) float32 metres above the plane (:func:`height_above_plane`)

    def height_image(self) -> np.ndarray:
        """The object's height map as uint8: 0 off the object, 255 at its highest point (what
        ``crop:=depth``'s peer check correlates besides the colours)."""
        height = self.height * (self.mask > 0)
        return (255 * height / max(1e-6, float(height.max()))).clip(0, 255).astype(np.uint8)


def depth_metres(msg) -> np.ndarray:
    """A sensor_msgs/Image depth message (16UC1 in millimetres, 32FC1 in metres) -> (h, w) float32
    metres, NaN where there is no return. Raises :class:`DepthError` for another encoding or a
    truncated buffer."""
    from .imgcodec import as_bytes

    enc = str(msg.encoding)
    if enc not in DEPTH_ENCODINGS:
        raise DepthError(f"depth encoding {enc!r}; publish 16UC1 (mm) or 32FC1 (m), aligned to the colour image.")
    kind, scale = DEPTH_ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    row = w * 4 if kind == "f4" else w * 2
    if h <= 0 or w <= 0 or step < row:
        raise DepthError(f"depth image {w}x{h} with step {step} ({enc}) is empty or its step is too small.")
    buf = as_bytes(msg.data)
    if buf.size < step * (h - 1) + row:
        raise DepthError(f"depth data has {buf.size} bytes, a {w}x{h} {enc} image with step {step} needs more.")
    rows = np.lib.stride_tricks.as_strided(buf, shape=(h, row), strides=(step, 1))
    dt = np.dtype((">" if msg.is_bigendian else "<") + kind)
    d = np.ascontiguousarray(rows).view(dt).reshape(h, w).astype(np.float32) * np.float32(scale)
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return d


def fit_plane(
    depth: np.ndarray, iterations: int = 64, samples: int = 1500, tolerance: float = 0.01, seed: int = 0
) -> tuple[np.ndarray, float]:
    """RANSAC of ``1/Z = a u + b v + c`` on the valid pixels of ``depth`` (metres); a pixel is an
    inlier where its depth lies within ``tolerance`` (relative) of the plane's. -> ((a, b, c), the
    inlier share of the sampled pixels), refined by least squares on the inliers."""
    ys, xs = np.nonzero(np.isfinite(depth))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(xs), size=min(samples, len(xs)), replace=False)
    u, v = xs[pick].astype(np.float64), ys[pick].astype(np.float64)
    q = 1.0 / depth[ys[pick], xs[pick]].astype(np.float64)
    A = np.stack([u, v, np.ones_like(u)], 1)
    # each trial: three random pixels -> the plane through them (batched: one solve for all trials)
    tri = rng.integers(0, len(u), size=(iterations, 3))
    M = A[tri]  # (iterations, 3, 3)
    ok = np.abs(np.linalg.det(M)) > 1e-9
    planes = np.zeros((iterations, 3))
    planes[ok] = np.linalg.solve(M[ok], q[tri][ok][:, :, None])[:, :, 0]
    # relative depth residual |Z - Zp| / Z = |q - qp| / qp
    pred = planes @ A.T  # (iterations, n)
    inl = (np.abs(q[None] - pred) <= tolerance * np.maximum(pred, 1e-9)) & ok[:, None]
    best = int(np.argmax(inl.sum(1)))
    keep = inl[best]
    if keep.sum() < 3:
        raise DepthError("depth image: no supporting plane found (no three pixels agree on one).")
    plane, *_ = np.linalg.lstsq(A[keep], q[keep], rcond=None)
    return plane, float(keep.mean())


def segment_depth(
    depth: np.ndarray,
    roi: tuple[int, int, int, int] | None = None,
    min_height: float = 0.01,
    min_area: float = 0.001,
    seed: int = 0,
) -> DepthSegmentation:
    """The object's mask from an aligned depth image (metres, NaN or 0 = no return).

    ``min_height``: metres closer to the camera than the plane that count as standing on it;
    ``min_area``: the smallest blob, as a share of the frame; ``roi`` (x, y, w, h): where the object
    is (its centre picks the blob), else the image centre."""
    d = np.asarray(depth, np.float32).copy()
    if d.ndim == 3:
        d = d[:, :, 0]
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    h, w = d.shape
    valid = np.isfinite(d)
    share = float(valid.mean())
    if share < MIN_VALID:
        raise DepthError(
            f"depth image: only {100 * share:.0f} % of its pixels have a depth (at least {100 * MIN_VALID:.0f} %)."
        )
    plane, _ = fit_plane(d, seed=seed)
    zp = _plane_depth((h, w), plane)
    with np.errstate(invalid="ignore"):
        raw = (valid & (zp - d > min_height)).astype(np.uint8)
    # holes of no return inside the object (dark or shiny spots, speckle) belong to it; valid gaps do not
    closed = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    above = cv2.morphologyEx(np.where(valid, raw, closed).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(above, connectivity=8)
    big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= max(4, min_area * h * w)]
    if not big:
        raise DepthError(f"depth image: nothing stands {100 * min_height:.0f} cm or more out of the supporting plane.")
    if roi is not None and roi[2] > 0 and roi[3] > 0:
        cx, cy = roi[0] + roi[2] / 2 - 0.5, roi[1] + roi[3] / 2 - 0.5
    else:
        cx, cy = (w - 1) / 2, (h - 1) / 2
    ys, xs = np.nonzero(np.isin(labels, big))
    lab = np.asarray(labels[ys, xs], np.intp)
    d2 = (xs - cx) ** 2 + (ys - cy) ** 2
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, lab, d2)  # each blob's pixel nearest the centre (0 where the blob covers it)
    target = int(np.argmin(nearest))
    mask = np.where(labels == target, 255, 0).astype(np.uint8)
    abc = (float(plane[0]), float(plane[1]), float(plane[2]))
    return DepthSegmentation(mask, abc, share, len(big), _height(zp, d))


def mask_from_depth(depth: np.ndarray, min_height: float = 0.01, max_side: int = 320) -> np.ndarray:
    """:func:`segment_depth`'s mask at the depth image's own size, the segmentation itself run on the
    image decimated to at most ``max_side`` pixels a side (a VGA frame costs what a 320 px one does)."""
    return object_from_depth(depth, min_height, max_side)[0]


def object_from_depth(
    depth: np.ndarray, min_height: float = 0.01, max_side: int = 320
) -> tuple[np.ndarray, np.ndarray]:
    """(mask, height) at the depth image's own size: :func:`mask_from_depth`'s mask and the object's
    height map as uint8 (0 off the object, 255 at its highest point), what ``crop:=depth``'s peer check
    correlates besides the colours."""
    h, w = depth.shape[:2]
    step = max(1, int(np.ceil(max(h, w) / max_side)))
    small = depth[::step, ::step]
    seg = segment_depth(small, min_height=min_height)
    h8 = seg.height_image()
    if step == 1:
        return seg.mask, h8
    return (
        cv2.resize(seg.mask, (w, h), interpolation=cv2.INTER_NEAREST),
        cv2.resize(h8, (w, h), interpolation=cv2.INTER_NEAREST),
    )


def _plane_depth(shape: tuple[int, int], plane) -> np.ndarray:
    """The plane (a, b, c)'s depth at every pixel, infinity beyond its horizon (nothing stands there)."""
    vv, uu = np.mgrid[0 : shape[0], 0 : shape[1]]
    qp = plane[0] * uu + plane[1] * vv + plane[2]  # the plane's inverse depth
    with np.errstate(divide="ignore"):
        return np.where(qp > 0, 1.0 / qp, np.inf)


def _height(zp: np.ndarray, depth: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        out = np.nan_to_num(zp - depth, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(out, 0, None).astype(np.float32)


def height_above_plane(depth: np.ndarray, plane) -> np.ndarray:
    """(h, w) float32: how much closer to the camera than the plane (a, b, c) each pixel is, metres
    (0 where there is no depth or nothing stands out): the object's height map, whatever its colours."""
    return _height(_plane_depth(depth.shape[:2], plane), depth)


def object_position(depth: np.ndarray, mask: np.ndarray, k) -> tuple[float, float, float] | None:
    """The object's place in the camera's optical frame (x right, y down, z forward; metres): the mean
    of its visible surface points, each pixel (u, v) of ``mask`` with a valid depth Z back-projected by
    the pinhole intrinsics ``k`` (fx, fy, cx, cy: CameraInfo's K[0], K[4], K[2], K[5]) to
    ((u - cx) Z / fx, (v - cy) Z / fy, Z). None when no masked pixel has a depth or ``k`` is unusable."""
    fx, fy, cx, cy = (float(v) for v in k)
    if not (all(np.isfinite((fx, fy, cx, cy))) and fx > 0 and fy > 0):
        return None
    v, u = np.nonzero(mask > 0)
    z = depth[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    if not ok.any():
        return None
    u, v, z = u[ok], v[ok], z[ok]
    return float(((u - cx) * z / fx).mean()), float(((v - cy) * z / fy).mean()), float(z.mean())
