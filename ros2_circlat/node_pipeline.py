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


"""The node's estimate: the models it loaded and what one job becomes (no subscriptions here).

:class:`Pipeline` holds the one-pass :class:`~.estimator.Estimator`, the accurate path's (issue
``accuracy``: :class:`~.accuracy.AccuracyPolicy` picks per pair), the library of library mode and the
reference latent of reference mode. :meth:`Pipeline.process` runs on the node's worker thread: the
encoder, eq. 7 (:func:`~.inverse.inverse_estimate`), the peer check, and the messages through
:class:`~.node_outputs.Outputs`.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from .accuracy import ACCURATE_SETTINGS, AccuracyPolicy, runs_accurate_path
from .angles import fold_half_pi, image_to_rep103, wrap_pi
from .classical import peer_check
from .errors import CirclatError
from .node_main import default_threads
from .node_stats import NodeStats

PEER_CROPS = ("mask", "depth", "grabcut")  # the crops whose views the peer check correlates


class Pipeline:
    """The models of one configured node (built by :meth:`load`) and the worker's processing.

    ``p`` is the node's parameter dict (runtime changes show through it, read under ``lock``)."""

    def __init__(self, p: dict, stats: NodeStats, lock: threading.Lock, logger):
        import torch

        from .estimator import Estimator

        self.p, self.stats, self.lock, self.log = p, stats, lock, logger
        torch.set_num_threads(p["threads"] or default_threads())
        device = p["device"]
        if device.startswith("cuda") and not torch.cuda.is_available():
            logger.warning("CUDA is not available; running the model on the CPU.")
            device = "cpu"
        self.device = device
        second = p["second_opinion"] if p["mode"] != "library" else ""  # resolved by node_setup.resolve
        self.estimator = Estimator(
            p["model_path"],
            device,
            p["ambiguity_margin"],
            mask_rotations=p["mask_rotations"],
            runtime=p["runtime"],
            placement_search=p["placement_search"],
            verify_candidates=p["verify_candidates"],
            parallel_pair=p["parallel_pair"],
            second_opinion=second or None,
        )
        self.accurate = None  # the accurate path's estimator (accuracy auto or accurate, pair or reference mode)
        self.library: Any = None  # library mode: the Library, and its ScanMatcher for a scan library
        self.matcher: Any = None
        try:
            self.estimator.warm_up()  # the first real pair must not pay torch's lazy start-up
            self.policy = AccuracyPolicy(p["accuracy"])
            if p["mode"] != "library" and runs_accurate_path(p["accuracy"], self.estimator.cfg.preset, p["model_path"]):
                self.accurate = Estimator(
                    p["model_path"],
                    device,
                    p["ambiguity_margin"],
                    runtime=p["runtime"],
                    second_opinion=second or None,
                    **ACCURATE_SETTINGS,
                )
                self.accurate.warm_up()
            if p["mode"] == "library":
                self._load_library()
        except BaseException:
            self.close()
            raise
        self.reference: np.ndarray | None = None  # reference mode: the reference latent
        self.reference_image: np.ndarray | None = (
            None  # reference mode: the image behind it (debug image, verified path)
        )

    def _load_library(self) -> None:
        from .library import ScanMatcher, load_library, model_fingerprint

        p = self.p
        if not p["library_path"]:
            raise CirclatError(
                "mode library needs the parameter library_path (build one with `circlat library build`)."
            )
        self.library = load_library(p["library_path"], self.estimator.R, model_fingerprint(p["model_path"]))
        self.matcher = ScanMatcher(self.library) if self.library.is_scan else None

    def close(self) -> None:
        """Stop the estimators' helper threads (parallel_pair); the pipeline is not used after."""
        for est in (self.estimator, self.accurate):
            if est is not None:
                est.close()

    def set_ambiguity_margin(self, margin: float) -> None:
        for est in (self.estimator, self.accurate):
            if est is not None:
                est.ambiguity_margin = margin

    def describe(self) -> str:
        """The effective settings, for the start-up line: the model, how its encoder runs, the crop,
        the accuracy policy and both paths' settings."""
        est, p, cfg = self.estimator, self.p, self.estimator.cfg
        runtime = "ONNX Runtime" if est.runtime == "onnx" else "eager"
        if est.runtime != "onnx" and est.traced:
            runtime = f"traced ({est.trace_variant.removeprefix('trace').lstrip(', ') or 'plain'})"
        runtime += ", a pair's two images on two threads" if p["parallel_pair"] else ""
        peer = " with peer_check" if p["crop"] in PEER_CROPS and p["peer_check"] else ""
        accurate = (
            f" (accurate path: {ACCURATE_SETTINGS})"
            if self.accurate is not None
            else " (one pass only: no accurate path for this model or mode)"
        )
        return (
            f"{p['model_path']} (R={est.R}, {cfg.image_size} px, {cfg.preset}, encoder {runtime}) on {self.device}; "
            f"mode {p['mode']}; crop {p['crop']}{peer}; accuracy {self.policy.mode}{accurate}; "
            f"second opinion {est.second_opinion or 'none'}; "
            f"one pass: {cfg.inference.summary()}"
        )

    def process(self, job, pending_reference, out, pop_position) -> None:
        """One job of :meth:`~.node_inputs.Inputs.offer` -> the messages on ``out`` (None: deactivated).
        ``pending_reference``: a new reference image (reference mode); ``pop_position(header)``: the
        object's place in the current view (crop depth), or None."""
        mode, header, ref_img, cur_img, (t_rx, t_queued), aux = job
        from .estimator import second_opinion
        from .inverse import inverse_estimate

        self.stats.stage("queue", (time.monotonic() - t_queued) * 1e3)
        tm: dict = {}
        readout: dict = {}  # verify_window's window, from encode_pair
        path = self.policy.choose() if self.accurate is not None else "fast"
        est = self.accurate if path == "accurate" and self.accurate is not None else self.estimator
        t_enc = time.monotonic()
        if mode == "pair":
            z_ref, z_cur = est.encode_pair([ref_img], [cur_img], tm, readout)
        elif mode == "reference":
            if pending_reference is not None:
                self.reference = self.estimator.encode([pending_reference])
                self.reference_image = pending_reference
            if self.reference is None:
                return
            if est.cfg.inference.verify_candidates and self.reference_image is not None:
                z_ref, z_cur = est.encode_pair([self.reference_image], [cur_img], tm, readout)
            else:
                z_ref, z_cur = self.reference, est.encode([cur_img], tm)
        elif self.matcher is not None:
            return self.process_scan(header, cur_img, t_rx, out)
        else:
            oid = self.p["object_id"]
            if not oid:
                self.log.warning("library mode: set the parameter object_id", throttle_duration_sec=5.0)
                return
            z_ref = self.library.default_latent(oid)[None]
            z_cur = self.estimator.encode([cur_img], tm)
        if not (np.isfinite(z_ref).all() and np.isfinite(z_cur).all()):
            self.stats.count("non_finite", "the encoder gave a non-finite latent (NaN/inf input or weights)")
            return
        t_inv = time.monotonic()
        res = inverse_estimate(
            z_ref,
            z_cur,
            ambiguity_margin=self.estimator.ambiguity_margin,
            temperature=self.estimator.temperature,
            observable_min=self.estimator.cfg.inference.observable_min,
            **readout,
        )
        ref_second = ref_img if mode == "pair" else self.reference_image
        if est.second is not None and ref_second is not None:  # unsure: ask the second opinion
            res = second_opinion(est.second, [ref_second], [cur_img], res)
            if res.second is not None and res.second[0]:
                self.stats.count("second_opinions")
        self.policy.record(path, time.monotonic() - t_enc)
        if res.unobservable is not None and res.unobservable[0]:
            self.stats.count("unobservable")  # confidence 0: the view shows no turn (a body of revolution)
        t_pub = time.monotonic()
        peak, amb, confidence = float(res.peak[0]), bool(res.ambiguous[0]), float(res.confidence[0])
        if not all(math.isfinite(v) for v in (peak, confidence, float(res.yaw[0]))):
            self.stats.count("non_finite", "eq. 7 gave a non-finite score (a constant latent?)")
            return
        with self.lock:
            p = dict(self.p)
        if mode == "pair" and p["peer_check"] and p["crop"] in PEER_CROPS:
            # the classical peers on the same crops (and the height maps or silhouettes): a turn they do not share is
            # the kind that is wrong (docs/experiments.md, "The peer check")
            pc = peer_check(float(res.yaw[0]), p["crop"], ref_img, cur_img, aux)
            confidence *= pc.factor  # folded: the same whichever half turn
            res.yaw[0] = pc.yaw
            if pc.replaced:
                self.stats.count("peer_replaced")
            if pc.turned:
                self.stats.count("peer_half_turns")
        if out is None:  # deactivated while this pair was in flight
            return
        out.confidence(header, confidence, peak, amb)
        if not confidence >= p["confidence_threshold"]:
            self.stats.count("low_confidence")
            self.stats.processed()
            return
        # REP 103: a right-hand angle about +axis of the image's frame (the viewing axis of an optical
        # frame); axis_sign -1 gives the image convention (counter-clockwise on the display)
        yaw = float(wrap_pi(p["axis_sign"] * float(image_to_rep103(res.yaw[0])) + p["angle_offset"]))
        grasp = float(fold_half_pi(yaw))
        out.orientation(header, p["axis"], yaw, grasp, pop_position(header))
        if out.wants_debug():
            ref = ref_img if mode == "pair" else self.reference_image if mode == "reference" else None
            out.debug(header, self.debug_image(ref, cur_img, float(res.yaw[0]), confidence, amb, yaw))
        out.angles(yaw, grasp)
        t_end = time.monotonic()
        self.stats.processed(
            (t_end - t_rx) * 1e3,
            {
                "preprocess": tm.get("preprocess_ms"),
                "encode": tm.get("encode_ms"),
                "inverse": (t_pub - t_inv) * 1e3,
                "publish": (t_end - t_pub) * 1e3,
            },
        )

    def process_scan(self, header, img, t_rx, out) -> None:
        """Library mode with a scan library: the view looked up among the object's scanned views
        (:class:`~.library.ScanMatcher`); the angle published is the turntable's from the object's
        pose 0; without ``object_id`` the recognised object goes out on ``object`` as well."""
        from .library import BLACK_THRESHOLD, dark_background_mask

        with self.lock:
            p = dict(self.p)
        t0 = time.monotonic()
        # crop mask/depth/grabcut hand over the object on an erased background (exactly 0): all else is it
        mask = dark_background_mask(img, 0 if p["crop"] in ("mask", "depth", "grabcut") else BLACK_THRESHOLD)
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
        from .debug_image import annotate
        from .preprocess import fit_image

        cfg = self.estimator.cfg
        ref_fit = fit_image(ref, cfg) if ref is not None else None
        return annotate(
            ref_fit, fit_image(cur_img, cfg), yaw_image, float(fold_half_pi(yaw_image)), confidence, amb, yaw
        )
