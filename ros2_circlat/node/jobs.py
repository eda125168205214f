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


"""The node's estimate: the worker's side of one job (no subscriptions here).

:class:`Pipeline` holds the node's :class:`~.pipeline.PairPipeline` (the one-pass and accurate
estimators, the second opinion, the peer check, the threshold), the library of library mode and the
reference latent of reference mode. :meth:`Pipeline.process` runs on the node's worker thread and
turns the pipeline's :class:`~.pipeline.Answer` into messages through :class:`~.outputs.Outputs`.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any

import numpy as np

from ..angles import fold_half_pi, wrap_pi
from ..errors import CirclatError
from ..pipeline import Answer, PairPipeline, Settings, View
from .stats import NodeStats


class Pipeline:
    """The models of one configured node (built at configure) and the worker's processing.

    ``p`` is the node's parameter dict (runtime changes show through it, read under ``lock``)."""

    def __init__(self, p: dict, stats: NodeStats, lock: threading.Lock, logger):
        self.p, self.stats, self.lock, self.log = p, stats, lock, logger
        settings = Settings.from_params(p)
        if p["mode"] == "library":  # library mode: one pass, no second opinion (the scan decides)
            settings = dataclasses.replace(settings, second_opinion="", accuracy="fast")
        self.pairs = PairPipeline(settings, logger=logger)
        self.estimator = self.pairs.fast
        self.accurate = self.pairs.accurate
        self.policy = self.pairs.policy
        self.library: Any = None  # library mode: the Library, and its ScanMatcher for a scan library
        self.matcher: Any = None
        try:
            if p["mode"] == "library":
                self._load_library()
        except BaseException:
            self.close()
            raise
        self.reference: np.ndarray | None = None  # reference mode: the reference latent
        self.reference_view: View | None = None  # reference mode: the view behind it

    def _load_library(self) -> None:
        from ..library import ScanMatcher, load_library, model_fingerprint

        p = self.p
        if not p["library_path"]:
            raise CirclatError(
                "mode library needs the parameter library_path (build one with `circlat library build`)."
            )
        self.library = load_library(p["library_path"], self.estimator.R, model_fingerprint(p["model_path"]))
        self.matcher = ScanMatcher(self.library) if self.library.is_scan else None

    def close(self) -> None:
        """Stop the estimators' helper threads (parallel_pair); the pipeline is not used after."""
        self.pairs.close()

    def set_ambiguity_margin(self, margin: float) -> None:
        self.pairs.set_ambiguity_margin(margin)

    def describe(self) -> str:
        """The effective settings, for the start-up line."""
        return self.pairs.describe(self.p["mode"])

    def _settings(self) -> None:
        """The runtime parameters into the pipeline's settings (``ros2 param set``)."""
        with self.lock:
            p = dict(self.p)
        s = self.pairs.settings
        now = dataclasses.replace(
            s,
            **{k: p[k] for k in ("confidence_threshold", "axis_sign", "angle_offset", "peer_check") if k in p},
        )
        if now != s:
            self.pairs.settings = now

    def process(self, job, pending_reference, out, pop_position=None) -> None:
        """One job of :meth:`~.inputs.Inputs.offer` -> the messages on ``out`` (None: deactivated).
        ``pending_reference``: a new reference view (reference mode)."""
        mode, header, ref, cur, (t_rx, t_queued), crop = job
        self.stats.stage("queue", (time.monotonic() - t_queued) * 1e3)
        self._settings()
        tm: dict = {}
        t_enc = time.monotonic()
        if mode == "pair":
            got = self.pairs.estimate([ref], [cur], crop, timings=tm)
        elif mode == "reference":
            if pending_reference is not None:
                self.reference = self.estimator.encode([pending_reference.image])
                self.reference_view = pending_reference
            if self.reference is None or self.reference_view is None:
                return
            path = self.pairs.choose_path()
            est = self.pairs.estimator(path)
            readout: dict = {}
            if est.cfg.inference.verify_candidates:
                z_ref, z_cur = est.encode_pair([self.reference_view.image], [cur.image], tm, readout)
            else:
                z_ref, z_cur = self.reference, est.encode([cur.image], tm)
            got = self.pairs.answers(
                est, z_ref, z_cur, readout, [self.reference_view], [cur], crop, path, peer_check=False
            )
            self.pairs.policy.record(path, time.monotonic() - t_enc)
        elif self.matcher is not None:
            return self.process_scan(header, cur.image, t_rx, out, crop)
        else:
            oid = self.p["object_id"]
            if not oid:
                self.log.warning("library mode: set the parameter object_id", throttle_duration_sec=5.0)
                return
            z_ref = self.library.default_latent(oid)[None]
            z_cur = self.estimator.encode([cur.image], tm)
            got = self.pairs.answers(self.estimator, z_ref, z_cur, {}, None, [cur], crop, "fast")
        t_inv = time.monotonic()
        tm["inverse_ms"] = max(0.0, (t_inv - t_enc) * 1e3 - tm.get("preprocess_ms", 0.0) - tm.get("encode_ms", 0.0))
        self.publish(got[0], header, out, ref, cur, t_rx, tm)

    def publish(self, a: Answer, header, out, ref: View | None, cur: View, t_rx, tm) -> None:
        """One answer as messages and counters: the confidence always, the angles where published."""
        if a.error is not None:
            self.stats.count(a.counter or "estimator_errors", a.error)
            return
        for flag, counter in (
            (a.second, "second_opinions"),
            (a.unobservable, "unobservable"),  # confidence 0: the view shows no turn (a body of revolution)
            (a.peer_replaced, "peer_replaced"),
            (a.peer_turned, "peer_half_turns"),
        ):
            if flag:
                self.stats.count(counter)
        if out is None:  # deactivated while this pair was in flight
            return
        t_pub = time.monotonic()
        out.confidence(header, a.confidence, a.peak, a.ambiguous)
        if not a.published:
            self.stats.count("low_confidence")
            self.stats.processed()
            return
        assert a.yaw is not None and a.grasp is not None
        out.orientation(header, self.p["axis"], a.yaw, a.grasp, a.position)
        if out.wants_debug():
            ref_view = ref if ref is not None else self.reference_view
            ref_img = ref_view.image if ref_view is not None else None
            out.debug(header, self.debug_image(ref_img, cur.image, a.yaw_image, a.confidence, a.ambiguous, a.yaw))
        out.angles(a.yaw, a.grasp)
        t_end = time.monotonic()
        self.stats.processed(
            (t_end - t_rx) * 1e3,
            {
                "preprocess": tm.get("preprocess_ms"),
                "encode": tm.get("encode_ms"),
                "inverse": tm.get("inverse_ms"),
                "publish": (t_end - t_pub) * 1e3,
            },
        )

    def process_scan(self, header, img, t_rx, out, crop: str = "none") -> None:
        """Library mode with a scan library: the view looked up among the object's scanned views
        (:class:`~.library.ScanMatcher`); the angle published is the turntable's from the object's
        pose 0; without ``object_id`` the recognised object goes out on ``object`` as well."""
        from ..library import BLACK_THRESHOLD, dark_background_mask

        with self.lock:
            p = dict(self.p)
        t0 = time.monotonic()
        # crop mask/depth/grabcut hand over the object on an erased background (exactly 0): all else is it
        mask = dark_background_mask(img, 0 if crop in ("mask", "depth", "grabcut") else BLACK_THRESHOLD)
        try:
            hit = self.matcher.match(img, mask, p["object_id"] or None)
        except CirclatError as e:  # no object in the view
            self.stats.count("crop_errors", f"library mode: {e}")
            self.log.warning(f"library mode: {e}", throttle_duration_sec=5.0)
            return
        self.stats.note_identity(hit.object, hit.score, hit.margin)
        if out is None:
            return
        amb = hit.gap < self.estimator.ambiguity_margin  # another pose of the scan matches about as well
        out.confidence(header, hit.confidence, hit.score, amb)
        if not p["object_id"]:
            out.object(header, hit.object)
        if not hit.confidence >= p["confidence_threshold"]:
            self.stats.count("low_confidence")
            self.stats.processed()
            return
        yaw = float(wrap_pi(p["axis_sign"] * hit.angle + p["angle_offset"]))
        out.orientation(header, p["axis"], yaw, float(fold_half_pi(yaw)))
        out.angles(yaw, float(fold_half_pi(yaw)))
        t_end = time.monotonic()
        self.stats.processed((t_end - t_rx) * 1e3, {"inverse": (t_end - t0) * 1e3})

    def debug_image(self, ref, cur_img, yaw_image, confidence, amb, yaw) -> np.ndarray:
        """The RViz debug image: both views as the model saw them, the estimate drawn on them."""
        from ..preprocess import fit_image
        from .debug_image import annotate

        cfg = self.estimator.cfg
        ref_fit = fit_image(ref, cfg) if ref is not None else None
        return annotate(
            ref_fit, fit_image(cur_img, cfg), yaw_image, float(fold_half_pi(yaw_image)), confidence, amb, yaw
        )
