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

"""The classical estimators (no training) that the inverse path, training and the bench share.

- polar phase correlation: centre on the object, warpPolar, circular cross-correlation along the
  angle axis (1-degree bins), then the 180-degree case resolved in the image domain by comparing the
  reference rotated by both candidates with the current image;
- Fourier-Mellin: log-polar resampling of the FFT magnitude (which ignores where the object sits),
  phase correlation along the angle axis, the 180-degree case resolved in the image domain;
- the principal-axis angle from image moments (pi-periodic: scored with E_pi only).

Angles follow the datasets' convention: positive = counter-clockwise in the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .angles import wrap_pi
from .grabcut import area_agreement


def _grey(img: np.ndarray) -> np.ndarray:
    if img.ndim == 3:
        g = img[:, :, 0] if img.shape[2] == 1 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    else:
        g = img
    return g.astype(np.float32)


def object_centre(img: np.ndarray, threshold: float = 10.0) -> tuple[float, float]:
    """Centroid of the object mask (pixels brighter than the erased background), else of intensity."""
    g = _grey(img)
    m = (g > threshold).astype(np.float32)
    w = m if m.sum() > 10 else g
    M = cv2.moments(w)
    if M["m00"] <= 0:
        return (g.shape[1] - 1) / 2, (g.shape[0] - 1) / 2
    # plain floats for OpenCV
    return float(M["m10"] / M["m00"]), float(M["m01"] / M["m00"])


def polar_phase_correlation(
    ref: np.ndarray, cur: np.ndarray, bins: int = 360, resolve_flip: bool = True, centre: str = "object"
) -> float:
    """Relative in-plane rotation (radians, counter-clockwise positive) from ref to cur."""
    g1, g2 = _grey(ref), _grey(cur)
    h, w = g1.shape
    if centre == "object":
        c1, c2 = object_centre(ref), object_centre(cur)
    else:
        c1 = c2 = ((w - 1) / 2, (h - 1) / 2)
    rmax = min(h, w) / 2
    nr = int(rmax)
    # warpPolar: rows are angles measured clockwise on the display (y points down)
    c1, c2 = (float(c1[0]), float(c1[1])), (float(c2[0]), float(c2[1]))
    # WARP_FILL_OUTLIERS: without it, polar samples beyond the image are left uninitialised
    p1 = cv2.warpPolar(g1, (nr, bins), c1, rmax, cv2.WARP_POLAR_LINEAR + cv2.INTER_LINEAR + cv2.WARP_FILL_OUTLIERS)
    p2 = cv2.warpPolar(g2, (nr, bins), c2, rmax, cv2.WARP_POLAR_LINEAR + cv2.INTER_LINEAR + cv2.WARP_FILL_OUTLIERS)
    p1 = p1 - p1.mean()
    p2 = p2 - p2.mean()
    F1, F2 = np.fft.rfft(p1, axis=0), np.fft.rfft(p2, axis=0)
    corr = np.fft.irfft((F2 * np.conj(F1)).sum(axis=1), n=bins)
    k = int(np.argmax(corr))
    a = -2 * math.pi * k / bins  # clockwise rows -> counter-clockwise angle
    if resolve_flip:
        scores = []
        for cand in (a, a + math.pi):
            M = cv2.getRotationMatrix2D(c1, math.degrees(cand), 1.0)
            M[:, 2] += np.array(c2) - np.array(c1)
            rot = cv2.warpAffine(g1, M, (w, h))
            scores.append(float(np.corrcoef(rot.ravel(), g2.ravel())[0, 1]) if rot.std() > 0 and g2.std() > 0 else 0.0)
        if scores[1] > scores[0]:
            a += math.pi
    return float(wrap_pi(a))


def principal_axis(img: np.ndarray) -> float:
    """Orientation of the principal axis (radians, counter-clockwise), defined modulo pi."""
    g = _grey(img)
    m = (g > 10).astype(np.float32)
    M = cv2.moments(m if m.sum() > 10 else g)
    return -0.5 * math.atan2(2 * M["mu11"], M["mu20"] - M["mu02"])


def moments_angle(ref: np.ndarray, cur: np.ndarray) -> float:
    return float(wrap_pi(principal_axis(cur) - principal_axis(ref)))


def _hann2(h: int, w: int) -> np.ndarray:
    return np.outer(np.hanning(h), np.hanning(w)).astype(np.float32)


def fourier_mellin(ref: np.ndarray, cur: np.ndarray, bins: int = 360, band: float = 1.0) -> float:
    """Fourier-Mellin rotation estimate (radians, counter-clockwise positive), no training.

    The FFT magnitude ignores translation; on a log-polar grid about the zero frequency a rotation
    is a shift along the angle axis and a scale change a shift along log-radius, so one 2-D phase
    correlation of the two log-polar magnitude spectra gives both. The magnitude of a real image's
    spectrum is symmetric (period pi): the 180-degree case is resolved in the image domain by
    undoing each candidate rotation and scale and phase-correlating the translation; the candidate
    with the stronger translation peak wins.
    """
    g1, g2 = _grey(ref), _grey(cur)
    h, w = g1.shape
    win = _hann2(h, w)
    ys, xs = np.mgrid[0:h, 0:w]
    r2 = ((ys - h / 2) / h) ** 2 + ((xs - w / 2) / w) ** 2
    hp = (1.0 - np.cos(np.pi * np.clip(np.sqrt(r2) * 2, 0, 1))).astype(np.float32)  # high-pass emphasis

    def logpolar(g):
        mag = np.abs(np.fft.fftshift(np.fft.fft2((g - g.mean()) * win))).astype(np.float32) * hp
        lp = cv2.warpPolar(
            np.log1p(mag),
            (w // 2, bins),
            (w / 2, h / 2),
            band * min(h, w) / 2,
            cv2.WARP_POLAR_LOG + cv2.INTER_LINEAR + cv2.WARP_FILL_OUTLIERS,
        )
        lp = lp - lp.mean(axis=0, keepdims=True)  # the radial profile is the same at every angle
        return lp * np.hanning(lp.shape[1])[None, :].astype(np.float32)  # periodic in angle, not in radius

    lp1, lp2 = logpolar(g1), logpolar(g2)
    (dx, dy), _ = cv2.phaseCorrelate(lp1.astype(np.float64), lp2.astype(np.float64))
    a = -2 * math.pi * dy / bins  # warpPolar rows turn clockwise on the display
    log_s = dx * math.log(band * min(h, w) / 2) / (w // 2)  # the spectrum scales by 1/s
    # a peak far along log-radius is spurious (an empty or flat image): keep the scale within 1/2..2
    s_img = math.exp(-min(max(log_s, -math.log(2.0)), math.log(2.0))) if math.isfinite(log_s) else 1.0
    best, best_a = -np.inf, a
    for cand in (a, a + math.pi):
        M = cv2.getRotationMatrix2D((w / 2, h / 2), math.degrees(cand), s_img)
        rot = cv2.warpAffine(g1, M, (w, h))
        _, resp = cv2.phaseCorrelate((rot * win).astype(np.float64), (g2 * win).astype(np.float64))
        if resp > best:
            best, best_a = resp, cand
    return float(wrap_pi(best_a))


PEER_SIZE = 64  # the classical peers see a crop at the model's input size
PEER_SCALE_DEG = 5.0


def peer_agreement(
    yaw: float, views: list[tuple[np.ndarray, np.ndarray]], scale_deg: float = PEER_SCALE_DEG
) -> tuple[float, list[float]]:
    """How well an estimate ``yaw`` (radians, counter-clockwise on the display) agrees with polar phase
    correlation on the same crops: ``views`` is a list of (reference crop, current crop), e.g. the
    colour crops and the height maps of ``crop:=depth``. -> (exp(-sum of the folded disagreements in
    degrees / ``scale_deg``), each peer's angle). Folded: modulo a half turn, so that a flip of a
    symmetric object (a right grasp) is no disagreement. The factor multiplies the published confidence:
    an estimate that no independent method shares is the kind that is wrong."""
    total, angles = 0.0, []
    for ref, cur in views:
        r = cv2.resize(ref, (PEER_SIZE, PEER_SIZE), interpolation=cv2.INTER_AREA)
        c = cv2.resize(cur, (PEER_SIZE, PEER_SIZE), interpolation=cv2.INTER_AREA)
        a = polar_phase_correlation(r, c)
        angles.append(a)
        d = abs(math.degrees(float(wrap_pi(a - yaw))))
        total += min(d, 180.0 - d)
    return math.exp(-total / scale_deg), angles


FUSE_DEG = 5.0  # the model and the colour peer this close (modulo a half turn) outvote the shape peer


def fuse_peers(yaw: float, colour: float, second: float, shape_turns: bool = False) -> tuple[float, bool, bool]:
    """The peer check's published turn from the model's ``yaw`` and its two peers' angles (radians,
    counter-clockwise on the display): polar correlation on the colour crops and on the second peer's
    crops, the object's shape (its height maps with ``crop:=depth``, its silhouettes, the masks
    themselves, with mask and grabcut). The second peer's angle, unless the model and the colour peer
    agree within :data:`FUSE_DEG` modulo a half turn and it does not (a shape that shows no turn, a
    round can with a label); then the half turn that two of the three see, or with ``shape_turns``
    the one nearer the second peer's angle (``crop:=grabcut``: docs/experiments.md, "The silhouette
    sets GrabCut's half turn"). -> (turn, the model
    outvoted: the second peer's angle published more than FUSE_DEG from the model's, turned by half a
    turn: away from the angle chosen). docs/experiments.md, "The peers' vote"."""

    def folded(a: float, b: float) -> float:
        d = abs(float(wrap_pi(a - b)))
        return min(d, math.pi - d)

    def sees_turned(a: float, b: float) -> bool:  # b is nearer a + pi than a
        return abs(float(wrap_pi(a + math.pi - b))) < abs(float(wrap_pi(a - b)))

    tol = math.radians(FUSE_DEG)
    kept = folded(yaw, colour) < tol and folded(yaw, second) > tol
    out = yaw if kept else second
    replaced = not kept and folded(yaw, second) > tol
    if shape_turns:
        turned = sees_turned(out, second)
    else:
        turned = sum(sees_turned(out, v) for v in (yaw, colour, second)) >= 2
    return float(wrap_pi(out + math.pi if turned else out)), replaced, turned


@dataclass
class PeerView:
    """What the peer check needs of one view beside its colour crop: the second peer's crop (the
    height map's with ``crop:=depth``, the mask's own, a silhouette, with mask and grabcut), and with
    grabcut the mask's share of the frame."""

    second: np.ndarray | None = None
    share: float | None = None


@dataclass
class PeerCheck:
    """What the peer check made of one estimate: the turn to publish, the confidence's factor, and
    whether the peers outvoted the model or turned it by half a turn."""

    yaw: float
    factor: float
    replaced: bool = False
    turned: bool = False


def peer_check(
    yaw: float, crop: str, ref: np.ndarray, cur: np.ndarray, aux: tuple[PeerView, PeerView] | None = None
) -> PeerCheck:
    """The node's ``peer_check`` (pair mode) on one pair, also run by ``bag evaluate`` and the scenes
    bench: the estimate ``yaw`` of the two crops ``ref``, ``cur`` of crop ``crop`` (mask, depth or
    grabcut) against polar correlation on the same crops (:func:`peer_agreement`); ``aux``: the two
    views' :class:`PeerView`. With both views' second crops, polar correlation on them is a second
    peer and the two peers vote (:func:`fuse_peers`; with grabcut the silhouettes set the half turn);
    with grabcut's shares the factor also times
    :func:`~.grabcut.area_agreement` (a cut that took a patch of the table changes size)."""
    views = [(ref, cur)]
    if aux is not None and aux[0].second is not None and aux[1].second is not None:
        views.append((aux[0].second, aux[1].second))
    factor, angles = peer_agreement(yaw, views)
    if crop == "grabcut" and aux is not None and aux[0].share is not None and aux[1].share is not None:
        factor *= area_agreement(aux[0].share, aux[1].share)
    if len(angles) == 2:
        colour, second = angles
        out, replaced, turned = fuse_peers(yaw, colour, second, shape_turns=crop == "grabcut")
        return PeerCheck(out, factor, replaced, turned)
    return PeerCheck(float(yaw), factor)
