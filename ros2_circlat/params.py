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

from .errors import CirclatError
from .pipeline import ACCURACIES
from .resources import GRABCUT_SEED_MODEL, default_model_path, model_for_elevation, second_opinion_for


@dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str
    range: tuple | None = None  # (low, high) for numbers
    choices: tuple | None = None  # allowed values (strings, or ints)
    runtime: bool = False  # may change while the node runs (`ros2 param set`)
    group: str = "expert"  # inputs, model, outputs, queues, expert (docs/parameters.md)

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


GROUPS = ("inputs", "model", "outputs", "queues", "expert")

PARAMS: tuple[Param, ...] = (
    # inputs: what comes in and how it is read
    Param(
        "mode",
        "pair",
        "pair: both topics; reference: each current image against the last reference; library: against a stored object",
        choices=("pair", "reference", "library"),
        group="inputs",
    ),
    Param(
        "reference_topic",
        "reference/image_raw",
        "reference image topic (relative: in the node's namespace)",
        group="inputs",
    ),
    Param(
        "current_topic", "current/image_raw", "current image topic (relative: in the node's namespace)", group="inputs"
    ),
    Param(
        "image_transport",
        "raw",
        "raw (sensor_msgs/Image) or compressed (<topic>/compressed)",
        choices=("raw", "compressed"),
        group="inputs",
    ),
    Param("reliable", False, "subscribe reliable instead of SensorData (best effort)", group="inputs"),
    Param(
        "crop",
        "auto",
        "where the object is: auto (what arrives: depth, else mask, else roi, else none), none (the whole frame), "
        "roi, mask, depth or grabcut",
        choices=("auto", "none", "roi", "mask", "depth", "grabcut"),
        group="inputs",
    ),
    Param(
        "crop_scale",
        2.0,
        "side of the square crop in units of the ROI's or mask's longer side",
        range=(1.0, 8.0),
        group="inputs",
    ),
    Param(
        "depth_min_height",
        0.01,
        "crop depth: metres above the supporting plane that count as the object",
        range=(0.001, 1.0),
        group="inputs",
    ),
    Param(
        "camera_info_topic",
        "",
        "crop depth: CameraInfo whose intrinsics place the object; '' = beside current_topic",
        group="inputs",
    ),
    Param(
        "grabcut_seed",
        GRABCUT_SEED_MODEL,
        "crop grabcut without an ROI: the checkpoint whose mask head seeds GrabCut; 'model' = model_path's",
        group="inputs",
    ),
    Param(
        "min_level_range",
        12,
        "a cropped view whose levels span less than this (of 255) is blank, never estimated; 0 = off",
        range=(0, 255),
        runtime=True,
        group="inputs",
    ),
    Param(
        "library_path",
        "",
        "library mode: object library (.npz) from `circlat library build` with this model",
        group="inputs",
    ),
    Param(
        "object_id",
        "",
        "library mode: the library object the current image shows; '' = recognised",
        runtime=True,
        group="inputs",
    ),
    # model: what estimates
    Param(
        "model_path",
        "",
        "trained checkpoint (.pt) or a shipped model's bare name; '' = the shipped default",
        group="model",
    ),
    Param(
        "camera_elevation_deg",
        -1.0,
        "with model_path '': the shipped model for the nearest camera elevation (degrees); -1 = the default",
        range=(-1.0, 90.0),
        group="model",
    ),
    Param(
        "device", "cpu", "torch device: cpu, cuda or cuda:N (cpu, with a warning, where CUDA is missing)", group="model"
    ),
    Param("threads", 0, "torch CPU threads (0 = half the logical CPUs, at least 1)", range=(0, 256), group="model"),
    Param(
        "runtime",
        "torch",
        "what runs the encoder: torch (a TorchScript trace) or onnx (ONNX Runtime, CPU)",
        choices=("torch", "onnx"),
        group="model",
    ),
    Param(
        "accuracy",
        "auto",
        "object-centred models: fast (one pass), accurate (the accurate path), auto (accurate where it fits)",
        choices=ACCURACIES,
        group="model",
    ),
    Param(
        "second_opinion",
        "auto",
        "a second checkpoint asked where the model is unsure; auto = the table-top model beside the default; '' = none",
        group="model",
    ),
    Param(
        "peer_check",
        True,
        "crop mask, depth or grabcut: weigh and correct the answer by the classical peers on the same crops",
        runtime=True,
        group="model",
    ),
    # outputs: what is published
    Param(
        "confidence_threshold",
        0.97,
        "a pair under this confidence (P(grasp within 10 deg)) is published without its angle; -1 = every angle",
        range=(-1.0, 1.0),
        runtime=True,
        group="outputs",
    ),
    Param(
        "ambiguity_margin",
        0.05,
        "flag a half-turn ambiguity where the opposite shift scores this close",
        range=(0.0, 2.0),
        runtime=True,
        group="outputs",
    ),
    Param(
        "axis",
        "z",
        "the image frame's viewing axis the quaternions turn about: z (optical frame) or x (camera_link)",
        choices=("x", "y", "z"),
        group="outputs",
    ),
    Param(
        "axis_sign",
        1,
        "+1: REP 103 about +axis (clockwise on the display for an optical frame); -1: counter-clockwise",
        range=(-1, 1),
        runtime=True,
        group="outputs",
    ),
    Param("angle_offset", 0.0, "radians added to every yaw", range=(-math.pi, math.pi), runtime=True, group="outputs"),
    Param("diagnostics_period", 1.0, "seconds between /diagnostics messages", range=(0.05, 60.0), group="outputs"),
    # queues: what waits, and for how long
    Param("qos_depth", 5, "subscription queue depth", range=(1, 1000), group="queues"),
    Param("queue_size", 10, "pairing queue per topic", range=(1, 1000), group="queues"),
    Param(
        "max_queue_mb",
        256,
        "bound on the decoded images waiting to be paired, MiB (the oldest go first)",
        range=(1, 65536),
        group="queues",
    ),
    Param(
        "max_pending",
        1,
        "complete pairs that may wait for the model (1 = only the newest; more: bag replay)",
        range=(1, 1000),
        group="queues",
    ),
    Param(
        "slop",
        0.0,
        "approximate pairing window in seconds (0 = exact stamps)",
        range=(0.0, 10.0),
        runtime=True,
        group="queues",
    ),
    Param(
        "jump_tolerance",
        1.0,
        "seconds: a stamp this far before the last pair resets pairing instead of being dropped",
        range=(0.0, 3600.0),
        group="queues",
    ),
    # expert: how the work runs
    Param(
        "parallel_pair",
        True,
        "encode a pair's two images on two threads at once; false = one batch on one thread",
        group="expert",
    ),
    Param(
        "spin_wait_ms",
        0.0,
        "after each pair, poll this long for the next before blocking (lower latency, a busy core)",
        range=(0.0, 1000.0),
        group="expert",
    ),
    Param(
        "max_pixels",
        4096 * 4096,
        "largest image accepted (width x height), checked before a compressed image is decoded",
        range=(1, 16384 * 16384),
        group="expert",
    ),
    Param("autostart", True, "configure and activate at start-up; false = a managed lifecycle node", group="expert"),
)

BY_NAME = {p.name: p for p in PARAMS}
# names the node does not take, and where their job is done
MOVED = {
    "transport": "use image_transport (raw or compressed).",
    **{
        name: f"a checkpoint's inference setting: circlat export --checkpoint IN --out OUT --set {name}=N, then "
        "model_path:=OUT (or accuracy:=accurate)."
        for name in ("mask_rotations", "placement_search", "verify_candidates")
    },
}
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
    for g in GROUPS:
        lines.append(f"\n {g}:")
        for p in (p for p in PARAMS if p.group == g):
            d = _shown(p.default)
            allowed = p.allowed()
            head = f"  {p.name} ({p.type_name}, default {d}{', ' + allowed if allowed else ''})"
            lines.append(head + ("  [runtime]" if p.runtime else ""))
            lines.append(f"      {p.description}")
    lines.append("\nThe longer explanations: docs/parameters.md.")
    return "\n".join(lines) + "\n"


def yaml_defaults() -> dict:
    """{name: default} as written in config/circlat_node.yaml (keyed ``/**``: any node name)."""
    return {p.name: p.default for p in PARAMS}


def markdown_table() -> str:
    """docs/parameters.md's tables, one per group (the test suite holds the page to this text)."""
    rows = []
    for g in GROUPS:
        rows += [
            f"### {g}",
            "",
            "| parameter | type | default | allowed | runtime | description |",
            "|---|---|---|---|---|---|",
        ]
        for p in (p for p in PARAMS if p.group == g):
            d = _shown(p.default)
            rows.append(
                f"| `{p.name}` | {p.type_name} | `{d}` | {p.allowed().replace('|', '/')} | "
                f"{'yes' if p.runtime else ''} | {p.description.replace('|', '/')} |"
            )
        rows.append("")
    return "\n".join(rows)


def resolve(p: dict, log) -> dict:
    """The values configure uses: ``model_path`` filled in (from ``camera_elevation_deg`` or the
    shipped default) and every choice checked; a mistake raises :class:`CirclatError` (one line)."""
    p = dict(p)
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
        if log is not None:
            log.info(f"camera_elevation_deg {elevation:g}: the model trained at {trained_for:g} degrees")
    if not p["model_path"]:
        p["model_path"] = default_model_path()
    p["second_opinion"] = second_opinion_for(p["second_opinion"], p["model_path"])  # auto: beside the default only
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
    return p


def parse_value(name: str, text: str) -> object:
    """``NAME=VALUE`` from the command line as the node would take ``-p NAME:=VALUE``: typed as the
    parameter's default, checked against its range. Raises :class:`CirclatError` (one line)."""
    prm = BY_NAME.get(name)
    if prm is None:
        import difflib

        near = difflib.get_close_matches(name, list(BY_NAME), n=1)
        raise CirclatError(f"unknown parameter {name!r}" + (f"; did you mean {near[0]!r}?" if near else "") + ".")
    kind = type(prm.default)
    try:
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError(text)
            value: object = text.lower() in ("true", "1")
        else:
            value = {int: int, float: float, str: str}[kind](text)
    except ValueError:
        raise CirclatError(f"parameter {name}={text!r}: not a {prm.type_name}.") from None
    if prm.range and not prm.range[0] <= value <= prm.range[1]:
        raise CirclatError(f"parameter {name}={text!r}: outside {prm.allowed()}.")
    return value
