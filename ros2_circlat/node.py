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

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CompressedImage, Image, RegionOfInterest
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger

from .angles import fold_half_pi, wrap_pi
from .errors import CirclatError
from .imgcodec import ImageDecodeError, decode_compressed, decode_image
from .imaging import crop_mask, crop_roi
from .node_params import PARAMS, RUNTIME, Param, help_text
from .pairing import StampPairer
from .resources import default_model_path, shipped_file  # noqa: F401  (shipped_file re-exported for callers)



def _axis_quaternion(axis: str, angle: float):
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    return {"x": (s, 0.0, 0.0, c), "y": (0.0, s, 0.0, c), "z": (0.0, 0.0, s, c)}[axis]


def _stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


class CirclatNode(Node):
    def __init__(self, **kwargs):
        super().__init__("circlat_node", **kwargs)
        for prm in PARAMS:
            self._declare(prm)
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
        from .checkpoint import Estimator

        if p["threads"] > 0:
            torch.set_num_threads(p["threads"])
        device = p["device"]
        if device.startswith("cuda") and not torch.cuda.is_available():
            self.get_logger().warning("CUDA is not available; running the model on the CPU.")
            device = "cpu"
        self.estimator = Estimator(p["model_path"], device, p["ambiguity_margin"])
        self.get_logger().info(f"loaded {p['model_path']} (R={self.estimator.R}, {self.estimator.cfg.image_size} px, "
                               f"{self.estimator.cfg.preset}) on {device}; mode {p['mode']}")
        self.library = None
        if p["mode"] == "library":
            from .library import load_library

            if not p["library_path"]:
                raise CirclatError("mode library needs the parameter library_path (build one with `circlat library build`).")
            self.library = load_library(p["library_path"], self.estimator.R)

        self.pairer = StampPairer(p["slop"], p["queue_size"])
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        self.latest = None  # newest pair waiting for the model
        self.reference = None  # reference mode: (stamp, latent)
        self.capture_next = False
        self._reference_pending = None
        self.counters = {"pairs_processed": 0, "pairs_dropped": 0, "decode_errors": 0, "low_confidence": 0,
                         "errors_encoding": 0, "errors_size": 0, "errors_truncated": 0, "estimator_errors": 0,
                         "crop_missing": 0, "crop_errors": 0}
        self.rois = {"reference": None, "current": None}  # crop roi: the latest (x, y, w, h) per side
        # crop mask: each side pairs its image with its mask by stamp before the two sides pair
        self.mask_pairers = {side: StampPairer(p["slop"], p["queue_size"]) for side in ("reference", "current")}
        self.arrivals = {"reference": deque(maxlen=200), "current": deque(maxlen=200)}
        self.latency_ms = deque(maxlen=500)

        if p["reliable"]:
            qos = QoSProfile(depth=p["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        else:
            qos = QoSProfile(depth=p["qos_depth"], reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability, history=qos_profile_sensor_data.history)
        msg_type = Image if p["transport"] == "raw" else CompressedImage
        suffix = "" if p["transport"] == "raw" else "/compressed"
        overrides = QoSOverridingOptions.with_default_policies()
        self.sub_cur = self.create_subscription(msg_type, p["current_topic"] + suffix, lambda m: self._on_image("current", m),
                                                qos, qos_overriding_options=overrides)
        if p["mode"] != "library":
            self.sub_ref = self.create_subscription(msg_type, p["reference_topic"] + suffix,
                                                    lambda m: self._on_image("reference", m), qos,
                                                    qos_overriding_options=overrides)
        sides = {"current": p["current_topic"]} if p["mode"] == "library" else \
            {"reference": p["reference_topic"], "current": p["current_topic"]}
        self.crop_subs = []
        for side, topic in sides.items():
            if p["crop"] == "roi":
                self.crop_subs.append(self.create_subscription(
                    RegionOfInterest, topic + "/roi", lambda m, s=side: self._on_roi(s, m), qos))
            elif p["crop"] == "mask":
                self.crop_subs.append(self.create_subscription(
                    Image, topic + "/mask", lambda m, s=side: self._on_mask(s, m), qos,
                    qos_overriding_options=overrides))
        out_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_rot = self.create_publisher(QuaternionStamped, "/circlat/rotation", out_qos)
        self.pub_grasp_q = self.create_publisher(QuaternionStamped, "/circlat/grasp", out_qos)
        self.pub_yaw = self.create_publisher(Float64, "/circlat/yaw", out_qos)
        self.pub_grasp = self.create_publisher(Float64, "/circlat/grasp_angle", out_qos)
        self.pub_conf = self.create_publisher(Vector3Stamped, "/circlat/confidence", out_qos)
        self.pub_amb = self.create_publisher(Bool, "/circlat/ambiguous", out_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.srv = self.create_service(Trigger, "~/capture_reference", self._on_capture)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.diag_timer = self.create_timer(p["diagnostics_period"], self._publish_diagnostics)
        self.running = True
        self.worker = threading.Thread(target=self._work, name="circlat-inference", daemon=True)
        self.worker.start()

    # ------------------------------------------------------------------ parameters
    def _declare(self, prm: Param):
        """Declare one row of :data:`node_params.PARAMS` with its description and range."""
        self._names = getattr(self, "_names", [])
        self._names.append(prm.name)
        # start-up-only parameters are refused in the set-parameters callback with a reason
        desc = ParameterDescriptor(description=prm.description + (f" ({prm.allowed()})" if prm.allowed() else ""))
        if prm.range and isinstance(prm.default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(prm.range[0]), to_value=float(prm.range[1]),
                                                            step=0.0)]
        elif prm.range and isinstance(prm.default, int) and not isinstance(prm.default, bool):
            step = 2 if prm.name == "axis_sign" else 1
            desc.integer_range = [IntegerRange(from_value=int(prm.range[0]), to_value=int(prm.range[1]), step=step)]
        self.declare_parameter(prm.name, prm.default, desc)

    def _on_set_parameters(self, params):
        for prm in params:
            if prm.name.startswith("qos_overrides."):
                continue
            if prm.name not in RUNTIME:
                return SetParametersResult(successful=False, reason=f"{prm.name} is read at start-up only; restart the node to change it.")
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
                    if prm.name == "slop":
                        self.pairer.set_slop(prm.value)
                        for mp in self.mask_pairers.values():
                            mp.set_slop(prm.value)
                    if prm.name == "ambiguity_margin":
                        self.estimator.ambiguity_margin = prm.value
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs
    def _on_image(self, side: str, msg):
        t_rx = time.monotonic()
        self.arrivals[side].append(t_rx)
        try:
            img = decode_image(msg) if isinstance(msg, Image) else decode_compressed(msg)
        except ImageDecodeError as e:
            with self.lock:
                self.counters["decode_errors"] += 1
                self.counters[f"errors_{e.kind}"] += 1
            self.get_logger().warning(f"dropping a malformed {side} image: {e}", throttle_duration_sec=5.0)
            return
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
            mask = decode_image(msg)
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
        with self.lock:
            self.counters["crop_errors"] += 1
        self.get_logger().warning(what, throttle_duration_sec=5.0)

    def _offer(self, side: str, header, img, t_rx):
        """One decoded (and cropped) image into pairing; the newest complete job waits for the worker."""
        stamp = _stamp_ns(header)
        with self.lock:
            mode = self.p["mode"]
            if mode == "pair":
                pair = self.pairer.add(side, stamp, (header, img))
                if pair is None:
                    return
                (_, ref_img), (cur_header, cur_img) = pair[1], pair[2]
                # outputs carry the current image's header, whichever image completed the pair
                job = ("pair", cur_header, ref_img, cur_img, t_rx)
            elif side == "reference":
                self._reference_pending = img  # encoded by the worker before its next estimate
                return
            else:
                if self.capture_next:
                    self.capture_next = False
                    self._reference_pending = img
                    return
                job = (mode, header, None, img, t_rx)
            if self.latest is not None:
                self.counters["pairs_dropped"] += 1
            self.latest = job
            self.cond.notify()

    def _on_capture(self, request, response):
        if self.p["mode"] != "reference":
            response.success, response.message = False, f"capture_reference only works in mode reference (mode is {self.p['mode']})."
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
                with self.lock:
                    self.counters["estimator_errors"] += 1
                self.get_logger().error(f"estimation failed: {type(e).__name__}: {e}", throttle_duration_sec=5.0)

    def _process(self, job, pending_reference):
        mode, header, ref_img, cur_img, t_rx = job
        from .inverse import inverse_estimate

        if mode == "pair":
            z = self.estimator.encode([ref_img, cur_img])
            z_ref, z_cur = z[:1], z[1:]
        elif mode == "reference":
            if pending_reference is not None:
                self.reference = self.estimator.encode([pending_reference])
            if self.reference is None:
                return
            z_ref, z_cur = self.reference, self.estimator.encode([cur_img])
        else:
            oid = self.p["object_id"]
            if not oid:
                self.get_logger().warning("library mode: set the parameter object_id", throttle_duration_sec=5.0)
                return
            z_ref = self.library["latents"][self.library["names"].index(oid)][None]
            z_cur = self.estimator.encode([cur_img])
        res = inverse_estimate(z_ref, z_cur, ambiguity_margin=self.estimator.ambiguity_margin,
                               temperature=self.estimator.temperature)
        peak, amb, confidence = float(res.peak[0]), bool(res.ambiguous[0]), float(res.confidence[0])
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
        yaw = float(wrap_pi(p["axis_sign"] * float(res.yaw[0]) + p["angle_offset"]))
        grasp = float(fold_half_pi(yaw))
        for pub, ang in ((self.pub_rot, yaw), (self.pub_grasp_q, grasp)):
            q = QuaternionStamped()
            q.header = header
            q.quaternion.x, q.quaternion.y, q.quaternion.z, q.quaternion.w = _axis_quaternion(p["axis"], ang)
            pub.publish(q)
        self.pub_yaw.publish(Float64(data=yaw))
        self.pub_grasp.publish(Float64(data=grasp))
        with self.lock:
            self.counters["pairs_processed"] += 1
            self.latency_ms.append((time.monotonic() - t_rx) * 1e3)

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict:
        with self.lock:
            c = dict(self.counters)
            c["unpaired_dropped"] = self.pairer.unpaired_dropped
            c["late_dropped"] = self.pairer.late_dropped
            lat = np.array(self.latency_ms) if self.latency_ms else None
        now = time.monotonic()
        for side, q in self.arrivals.items():
            recent = [t for t in q if now - t < 5.0]
            c[f"{side}_rate_hz"] = round(len(recent) / 5.0, 3) if recent else 0.0
        c["latency_p50_ms"] = round(float(np.percentile(lat, 50)), 3) if lat is not None else float("nan")
        c["latency_p95_ms"] = round(float(np.percentile(lat, 95)), 3) if lat is not None else float("nan")
        return c

    def _publish_diagnostics(self):
        c = self.diagnostics()
        st = DiagnosticStatus(name="circlat_node: rotation estimator", hardware_id=self.p["model_path"])
        bad = c["decode_errors"] or c["estimator_errors"]
        st.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        st.message = "malformed input seen" if bad else "ok"
        st.values = [KeyValue(key=k, value=str(v)) for k, v in c.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def destroy_node(self):
        with self.cond:
            self.running = False
            self.cond.notify_all()
        if self.worker.is_alive():
            self.worker.join(timeout=5.0)
        return super().destroy_node()


def main(args=None):
    argv = list(sys.argv if args is None else args)
    user = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user or "--help" in user:
        sys.stdout.write(help_text())
        return 0
    if user:
        print(f"circlat_node: error: unknown arguments {' '.join(user)!r}; node options go after --ros-args "
              f"(e.g. --ros-args -p mode:=reference); see circlat_node --help.", file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    node = None
    try:
        node = CirclatNode()
        rclpy.spin(node)
    except CirclatError as e:
        print(f"circlat_node: error: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
