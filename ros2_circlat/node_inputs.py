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


"""The node's inputs: decode, crop and pair (no model here).

:class:`Inputs` takes each message a subscription hands over (images, their ROI, mask or depth image,
the current camera's CameraInfo), decodes it, crops it as ``crop`` says, pairs the two sides by stamp
and hands the newest complete job to ``submit`` (the node's worker queue). What goes wrong with one
message is counted in :class:`~.node_stats.NodeStats` and logged (throttled), never raised.
:func:`subscribe` creates the subscriptions that feed it.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, RegionOfInterest

from .classical import PeerView
from .depth import DepthError, depth_metres, object_from_depth, object_position
from .errors import CirclatError
from .grabcut import find_object
from .imaging import crop_mask, crop_roi, crop_silhouette, level_range
from .imgcodec import ImageDecodeError, decode_compressed, decode_image
from .node_stats import NodeStats
from .pairing import StampPairer

SIDES = ("reference", "current")


def stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def camera_info_topic(p: dict) -> str:
    """The current camera's CameraInfo topic: the parameter, or beside the current image topic
    (``current/image_raw`` -> ``current/camera_info``, as camera drivers publish them)."""
    if p["camera_info_topic"]:
        return p["camera_info_topic"]
    head, _, _ = p["current_topic"].rpartition("/")
    return f"{head}/camera_info" if head else "camera_info"


def item_bytes(item) -> int:
    """Bytes held by a pairing-queue item: a (header, image, ...) tuple, a (mask, height map) tuple
    (crop depth) or a mask image: every array in it counts."""
    parts = item if isinstance(item, tuple) else (item,)
    return int(sum(getattr(p, "nbytes", 0) for p in parts))


class Inputs:
    """Pairing state of one configured node. ``p`` is the node's parameter dict (runtime changes show
    through it); ``submit(job)`` queues a job for the worker; ``lock`` guards the pairing state
    against the worker (:meth:`take_reference`, :meth:`pop_position`)."""

    def __init__(
        self,
        p: dict,
        stats: NodeStats,
        lock: threading.Lock,
        logger,
        submit: Callable[[tuple], None],
        head: Callable[[np.ndarray], np.ndarray] | None = None,
    ):
        self.p, self.stats, self.lock, self.log, self.submit = p, stats, lock, logger, submit
        self.head = head  # crop grabcut without an ROI: grabcut_seed's mask head seeds GrabCut (None: the centre)
        max_bytes = p["max_queue_mb"] * 2**20
        self.pairer = StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, item_bytes)
        # crop mask/depth: each side pairs its image with its mask by stamp before the two sides pair
        self.mask_pairers = {
            side: StampPairer(p["slop"], p["queue_size"], p["jump_tolerance"], max_bytes, item_bytes) for side in SIDES
        }
        self.rois: dict[str, tuple[int, int, int, int] | None] = dict.fromkeys(SIDES)  # crop roi: the latest
        self.intrinsics: tuple[float, float, float, float] | None = None  # crop depth: the current camera's
        self.positions: dict[int, tuple[float, float, float]] = {}  # current image stamp -> object's place
        self.capture_next = False  # reference mode: the next current image becomes the reference
        self.reference_pending = None  # reference mode: a new reference image, for the worker to encode

    def set_slop(self, slop: float) -> None:
        for pairer in (self.pairer, *self.mask_pairers.values()):
            pairer.set_slop(slop)

    def take_reference(self) -> np.ndarray | None:
        """The reference image that arrived since the last call (None if none); the worker's."""
        with self.lock:
            pending, self.reference_pending = self.reference_pending, None
        return pending

    def pop_position(self, header) -> tuple[float, float, float] | None:
        """The object's place in the current image of this stamp (crop depth with CameraInfo)."""
        with self.lock:
            return self.positions.pop(stamp_ns(header), None)

    def count(self, counter: str, problem: str | None = None, *also: str) -> None:
        self.stats.count(counter, problem, *also)

    def on_image(self, side: str, msg) -> None:
        t_rx = time.monotonic()
        self.stats.arrived(side, t_rx)
        self.stats.frame_id = str(msg.header.frame_id)  # the camera, for /diagnostics' hardware_id
        try:
            max_px = self.p["max_pixels"]
            img = decode_image(msg, max_px) if isinstance(msg, Image) else decode_compressed(msg, max_px)
        except ImageDecodeError as e:
            self.count("decode_errors", f"{side}: {e}", f"errors_{e.kind}")
            self.log.warning(f"dropping a malformed {side} image: {e}", throttle_duration_sec=5.0)
            return
        self.stats.stage("decode", (time.monotonic() - t_rx) * 1e3)
        crop = self.p["crop"]
        if crop in ("mask", "depth"):
            with self.lock:
                got = self.mask_pairers[side].add("reference", stamp_ns(msg.header), (msg.header, img))
            if got is not None:
                self.offer_masked(side, got[1], got[2], t_rx)
            return
        if crop == "roi":
            roi = self.rois[side]
            if roi is None:
                self.stats.count("crop_missing")  # no ROI yet on this side: the whole frame is used
            else:
                try:
                    img = crop_roi(img, *roi, scale=self.p["crop_scale"])
                except CirclatError as e:
                    return self.crop_error(f"dropping a {side} image: {e}")
        if crop == "grabcut":
            return self.offer_grabcut(side, msg.header, img, t_rx)
        self.offer(side, msg.header, img, t_rx)

    def offer_grabcut(self, side: str, header, img, t_rx) -> None:
        """crop grabcut: the object by GrabCut in the side's latest ROI, or without one seeded by the
        mask head of ``grabcut_seed`` (or in the frame's centre, without a head), then as a mask; its
        silhouette and share of the frame travel with it for the peer check (:mod:`.grabcut`)."""
        t0 = time.monotonic()
        try:
            mask = find_object(img, self.rois[side], self.head)
            aux = PeerView(crop_silhouette(mask, self.p["crop_scale"]), float((mask > 0).mean()))
            img = crop_mask(img, mask, self.p["crop_scale"])
        except CirclatError as e:
            self.count("crop_errors", f"dropping a {side} image: {e}", "errors_grabcut")
            self.log.warning(f"dropping a {side} image: {e}", throttle_duration_sec=5.0)
            return
        self.stats.stage("crop", (time.monotonic() - t0) * 1e3)
        self.offer(side, header, img, t_rx, aux)

    def on_roi(self, side: str, msg) -> None:
        self.rois[side] = (int(msg.x_offset), int(msg.y_offset), int(msg.width), int(msg.height))

    def on_mask(self, side: str, msg) -> None:
        t_rx = time.monotonic()
        try:
            mask = decode_image(msg, self.p["max_pixels"])
        except ImageDecodeError as e:
            return self.crop_error(f"dropping a malformed {side} mask: {e}")
        with self.lock:
            got = self.mask_pairers[side].add("current", stamp_ns(msg.header), mask)
        if got is not None:
            self.offer_masked(side, got[1], got[2], t_rx)

    def on_depth(self, side: str, msg) -> None:
        """crop depth: the object's mask from the aligned depth image, then as a mask (:mod:`.depth`)."""
        t_rx = time.monotonic()
        try:
            depth = depth_metres(msg)
            mask, height = object_from_depth(depth, self.p["depth_min_height"])
        except DepthError as e:
            self.count("crop_errors", f"dropping a {side} depth image: {e}", "errors_depth")
            self.log.warning(f"dropping a {side} depth image: {e}", throttle_duration_sec=5.0)
            return
        k = self.intrinsics if side == "current" else None  # the pose's place: the current view's object
        position = object_position(depth, mask, k) if k is not None and depth.shape == mask.shape else None
        with self.lock:
            got = self.mask_pairers[side].add("current", stamp_ns(msg.header), (mask, height, position))
        if got is not None:
            self.offer_masked(side, got[1], got[2], t_rx)

    def on_camera_info(self, msg) -> None:
        """The current camera's intrinsics (fx, fy, cx, cy) for the pose's position (crop depth)."""
        k = (float(msg.k[0]), float(msg.k[4]), float(msg.k[2]), float(msg.k[5]))
        if all(math.isfinite(v) for v in k) and k[0] > 0 and k[1] > 0:
            self.intrinsics = k
        else:
            self.count("crop_errors", f"camera_info with unusable intrinsics K={list(msg.k)}", "errors_camera_info")

    def offer_masked(self, side: str, header_img, mask, t_rx) -> None:
        """An image and its mask (crop mask) or its (mask, height map) (crop depth) -> the crop, into pairing;
        the height map's crop (depth) or the silhouette's (mask) travels with it for the peer check."""
        header, img = header_img
        mask, height, position = mask if isinstance(mask, tuple) else (mask, None, None)
        if position is not None:
            with self.lock:
                self.positions[stamp_ns(header)] = position
                while len(self.positions) > 64:  # positions of pairs that never formed
                    self.positions.pop(next(iter(self.positions)))
        try:
            img = crop_mask(img, mask, self.p["crop_scale"])
            if height is not None:
                second = crop_mask(height, mask, self.p["crop_scale"])
            else:
                second = crop_silhouette(mask, self.p["crop_scale"])
        except CirclatError as e:
            return self.crop_error(f"dropping a {side} image: {e}")
        self.offer(side, header, img, t_rx, PeerView(second))

    def crop_error(self, what: str) -> None:
        self.count("crop_errors", what)
        self.log.warning(what, throttle_duration_sec=5.0)

    def offer(self, side: str, header, img, t_rx, aux=None) -> None:
        """One decoded (and cropped) image into pairing; the newest complete job goes to ``submit``:
        (mode, header, reference image, current image, (t_rx, t_queued), the two sides' ``aux`` or
        None). ``aux``: what the peer check needs of this view beside its crop
        (:class:`~.classical.PeerView`: its height map's or its silhouette's crop, with grabcut its
        mask's share of the frame)."""
        spread = level_range(img)
        if spread < self.p["min_level_range"]:
            self.count("blank_views", f"{side}: levels span {spread} < min_level_range")
            self.log.warning(
                f"dropping a blank {side} view (levels span {spread} of 255, under min_level_range "
                f"{self.p['min_level_range']}): nothing to estimate",
                throttle_duration_sec=5.0,
            )
            return
        with self.lock:
            mode = self.p["mode"]
            if mode == "pair":
                pair = self.pairer.add(side, stamp_ns(header), (header, img, t_rx, aux))
                if pair is None:
                    return
                (_, ref_img, t_ref, ref_h), (cur_header, cur_img, t_cur, cur_h) = pair[1], pair[2]
                self.stats.stage("pairing", abs(t_cur - t_ref) * 1e3)  # first image's wait for its partner
                # outputs carry the current image's header, whichever image completed the pair
                both = (ref_h, cur_h) if ref_h is not None and cur_h is not None else None
                job = ("pair", cur_header, ref_img, cur_img, (t_rx, time.monotonic()), both)
            elif side == "reference":  # encoded by the worker before its next estimate
                self.reference_pending = img
                return
            elif self.capture_next:  # ~/capture_reference: this current image becomes the reference
                self.capture_next = False
                self.reference_pending = img
                return
            else:
                job = (mode, header, None, img, (t_rx, time.monotonic()), None)
            self.stats.t_last_pair = t_rx
            self.submit(job)


def input_qos(p: dict) -> QoSProfile:
    """The image subscriptions' QoS: sensor data (best effort, the latest few) or ``reliable``."""
    if p["reliable"]:
        return QoSProfile(depth=p["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
    return QoSProfile(
        depth=p["qos_depth"],
        reliability=qos_profile_sensor_data.reliability,
        durability=qos_profile_sensor_data.durability,
        history=qos_profile_sensor_data.history,
    )


def subscribe(node, p: dict, inputs: Inputs, guarded: Callable) -> list:
    """The subscriptions of an active node, each callback wrapped by ``guarded`` (nothing escapes):
    the images (raw or ``/compressed``), and per side its ``/roi``, ``/mask`` or ``/depth`` as
    ``crop`` says; with crop depth the current camera's CameraInfo."""
    qos = input_qos(p)
    transport = p["image_transport"] or p["transport"]
    msg_type = Image if transport == "raw" else CompressedImage
    suffix = "" if transport == "raw" else "/compressed"
    overrides = QoSOverridingOptions.with_default_policies()
    sides = {"current": p["current_topic"]}
    if p["mode"] != "library":
        sides["reference"] = p["reference_topic"]
    subs = []
    for side, topic in sides.items():
        on_image = guarded(lambda m, s=side: inputs.on_image(s, m))
        subs.append(node.create_subscription(msg_type, topic + suffix, on_image, qos, qos_overriding_options=overrides))
    for side, topic in sides.items():
        if p["crop"] in ("roi", "grabcut"):  # grabcut: its box, where one is published
            on_roi = guarded(lambda m, s=side: inputs.on_roi(s, m))
            subs.append(node.create_subscription(RegionOfInterest, topic + "/roi", on_roi, qos))
        elif p["crop"] in ("mask", "depth"):
            on = inputs.on_mask if p["crop"] == "mask" else inputs.on_depth
            on_crop = guarded(lambda m, s=side, on=on: on(s, m))
            subs.append(
                node.create_subscription(Image, topic + "/" + p["crop"], on_crop, qos, qos_overriding_options=overrides)
            )
    if p["crop"] == "depth":  # the pose's position: the current camera's intrinsics
        subs.append(node.create_subscription(CameraInfo, camera_info_topic(p), guarded(inputs.on_camera_info), qos))
    return subs
