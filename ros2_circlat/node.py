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

"""The ROS 2 perception node: paired images in, yaw and grasp angle out.

Only decoding, pairing and publishing live here; the estimate is :class:`Estimator` (the
inverse network, eq. 7). Callbacks decode and pair; one worker thread runs the model on the
newest pair only, and pairs it could not get to are counted as dropped. See README "Topics".
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, QuaternionStamped, Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CompressedImage, Image, RegionOfInterest
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

from .angles import axis_quaternion, fold_half_pi, image_to_rep103, wrap_pi
from .errors import CirclatError
from .imaging import crop_mask, crop_roi
from .imgcodec import ImageDecodeError, decode_compressed, decode_image
from .node_params import PARAMS, RUNTIME, Param, help_text
from .pairing import StampPairer
from .resources import default_model_path, shipped_file  # noqa: F401  (shipped_file re-exported for callers)


def _stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def _item_bytes(item) -> int:
    """Bytes held by a pairing-queue item: (header, image) or a mask image."""
    img = item[1] if isinstance(item, tuple) else item
    return int(getattr(img, "nbytes", 0))


class CirclatNode(LifecycleNode):
    """The rotation estimator as a managed (lifecycle) node; with ``autostart`` it configures and
    activates itself, so ``ros2 run`` alone works.

    configure: read and check the parameters, load the model (and library); activate: the
    subscriptions, publishers, service, diagnostics timer and the inference worker; deactivate: all of
    those go (nothing is received, nothing published); cleanup: the model goes; shutdown: from any
    state. Callbacks only decode and pair; the worker runs the model on the newest complete pair.
    """

    def __init__(self, **kwargs):
        super().__init__("circlat_node", **kwargs)
        for prm in PARAMS:
            self._declare(prm)
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        self.running = False
        self.worker = None
        self.estimator = None
        self.library = None
        self.p = {n: self.get_parameter(n).value for n in self._names}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._transition_error: BaseException | None = None
        if self.p["autostart"]:
            for trigger in (self.trigger_configure, self.trigger_activate):
                trigger()
                if self._transition_error is not None:
                    raise self._transition_error  # main() prints it as one line

    # ------------------------------------------------------------------ lifecycle
    def _failed(self, what: str, e: BaseException) -> TransitionCallbackReturn:
        """A transition that failed: with autostart the constructor raises it (one line from main);
        a managed node logs it and stays where it was, as lifecycle nodes do."""
        self._transition_error = e
        if not self.p.get("autostart", True):
            self.get_logger().error(f"{what} failed: {startup_error(e)}")
        return TransitionCallbackReturn.FAILURE

    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            self._configure()
        except Exception as e:
            return self._failed("configure", e)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        try:
            self._activate()
        except Exception as e:  # e.g. a bad qos_overrides value, raised by create_subscription
            self._deactivate()
            return self._failed("activate", e)
        self.get_logger().info(
            f"active: {self.p['model_path']} (R={self.estimator.R}, {self.estimator.cfg.image_size} "
            f"px, {self.estimator.cfg.preset}) on {self.device}; mode {self.p['mode']}"
        )
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.estimator = self.library = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        self.estimator = self.library = None
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        p = {n: self.get_parameter(n).value for n in self._names}
        if not p["model_path"]:
            p["model_path"] = default_model_path()
        self.p = p
        if p["mode"] not in ("pair", "reference", "library"):
            raise CirclatError(f"parameter mode={p['mode']!r}: use pair, reference or library.")
        if p["axis"] not in ("x", "y", "z"):
            raise CirclatError(f"parameter axis={p['axis']!r}: use x, y or z.")
        for prm in PARAMS:
            if prm.choices and p[prm.name] not in prm.choices:
                raise CirclatError(f"parameter {prm.name}={p[prm.name]!r}: use one of {', '.join(prm.choices)}.")

        if not (p["device"] == "cpu" or p["device"] == "cuda" or p["device"].startswith("cuda:")):
            raise CirclatError(f"parameter device={p['device']!r}: use cpu, cuda or cuda:N.")
        import torch

        from .estimator import Estimator

        if p["threads"] > 0:
            torch.set_num_threads(p["threads"])
        device = p["device"]
        if device.startswith("cuda") and not torch.cuda.is_available():
            self.get_logger().warning("CUDA is not available; running the model on the CPU.")
            device = "cpu"
        self.device = device
        self.estimator = Estimator(p["model_path"], device, p["ambiguity_margin"])
        self.library = None
        if p["mode"] == "library":
            from .library import load_library

            if not p["library_path"]:
                raise CirclatError(
                    "mode library needs the parameter library_path (build one with `circlat library build`)."
                )
            self.library = load_library(p["library_path"], self.estimator.R)

        max_bytes = p["max_queue_mb"] * 2**20
        self.pairer = StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, _item_bytes)
        self.latest: tuple | None = None  # newest pair waiting for the model
        self.reference = None  # reference mode: (stamp, latent)
        self.capture_next = False
        self._reference_pending = None
        self._reference_image = None  # reference mode: the image behind self.reference (debug image)
        self.counters = {
            "pairs_processed": 0,
            "pairs_dropped": 0,
            "decode_errors": 0,
            "low_confidence": 0,
            "errors_encoding": 0,
            "errors_size": 0,
            "errors_truncated": 0,
            "errors_depth": 0,
            "estimator_errors": 0,
            "non_finite": 0,
            "callback_errors": 0,
            "crop_missing": 0,
            "crop_errors": 0,
        }
        self.last_problem: dict[str, str] = {}  # counter -> the last message of that kind, for /diagnostics
        self.t_start = time.monotonic()
        self.t_last_pair = None  # when the pairer last completed a job
        self.history: deque = deque()  # (monotonic time, counters) at each diagnostics tick, the last 5 s
        self.rois: dict[str, tuple[int, int, int, int] | None] = {
            "reference": None,
            "current": None,
        }  # crop roi: the latest (x, y, w, h) per side
        # crop mask: each side pairs its image with its mask by stamp before the two sides pair
        self.mask_pairers = {
            side: StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, _item_bytes)
            for side in ("reference", "current")
        }
        # arrival times of the last RATE_WINDOW s
        self.arrivals: dict[str, deque] = {"reference": deque(), "current": deque()}
        self.t_last_image: dict[str, float] = {}  # side -> when its last image arrived (stale-input warning)
        self.latency_ms: deque = deque(maxlen=500)
        # latency breakdown, see diagnostics()
        self.stage_ms: dict[str, deque] = {s: deque(maxlen=500) for s in self.STAGES}

    def _activate(self) -> None:
        p = self.p
        if p["reliable"]:
            qos = QoSProfile(depth=p["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        else:
            qos = QoSProfile(
                depth=p["qos_depth"],
                reliability=qos_profile_sensor_data.reliability,
                durability=qos_profile_sensor_data.durability,
                history=qos_profile_sensor_data.history,
            )
        transport = p["image_transport"] or p["transport"]
        msg_type = Image if transport == "raw" else CompressedImage
        suffix = "" if transport == "raw" else "/compressed"
        overrides = QoSOverridingOptions.with_default_policies()
        out_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # publishers first: a message may arrive as soon as a subscription exists
        self.pub_rot = self.create_publisher(QuaternionStamped, "rotation", out_qos)
        self.pub_grasp_q = self.create_publisher(QuaternionStamped, "grasp", out_qos)
        self.pub_yaw = self.create_publisher(Float64, "yaw", out_qos)
        self.pub_grasp = self.create_publisher(Float64, "grasp_angle", out_qos)
        self.pub_conf = self.create_publisher(Vector3Stamped, "confidence", out_qos)
        self.pub_amb = self.create_publisher(Bool, "ambiguous", out_qos)
        self.pub_pose = self.create_publisher(PoseStamped, "pose", out_qos)  # RViz: Pose display
        self.pub_marker = self.create_publisher(Marker, "marker", out_qos)  # RViz: Marker display
        self.pub_debug = self.create_publisher(Image, "~/debug_image", out_qos)  # built only when subscribed
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.running = True
        self.worker = threading.Thread(target=self._work, name="circlat-inference", daemon=True)
        self.worker.start()
        self.subs = [
            self.create_subscription(
                msg_type,
                p["current_topic"] + suffix,
                self._guarded(lambda m: self._on_image("current", m)),
                qos,
                qos_overriding_options=overrides,
            )
        ]
        if p["mode"] != "library":
            self.subs.append(
                self.create_subscription(
                    msg_type,
                    p["reference_topic"] + suffix,
                    self._guarded(lambda m: self._on_image("reference", m)),
                    qos,
                    qos_overriding_options=overrides,
                )
            )
        sides = (
            {"current": p["current_topic"]}
            if p["mode"] == "library"
            else {"reference": p["reference_topic"], "current": p["current_topic"]}
        )
        for side, topic in sides.items():
            if p["crop"] == "roi":
                self.subs.append(
                    self.create_subscription(
                        RegionOfInterest, topic + "/roi", self._guarded(lambda m, s=side: self._on_roi(s, m)), qos
                    )
                )
            elif p["crop"] == "mask":
                self.subs.append(
                    self.create_subscription(
                        Image,
                        topic + "/mask",
                        self._guarded(lambda m, s=side: self._on_mask(s, m)),
                        qos,
                        qos_overriding_options=overrides,
                    )
                )
        self.srv = self.create_service(Trigger, "~/capture_reference", self._on_capture)
        self.diag_timer = self.create_timer(p["diagnostics_period"], self._guarded(self._publish_diagnostics))

    def _stop_worker(self) -> None:
        with self.cond:
            self.running = False
            self.cond.notify_all()
        if self.worker is not None and self.worker.is_alive() and self.worker is not threading.current_thread():
            self.worker.join(timeout=5.0)
        self.worker = None

    def _deactivate(self) -> None:
        """Subscriptions, timer and service go first (nothing new arrives), then the worker, then the
        publishers (the worker may be publishing its last estimate)."""
        for sub in getattr(self, "subs", []):
            self.destroy_subscription(sub)
        self.subs = []
        for name, destroy in (("diag_timer", self.destroy_timer), ("srv", self.destroy_service)):
            if getattr(self, name, None) is not None:
                destroy(getattr(self, name))
                setattr(self, name, None)
        self._stop_worker()
        for name in (
            "pub_rot",
            "pub_grasp_q",
            "pub_yaw",
            "pub_grasp",
            "pub_conf",
            "pub_amb",
            "pub_pose",
            "pub_marker",
            "pub_debug",
            "pub_diag",
        ):
            if getattr(self, name, None) is not None:
                self.destroy_publisher(getattr(self, name))
                setattr(self, name, None)
        with self.lock:
            self.latest = None

    # ------------------------------------------------------------------ parameters
    def _declare(self, prm: Param):
        """Declare one row of :data:`node_params.PARAMS` with its description and range."""
        self._names = getattr(self, "_names", [])
        self._names.append(prm.name)
        # start-up-only parameters are read-only: rclpy refuses `ros2 param set` on them with the reason
        desc = ParameterDescriptor(
            description=prm.description + (f" ({prm.allowed()})" if prm.allowed() else ""), read_only=not prm.runtime
        )
        if prm.range and isinstance(prm.default, float):
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(prm.range[0]), to_value=float(prm.range[1]), step=0.0)
            ]
        elif prm.range and isinstance(prm.default, int) and not isinstance(prm.default, bool):
            step = 2 if prm.name == "axis_sign" else 1
            desc.integer_range = [IntegerRange(from_value=int(prm.range[0]), to_value=int(prm.range[1]), step=step)]
        self.declare_parameter(prm.name, prm.default, desc)

    def _on_set_parameters(self, params):
        for prm in params:
            if prm.name.startswith("qos_overrides."):
                continue
            if prm.name not in RUNTIME:  # (declared read-only, so rclpy refuses these first)
                return SetParametersResult(
                    successful=False, reason=f"{prm.name} is read at start-up only; restart the node to change it."
                )
            v = prm.value
            if prm.name == "slop" and not (isinstance(v, float) and 0.0 <= v <= 10.0):
                return SetParametersResult(successful=False, reason="slop must be a float in [0, 10] seconds.")
            if prm.name == "confidence_threshold" and not (isinstance(v, float) and -1.0 <= v <= 1.0):
                return SetParametersResult(successful=False, reason="confidence_threshold must be a float in [-1, 1].")
            if prm.name == "ambiguity_margin" and not (isinstance(v, float) and 0.0 <= v <= 2.0):
                return SetParametersResult(successful=False, reason="ambiguity_margin must be a float in [0, 2].")
            if prm.name == "angle_offset" and not (isinstance(v, float) and math.isfinite(v) and abs(v) <= math.pi):
                return SetParametersResult(successful=False, reason="angle_offset must be a finite float in [-pi, pi].")
            if prm.name == "axis_sign" and v not in (-1, 1):
                return SetParametersResult(successful=False, reason="axis_sign must be 1 or -1.")
            if prm.name == "object_id" and self.library is not None and v and v not in self.library["names"]:
                return SetParametersResult(successful=False, reason=f"object_id {v!r} is not in the library.")
        with self.lock:
            for prm in params:
                if prm.name in RUNTIME:
                    self.p[prm.name] = prm.value
                    if not hasattr(self, "pairer"):  # not configured yet: configure reads the values
                        continue
                    if prm.name == "slop":
                        self.pairer.set_slop(prm.value)
                        for mp in self.mask_pairers.values():
                            mp.set_slop(prm.value)
                    if prm.name == "ambiguity_margin" and self.estimator is not None:
                        self.estimator.ambiguity_margin = prm.value
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _guarded(self, callback):
        """A subscription callback that no exception escapes: whatever one message does is counted."""

        def run(*args):
            try:
                callback(*args)
            except Exception as e:
                self._count("callback_errors", f"{type(e).__name__}: {str(e)[:200]}")
                self.get_logger().error(
                    f"a message could not be handled: {type(e).__name__}: {e}", throttle_duration_sec=5.0
                )

        return run

    def _count(self, counter: str, problem: str | None = None, *also: str) -> None:
        with self.lock:
            for c in (counter, *also):
                self.counters[c] = self.counters.get(c, 0) + 1
            if problem is not None:
                self.last_problem[counter] = problem

    def _on_image(self, side: str, msg):
        t_rx = time.monotonic()
        with self.lock:
            self.arrivals[side].append(t_rx)
            self.t_last_image[side] = t_rx
        try:
            max_px = self.p["max_pixels"]
            img = decode_image(msg, max_px) if isinstance(msg, Image) else decode_compressed(msg, max_px)
        except ImageDecodeError as e:
            self._count("decode_errors", f"{side}: {e}", f"errors_{e.kind}")
            self.get_logger().warning(f"dropping a malformed {side} image: {e}", throttle_duration_sec=5.0)
            return
        self.stage_ms["decode"].append((time.monotonic() - t_rx) * 1e3)
        crop = self.p["crop"]
        if crop == "mask":
            with self.lock:
                got = self.mask_pairers[side].add("reference", _stamp_ns(msg.header), (msg.header, img))
            if got is not None:
                self._offer_masked(side, got[1], got[2], t_rx)
            return
        if crop == "roi":
            roi = self.rois[side]
            if roi is None:
                with self.lock:
                    self.counters["crop_missing"] += 1  # no ROI yet on this side: the whole frame is used
            else:
                try:
                    img = crop_roi(img, *roi, scale=self.p["crop_scale"])
                except CirclatError as e:
                    return self._crop_error(f"dropping a {side} image: {e}")
        self._offer(side, msg.header, img, t_rx)

    def _on_roi(self, side: str, msg):
        self.rois[side] = (int(msg.x_offset), int(msg.y_offset), int(msg.width), int(msg.height))

    def _on_mask(self, side: str, msg):
        t_rx = time.monotonic()
        try:
            mask = decode_image(msg, self.p["max_pixels"])
        except ImageDecodeError as e:
            return self._crop_error(f"dropping a malformed {side} mask: {e}")
        with self.lock:
            got = self.mask_pairers[side].add("current", _stamp_ns(msg.header), mask)
        if got is not None:
            self._offer_masked(side, got[1], got[2], t_rx)

    def _offer_masked(self, side: str, header_img, mask, t_rx):
        header, img = header_img
        try:
            img = crop_mask(img, mask, self.p["crop_scale"])
        except CirclatError as e:
            return self._crop_error(f"dropping a {side} image: {e}")
        self._offer(side, header, img, t_rx)

    def _crop_error(self, what: str) -> None:
        self._count("crop_errors", what)
        self.get_logger().warning(what, throttle_duration_sec=5.0)

    def _offer(self, side: str, header, img, t_rx):
        """One decoded (and cropped) image into pairing; the newest complete job waits for the worker."""
        stamp = _stamp_ns(header)
        with self.lock:
            mode = self.p["mode"]
            if mode == "pair":
                pair = self.pairer.add(side, stamp, (header, img, t_rx))
                if pair is None:
                    return
                self.t_last_pair = t_rx
                (_, ref_img, t_ref), (cur_header, cur_img, t_cur) = pair[1], pair[2]
                self.stage_ms["pairing"].append(abs(t_cur - t_ref) * 1e3)  # first image's wait for its partner
                # outputs carry the current image's header, whichever image completed the pair
                job = ("pair", cur_header, ref_img, cur_img, (t_rx, time.monotonic()))
            elif side == "reference":
                self._reference_pending = img  # encoded by the worker before its next estimate
                return
            else:
                if self.capture_next:
                    self.capture_next = False
                    self._reference_pending = img
                    return
                job = (mode, header, None, img, (t_rx, time.monotonic()))
                self.t_last_pair = t_rx
            if self.latest is not None:
                self.counters["pairs_dropped"] += 1
            self.latest = job
            self.cond.notify()

    def _on_capture(self, request, response):
        if self.p["mode"] != "reference":
            response.success = False
            response.message = f"capture_reference only works in mode reference (mode is {self.p['mode']})."
            return response
        with self.lock:
            self.capture_next = True
        response.success = True
        response.message = "the next current image becomes the reference"
        return response

    # ------------------------------------------------------------------ inference
    def _work(self):
        while True:
            with self.cond:
                while self.running and self.latest is None:
                    self.cond.wait(0.5)
                if not self.running:
                    return
                job, self.latest = self.latest, None
                pending, self._reference_pending = self._reference_pending, None
            try:
                self._process(job, pending)
            except Exception as e:  # the node keeps serving whatever one pair does
                if not self.running or not self.context.ok():
                    return  # shutting down: the context went while a pair was in flight
                self._count("estimator_errors", f"{type(e).__name__}: {str(e)[:200]}")
                self.get_logger().error(f"estimation failed: {type(e).__name__}: {e}", throttle_duration_sec=5.0)

    def _process(self, job, pending_reference):
        mode, header, ref_img, cur_img, (t_rx, t_queued) = job
        from .inverse import inverse_estimate

        self.stage_ms["queue"].append((time.monotonic() - t_queued) * 1e3)
        tm: dict = {}
        if mode == "pair":
            z = self.estimator.encode([ref_img, cur_img], tm)
            z_ref, z_cur = z[:1], z[1:]
        elif mode == "reference":
            if pending_reference is not None:
                self.reference = self.estimator.encode([pending_reference])
                self._reference_image = pending_reference
            if self.reference is None:
                return
            z_ref, z_cur = self.reference, self.estimator.encode([cur_img], tm)
        else:
            oid = self.p["object_id"]
            if not oid:
                self.get_logger().warning("library mode: set the parameter object_id", throttle_duration_sec=5.0)
                return
            z_ref = self.library["latents"][self.library["names"].index(oid)][None]
            z_cur = self.estimator.encode([cur_img], tm)
        if not (np.isfinite(z_ref).all() and np.isfinite(z_cur).all()):
            self._count("non_finite", "the encoder gave a non-finite latent (NaN/inf input or weights)")
            return
        t_inv = time.monotonic()
        res = inverse_estimate(
            z_ref, z_cur, ambiguity_margin=self.estimator.ambiguity_margin, temperature=self.estimator.temperature
        )
        t_pub = time.monotonic()
        peak, amb, confidence = float(res.peak[0]), bool(res.ambiguous[0]), float(res.confidence[0])
        if not all(math.isfinite(v) for v in (peak, confidence, float(res.yaw[0]))):
            self._count("non_finite", "eq. 7 gave a non-finite score (a constant latent?)")
            return
        with self.lock:
            p = dict(self.p)
        conf = Vector3Stamped()
        conf.header = header
        conf.vector.x, conf.vector.y, conf.vector.z = confidence, peak, 1.0 if amb else 0.0
        self.pub_conf.publish(conf)
        self.pub_amb.publish(Bool(data=amb))
        if not confidence >= p["confidence_threshold"]:
            with self.lock:
                self.counters["low_confidence"] += 1
                self.counters["pairs_processed"] += 1
            return
        # REP 103: a right-hand angle about +axis of the image's frame (the viewing axis of an optical
        # frame); axis_sign -1 gives the image convention (counter-clockwise on the display)
        yaw = float(wrap_pi(p["axis_sign"] * float(image_to_rep103(res.yaw[0])) + p["angle_offset"]))
        grasp = float(fold_half_pi(yaw))
        for pub, ang in ((self.pub_rot, yaw), (self.pub_grasp_q, grasp)):
            q = QuaternionStamped()
            q.header = header
            q.quaternion.x, q.quaternion.y, q.quaternion.z, q.quaternion.w = axis_quaternion(p["axis"], ang)
            pub.publish(q)
        self._publish_rviz(header, p["axis"], yaw)
        if self.pub_debug.get_subscription_count() > 0:
            self._publish_debug(header, mode, ref_img, cur_img, float(res.yaw[0]), confidence, amb, yaw)
        self.pub_yaw.publish(Float64(data=yaw))
        self.pub_grasp.publish(Float64(data=grasp))
        t_end = time.monotonic()
        with self.lock:
            self.counters["pairs_processed"] += 1
            self.latency_ms.append((t_end - t_rx) * 1e3)
            for stage, ms in (
                ("preprocess", tm.get("preprocess_ms")),
                ("encode", tm.get("encode_ms")),
                ("inverse", (t_pub - t_inv) * 1e3),
                ("publish", (t_end - t_pub) * 1e3),
            ):
                if ms is not None:
                    self.stage_ms[stage].append(ms)

    def _publish_rviz(self, header, axis: str, yaw: float) -> None:
        """PoseStamped (orientation = the estimate; position zero: without depth the object's
        distance is unknown) and an arrow Marker along the turned +x axis, both in the image's frame."""
        x, y, z, w = axis_quaternion(axis, yaw)
        pose = PoseStamped()
        pose.header = header
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = x, y, z, w
        self.pub_pose.publish(pose)
        m = Marker(ns="circlat", id=0, type=Marker.ARROW, action=Marker.ADD)
        m.header = header
        m.pose = pose.pose
        m.scale.x, m.scale.y, m.scale.z = 0.1, 0.01, 0.01  # a 10 cm arrow
        m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.2, 0.2, 1.0
        self.pub_marker.publish(m)

    def _publish_debug(self, header, mode, ref_img, cur_img, yaw_image, confidence, amb, yaw) -> None:
        from .debug_image import annotate
        from .imgcodec import image_fields
        from .preprocess import fit_image

        cfg = self.estimator.cfg
        ref = ref_img if mode == "pair" else self._reference_image if mode == "reference" else None
        img = annotate(
            fit_image(ref, cfg) if ref is not None else None,
            fit_image(cur_img, cfg),
            yaw_image,
            float(fold_half_pi(yaw_image)),
            confidence,
            amb,
            yaw,
        )
        f = image_fields(img, "rgb8")
        msg = Image(
            height=f["height"], width=f["width"], encoding="rgb8", is_bigendian=0, step=f["step"], data=f["data"]
        )
        msg.header = header
        self.pub_debug.publish(msg)

    # ------------------------------------------------------------------ diagnostics
    RATE_WINDOW = 5.0  # seconds over which rates and recent problems are judged
    # where a pair's time goes inside the node: decode (per image, in its callback), pairing (the first
    # image's wait for its partner), queue (complete pair -> worker), preprocess (crop, resize),
    # encode (the encoder), inverse (eq. 7 and confidence), publish (all outputs)
    STAGES = ("decode", "pairing", "queue", "preprocess", "encode", "inverse", "publish")
    PROBLEMS = {  # counter -> (level, what it means), most serious first
        "estimator_errors": ("ERROR", "estimation failing"),
        "non_finite": ("WARN", "non-finite latents or scores (not published)"),
        "callback_errors": ("WARN", "messages that could not be handled"),
        "decode_errors": ("WARN", "malformed images"),
        "crop_errors": ("WARN", "crop failures"),
    }

    def diagnostics(self) -> dict:
        now = time.monotonic()
        with self.lock:
            c: dict[str, Any] = dict(self.counters)
            c["unpaired_dropped"] = self.pairer.unpaired_dropped
            c["late_dropped"] = self.pairer.late_dropped
            c["stamp_resets"] = self.pairer.resets
            c["queued_mb"] = round(self.pairer.bytes / 2**20, 3)
            lat = np.array(self.latency_ms) if self.latency_ms else None
            for side, q in self.arrivals.items():
                while q and now - q[0] > self.RATE_WINDOW:
                    q.popleft()
                span = min(self.RATE_WINDOW, now - self.t_start)
                c[f"{side}_rate_hz"] = round(len(q) / span, 3) if q and span > 0 else 0.0
        with self.lock:
            stages = {s: np.array(q) for s, q in self.stage_ms.items()}
        for s, a in stages.items():
            c[f"{s}_p50_ms"] = round(float(np.median(a)), 3) if a.size else float("nan")
        c["latency_p50_ms"] = round(float(np.percentile(lat, 50)), 3) if lat is not None else float("nan")
        c["latency_p95_ms"] = round(float(np.percentile(lat, 95)), 3) if lat is not None else float("nan")
        return c

    def status(self, c: dict) -> tuple[str, str]:
        """(level, message) from what changed in the last RATE_WINDOW seconds: the real cause, named."""
        now = time.monotonic()
        self.history.append((now, c))
        while len(self.history) > 1 and now - self.history[0][0] > self.RATE_WINDOW:
            self.history.popleft()
        old = self.history[0][1]
        for key, (level, what) in self.PROBLEMS.items():
            new = c[key] - old[key] if len(self.history) > 1 else c[key]
            if new > 0:
                last = self.last_problem.get(key, "")
                return level, f"{what}: {new} in the last {self.RATE_WINDOW:g} s (last: {last})"[:400]
        needs = ("current",) if self.p["mode"] != "pair" else ("reference", "current")
        for side in needs:  # an input that was flowing and stopped: the camera or its driver went away
            t_last = self.t_last_image.get(side)
            if t_last is not None and now - t_last > self.RATE_WINDOW:
                return "WARN", f"{side} input stale: no image for {now - t_last:.0f} s (it was arriving before)"
        arriving = all(c[f"{side}_rate_hz"] > 0 for side in needs)
        quiet = self.t_last_pair is None or now - self.t_last_pair > self.RATE_WINDOW
        if arriving and quiet and now - self.t_start > self.RATE_WINDOW:
            return "WARN", (
                f"images arrive but none pair in {self.RATE_WINDOW:g} s: check the stamps of both "
                f"topics and slop ({self.p['slop']} s)"
            )
        return "OK", "ok"

    def _publish_diagnostics(self):
        c = self.diagnostics()
        level, message = self.status(c)
        st = DiagnosticStatus(name=f"{self.get_fully_qualified_name()}: rotation estimator", hardware_id="none")
        st.level = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR}[level]
        st.message = message
        st.values = [KeyValue(key="model_path", value=self.p["model_path"])] + [
            KeyValue(key=k, value=str(v)) for k, v in c.items()
        ]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def destroy_node(self):
        self._stop_worker()  # before the context goes: no publish on a dead context
        return super().destroy_node()


def startup_error(e: BaseException) -> str:
    """One line for a start-up failure: which parameter or argument, and what is allowed."""
    import re

    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, ParameterException

    from .node_params import BY_NAME

    text = str(e).replace("\n", " ")
    if isinstance(e, CirclatError):
        return text
    if isinstance(e, ParameterException):
        name = text.rsplit(": ", 1)[-1].strip()
        prm = BY_NAME.get(name)
        allowed = ""
        if prm:
            allowed = f"; {name} takes {'an' if prm.type_name == 'int' else 'a'} {prm.type_name}"
            allowed += f" in {prm.allowed()}" if prm.allowed() else ""
        if isinstance(e, InvalidParameterTypeException):
            m = re.search(r"to '(.*)' of type '(\w+)'", text)
            got = f"{m.group(1)} ({m.group(2).lower()})" if m else "?"
            return (
                f"parameter {name}={got}: wrong type{allowed}"
                + (
                    f" (write {m.group(1)}.0 for a float)"
                    if m and prm and prm.type_name == "float" and m.group(2) == "INTEGER"
                    else ""
                )
                + "."
            )
        if isinstance(e, InvalidParameterValueException):
            m = re.search(r"value \((.*?)\) for parameter", text)
            return f"parameter {name}={m.group(1) if m else '?'}: out of range{allowed}."
        return f"parameter {name}: {text}"
    if type(e).__name__ == "UnknownROSArgsError":
        return f"unknown ROS arguments {text}; see circlat_node --help."
    if type(e).__name__ == "RCLError":
        text = re.sub(r",? at /\S+:\d+", "", text).replace("failed to initialize rcl: ", "")
        text = text.replace(". Error: error not set", "")
        if "parameter override rule" in text and text.rstrip("'. ").endswith(":="):
            text += " (an empty string is written NAME:='')"
        return f"ROS arguments: {text.strip()}"
    if "QoS override" in text:
        return (
            f"{text} (qos_overrides.<topic>.subscription.reliability: reliable | best_effort; "
            "history: keep_last | keep_all; depth: an integer)"
        )
    return f"{type(e).__name__}: {text}"


def _init_quietly(argv) -> None:
    """rclpy.init, holding back rcl's own "Failed to parse global arguments" log line: on failure the
    one-line error says it better; on success whatever rcl wrote is passed on to stderr."""
    import os
    import tempfile

    with tempfile.TemporaryFile() as held:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=argv)
        except BaseException:
            os.dup2(saved, 2)
            raise
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        sys.stderr.write(held.read().decode(errors="replace"))


def main(args=None):
    argv = list(sys.argv if args is None else args)
    user = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user or "--help" in user:
        sys.stdout.write(help_text())
        return 0
    if user:
        print(
            f"circlat_node: error: unknown arguments {' '.join(user)!r}; node options go after --ros-args "
            f"(e.g. --ros-args -p mode:=reference); see circlat_node --help.",
            file=sys.stderr,
        )
        return 2
    node = None
    initialised = False
    try:
        _init_quietly(argv)
        initialised = True
        node = CirclatNode()
    except (KeyboardInterrupt, ExternalShutdownException):
        if rclpy.ok():
            rclpy.shutdown()  # leave the DDS graph now, not when the participant's lease expires
        return 0
    except Exception as e:  # a start-up mistake is one line naming it, never a traceback
        if initialised and not rclpy.ok():
            return 0  # SIGINT/SIGTERM during start-up: rclpy shut the context down under the constructor
        print(f"circlat_node: error: {startup_error(e)}", file=sys.stderr)
        if rclpy.ok():
            rclpy.shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM: rclpy's handler shut the context down while the executor was building its
        # wait set (RCLError "context is not valid"): an ordinary shutdown, not an error
    finally:
        node.destroy_node()  # stops the inference worker before the context goes
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
