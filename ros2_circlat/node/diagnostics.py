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


"""The node's ``/diagnostics`` message (diagnostic_msgs): one DiagnosticStatus per period, built from
what :class:`~.stats.NodeStats` says, and a check that no other node has this node's name."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

LEVELS = {
    "OK": DiagnosticStatus.OK,
    "WARN": DiagnosticStatus.WARN,
    "ERROR": DiagnosticStatus.ERROR,
    "STALE": DiagnosticStatus.STALE,
}


def status_array(name: str, hardware_id: str, level: str, message: str, values: dict, stamp) -> DiagnosticArray:
    """One status named ``"<node>: rotation estimator"``; ``hardware_id``: the device it is about
    (diagnostic_updater's convention: here the camera's frame); ``values`` as key/value strings."""
    st = DiagnosticStatus(name=f"{name}: rotation estimator", hardware_id=hardware_id)
    st.level = LEVELS[level]
    st.message = message
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = stamp
    return arr


def twin_warning(node) -> str | None:
    """The WARN message when other nodes in the graph have this node's fully qualified name."""
    twins = same_name_count(node)
    if twins <= 1:
        return None
    return (
        f"{twins} nodes are named {node.get_fully_qualified_name()}: parameter calls, services and "
        "lifecycle transitions reach either one; give each its own namespace or __node name"
    )


def same_name_count(node) -> int:
    """How many nodes in the graph (this one included) have this node's fully qualified name."""
    fq = node.get_fully_qualified_name()
    try:
        graph = node.get_node_names_and_namespaces()
    except Exception:  # shutting down
        return 1
    return sum(1 for name, ns in graph if (ns.rstrip("/") + "/" + name) == fq)
