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

"""``circlat bag play``: publish a bag's messages through rclpy at their recorded spacing.

A stand-in for ``ros2 bag play`` where rosbag2 is not installed (ROS from pip). Each topic is
published with the QoS recorded in the bag's ``offered_qos_profiles``; ``--clock`` also
publishes /clock; ``--loop`` repeats; Ctrl-C stops cleanly. Messages go out still serialized.
"""

from __future__ import annotations

import importlib
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import CirclatError
from .read import iter_messages, open_bag
from .topics import check_topic_name

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


def message_class(msgtype: str) -> type:
    pkg, kind, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise CirclatError(f"message type {msgtype} is not installed in this ROS environment.") from None


def rclpy_qos(profiles) -> QoSProfile:
    """The first recorded rosbags Qos -> rclpy QoSProfile (keep-last 10 reliable if none/unknown)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    q = QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )
    if profiles:
        p = profiles[0]
        if p.reliability.name in ("RELIABLE", "BEST_EFFORT"):
            q.reliability = ReliabilityPolicy[p.reliability.name]
        if p.durability.name in ("VOLATILE", "TRANSIENT_LOCAL"):
            q.durability = DurabilityPolicy[p.durability.name]
        if p.history.name == "KEEP_LAST" and p.depth > 0:
            q.depth = p.depth
        elif p.history.name == "KEEP_ALL":
            q.history = HistoryPolicy.KEEP_ALL
    return q


QOS_KEYS = {
    "reliability": ("reliable", "best_effort"),
    "durability": ("volatile", "transient_local"),
    "history": ("keep_last", "keep_all"),
    "depth": None,
}


def load_qos_overrides(path) -> dict[str, dict]:
    """``ros2 bag play --qos-profile-overrides-path`` YAML: {topic: {reliability, durability, history,
    depth}}; every mistake is one CirclatError naming the topic, the key and the allowed values."""
    import yaml

    try:
        d = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise CirclatError(f"QoS overrides {path} cannot be read: {e}") from None
    if not isinstance(d, dict) or not all(isinstance(v, dict) for v in d.values()):
        raise CirclatError(
            f"QoS overrides {path}: write one mapping per topic, e.g. /camera/image_raw: "
            "{reliability: best_effort, depth: 5}."
        )
    for topic, prof in d.items():
        for k, v in prof.items():
            if k not in QOS_KEYS:
                raise CirclatError(f"QoS overrides {path}: {topic}: unknown key {k!r}; known: {', '.join(QOS_KEYS)}.")
            allowed = QOS_KEYS[k]
            if allowed is None and not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
                raise CirclatError(f"QoS overrides {path}: {topic}: depth {v!r} must be a positive integer.")
            if allowed is not None and str(v).lower() not in allowed:
                raise CirclatError(f"QoS overrides {path}: {topic}: {k} {v!r}; use {' or '.join(allowed)}.")
    return {str(t): {k: (v if k == "depth" else str(v).lower()) for k, v in p.items()} for t, p in d.items()}


def apply_qos_override(q: QoSProfile, override: dict) -> QoSProfile:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    if "reliability" in override:
        q.reliability = ReliabilityPolicy[override["reliability"].upper()]
    if "durability" in override:
        q.durability = DurabilityPolicy[override["durability"].upper()]
    if "history" in override:
        q.history = HistoryPolicy[override["history"].upper()]
    if "depth" in override:
        q.depth = int(override["depth"])
    return q


def play(
    path,
    rate: float = 1.0,
    loop: bool = False,
    topics: list[str] | None = None,
    clock: bool | float = False,
    wait_subscribers: float = 0.0,
    node=None,
    stop=None,
    log=print,
    remap: dict[str, str] | None = None,
    qos_overrides: dict[str, dict] | None = None,
) -> int:
    """Publish the bag; returns the number of messages published. ``stop``: a callable that ends play early.

    ``remap`` {bag topic: published topic} as ``ros2 bag play --remap``; ``qos_overrides`` {bag topic:
    profile} from :func:`load_qos_overrides` replace the recorded QoS; ``clock`` True publishes
    /clock with every message, a number publishes it at that rate (Hz) as ``ros2 bag play --clock HZ``.
    With ``node`` given (tests, the demo) publishers are created on it; else a node of its own
    is created in the global context, which must already be initialised.
    """
    import rclpy

    if not (math.isfinite(rate) and rate > 0):
        raise CirclatError(f"--rate {rate}: use a finite number > 0.")
    own = node is None
    if own:
        node = rclpy.create_node("circlat_bag_player")
    path = Path(path)
    pubs, sent = {}, 0
    try:
        with open_bag(path) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            if not conns:
                raise CirclatError(f"bag {path} has none of the topics {topics}.")
            remap = remap or {}
            unknown = sorted(set(remap) - {c.topic for c in reader.connections})
            if unknown:
                raise CirclatError(
                    f"--remap {unknown[0]}: the bag has no such topic (topics: "
                    f"{sorted({c.topic for c in reader.connections})})."
                )
            for bag_topic, target in remap.items():
                check_topic_name(target, f"--remap {bag_topic}:=")
            for c in conns:
                if c.topic not in remap:
                    try:
                        check_topic_name(c.topic, f"bag {path}: its topic")
                    except CirclatError as e:
                        raise CirclatError(
                            f"{e} Play it with --remap {c.topic}:=/a/valid/name or leave it out with --topics."
                        ) from None
                if c.topic not in pubs:
                    q = rclpy_qos(getattr(c.ext, "offered_qos_profiles", []))  # rosbag2 connections carry QoS
                    q = apply_qos_override(q, (qos_overrides or {}).get(c.topic, {}))
                    pubs[c.topic] = node.create_publisher(message_class(c.msgtype), remap.get(c.topic, c.topic), q)
            clock_pub = None
            if clock is not False and clock is not None:
                from builtin_interfaces.msg import Time
                from rosgraph_msgs.msg import Clock

                clock_pub = node.create_publisher(Clock, "/clock", 10)
            if wait_subscribers:
                deadline = time.monotonic() + wait_subscribers
                while time.monotonic() < deadline and not all(p.get_subscription_count() > 0 for p in pubs.values()):
                    time.sleep(0.02)
                time.sleep(0.5)  # matched on our side; let the subscribers' side of discovery settle too
            while True:
                t_bag0, t_wall0 = None, time.monotonic()
                for conn, t, raw in iter_messages(reader, {c.topic for c in conns}):
                    if stop is not None and stop():
                        return sent
                    if t_bag0 is None:
                        t_bag0 = t
                    due = t_wall0 + (t - t_bag0) / 1e9 / rate
                    if clock_pub is not None and not isinstance(clock, bool) and clock > 0:
                        tick = 1.0 / clock  # periodic /clock at the bag time of the wall time, until this message
                        while (now := time.monotonic()) < due:
                            bag_ns = t_bag0 + int((now - t_wall0) * rate * 1e9)
                            clock_pub.publish(Clock(clock=Time(sec=bag_ns // 10**9, nanosec=bag_ns % 10**9)))
                            time.sleep(min(tick, max(0.0, due - time.monotonic())))
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    if clock_pub is not None and (isinstance(clock, bool) or clock <= 0):
                        clock_pub.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))
                    pubs[conn.topic].publish(bytes(raw))
                    sent += 1
                if not loop:
                    break
    except KeyboardInterrupt:
        log(f"stopped after {sent} messages")
    finally:
        if own:
            node.destroy_node()
    return sent


def main_play(
    bag,
    rate: float = 1.0,
    loop: bool = False,
    topics: list[str] | None = None,
    clock: bool | float = False,
    wait_subscribers: float = 0.0,
    remap: dict[str, str] | None = None,
    qos_overrides_path: str | None = None,
) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    overrides = load_qos_overrides(qos_overrides_path) if qos_overrides_path else None  # before any DDS
    rclpy.init()
    try:
        n = play(bag, rate, loop, topics, clock, wait_subscribers, remap=remap, qos_overrides=overrides)
        print(f"published {n} messages from {bag}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    return 0
