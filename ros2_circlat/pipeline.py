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


"""What the product does to a pair of views, in one place and free of ROS.

The node (:mod:`.node`), ``circlat estimate``, ``bag evaluate``, ``circlat demo``'s summary and the
benches all run a pair through this module, so each measures the answer the node publishes:

1. **The crop** (:func:`segment` then :func:`cut`, or :meth:`PairPipeline.view` for both): one view's
   object from its mask, instance labels, aligned depth image (the supporting plane by RANSAC,
   :mod:`.depth`), ROI or GrabCut (:mod:`.grabcut`), cut out as the model sees it, with what the peer
   check needs beside it (the height map's or the silhouette's crop).
2. **The path**: one pass, or the accurate path (``accuracy``, :class:`AccuracyPolicy`).
3. **Eq. 7** (:func:`~.inverse.inverse_estimate`) on the encoder's latents, and the **second opinion**
   (:func:`~.estimator.second_opinion`) on the pairs the model is unsure of.
4. **The peer check** (:func:`~.classical.peer_check`) with a crop.
5. **The threshold and the published convention**: REP 103, ``axis_sign``, ``angle_offset``; a pair under
   ``confidence_threshold`` keeps its confidence but no angle.

:class:`Settings` holds the node's parameters that decide these steps (one frozen dataclass, built from
the node's parameter table :data:`~.params.PARAMS`); :class:`Answer` is what is published of one pair.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .angles import fold_half_pi, image_to_rep103, wrap_pi
from .classical import PeerView
from .classical import peer_check as check_peers
from .errors import CirclatError
from .imaging import crop_mask, crop_roi, crop_silhouette, level_range

if TYPE_CHECKING:
    from .estimator import Estimator

# ------------------------------------------------------------------ the path (accuracy)
# ``accuracy:=auto``: the accurate path (``mask_rotations 4, verify_candidates 6``) whenever the
# pairs leave time for it, one pass otherwise. No ROS and no torch here: the node, ``bag evaluate`` and
# the tests share it.
#
# :class:`AccuracyPolicy` keeps the median of the last few times a pair cost on each path (one slow
# pair on a busy machine does not decide) and a running mean of the period between the pairs offered;
# a pair gets the accurate path when its cost fits ``budget`` times the
# period (a 10 Hz camera, a bag replay, a reference or library stream), one pass when it does not (a
# 30 Hz camera on 2 cores). A path whose cost is not known yet is tried; while one pass runs the
# accurate path is tried again every ``retry_s`` seconds, so a machine that got faster (or a stream
# that slowed) switches back.

ACCURACIES = ("auto", "fast", "accurate")
# the accurate path of the object-centred preset: the mask head over every quarter turn, eq. 7's six
# best peaks checked by registering the two views (registration.py)
COST_WINDOW = 5  # pairs per path whose median cost decides
ACCURATE_SETTINGS: dict[str, Any] = {"mask_rotations": 4, "verify_candidates": 6}


def runs_accurate_path(accuracy: str, preset: str | None, model: object) -> bool:
    """Whether ``accuracy`` (auto, fast, accurate) gives a model of ``preset`` an accurate path: the
    object-centred preset alone has one (auto is then one pass only); ``accurate`` on another is one
    line naming ``model``, as is an unknown ``accuracy``."""
    if accuracy not in ACCURACIES:
        raise CirclatError(f"accuracy={accuracy!r}; use one of {', '.join(ACCURACIES)}.")
    if accuracy == "accurate" and preset != "centred":
        raise CirclatError(
            f"accuracy=accurate: {model} is not an object-centred model, which alone has the accurate path; "
            "use accuracy auto or fast."
        )
    return accuracy != "fast" and preset == "centred"


class AccuracyPolicy:
    """Which path the next pair takes: ``mode`` auto, fast or accurate (the last two force one).

    ``clock`` () -> seconds (monotonic; a fake one in tests). :meth:`offered` is called for each pair
    as it is queued, :meth:`choose` when the worker takes it, :meth:`record` with what it cost."""

    def __init__(
        self,
        mode: str = "auto",
        budget: float = 0.8,
        retry_s: float = 5.0,
        smoothing: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ):
        if mode not in ACCURACIES:
            raise ValueError(f"accuracy={mode!r}; use one of {', '.join(ACCURACIES)}.")
        self.mode, self.budget, self.retry_s, self.smoothing, self.clock = mode, budget, retry_s, smoothing, clock
        self.costs: dict[str, deque[float]] = {"fast": deque(maxlen=COST_WINDOW), "accurate": deque(maxlen=COST_WINDOW)}
        self.period_s: float | None = None
        self.counts = {"fast": 0, "accurate": 0}
        self._last_offer: float | None = None
        self._last_accurate_try = -float("inf")

    def _mean(self, old: float | None, new: float) -> float:
        return new if old is None else old + self.smoothing * (new - old)

    def offered(self) -> None:
        """A pair was queued now: the period between pairs (a gap of over a minute restarts it)."""
        now = self.clock()
        if self._last_offer is not None:
            gap = now - self._last_offer
            self.period_s = gap if self.period_s is None or gap > 60.0 else self._mean(self.period_s, gap)
        self._last_offer = now

    def cost_s(self, path: str) -> float | None:
        """The median of the last :data:`COST_WINDOW` costs of ``path`` in seconds (None before any)."""
        c = self.costs[path]
        return statistics.median(c) if c else None

    def fits(self) -> bool:
        """Whether the accurate path's known cost fits the pairs' period (no period yet: it fits)."""
        cost = self.cost_s("accurate")
        return cost is None or self.period_s is None or cost <= self.budget * self.period_s

    def choose(self) -> str:
        """fast or accurate for the pair about to run."""
        if self.mode != "auto":
            return self.mode
        now = self.clock()
        if self.fits() or now - self._last_accurate_try >= self.retry_s:
            self._last_accurate_try = now
            return "accurate"
        return "fast"

    def record(self, path: str, seconds: float) -> None:
        """The pair that ran on ``path`` cost ``seconds``."""
        self.counts[path] += 1
        self.costs[path].append(seconds)

    def summary(self) -> dict:
        """What /diagnostics shows: the mode, pairs per path, each path's median ms and the period (NaN
        before it is known)."""
        ms = {k: (float("nan") if (v := self.cost_s(k)) is None else round(v * 1e3, 2)) for k in self.costs}
        return {
            "accuracy": self.mode,
            "accurate_pairs": self.counts["accurate"],
            "fast_pairs": self.counts["fast"],
            "accurate_ms": ms["accurate"],
            "fast_ms": ms["fast"],
            "pair_period_ms": float("nan") if self.period_s is None else round(self.period_s * 1e3, 2),
        }


# ------------------------------------------------------------------ the crop
CROPS = ("none", "mask", "depth", "roi", "grabcut")  # the node's crop parameter
PEER_CROPS = ("mask", "depth", "grabcut")  # the crops whose views the peer check correlates


class CropError(CirclatError):
    """A view whose object could not be cut out (an empty mask, no depth plane, no GrabCut object);
    ``counter`` names the node's error counter of that kind."""

    def __init__(self, message: str, counter: str = "crop_errors"):
        super().__init__(message)
        self.counter = counter


class BlankView(CirclatError):
    """A view whose levels span less than ``min_level_range``: nothing to estimate."""


def default_threads() -> int:
    """torch's CPU threads where the ``threads`` parameter is 0: half the logical CPUs, at least one
    (with ``parallel_pair`` the pair's two images each get that many)."""
    return max(1, (os.cpu_count() or 2) // 2)


class Calibration:
    """The published confidence as P(grasp within 10 degrees): per crop and path (``"<crop>/<path>"``)
    Platt scaling of the raw confidence (``{"a", "b"}``: sigmoid(a logit(raw) + b),
    :func:`~.metrics.platt`), fitted on validation pairs by ``circlat bench calibrate`` and carried in the
    checkpoint (``meta["calibration"]``, written by ``circlat export --calibration``). A crop or path
    without a map keeps the raw confidence."""

    def __init__(self, maps: Mapping | None = None):
        self.maps = {k: (float(v["a"]), float(v["b"])) for k, v in (maps or {}).items()}

    @classmethod
    def of(cls, est) -> Calibration:
        return cls(((getattr(est, "ckpt", None) or {}).get("meta") or {}).get("calibration"))

    def has(self, crop: str, path: str) -> bool:
        return f"{crop}/{path}" in self.maps

    def __call__(self, crop: str, path: str, confidence: float) -> float:
        from .metrics import platt_apply

        m = self.maps.get(f"{crop}/{path}")
        if m is None or not math.isfinite(confidence):
            return confidence
        return float(platt_apply(confidence, *m))


@dataclass(frozen=True)
class Settings:
    """The node's parameters that decide what a pair becomes (names and defaults as
    :data:`~.params.PARAMS`; :meth:`from_params` takes them from a parameter dict)."""

    model_path: str = ""
    device: str = "cpu"
    threads: int = 0
    parallel_pair: bool = True
    runtime: str = "torch"
    crop: str = "auto"
    crop_scale: float = 2.0
    depth_min_height: float = 0.01
    grabcut_seed: str = "circlat_tabletop.pt"
    second_opinion: str = "auto"
    accuracy: str = "auto"
    peer_check: bool = True
    min_level_range: int = 12
    confidence_threshold: float = 0.97
    ambiguity_margin: float = 0.05
    axis_sign: int = 1
    angle_offset: float = 0.0
    inference: Mapping = field(default_factory=dict)  # over the checkpoint's inference settings (circlat export --set)

    @classmethod
    def from_params(cls, p: Mapping) -> Settings:
        """The pipeline's part of a node parameter dict (other keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in p.items() if k in names})


@dataclass
class Segment:
    """What the crop found of the object in one view: its mask at the image's size, the height map
    (crop depth: uint8, 0 off the object), the mask's share of the frame (grabcut, for the peer
    check's area agreement) and its place in the camera frame (depth with intrinsics)."""

    mask: np.ndarray | None = None
    height: np.ndarray | None = None
    share: float | None = None
    position: tuple[float, float, float] | None = None


@dataclass
class View:
    """One view as the model sees it: the crop, and what the peer check needs beside it."""

    image: np.ndarray
    aux: PeerView | None = None
    position: tuple[float, float, float] | None = None
    crop: str = "none"  # the crop that cut it


@dataclass
class ViewInput:
    """One decoded view and what came with it (any may be absent): a mono8 mask (0 = background),
    instance labels (0 = background; the object is the label nearest the image centre), an aligned depth
    image in metres, an ROI (x, y, w, h)."""

    image: np.ndarray
    mask: np.ndarray | None = None
    instances: np.ndarray | None = None
    depth: np.ndarray | None = None
    roi: tuple[int, int, int, int] | None = None

    def crop(self) -> str:
        """``crop:=auto`` for this view: depth where an aligned depth image came, else mask (or instance
        labels), else roi, else none."""
        if self.depth is not None:
            return "depth"
        if self.mask is not None or self.instances is not None:
            return "mask"
        return "roi" if self.roi is not None else "none"


def resolve_crop(crop: str, ref: ViewInput, cur: ViewInput) -> str:
    """``crop`` for a pair: ``auto`` becomes the input both views provide (:meth:`ViewInput.crop`)."""
    if crop != "auto":
        return crop
    a, b = ref.crop(), cur.crop()
    return a if a == b else "none"


def instance_mask(labels: np.ndarray) -> np.ndarray:
    """The object of an instance image: the label whose pixels lie nearest the image centre (mono8
    mask, 255 on it). Raises :class:`CropError` where no pixel is labelled."""
    lab = labels[:, :, 0] if labels.ndim == 3 else labels
    ids = np.unique(lab[lab > 0])
    if len(ids) == 0:
        raise CropError("instance image has no labelled pixel: no object.")
    h, w = lab.shape
    best, best_d = ids[0], math.inf
    for i in ids:
        ys, xs = np.nonzero(lab == i)
        d = (xs.mean() - (w - 1) / 2) ** 2 + (ys.mean() - (h - 1) / 2) ** 2
        if d < best_d:
            best, best_d = i, d
    return np.where(lab == best, 255, 0).astype(np.uint8)


def segment_depth(depth: np.ndarray, min_height: float = 0.01, intrinsics=None) -> Segment:
    """crop depth: the object standing out of the supporting plane (:func:`~.depth.object_from_depth`),
    its height map and, with ``intrinsics`` (fx, fy, cx, cy), its place (:func:`~.depth.object_position`)."""
    from .depth import DepthError, object_from_depth, object_position

    try:
        mask, height = object_from_depth(depth, min_height)
    except DepthError as e:
        raise CropError(str(e), "errors_depth") from None
    position = object_position(depth, mask, intrinsics) if intrinsics is not None else None
    return Segment(mask, height, position=position)


def segment_grabcut(image: np.ndarray, roi=None, head=None) -> Segment:
    """crop grabcut: GrabCut in ``roi``, or without one seeded by the mask head ``head`` (or in the
    frame's centre without a head, :func:`~.grabcut.find_object`); the mask's share travels with it."""
    from .grabcut import find_object

    try:
        mask = find_object(image, roi, head)
    except CirclatError as e:
        raise CropError(str(e), "errors_grabcut") from None
    return Segment(mask, share=float((mask > 0).mean()))


def cut(image: np.ndarray, crop: str, seg: Segment | None = None, roi=None, scale: float = 2.0) -> View:
    """One view cut out as ``crop`` says, from what :func:`segment` found (mask, depth, grabcut) or its
    ``roi`` (roi; none: the whole frame, as is a roi view without a box). Raises :class:`CropError`."""
    if crop == "none":
        return View(image)
    if crop == "roi":
        if roi is None:
            return View(image, crop="roi")
        try:
            x, y, w, h = roi
            return View(crop_roi(image, x, y, w, h, scale=scale), crop="roi")
        except CirclatError as e:
            raise CropError(str(e)) from None
    if seg is None or seg.mask is None:
        raise CropError(f"crop {crop}: no mask for this view.")
    try:
        img = crop_mask(image, seg.mask, scale)
        second = crop_mask(seg.height, seg.mask, scale) if seg.height is not None else crop_silhouette(seg.mask, scale)
    except CirclatError as e:
        raise CropError(str(e)) from None
    return View(img, PeerView(second, seg.share), seg.position, crop)


def check_level(view: View, min_level_range: int) -> None:
    """Raises :class:`BlankView` where the crop's levels span less than ``min_level_range``."""
    spread = level_range(view.image)
    if spread < min_level_range:
        raise BlankView(f"levels span {spread} of 255, under min_level_range {min_level_range}: nothing to estimate")


@dataclass
class Answer:
    """What the product makes of one pair. ``yaw`` and ``grasp``: radians as published (REP 103 about
    ``axis``, ``axis_sign``, ``angle_offset``; None where the pair is withheld: under
    ``confidence_threshold``, or ``error``); ``yaw_image``: the estimate in the image convention
    (counter-clockwise on the display), before the threshold, for scoring against truths in that
    convention; ``peak``: the latent's peak cosine; ``ambiguous``: the half-turn flag."""

    yaw: float | None
    grasp: float | None
    yaw_image: float
    confidence: float
    peak: float = float("nan")
    ambiguous: bool = False
    path: str = "fast"
    crop: str = "none"
    second: bool = False
    peer_replaced: bool = False
    peer_turned: bool = False
    unobservable: bool = False
    error: str | None = None
    counter: str | None = None  # the node's error counter, with ``error``
    raw_confidence: float = float("nan")  # before the checkpoint's calibration (equal where it has none)
    position: tuple[float, float, float] | None = None

    @property
    def published(self) -> bool:
        return self.yaw is not None

    def record(self) -> dict:
        """The JSON record of ``circlat estimate --json``."""

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        out = {
            "yaw": num(self.yaw),
            "grasp": num(self.grasp),
            "confidence": num(self.confidence),
            "ambiguous": bool(self.ambiguous),
            "path": self.path,
            "crop": self.crop,
            "peak": num(self.peak),
            "second_opinion": bool(self.second),
            "raw_confidence": num(self.raw_confidence),
        }
        if self.position is not None:
            out["position"] = [float(v) for v in self.position]
        if self.error is not None:
            out["error"] = self.error
        return out


def failed(message: str, crop: str, counter: str = "crop_errors") -> Answer:
    """The answer of a pair that could not be estimated: no angle, confidence 0, the cause."""
    return Answer(None, None, float("nan"), 0.0, crop=crop, error=message, counter=counter)


class PairPipeline:
    """The models of one configuration and what a pair becomes: :meth:`view` (the crop),
    :meth:`estimate` (path, eq. 7, second opinion, peer check, threshold). ``model``: an in-memory
    :class:`~.model.ForwardNetwork` instead of ``model_path`` (benches, the untrained control)."""

    def __init__(self, settings: Settings, *, model=None, logger=None):
        import torch

        from .estimator import Estimator
        from .resources import default_model_path, second_opinion_for

        s = settings
        if s.crop not in (*CROPS, "auto"):
            raise CirclatError(f"crop={s.crop!r}; use one of auto, {', '.join(CROPS)}.")
        if model is None and not s.model_path:
            s = dataclasses.replace(s, model_path=default_model_path())
        if s.second_opinion == "auto":
            s = dataclasses.replace(s, second_opinion=second_opinion_for("auto", s.model_path) if model is None else "")
        self.settings = s
        torch.set_num_threads(s.threads or default_threads())
        device = s.device
        if device.startswith("cuda") and not torch.cuda.is_available():
            if logger is not None:
                logger.warning("CUDA is not available; running the model on the CPU.")
            device = "cpu"
        self.device = device
        common: dict[str, Any] = dict(
            device=device,
            ambiguity_margin=s.ambiguity_margin,
            runtime=s.runtime,
            parallel_pair=s.parallel_pair,
            second_opinion=s.second_opinion or None,
        )
        self.fast = Estimator(s.model_path or None, model=model, inference=s.inference, **common)
        self.accurate: Estimator | None = None
        self.calibration = Calibration.of(self.fast)
        self._head: Callable[[np.ndarray], np.ndarray] | bool | None = None
        try:
            self.fast.warm_up()  # the first real pair must not pay torch's lazy start-up
            self.policy = AccuracyPolicy(s.accuracy)
            if runs_accurate_path(s.accuracy, self.fast.cfg.preset, s.model_path or "this model"):
                self.accurate = Estimator(
                    s.model_path or None, model=model, inference={**s.inference, **ACCURATE_SETTINGS}, **common
                )
                self.accurate.warm_up()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ the crop
    def head(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """The seed of crop grabcut without an ROI: the mask head of ``grabcut_seed``, loaded once."""
        if self._head is None:
            from .estimator import grabcut_seed

            self._head = grabcut_seed(self.settings.grabcut_seed, self.fast) or False
        return None if isinstance(self._head, bool) else self._head

    def segment(self, v: ViewInput, crop: str, intrinsics=None) -> Segment | None:
        """What ``crop`` finds of the object in ``v`` (None for none and roi)."""
        if crop in ("none", "roi"):
            return None
        if crop == "depth":
            if v.depth is None:
                raise CropError("crop depth: no depth image for this view.")
            return segment_depth(v.depth, self.settings.depth_min_height, intrinsics)
        if crop == "grabcut":
            return segment_grabcut(v.image, v.roi, self.head() if v.roi is None else None)
        if v.mask is None and v.instances is None:
            raise CropError("crop mask: no mask or instance image for this view.")
        mask = v.mask if v.mask is not None else instance_mask(v.instances)  # type: ignore[arg-type]
        if mask.shape[:2] != v.image.shape[:2]:
            raise CropError(
                f"mask is {mask.shape[1]}x{mask.shape[0]}, the image {v.image.shape[1]}x{v.image.shape[0]}."
            )
        return Segment(mask)

    def view(self, v: ViewInput, crop: str, intrinsics=None) -> View:
        """One view through the crop and the blank check. Raises :class:`CropError`, :class:`BlankView`."""
        out = cut(v.image, crop, self.segment(v, crop, intrinsics), v.roi, self.settings.crop_scale)
        check_level(out, self.settings.min_level_range)
        return out

    # ------------------------------------------------------------------ the estimate
    def choose_path(self) -> str:
        """The path of the next pair: :class:`AccuracyPolicy` (auto: the accurate path where
        the pairs' period leaves time for it; offline nothing limits it, so the accurate path)."""
        return self.policy.choose() if self.accurate is not None else "fast"

    def estimator(self, path: str) -> Estimator:
        """The estimator of ``path`` (fast, or accurate where this model has the accurate path)."""
        return self.accurate if path == "accurate" and self.accurate is not None else self.fast

    def estimate(
        self,
        refs: Sequence[View],
        curs: Sequence[View],
        crop: str | Sequence[str] = "none",
        *,
        path: str | None = None,
        peer_check: bool | None = None,
        timings: dict | None = None,
    ) -> list[Answer]:
        """Paired views (as :meth:`view` gives them) -> their answers, one encoder batch. ``crop``: the
        crop they were cut with (one for all, or one a pair); ``path``: fast or accurate (None: as the
        node chooses); ``peer_check``: None = the setting."""
        if not refs:
            return []
        path = path or self.choose_path()
        est = self.estimator(path)
        readout: dict = {}
        t0 = time.monotonic()
        z_ref, z_cur = est.encode_pair([v.image for v in refs], [v.image for v in curs], timings, readout)
        out = self.answers(est, z_ref, z_cur, readout, refs, curs, crop, path, peer_check=peer_check)
        self.policy.record(path, time.monotonic() - t0)
        return out

    def answers(
        self,
        est,
        z_ref: np.ndarray,
        z_cur: np.ndarray,
        readout: dict,
        refs: Sequence[View] | None,
        curs: Sequence[View],
        crop: str | Sequence[str],
        path: str,
        *,
        peer_check: bool | None = None,
    ) -> list[Answer]:
        """Eq. 7 on the latents of ``est`` and what follows it: the second opinion (where ``refs`` gives
        the reference views), the peer check (pairs with a peer crop and both views' ``aux``), the
        threshold and the published convention. A pair with a non-finite latent or score is answered
        with ``error`` (counter ``non_finite``)."""
        from .estimator import second_opinion
        from .inverse import inverse_estimate

        n = len(curs)
        crops = [crop] * n if isinstance(crop, str) else list(crop)
        finite = np.isfinite(z_ref).reshape(len(z_ref), -1).all(1) & np.isfinite(z_cur).reshape(n, -1).all(1)
        if len(z_ref) == 1 and n > 1:  # reference and library modes: one reference for every view
            finite = finite & bool(np.isfinite(z_ref).all())
        res = inverse_estimate(
            np.nan_to_num(z_ref),
            np.nan_to_num(z_cur),
            ambiguity_margin=est.ambiguity_margin,
            temperature=est.temperature,
            observable_min=est.cfg.inference.observable_min,
            **readout,
        )
        if est.second is not None and refs is not None:  # unsure: ask the second opinion
            res = second_opinion(est.second, [v.image for v in refs], [v.image for v in curs], res)
        s = self.settings
        check = s.peer_check if peer_check is None else peer_check
        out = []
        for i in range(n):
            yaw_img, conf, peak = float(res.yaw[i]), float(res.confidence[i]), float(res.peak[i])
            if not finite[i]:
                why = "the encoder gave a non-finite latent (NaN/inf input or weights)"
                out.append(failed(why, crops[i], "non_finite"))
                continue
            if not all(math.isfinite(v) for v in (yaw_img, conf, peak)):
                out.append(failed("eq. 7 gave a non-finite score (a constant latent?)", crops[i], "non_finite"))
                continue
            a = Answer(
                None,
                None,
                yaw_img,
                conf,
                peak,
                bool(res.ambiguous[i]),
                path,
                crops[i],
                second=bool(res.second is not None and res.second[i]),
                unobservable=bool(res.unobservable is not None and res.unobservable[i]),
                position=curs[i].position,
            )
            ref = refs[i] if refs is not None else None
            if check and crops[i] in PEER_CROPS and ref is not None:
                # the classical peers on the same crops (and the height maps or silhouettes): a turn they do not
                # share is the kind that is wrong (docs/experiments.md, "The peer check")
                ra, ca = ref.aux, curs[i].aux
                aux = (ra, ca) if ra is not None and ca is not None else None
                pc = check_peers(a.yaw_image, crops[i], ref.image, curs[i].image, aux)
                a.yaw_image, a.confidence = float(pc.yaw), a.confidence * pc.factor  # folded: either half turn
                a.peer_replaced, a.peer_turned = pc.replaced, pc.turned
            a.raw_confidence = a.confidence
            a.confidence = self.calibration(crops[i], path, a.confidence)
            out.append(self.publish(a))
        return out

    def publish(self, a: Answer) -> Answer:
        """The threshold and the published convention: REP 103 (a right-hand angle about +axis of the
        image's frame), ``axis_sign`` (-1: counter-clockwise on the display), ``angle_offset``."""
        s = self.settings
        if a.confidence >= s.confidence_threshold:
            a.yaw = float(wrap_pi(s.axis_sign * float(image_to_rep103(a.yaw_image)) + s.angle_offset))
            a.grasp = float(fold_half_pi(a.yaw))
        return a

    def run(self, pairs: Sequence[tuple[ViewInput, ViewInput]], *, path: str | None = None) -> list[Answer]:
        """Decoded pairs -> answers: each pair cropped (``crop``; auto per pair), then one encoder batch.
        A pair whose crop fails or whose view is blank is answered with ``error``, the others estimated."""
        views, answers = [], {}
        for i, (r, c) in enumerate(pairs):
            crop = resolve_crop(self.settings.crop, r, c)
            try:
                views.append((i, self.view(r, crop), self.view(c, crop), crop))
            except BlankView as e:
                answers[i] = failed(str(e), crop, "blank_views")
            except CropError as e:
                answers[i] = failed(str(e), crop, e.counter)
        got = self.estimate([v[1] for v in views], [v[2] for v in views], [v[3] for v in views], path=path)
        answers.update({v[0]: a for v, a in zip(views, got)})
        return [answers[i] for i in range(len(pairs))]

    def calibration_warning(self) -> str | None:
        """A line for the start-up where the threshold meets an uncalibrated (raw) confidence."""
        s = self.settings
        if self.calibration.maps or s.confidence_threshold <= -1.0:
            return None
        return (
            f"{s.model_path or 'this model'} carries no confidence calibration: confidence_threshold "
            f"{s.confidence_threshold:g} applies to its raw confidence (calibrate it: circlat bench calibrate, then "
            "circlat export --calibration; or confidence_threshold:=-1.0 publishes every angle)"
        )

    def set_ambiguity_margin(self, margin: float) -> None:
        for est in (self.fast, self.accurate):
            if est is not None:
                est.ambiguity_margin = margin

    def describe(self, mode: str = "pair") -> str:
        """The effective settings, for the start-up line: the model, how its encoder runs, the crop,
        the accuracy policy and both paths' settings."""
        est, s, cfg = self.fast, self.settings, self.fast.cfg
        calibrated = f"calibrated ({', '.join(self.calibration.maps)})" if self.calibration.maps else "raw"
        runtime = "ONNX Runtime" if est.runtime == "onnx" else "eager"
        if est.runtime != "onnx" and est.traced:
            runtime = f"traced ({est.trace_variant.removeprefix('trace').lstrip(', ') or 'plain'})"
        runtime += ", a pair's two images on two threads" if s.parallel_pair else ""
        peer = " with peer_check" if s.crop in PEER_CROPS and s.peer_check else ""
        accurate = (
            f" (accurate path: {ACCURATE_SETTINGS})"
            if self.accurate is not None
            else " (one pass only: no accurate path for this model or mode)"
        )
        return (
            f"{s.model_path} (R={est.R}, {cfg.image_size} px, {cfg.preset}, encoder {runtime}) on {self.device}; "
            f"mode {mode}; crop {s.crop}{peer}; accuracy {self.policy.mode}{accurate}; "
            f"second opinion {est.second_opinion or 'none'}; "
            f"confidence {calibrated}, threshold {s.confidence_threshold:g}; "
            f"one pass: {cfg.inference.summary()}"
        )

    def close(self) -> None:
        """Stop the estimators' helper threads (parallel_pair); the pipeline is not used after."""
        for est in (getattr(self, "fast", None), self.accurate if hasattr(self, "accurate") else None):
            if est is not None:
                est.close()
