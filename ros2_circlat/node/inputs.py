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
message is counted in :class:`~.stats.NodeStats` and logged (throttled), never raised.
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

from ..depth import DepthError, depth_metres
from ..imgcodec import ImageDecodeError, decode_compressed, decode_image
from ..pipeline import BlankView, CropError, Segment, View, check_level, cut, segment_depth, segment_grabcut
from .pairing import StampPairer
from .stats import NodeStats

SIDES = ("reference", "current")
AUTO_KINDS = ("depth", "mask", "roi")  # crop auto: the inputs it takes, the first arriving one wins
AUTO_STALE_IMAGES = 3  # crop auto: an input is arriving while it came within this many images of its side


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
    """Bytes held by a pairing-queue item: a (header, view, t) tuple, a (header, image) tuple or a
    :class:`~.pipeline.Segment` (crop mask, depth): every array in it counts."""
    if isinstance(item, tuple):
        return sum(item_bytes(p) for p in item)
    if isinstance(item, (View, Segment)):
        parts = (
            [item.image, item.aux.second if item.aux else None] if isinstance(item, View) else [item.mask, item.height]
        )
        return sum(item_bytes(p) for p in parts)
    return int(getattr(item, "nbytes", 0))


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
        self.capture_next = False  # reference mode: the next current image becomes the reference
        # crop auto: per side, images since the last depth image, mask and ROI (the crop in effect:
        # the first of depth, mask, roi arriving on every side that needs it, else none)
        self.auto = p["crop"] == "auto"
        self.active = "none" if self.auto else p["crop"]
        self.since = {side: dict.fromkeys(AUTO_KINDS, math.inf) for side in SIDES}
        # before a side's first mask, depth image or ROI: a matched publisher of it counts as arriving for
        # that side's first AUTO_STALE_IMAGES images (an RGB-D camera's first pair is cut by depth too)
        self.images_seen = dict.fromkeys(SIDES, 0)
        self.received: dict[str, set] = {side: set() for side in SIDES}
        self.side_subs: dict[tuple[str, str], object] = {}  # (side, kind) -> its subscription (subscribe)
        stats.crop_in_effect = self.active
        self.reference_pending: View | None = None  # reference mode: a new reference image, for the worker to encode

    def set_slop(self, slop: float) -> None:
        for pairer in (self.pairer, *self.mask_pairers.values()):
            pairer.set_slop(slop)

    def take_reference(self) -> View | None:
        """The reference image that arrived since the last call (None if none); the worker's."""
        with self.lock:
            pending, self.reference_pending = self.reference_pending, None
        return pending

    def _auto_sides(self) -> tuple[str, ...]:
        return SIDES if self.p["mode"] == "pair" else ("current",)

    def _retune(self) -> list:
        """crop auto: the crop in effect from what arrives (depth, then mask, then roi, else none),
        logged once at a change. Called with the lock held; returns the images that waited for a mask
        or depth image that no longer comes, (side, header, image) oldest first, for the caller to cut
        with the new crop once the lock is released (a pair cut two ways is dropped in :meth:`offer`)."""
        sides = self._auto_sides()
        new = next((k for k in AUTO_KINDS if all(self._arriving(s, k) for s in sides)), "none")
        if new == self.active:
            return []
        old, self.active = self.active, new
        self.stats.crop_in_effect = new
        self.stats.count("crop_switches")
        why = f"a {new} input arrives on {' and '.join(sides)}" if new != "none" else "no depth, mask or ROI arrives"
        self.log.info(f"crop auto: {old} -> {new} ({why})")
        waiting = []
        if new not in ("mask", "depth"):
            for side in SIDES:
                waiting += [(side, *item) for item in self.mask_pairers[side].take("reference")]
                self.mask_pairers[side].take("current")
        return waiting

    def _arriving(self, side: str, kind: str) -> bool:
        """crop auto: whether ``kind`` arrives on ``side``: it came within the last AUTO_STALE_IMAGES
        images, or, before any came, a publisher of it is matched and the side's first images wait."""
        if self.since[side][kind] <= AUTO_STALE_IMAGES:
            return True
        if kind in self.received[side] or self.images_seen[side] > AUTO_STALE_IMAGES:
            return False
        sub = self.side_subs.get((side, kind))
        return sub is not None and sub.get_publisher_count() > 0  # type: ignore[attr-defined]

    def _feeds(self, side: str, kind: str) -> bool:
        """Whether a side input of ``kind`` (mask, depth) on ``side`` goes to its image: with crop auto
        it also counts as arriving, and depth wins over a mask arriving too."""
        if not self.auto:
            return self.active == kind
        with self.lock:
            self.since[side][kind] = 0
            self.received[side].add(kind)
            waiting = self._retune()
            feeds = kind == "depth" or not self._arriving(side, "depth")
        self._recut(waiting)
        return feeds

    def _recut(self, waiting: list) -> None:
        for side, header, img in waiting:
            view = cut(img, self.active, roi=self.rois[side], scale=self.p["crop_scale"])
            self.offer(side, header, view, time.monotonic())

    def count(self, counter: str, problem: str | None = None, *also: str) -> None:
        self.stats.count(counter, problem, *also)

    def on_image(self, side: str, msg) -> None:
        t_rx = time.monotonic()
        self.stats.arrived(side, t_rx)
        if msg.header.frame_id:  # the camera, for /diagnostics' hardware_id (an empty frame_id names none)
            self.stats.frame_id = str(msg.header.frame_id)
        try:
            max_px = self.p["max_pixels"]
            img = decode_image(msg, max_px) if isinstance(msg, Image) else decode_compressed(msg, max_px)
        except ImageDecodeError as e:
            self.count("decode_errors", f"{side}: {e}", f"errors_{e.kind}")
            self.log.warning(f"dropping a malformed {side} image: {e}", throttle_duration_sec=5.0)
            return
        self.stats.stage("decode", (time.monotonic() - t_rx) * 1e3)
        if self.auto:
            with self.lock:
                self.images_seen[side] += 1
                for k in AUTO_KINDS:
                    self.since[side][k] += 1
                waiting = self._retune()
            self._recut(waiting)
        crop = self.active
        if crop in ("mask", "depth"):
            with self.lock:
                got = self.mask_pairers[side].add("reference", stamp_ns(msg.header), (msg.header, img))
            if got is not None:
                self.offer_masked(side, got[1], got[2], t_rx)
            return
        try:
            if crop == "grabcut":
                t0 = time.monotonic()
                view = cut(img, crop, segment_grabcut(img, self.rois[side], self.head), scale=self.p["crop_scale"])
                self.stats.stage("crop", (time.monotonic() - t0) * 1e3)
            else:
                if crop == "roi" and self.rois[side] is None:
                    self.stats.count("crop_missing")  # no ROI yet on this side: the whole frame is used
                view = cut(img, crop, roi=self.rois[side], scale=self.p["crop_scale"])
        except CropError as e:
            return self.crop_error(f"dropping a {side} image: {e}", e.counter)
        self.offer(side, msg.header, view, t_rx)

    def on_roi(self, side: str, msg) -> None:
        self.rois[side] = (int(msg.x_offset), int(msg.y_offset), int(msg.width), int(msg.height))
        if self.auto:
            with self.lock:
                self.since[side]["roi"] = 0
                self.received[side].add("roi")
                waiting = self._retune()
            self._recut(waiting)

    def on_mask(self, side: str, msg) -> None:
        t_rx = time.monotonic()
        if not self._feeds(side, "mask"):  # crop auto with depth arriving too: depth wins
            return
        try:
            mask = decode_image(msg, self.p["max_pixels"])
        except ImageDecodeError as e:
            return self.crop_error(f"dropping a malformed {side} mask: {e}")
        with self.lock:
            got = self.mask_pairers[side].add("current", stamp_ns(msg.header), Segment(mask))
        if got is not None:
            self.offer_masked(side, got[1], got[2], t_rx)

    def on_depth(self, side: str, msg) -> None:
        """crop depth: the object's mask from the aligned depth image (:func:`~.pipeline.segment_depth`),
        with the current camera's intrinsics its place too."""
        t_rx = time.monotonic()
        if not self._feeds(side, "depth"):
            return
        k = self.intrinsics if side == "current" else None  # the pose's place: the current view's object
        try:
            seg = segment_depth(depth_metres(msg), self.p["depth_min_height"], k)
        except (DepthError, CropError) as e:
            return self.crop_error(f"dropping a {side} depth image: {e}", "errors_depth")
        with self.lock:
            got = self.mask_pairers[side].add("current", stamp_ns(msg.header), seg)
        if got is not None:
            self.offer_masked(side, got[1], got[2], t_rx)

    def on_camera_info(self, msg) -> None:
        """The current camera's intrinsics (fx, fy, cx, cy) for the pose's position (crop depth)."""
        k = (float(msg.k[0]), float(msg.k[4]), float(msg.k[2]), float(msg.k[5]))
        if all(math.isfinite(v) for v in k) and k[0] > 0 and k[1] > 0:
            self.intrinsics = k
        else:
            self.count("crop_errors", f"camera_info with unusable intrinsics K={list(msg.k)}", "errors_camera_info")

    def offer_masked(self, side: str, header_img, seg: Segment, t_rx) -> None:
        """An image and what its mask or depth image gave (crop mask, depth) -> the crop, into pairing."""
        header, img = header_img
        try:
            crop = self.active if self.active in ("mask", "depth") else ("depth" if seg.height is not None else "mask")
            view = cut(img, crop, seg, scale=self.p["crop_scale"])
        except CropError as e:
            return self.crop_error(f"dropping a {side} image: {e}")
        self.offer(side, header, view, t_rx)

    def crop_error(self, what: str, kind: str = "crop_errors") -> None:
        self.count("crop_errors", what, *([kind] if kind != "crop_errors" else []))
        self.log.warning(what, throttle_duration_sec=5.0)

    def offer(self, side: str, header, view: View, t_rx) -> None:
        """One decoded and cropped view (:func:`~.pipeline.cut`) into pairing; the newest complete job
        goes to ``submit``: (mode, header, reference view, current view, (t_rx, t_queued), crop)."""
        try:
            check_level(view, self.p["min_level_range"])
        except BlankView as e:
            self.count("blank_views", f"{side}: {e}")
            self.log.warning(f"dropping a blank {side} view ({e})", throttle_duration_sec=5.0)
            return
        with self.lock:
            mode = self.p["mode"]
            if mode == "pair":
                pair = self.pairer.add(side, stamp_ns(header), (header, view, t_rx))
                if pair is None:
                    return
                (_, ref, t_ref), (cur_header, cur, t_cur) = pair[1], pair[2]
                if ref.crop != cur.crop:  # crop auto, at a switch: never estimate a pair cut two ways
                    self.stats.count("crop_switch_dropped")
                    return
                crop = cur.crop
                self.stats.stage("pairing", abs(t_cur - t_ref) * 1e3)  # first image's wait for its partner
                # outputs carry the current image's header, whichever image completed the pair
                job = ("pair", cur_header, ref, cur, (t_rx, time.monotonic()), crop)
            elif side == "reference":  # encoded by the worker before its next estimate
                self.reference_pending = view
                return
            elif self.capture_next:  # ~/capture_reference: this current image becomes the reference
                self.capture_next = False
                self.reference_pending = view
                return
            else:
                job = (mode, header, None, view, (t_rx, time.monotonic()), view.crop)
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
    ``crop`` says (auto: all three); with crop depth (or auto) the current camera's CameraInfo."""
    qos = input_qos(p)
    transport = p["image_transport"]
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
    auto = p["crop"] == "auto"  # every side input: the crop in effect follows what arrives
    for side, topic in sides.items():
        if p["crop"] in ("roi", "grabcut") or auto:  # grabcut: its box, where one is published
            on_roi = guarded(lambda m, s=side: inputs.on_roi(s, m))
            subs.append(node.create_subscription(RegionOfInterest, topic + "/roi", on_roi, qos))
            inputs.side_subs[(side, "roi")] = subs[-1]
        for kind in ("mask", "depth"):
            if p["crop"] == kind or auto:
                on = inputs.on_mask if kind == "mask" else inputs.on_depth
                on_crop = guarded(lambda m, s=side, on=on: on(s, m))
                subs.append(
                    node.create_subscription(Image, topic + "/" + kind, on_crop, qos, qos_overriding_options=overrides)
                )
                inputs.side_subs[(side, kind)] = subs[-1]
    if p["crop"] in ("depth", "auto"):  # the pose's position: the current camera's intrinsics
        # best effort whatever `reliable` says: it matches a reliable and a best-effort CameraInfo publisher alike
        info_qos = QoSProfile(depth=p["qos_depth"], reliability=ReliabilityPolicy.BEST_EFFORT)
        subs.append(
            node.create_subscription(CameraInfo, camera_info_topic(p), guarded(inputs.on_camera_info), info_qos)
        )
    return subs
