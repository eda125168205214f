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


"""The node's parameters on the ROS side: declared from :data:`~.node_params.PARAMS` with their
descriptions and ranges, start-up overrides the node does not have named, and the values checked
and resolved at configure (:func:`resolve`: which model file, which choices are valid)."""

from __future__ import annotations

import difflib

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .errors import CirclatError
from .node_params import PARAMS, Param
from .resources import default_model_path, model_for_elevation, second_opinion_for


def descriptor(prm: Param) -> ParameterDescriptor:
    """One row of :data:`~.node_params.PARAMS` as rclpy declares it: its description (with what it
    allows and whether it is start-up only) and its range, which rclpy then enforces."""
    # start-up parameters are read at configure: settable only while unconfigured (the node's set callback)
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
    return desc


def declare(node) -> list[str]:
    """Declare every parameter on ``node``; their names."""
    for prm in PARAMS:
        node.declare_parameter(prm.name, prm.default, descriptor(prm))
    return [prm.name for prm in PARAMS]


def unknown_parameters(overrides, names: list[str]) -> list[str]:
    """A line for each start-up override the node does not have (a typo, another node's), which
    would otherwise be ignored without a word, with the nearest name it has."""
    known = set(names) | {"use_sim_time", "start_type_description_service"}
    lines = []
    for name in sorted(overrides):
        if name in known or name.startswith("qos_overrides."):
            continue
        near = difflib.get_close_matches(name, names, n=1)
        lines.append(
            f"unknown parameter {name!r} is ignored"
            + (f"; did you mean {near[0]!r}?" if near else "")
            + " (circlat_node --help lists them)"
        )
    return lines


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
