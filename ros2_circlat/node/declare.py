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


"""The node's parameters on the ROS side: declared from :data:`~ros2_circlat.params.PARAMS` with their
descriptions and ranges, start-up overrides the node does not have named, and the values checked
and resolved at configure (:func:`resolve`: which model file, which choices are valid)."""

from __future__ import annotations

import difflib

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..params import MOVED, PARAMS, Param, resolve

__all__ = ["declare", "descriptor", "moved_parameter", "resolve", "unknown_parameters"]


def descriptor(prm: Param) -> ParameterDescriptor:
    """One row of :data:`~ros2_circlat.params.PARAMS` as rclpy declares it: its description (with what it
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


def moved_parameter(overrides) -> str | None:
    """The start-up error for an override of a parameter the node no longer has (:data:`~ros2_circlat.params.MOVED`),
    naming where it went; None where there is none."""
    for name in sorted(overrides):
        if name in MOVED:
            return f"parameter {name!r} is not the node's: {MOVED[name]}"
    return None


def unknown_parameters(overrides, names: list[str]) -> list[str]:
    """A line for each start-up override the node does not have (a typo, another node's), which
    would otherwise be ignored without a word, with the nearest name it has."""
    known = set(names) | {"use_sim_time", "start_type_description_service"}
    lines = []
    for name in sorted(overrides):
        if name in known or name in MOVED or name.startswith("qos_overrides."):
            continue
        near = difflib.get_close_matches(name, names, n=1)
        lines.append(
            f"unknown parameter {name!r} is ignored"
            + (f"; did you mean {near[0]!r}?" if near else "")
            + " (circlat_node --help lists them)"
        )
    return lines
