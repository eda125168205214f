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

"""Every parameter of ``circlat_node`` in one table: the node declares from it, ``--help`` prints it,
and the tests hold ``config/circlat_node.yaml`` and the README to it. No ROS import here, so help
never loads rclpy, torch or the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .accuracy import ACCURACIES
from .resources import GRABCUT_SEED_MODEL


@dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str
    range: tuple | None = None  # (low, high) for numbers
    choices: tuple | None = None  # allowed values (strings, or ints)
    runtime: bool = False  # may change while the node runs (`ros2 param set`)

    @property
    def type_name(self) -> str:
        return {bool: "bool", int: "int", float: "float", str: "string"}[type(self.default)]

    def allowed(self) -> str:
        if self.choices:
            return " | ".join(str(c) for c in self.choices)
        if self.range:
            lo, hi = self.range
            return f"[{lo:g}, {hi:g}]" if isinstance(lo, float) else f"[{lo}, {hi}]"
        return ""


PARAMS: tuple[Param, ...] = (
    Param(
        "model_path",
        "",
        "trained checkpoint (.pt); '' = the shipped default model; a shipped model's bare name (circlat_tabletop.pt) "
        "reads the shipped file; the file carries R, input size and normalisation",
    ),
    Param(
        "camera_elevation_deg",
        -1.0,
        "the camera's elevation above the table in degrees (0 = level, 90 = straight down): with model_path '', "
        "the shipped model for the nearest of 10, 30, 50, 70 (side and oblique views) and 89 "
        "degrees (the default); -1 = the default model",
        range=(-1.0, 90.0),
    ),
    Param("device", "cpu", "torch device: cpu, cuda or cuda:N (falls back to cpu with a warning when CUDA is missing)"),
    Param("threads", 0, "torch CPU threads (0 = half the logical CPUs, at least 1)", range=(0, 256)),
    Param(
        "parallel_pair",
        True,
        "encode the two images of a pair on two threads at once, each with `threads` torch threads (on 2 cores "
        "a pair then costs about one image's time); false = one batch on one thread",
    ),
    Param(
        "spin_wait_ms",
        0.0,
        "after each pair the inference thread polls for the next one this long (yielding its core) before it "
        "blocks: lower latency on machines whose idle cores come back slowly (shared virtual machines), at the "
        "price of a core kept busy between frames; 0 = block at once",
        range=(0.0, 1000.0),
    ),
    Param(
        "runtime",
        "torch",
        "what runs the encoder: torch (a TorchScript trace) or onnx (ONNX Runtime on the CPU, the same latents, "
        "about 1.6x faster there; needs pip install onnxruntime onnx)",
        choices=("torch", "onnx"),
    ),
    Param(
        "mode",
        "pair",
        "pair: both topics; reference: every current image against the last reference; "
        "library: against a stored object (a scan library: its turntable scan; a pose library: its default pose)",
        choices=("pair", "reference", "library"),
    ),
    Param("reference_topic", "reference/image_raw", "reference image topic (relative: in the node's namespace)"),
    Param("current_topic", "current/image_raw", "current image topic (relative: in the node's namespace)"),
    Param(
        "image_transport",
        "",
        "raw (sensor_msgs/Image) or compressed (<topic>/compressed, CompressedImage): "
        "image_transport's own parameter name; '' = use transport",
        choices=("", "raw", "compressed"),
    ),
    Param("transport", "raw", "the same as image_transport (kept as an alias)", choices=("raw", "compressed")),
    Param("reliable", False, "subscribe reliable instead of SensorData (best effort)"),
    Param("qos_depth", 5, "subscription queue depth", range=(1, 1000)),
    Param("queue_size", 10, "pairing queue per topic", range=(1, 1000)),
    Param(
        "max_queue_mb",
        256,
        "bound on the decoded images waiting in the pairing queues, in MiB (the oldest go first)",
        range=(1, 65536),
    ),
    Param(
        "max_pending",
        1,
        "complete pairs that may wait for the model; beyond this the oldest waiting pair is dropped "
        "(1 = only the newest: live cameras, never a stale answer; more: bag replay, every pair answered)",
        range=(1, 1000),
    ),
    Param(
        "max_pixels",
        4096 * 4096,
        "largest image accepted (width x height); a compressed image's declared size is checked before it is decoded",
        range=(1, 16384 * 16384),
    ),
    Param(
        "jump_tolerance",
        1.0,
        "seconds: a stamp this far before the last pair (a looped bag, a restarted "
        "driver, a reset sim clock) resets pairing instead of being dropped as late",
        range=(0.0, 3600.0),
    ),
    Param(
        "crop",
        "none",
        "where the object is: none (the model finds it in the frame), roi "
        "(sensor_msgs/RegionOfInterest on <image topic>/roi, the latest per side), mask (mono8 Image on "
        "<image topic>/mask, paired by stamp; also erases the background), depth (an aligned depth Image, "
        "16UC1 mm or 32FC1 m, on <image topic>/depth, paired by stamp: the object is the blob standing out of "
        "its supporting plane nearest the image centre, then as mask), grabcut (no extra input: GrabCut on the "
        "colours in the latest <image topic>/roi, the piece nearest the box's centre; without one, GrabCut "
        "over the whole frame seeded by a mask head (grabcut_seed); then as mask; slower, about 20 ms a view)",
        choices=("none", "roi", "mask", "depth", "grabcut"),
    ),
    Param(
        "grabcut_seed",
        GRABCUT_SEED_MODEL,
        "crop grabcut without an ROI: the checkpoint whose mask head seeds GrabCut (a path, or a shipped "
        "model's bare name; the default, the table-top model, was trained on rendered tables and bins); "
        "'model' = model_path's own head; a model without a head: the frame less 20 % on each edge",
    ),
    Param(
        "second_opinion",
        "auto",
        "pair and reference modes: a second checkpoint asked about the pairs the model is unsure of "
        "(confidence under 0.5), whose answer is published where its confidence is higher by 0.1 (counted in "
        "second_opinions); auto = the table-top model (circlat_tabletop.pt) with the default model, none with "
        "another; '' = never; a path or a shipped model's bare name",
    ),
    Param(
        "camera_info_topic",
        "",
        "crop depth: the current camera's sensor_msgs/CameraInfo, whose intrinsics place the object (pose's "
        "position: the mean of its visible surface points in the image's optical frame, metres); '' = beside "
        "current_topic (current/image_raw -> current/camera_info); without it the position stays zero",
    ),
    Param(
        "depth_min_height",
        0.01,
        "crop depth: metres closer to the camera than the supporting plane that count as the object",
        range=(0.001, 1.0),
    ),
    Param(
        "peer_check",
        True,
        "crop mask, depth or grabcut, pair mode: the published confidence times exp(-d / 5 degrees), d the "
        "estimate's disagreement (modulo a half turn) with polar correlation on the same two crops and on a "
        "second pair: the object's two height maps (depth) or its two silhouettes (mask, grabcut); with "
        "grabcut also times (smaller mask / larger mask)^2; the published angle is the second pair's (the "
        "object's shape) unless the model and the colour peer agree within 5 degrees against it (then the "
        "model's; the model outvoted: peer_replaced), turned by half a turn where two of the three see it so "
        "(with grabcut: where the silhouettes do; peer_half_turns)",
        runtime=True,
    ),
    Param(
        "min_level_range",
        12,
        "a view (after its crop) whose levels span less than this (of 255) is blank: counted as blank_views, "
        "never estimated (it shows nothing to turn: a lens cap, the light off, a dark object on black); 0 = off",
        range=(0, 255),
        runtime=True,
    ),
    Param(
        "crop_scale",
        2.0,
        "crop mode: side of the square crop in units of the ROI's or mask's longer side",
        range=(1.0, 8.0),
    ),
    Param(
        "accuracy",
        "auto",
        "object-centred models, pair and reference modes: auto runs the accurate path (mask_rotations 4, "
        "verify_candidates 6) on every pair whose cost fits 0.8 of the period between pairs and one pass "
        "otherwise (both costs measured as it runs; /diagnostics counts each path); fast: one pass always; "
        "accurate: the accurate path always (pairs that arrive faster wait or are dropped, as max_pending says)",
        choices=ACCURACIES,
    ),
    Param(
        "mask_rotations",
        0,
        "object-centred models, the one-pass path (see accuracy): average the mask head over each image turned by "
        "0 and 180 degrees (2) or by every quarter turn (4), 1 = once; 0 = the checkpoint's setting",
        choices=(0, 1, 2, 4),
    ),
    Param(
        "placement_search",
        0,
        "object-centred models: try each view's polar grid at 9, 27 or 75 placements about its mask's centre and "
        "radius and keep the pair that agrees best (eq. 7 maximised over shift and placements; 27: about half the "
        "error on cluttered input, at about 13x the time a pair), 1 = the mask's own; 0 = the checkpoint's setting",
        choices=(0, 1, 9, 27, 75),
    ),
    Param(
        "verify_candidates",
        -1,
        "object-centred models, the one-pass path (see accuracy): check eq. 7's k highest peaks by registering "
        "the current view onto the reference (turned by each candidate angle) and re-place the current view's "
        "polar grid by the best (the accurate path's 6), 0 = off; -1 = the checkpoint's setting",
        range=(-1, 16),
    ),
    Param("slop", 0.0, "approximate pairing window in seconds (0 = exact stamps)", range=(0.0, 10.0), runtime=True),
    Param(
        "confidence_threshold",
        -1.0,
        "estimates with a lower confidence (confidence x, the "
        "probability of being within 10 degrees) are not published",
        range=(-1.0, 1.0),
        runtime=True,
    ),
    Param(
        "ambiguity_margin",
        0.05,
        "flag a 180-degree ambiguity when the opposite shift is this close",
        range=(0.0, 2.0),
        runtime=True,
    ),
    Param("angle_offset", 0.0, "radians added to every yaw", range=(-math.pi, math.pi), runtime=True),
    Param(
        "axis_sign",
        1,
        "+1: REP 103, a right-hand angle about +axis of the image's frame (clockwise on the "
        "display for an optical frame); -1: counter-clockwise on the display",
        range=(-1, 1),
        runtime=True,
    ),
    Param(
        "axis",
        "z",
        "the image frame's viewing axis, about which the quaternions turn: z for an optical "
        "frame (REP 103), x for a camera_link-style frame",
        choices=("x", "y", "z"),
    ),
    Param("library_path", "", "library mode: object library (.npz) from `circlat library build` with this model"),
    Param(
        "object_id",
        "",
        "library mode: which library object the current image shows; empty with a scan library: recognised, "
        "published on `object`",
        runtime=True,
    ),
    Param("diagnostics_period", 1.0, "seconds between /diagnostics messages", range=(0.05, 60.0)),
    Param(
        "autostart",
        True,
        "configure and activate at start-up; false = a managed lifecycle node that waits "
        "for `ros2 lifecycle set <node> configure` / `activate`",
    ),
)

BY_NAME = {p.name: p for p in PARAMS}
RUNTIME = tuple(p.name for p in PARAMS if p.runtime)

USAGE = """\
usage: circlat_node [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] [-r FROM:=TO ...]]
       circlat node  [-h] [--ros-args ...]          (the same node)
       ros2 run ros2_circlat circlat_node [--ros-args ...]

Paired images in (reference and current view of one object), the rotation between them out
(yaw, pi-folded grasp angle, confidence, ambiguity, diagnostics). Every option goes after
--ros-args, as for any ROS 2 node:

  circlat_node --ros-args -p mode:=reference -p slop:=0.02
  circlat_node --ros-args --params-file config/circlat_node.yaml
  circlat_node --ros-args -r __ns:=/circlat          (topics: /circlat/reference/image_raw, ...)
  circlat_node --ros-args -r current/image_raw:=/camera/image_raw

Parameters (type, default, allowed values; [runtime] = `ros2 param set` works while it runs):
"""


def _shown(default) -> str:
    """A default as the user writes it: strings quoted, booleans lower-case."""
    if isinstance(default, str):
        return repr(default)
    return str(default).lower() if isinstance(default, bool) else str(default)


def help_text() -> str:
    lines = [USAGE]
    for p in PARAMS:
        d = _shown(p.default)
        allowed = p.allowed()
        head = f"  {p.name} ({p.type_name}, default {d}{', ' + allowed if allowed else ''})"
        lines.append(head + ("  [runtime]" if p.runtime else ""))
        lines.append(f"      {p.description}")
    return "\n".join(lines) + "\n"


def yaml_defaults() -> dict:
    """{name: default} as written in config/circlat_node.yaml (keyed ``/**``: any node name)."""
    return {p.name: p.default for p in PARAMS}


def markdown_table() -> str:
    """The README's parameter table (the test suite holds the README to this text)."""
    rows = ["| parameter | type | default | allowed | runtime | description |", "|---|---|---|---|---|---|"]
    for p in PARAMS:
        d = _shown(p.default)
        rows.append(
            f"| `{p.name}` | {p.type_name} | `{d}` | {p.allowed().replace('|', '/')} | "
            f"{'yes' if p.runtime else ''} | {p.description.replace('|', '/')} |"
        )
    return "\n".join(rows) + "\n"
