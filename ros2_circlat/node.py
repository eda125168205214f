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
newest pair only, and pairs it could not get to are counted as dropped. See README "Interfaces".
The process around the node (arguments, start-up errors, signals) is :mod:`.node_main`.
"""

from __future__ import annotations

import math
import sys
import threading
import time

if __name__ == "__main__":  # run as a program: Ctrl-C while the imports below still run exits quietly
    import signal

    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.service import Service
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, RegionOfInterest
from std_srvs.srv import Trigger

from .accuracy import ACCURATE_SETTINGS, AccuracyPolicy, runs_accurate_path
from .angles import fold_half_pi, image_to_rep103, wrap_pi
from .classical import peer_agreement, peers_say_half_turn
from .depth import DepthError, depth_metres, object_from_depth, object_position
from .errors import CirclatError
from .imaging import crop_mask, crop_roi, level_range
from .imgcodec import ImageDecodeError, decode_compressed, decode_image
from .node_main import default_threads, startup_error
from .node_outputs import Outputs
from .node_params import PARAMS, RUNTIME, Param
from .node_stats import NodeStats
from .node_worker import LatestOnlyWorker
from .pairing import StampPairer
from .resources import default_model_path, model_for_elevation


def _stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def camera_info_topic(p: dict) -> str:
    """The current camera's CameraInfo topic: the parameter, or beside the current image topic
    (``current/image_raw`` -> ``current/camera_info``, as camera drivers publish them)."""
    if p["camera_info_topic"]:
        return p["camera_info_topic"]
    head, _, _ = p["current_topic"].rpartition("/")
    return f"{head}/camera_info" if head else "camera_info"


def _item_bytes(item) -> int:
    """Bytes held by a pairing-queue item: a (header, image, ...) tuple, a (mask, height map) tuple
    (crop depth) or a mask image: every array in it counts."""
    parts = item if isinstance(item, tuple) else (item,)
    return int(sum(getattr(p, "nbytes", 0) for p in parts))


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
        self.lock = threading.Lock()  # pairing and the node's state (callbacks vs. worker)
        self.worker: LatestOnlyWorker | None = None
        self.out: Outputs | None = None
        self.estimator = None
        self.accurate = None
        self.policy = AccuracyPolicy("fast")
        self.library = None
        self.matcher = None
        self.p = {n: self.get_parameter(n).value for n in self._names}
        self._warn_unknown_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._transition_error: BaseException | None = None
        self.lifecycle = "unconfigured"  # the lifecycle state, as /diagnostics reports it
        self.srv: Service | None = None  # ~/capture_reference, while active
        self._failure = ""  # the last failed transition, one line ("" after a success)
        # /diagnostics in every state (the lifecycle state in the status): its own publisher and timer
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.diag_timer = self.create_timer(self.p["diagnostics_period"], self._guarded(self._publish_diagnostics))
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
        self._failure = f"{what} failed: {startup_error(e)}"
        if not self.p.get("autostart", True):
            self.get_logger().error(f"{what} failed: {startup_error(e)}")
        return TransitionCallbackReturn.FAILURE

    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            self._configure()
        except Exception as e:
            self._drop_model()
            return self._failed("configure", e)
        self.lifecycle, self._failure = "inactive", ""
        self._restart_diagnostics_timer()
        return TransitionCallbackReturn.SUCCESS

    def _restart_diagnostics_timer(self) -> None:
        """The timer at the configured ``diagnostics_period`` (a start-up parameter, read at configure)."""
        self.destroy_timer(self.diag_timer)
        self.diag_timer = self.create_timer(self.p["diagnostics_period"], self._guarded(self._publish_diagnostics))

    def on_activate(self, state) -> TransitionCallbackReturn:
        try:
            self._activate()
        except Exception as e:  # e.g. a bad qos_overrides value, raised by create_subscription
            self._deactivate()
            return self._failed("activate", e)
        self.lifecycle, self._failure = "active", ""
        cfg = self.estimator.cfg
        self.get_logger().info(
            f"active: {self.p['model_path']} (R={self.estimator.R}, {cfg.image_size} "
            f"px, {cfg.preset}, encoder {self._runtime_name()}) on "
            f"{self.device}; mode {self.p['mode']}; crop {self.p['crop']}"
            + (" with peer_check" if self.p["crop"] in ("mask", "depth") and self.p["peer_check"] else "")
            + f"; accuracy {self.policy.mode}"
            + (
                f" (accurate path: {ACCURATE_SETTINGS})"
                if self.accurate is not None
                else " (one pass only: no accurate path for this model or mode)"
            )
            + f"; one pass: mask_rotations {cfg.mask_rotations}, placement_search "
            f"{cfg.placement_search}, verify_candidates {cfg.verify_candidates}, grid_radius {cfg.grid_radius}"
        )
        return super().on_activate(state)

    def _runtime_name(self) -> str:
        """How the encoder runs, for the start-up line: "ONNX Runtime", "traced (channels-last,
        frozen)" or "eager", and whether a pair's two images are encoded at once (``parallel_pair``)."""
        est = self.estimator
        if est.runtime == "onnx":
            name = "ONNX Runtime"
        else:
            name = "eager"
            if est.traced:
                name = f"traced ({est.trace_variant.removeprefix('trace').lstrip(', ') or 'plain'})"
        return name + (", a pair's two images on two threads" if self.p["parallel_pair"] else "")

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        self.lifecycle = "inactive"
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._drop_model()
        self.lifecycle = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        self._drop_model()
        self.lifecycle = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def _drop_model(self) -> None:
        for est in (self.estimator, self.accurate):
            if est is not None:
                est.close()  # its encoder helper thread (parallel_pair)
        self.estimator = self.accurate = self.library = self.matcher = None

    def _configure(self) -> None:
        p = {n: self.get_parameter(n).value for n in self._names}
        elevation = p["camera_elevation_deg"]
        if elevation != -1.0:  # -1: not set
            try:
                trained_for, shipped = model_for_elevation(elevation)
            except ValueError:
                raise CirclatError(
                    f"parameter camera_elevation_deg={elevation!r}: use -1 (not set) or [0, 90] degrees."
                ) from None
            if p["model_path"]:
                raise CirclatError(
                    "parameters model_path and camera_elevation_deg both set: give one (camera_elevation_deg picks "
                    "a shipped model; model_path names any checkpoint)."
                )
            p["model_path"] = shipped
            self.get_logger().info(f"camera_elevation_deg {elevation:g}: the model trained at {trained_for:g} degrees")
        if not p["model_path"]:
            p["model_path"] = default_model_path()
        self.p = p
        if p["mode"] not in ("pair", "reference", "library"):
            raise CirclatError(f"parameter mode={p['mode']!r}: use pair, reference or library.")
        if p["axis"] not in ("x", "y", "z"):
            raise CirclatError(f"parameter axis={p['axis']!r}: use x, y or z.")
        for prm in PARAMS:
            if prm.choices and p[prm.name] not in prm.choices:
                allowed = ", ".join(str(c) for c in prm.choices)
                raise CirclatError(f"parameter {prm.name}={p[prm.name]!r}: use one of {allowed}.")

        if not (p["device"] == "cpu" or p["device"] == "cuda" or p["device"].startswith("cuda:")):
            raise CirclatError(f"parameter device={p['device']!r}: use cpu, cuda or cuda:N.")
        import torch

        from .estimator import Estimator

        torch.set_num_threads(p["threads"] or default_threads())
        device = p["device"]
        if device.startswith("cuda") and not torch.cuda.is_available():
            self.get_logger().warning("CUDA is not available; running the model on the CPU.")
            device = "cpu"
        self.device = device
        self.estimator = Estimator(
            p["model_path"],
            device,
            p["ambiguity_margin"],
            mask_rotations=p["mask_rotations"],
            runtime=p["runtime"],
            placement_search=p["placement_search"],
            verify_candidates=p["verify_candidates"],
            parallel_pair=p["parallel_pair"],
        )
        self.estimator.warm_up()  # the first real pair must not pay torch's lazy start-up
        self.policy = AccuracyPolicy(p["accuracy"])
        self.accurate = None  # the accurate path's estimator (accuracy auto or accurate, pair or reference mode)
        if p["mode"] != "library" and runs_accurate_path(p["accuracy"], self.estimator.cfg.preset, p["model_path"]):
            self.accurate = Estimator(
                p["model_path"], device, p["ambiguity_margin"], runtime=p["runtime"], **ACCURATE_SETTINGS
            )
            self.accurate.warm_up()
        self.library = None
        if p["mode"] == "library":
            from .library import load_library

            if not p["library_path"]:
                raise CirclatError(
                    "mode library needs the parameter library_path (build one with `circlat library build`)."
                )
            from .library import ScanMatcher, model_fingerprint

            self.library = load_library(p["library_path"], self.estimator.R, model_fingerprint(p["model_path"]))
            self.matcher = ScanMatcher(self.library) if self.library.is_scan else None

        max_bytes = p["max_queue_mb"] * 2**20
        self.pairer = StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, _item_bytes)
        self.reference = None  # reference mode: (stamp, latent)
        self.capture_next = False
        self._reference_pending = None
        self._reference_image = None  # reference mode: the image behind self.reference (debug image)
        self.stats = NodeStats()
        # crop roi: the latest (x, y, w, h) per side
        self.rois: dict[str, tuple[int, int, int, int] | None] = {"reference": None, "current": None}
        self.intrinsics: tuple[float, float, float, float] | None = None  # crop depth: the current camera's
        self.positions: dict[int, tuple[float, float, float]] = {}  # current image stamp -> object's place
        # crop mask: each side pairs its image with its mask by stamp before the two sides pair
        self.mask_pairers = {
            side: StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, _item_bytes)
            for side in ("reference", "current")
        }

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
        self.out = Outputs(self)  # publishers first: a message may arrive as soon as a subscription exists
        self.worker = LatestOnlyWorker(
            self._process_job, self._worker_error, capacity=p["max_pending"], spin_s=p["spin_wait_ms"] / 1e3
        )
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
            elif p["crop"] in ("mask", "depth"):
                on = self._on_mask if p["crop"] == "mask" else self._on_depth
                self.subs.append(
                    self.create_subscription(
                        Image,
                        topic + "/" + p["crop"],
                        self._guarded(lambda m, s=side, on=on: on(s, m)),
                        qos,
                        qos_overriding_options=overrides,
                    )
                )
        if p["crop"] == "depth":  # the pose's position: the current camera's intrinsics
            self.subs.append(
                self.create_subscription(CameraInfo, camera_info_topic(p), self._guarded(self._on_camera_info), qos)
            )
        self.srv = self.create_service(Trigger, "~/capture_reference", self._on_capture)

    def _stop_worker(self) -> None:
        if self.worker is not None:
            self.worker.stop()
        self.worker = None

    def _deactivate(self) -> None:
        """Subscriptions, timer and service go first (nothing new arrives), then the worker, then the
        publishers (the worker may be publishing its last estimate)."""
        for sub in getattr(self, "subs", []):
            self.destroy_subscription(sub)
        self.subs = []
        if self.srv is not None:
            self.destroy_service(self.srv)
            self.srv = None
        self._stop_worker()
        if self.out is not None:
            self.out.destroy()
            self.out = None

    # ------------------------------------------------------------------ parameters
    def _warn_unknown_parameters(self) -> None:
        """A parameter given at start-up that this node does not have (a typo, another node's) would
        be ignored without a word: name it, and the nearest parameter it has."""
        import difflib

        known = set(self._names) | {"use_sim_time", "start_type_description_service"}
        for name in sorted(self._parameter_overrides):
            if name in known or name.startswith("qos_overrides."):
                continue
            near = difflib.get_close_matches(name, self._names, n=1)
            self.get_logger().warning(
                f"unknown parameter {name!r} is ignored"
                + (f"; did you mean {near[0]!r}?" if near else "")
                + " (circlat_node --help lists them)"
            )

    def _declare(self, prm: Param):
        """Declare one row of :data:`node_params.PARAMS` with its description and range."""
        self._names = getattr(self, "_names", [])
        self._names.append(prm.name)
        # start-up parameters are read at configure: settable only while unconfigured (_on_set_parameters)
        desc = ParameterDescriptor(
            description=prm.description
            + (f" ({prm.allowed()})" if prm.allowed() else "")
            + ("" if prm.runtime else " [start-up: set while unconfigured]")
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
        """Parameter changes. rclpy has already refused other types and values outside the declared
        ranges (the descriptors of :data:`node_params.PARAMS`); what is left needs the node: a start-up
        parameter only while unconfigured (configure reads it), an object_id must be in the library."""
        for prm in params:
            v = prm.value
            if prm.name in self._names and prm.name not in RUNTIME and self.lifecycle != "unconfigured":
                return SetParametersResult(
                    successful=False,
                    reason=f"{prm.name} is a start-up parameter, read at configure: set it while the node is "
                    f"unconfigured (it is {self.lifecycle}: deactivate and clean it up first).",
                )
            if prm.name == "object_id" and self.library is not None and v and v not in self.library.names:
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
                    if prm.name == "ambiguity_margin":
                        for est in (self.estimator, self.accurate):
                            if est is not None:
                                est.ambiguity_margin = prm.value
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _guarded(self, callback):
        """A subscription callback that no exception escapes: whatever one message does is counted."""

        def run(*args):
            try:
                callback(*args)
            except Exception as e:
                if not self.context.ok():
                    return  # shutting down: a signal took the context while this message was published
                self._count("callback_errors", f"{type(e).__name__}: {str(e)[:200]}")
                self.get_logger().error(
                    f"a message could not be handled: {type(e).__name__}: {e}", throttle_duration_sec=5.0
                )

        return run

    def _count(self, counter: str, problem: str | None = None, *also: str) -> None:
        self.stats.count(counter, problem, *also)

    def _on_image(self, side: str, msg):
        t_rx = time.monotonic()
        self.stats.arrived(side, t_rx)
        self.stats.frame_id = str(msg.header.frame_id)  # the camera, for /diagnostics' hardware_id
        try:
            max_px = self.p["max_pixels"]
            img = decode_image(msg, max_px) if isinstance(msg, Image) else decode_compressed(msg, max_px)
        except ImageDecodeError as e:
            self._count("decode_errors", f"{side}: {e}", f"errors_{e.kind}")
            self.get_logger().warning(f"dropping a malformed {side} image: {e}", throttle_duration_sec=5.0)
            return
        self.stats.stage("decode", (time.monotonic() - t_rx) * 1e3)
        crop = self.p["crop"]
        if crop in ("mask", "depth"):
            with self.lock:
                got = self.mask_pairers[side].add("reference", _stamp_ns(msg.header), (msg.header, img))
            if got is not None:
                self._offer_masked(side, got[1], got[2], t_rx)
            return
        if crop == "roi":
            roi = self.rois[side]
            if roi is None:
                self.stats.count("crop_missing")  # no ROI yet on this side: the whole frame is used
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

    def _on_depth(self, side: str, msg):
        """crop depth: the object's mask from the aligned depth image, then as a mask (:mod:`.depth`)."""
        t_rx = time.monotonic()
        try:
            depth = depth_metres(msg)
            mask, height = object_from_depth(depth, self.p["depth_min_height"])
        except DepthError as e:
            self._count("crop_errors", f"dropping a {side} depth image: {e}", "errors_depth")
            self.get_logger().warning(f"dropping a {side} depth image: {e}", throttle_duration_sec=5.0)
            return
        k = self.intrinsics if side == "current" else None  # the pose's place: the current view's object
        position = object_position(depth, mask, k) if k is not None and depth.shape == mask.shape else None
        with self.lock:
            got = self.mask_pairers[side].add("current", _stamp_ns(msg.header), (mask, height, position))
        if got is not None:
            self._offer_masked(side, got[1], got[2], t_rx)

    def _on_camera_info(self, msg) -> None:
        """The current camera's intrinsics (fx, fy, cx, cy) for the pose's position (crop depth)."""
        k = (float(msg.k[0]), float(msg.k[4]), float(msg.k[2]), float(msg.k[5]))
        if all(math.isfinite(v) for v in k) and k[0] > 0 and k[1] > 0:
            self.intrinsics = k
        else:
            self._count("crop_errors", f"camera_info with unusable intrinsics K={list(msg.k)}", "errors_camera_info")

    def _offer_masked(self, side: str, header_img, mask, t_rx):
        """An image and its mask (crop mask) or its (mask, height map) (crop depth) -> the crop, into pairing;
        the height map's crop travels with it for the peer check."""
        header, img = header_img
        mask, height, position = mask if isinstance(mask, tuple) else (mask, None, None)
        if position is not None:
            with self.lock:
                self.positions[_stamp_ns(header)] = position
                while len(self.positions) > 64:  # positions of pairs that never formed
                    self.positions.pop(next(iter(self.positions)))
        try:
            img = crop_mask(img, mask, self.p["crop_scale"])
            if height is not None:
                height = crop_mask(height, mask, self.p["crop_scale"])
        except CirclatError as e:
            return self._crop_error(f"dropping a {side} image: {e}")
        self._offer(side, header, img, t_rx, height)

    def _crop_error(self, what: str) -> None:
        self._count("crop_errors", what)
        self.get_logger().warning(what, throttle_duration_sec=5.0)

    def _offer(self, side: str, header, img, t_rx, height=None):
        """One decoded (and cropped) image into pairing; the newest complete job waits for the worker."""
        stamp = _stamp_ns(header)
        spread = level_range(img)
        if spread < self.p["min_level_range"]:
            self._count("blank_views", f"{side}: levels span {spread} < min_level_range")
            self.get_logger().warning(
                f"dropping a blank {side} view (levels span {spread} of 255, under min_level_range "
                f"{self.p['min_level_range']}): nothing to estimate",
                throttle_duration_sec=5.0,
            )
            return
        with self.lock:
            mode = self.p["mode"]
            if mode == "pair":
                pair = self.pairer.add(side, stamp, (header, img, t_rx, height))
                if pair is None:
                    return
                self.stats.t_last_pair = t_rx
                (_, ref_img, t_ref, ref_h), (cur_header, cur_img, t_cur, cur_h) = pair[1], pair[2]
                self.stats.stage("pairing", abs(t_cur - t_ref) * 1e3)  # first image's wait for its partner
                # outputs carry the current image's header, whichever image completed the pair
                heights = (ref_h, cur_h) if ref_h is not None and cur_h is not None else None
                job = ("pair", cur_header, ref_img, cur_img, (t_rx, time.monotonic()), heights)
            elif side == "reference":
                self._reference_pending = img  # encoded by the worker before its next estimate
                return
            else:
                if self.capture_next:
                    self.capture_next = False
                    self._reference_pending = img
                    return
                job = (mode, header, None, img, (t_rx, time.monotonic()), None)
                self.stats.t_last_pair = t_rx
            self.policy.offered()
            if self.worker is not None and self.worker.submit(job):
                self.stats.count("pairs_dropped")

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
    def _process_job(self, job) -> None:
        with self.lock:
            pending, self._reference_pending = self._reference_pending, None
        self._process(job, pending)

    def _worker_error(self, e: BaseException) -> bool:
        """The worker's handler: count and log, and keep serving (False: shutting down, stop)."""
        if self.worker is None or not self.worker.running or not self.context.ok():
            return False  # shutting down: the context went while a pair was in flight
        self._count("estimator_errors", f"{type(e).__name__}: {str(e)[:200]}")
        self.get_logger().error(f"estimation failed: {type(e).__name__}: {e}", throttle_duration_sec=5.0)
        return True

    def _process(self, job, pending_reference):
        mode, header, ref_img, cur_img, (t_rx, t_queued), heights = job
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
                self._reference_image = pending_reference
            if self.reference is None:
                return
            if est.cfg.verify_candidates and self._reference_image is not None:
                z_ref, z_cur = est.encode_pair([self._reference_image], [cur_img], tm, readout)
            else:
                z_ref, z_cur = self.reference, est.encode([cur_img], tm)
        elif self.matcher is not None:
            return self._process_scan(header, cur_img, t_rx)
        else:
            oid = self.p["object_id"]
            if not oid:
                self.get_logger().warning("library mode: set the parameter object_id", throttle_duration_sec=5.0)
                return
            z_ref = self.library.default_latent(oid)[None]
            z_cur = self.estimator.encode([cur_img], tm)
        self.policy.record(path, time.monotonic() - t_enc)
        if not (np.isfinite(z_ref).all() and np.isfinite(z_cur).all()):
            self._count("non_finite", "the encoder gave a non-finite latent (NaN/inf input or weights)")
            return
        t_inv = time.monotonic()
        res = inverse_estimate(
            z_ref,
            z_cur,
            ambiguity_margin=self.estimator.ambiguity_margin,
            temperature=self.estimator.temperature,
            observable_min=self.estimator.cfg.observable_min,
            **readout,
        )
        if res.unobservable is not None and res.unobservable[0]:
            self.stats.count("unobservable")  # confidence 0: the view shows no turn (a body of revolution)
        t_pub = time.monotonic()
        peak, amb, confidence = float(res.peak[0]), bool(res.ambiguous[0]), float(res.confidence[0])
        if not all(math.isfinite(v) for v in (peak, confidence, float(res.yaw[0]))):
            self._count("non_finite", "eq. 7 gave a non-finite score (a constant latent?)")
            return
        if mode == "pair" and self.p["peer_check"] and self.p["crop"] in ("mask", "depth"):
            # the classical peers on the same crops (and the height maps): a turn they do not share is
            # the kind that is wrong (docs/experiments.md, "The peer check")
            views = [(ref_img, cur_img)] + ([heights] if heights is not None else [])
            factor, angles = peer_agreement(float(res.yaw[0]), views)
            confidence *= factor  # folded: the same whichever half turn
            if peers_say_half_turn(float(res.yaw[0]), angles):  # colour and height both see it turned back
                res.yaw[0] = wrap_pi(res.yaw[0] + math.pi)
                self.stats.count("peer_half_turns")
        with self.lock:
            p = dict(self.p)
        out = self.out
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
        with self.lock:
            position = self.positions.pop(_stamp_ns(header), None)
        out.orientation(header, p["axis"], yaw, grasp, position)
        if out.wants_debug():
            self._publish_debug(header, mode, ref_img, cur_img, float(res.yaw[0]), confidence, amb, yaw)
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

    def _process_scan(self, header, img, t_rx) -> None:
        """Library mode with a scan library: the view looked up among the object's scanned views
        (:class:`~.library.ScanMatcher`); the angle published is the turntable's from the object's
        pose 0; without ``object_id`` the recognised object goes out on ``object`` as well."""
        from .library import BLACK_THRESHOLD, dark_background_mask

        with self.lock:
            p = dict(self.p)
        t0 = time.monotonic()
        # crop mask/depth hand over the object on an erased background (exactly 0): every other pixel is it
        mask = dark_background_mask(img, 0 if p["crop"] in ("mask", "depth") else BLACK_THRESHOLD)
        try:
            hit = self.matcher.match(img, mask, p["object_id"] or None)
        except CirclatError as e:  # no object in the view
            return self._crop_error(f"library mode: {e}")
        self.stats.note_identity(hit.object, hit.score, hit.margin)
        out = self.out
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

    def _publish_debug(self, header, mode, ref_img, cur_img, yaw_image, confidence, amb, yaw) -> None:
        from .debug_image import annotate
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
        if self.out is not None:
            self.out.debug(header, img)

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict:
        """The key/values /diagnostics publishes (:meth:`NodeStats.snapshot`)."""
        return {**self.stats.snapshot(self.pairer), **self.policy.summary()}

    def status(self, c: dict) -> tuple[str, str]:
        needs = ("current",) if self.p["mode"] != "pair" else ("reference", "current")
        return self.stats.status(c, needs, self.p["slop"])

    def _publish_diagnostics(self):
        if self.lifecycle != "active":  # nothing is processed: the state (and a failed transition) alone
            level = "ERROR" if self._failure else "OK"
            message = self.lifecycle + (f"; {self._failure}" if self._failure else ": not processing images")
            self._send_status(level, message, {"lifecycle_state": self.lifecycle})
            return
        c = {"lifecycle_state": "active", **self.diagnostics()}
        level, message = self.status(c)
        twins = self._same_name_count()
        if twins > 1 and level == "OK":
            level, message = (
                "WARN",
                (
                    f"{twins} nodes are named {self.get_fully_qualified_name()}: parameter calls, services and "
                    "lifecycle transitions reach either one; give each its own namespace or __node name"
                ),
            )
        self._send_status(level, message, c)

    def _send_status(self, level: str, message: str, c: dict) -> None:
        # diagnostic_updater's convention: the device the status is about, here the camera's frame
        stats = getattr(self, "stats", None)
        hardware = (stats.frame_id if stats is not None else "") or self.get_fully_qualified_name()
        st = DiagnosticStatus(name=f"{self.get_fully_qualified_name()}: rotation estimator", hardware_id=hardware)
        st.level = {
            "OK": DiagnosticStatus.OK,
            "WARN": DiagnosticStatus.WARN,
            "ERROR": DiagnosticStatus.ERROR,
            "STALE": DiagnosticStatus.STALE,
        }[level]
        st.message = message
        st.values = [KeyValue(key="model_path", value=self.p["model_path"])] + [
            KeyValue(key=k, value=str(v)) for k, v in c.items()
        ]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def _same_name_count(self) -> int:
        """How many nodes in the graph (this one included) have this node's fully qualified name."""
        fq = self.get_fully_qualified_name()
        try:
            graph = self.get_node_names_and_namespaces()
        except Exception:  # shutting down
            return 1
        return sum(1 for name, ns in graph if (ns.rstrip("/") + "/" + name) == fq)

    def destroy_node(self) -> None:
        self._stop_worker()  # before the context goes: no publish on a dead context
        return super().destroy_node()


if __name__ == "__main__":
    from .node_main import entry

    sys.exit(entry())  # imports done: entry() installs the SIGINT handler of the program
