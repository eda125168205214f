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


"""One pair's answer on demand, for pick-and-place scripts: :class:`PairClient` hands a running node
(pair mode) the two images and returns its yaw, grasp angle and confidence for them.

A ROS service with two Images in would need a service type of its own, which an ``ament_python``
package cannot generate; the client is built on the node's own topics instead, with the header stamp
as the request's id: it publishes the pair under a stamp no camera uses, and waits for the
``confidence`` (always published) and, where that reaches the node's ``confidence_threshold``, the
``rotation`` of that stamp. Give the node topics of its own for requests (or a namespace): a camera
streaming on the same topics would compete for its worker.

    with PairClient("/circlat") as client:
        answer = client.estimate(reference_rgb, current_rgb)  # yaw, grasp (radians, REP 103), confidence

``circlat ask REF.png CUR.png`` does the same from a shell.
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..angles import axis_angle, fold_half_pi
from ..errors import CirclatError
from ..imgcodec import image_fields
from .inputs import stamp_ns

_STAMPS = itertools.count(1)  # request ids: seconds counted from 2**30 (2004), far from any camera's clock


@dataclass(frozen=True)
class Answer:
    """The node's answer for one pair: ``yaw`` and ``grasp`` in radians (REP 103, about the node's
    ``axis``; None where the confidence is under the node's ``confidence_threshold``), ``confidence``
    (the probability mass within 10 degrees), ``peak`` (eq. 7's cosine), ``ambiguous`` (the half turn)."""

    yaw: float | None
    grasp: float | None
    confidence: float
    peak: float
    ambiguous: bool


class PairClient:
    """A node of its own (spun on a thread of its own) that talks to the circlat node in ``namespace``
    (``node_name`` there, for its ``confidence_threshold``). Use as a context manager, or :meth:`close`."""

    def __init__(self, namespace: str = "/circlat", node_name: str = "circlat_node", context=None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image

        self._own_context = context is None
        self.context = rclpy.Context() if context is None else context
        if self._own_context:
            rclpy.init(context=self.context)
        self.ns = namespace.rstrip("/")
        self.target = f"{self.ns}/{node_name}"
        self.node = rclpy.create_node("circlat_pair_client", context=self.context)
        self.cond = threading.Condition()
        self.rotations: dict[int, float] = {}
        self.confidences: dict[int, tuple[float, float, bool]] = {}
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = [
            self.node.create_publisher(Image, f"{self.ns}/{side}/image_raw", qos) for side in ("reference", "current")
        ]
        listen = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.subs = [
            self.node.create_subscription(QuaternionStamped, f"{self.ns}/rotation", self._on_rotation, listen),
            self.node.create_subscription(Vector3Stamped, f"{self.ns}/confidence", self._on_confidence, listen),
        ]
        self.status: tuple[str, str] | None = None  # the node's last /diagnostics (level, message)
        self._diag: Any = self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, listen)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.threshold: float | None = None

    def __enter__(self) -> PairClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        for sub in [*self.subs, self._diag]:
            self.node.destroy_subscription(sub)
        for pub in self.pubs:
            self.node.destroy_publisher(pub)
        # their callbacks hold this client: no cycle left for a later collection
        self.subs, self.pubs, self._diag = [], [], None
        self.node.destroy_node()
        if self._own_context:
            rclpy.shutdown(context=self.context)

    def _on_rotation(self, m) -> None:
        with self.cond:
            self.rotations[stamp_ns(m.header)] = axis_angle(m.quaternion)  # about the node's axis
            self.cond.notify_all()

    def _on_diagnostics(self, m) -> None:
        levels = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
        for st in m.status:
            if st.name.startswith(f"{self.target}:"):
                level = st.level if isinstance(st.level, int) else int.from_bytes(st.level, "little")
                self.status = (levels.get(level, str(level)), st.message)

    def why(self) -> str:
        """The node's own word on the pairs it did not answer: its last /diagnostics status."""
        if self.status is None:
            return "no /diagnostics from it yet"
        level, message = self.status
        return f"its /diagnostics: {level} {message}"

    def _on_confidence(self, m) -> None:
        with self.cond:
            self.confidences[stamp_ns(m.header)] = (float(m.vector.x), float(m.vector.y), m.vector.z > 0.5)
            self.cond.notify_all()

    def _take(self, store: dict, stamp: int, deadline: float, what: str):
        """``store``'s entry for ``stamp`` once it has arrived (removed); TimeoutError at ``deadline``."""
        with self.cond:
            while stamp not in store:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(what)
                self.cond.wait(left)
            return store.pop(stamp)

    def wait_ready(self, timeout: float = 10.0) -> None:
        """Until the node is found: both inputs and both outputs matched, and its threshold read."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() for p in self.pubs) and all(s.get_publisher_count() for s in self.subs):
                break
            time.sleep(0.02)
        else:
            raise TimeoutError(
                f"no circlat node answers on {self.ns}/reference/image_raw, current/image_raw, rotation and "
                f"confidence within {timeout:g} s (is it running in pair mode in {self.ns}?)"
            )
        self.threshold = self._read_threshold(deadline)

    def _read_threshold(self, deadline: float) -> float:
        from rcl_interfaces.srv import GetParameters

        cli = self.node.create_client(GetParameters, f"{self.target}/get_parameters")
        try:
            if not cli.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic())):
                raise TimeoutError(f"{self.target}/get_parameters did not answer (another node_name?)")
            fut = cli.call_async(GetParameters.Request(names=["confidence_threshold", "mode"]))
            done = threading.Event()
            fut.add_done_callback(lambda _: done.set())
            if not done.wait(max(0.1, deadline - time.monotonic())):
                raise TimeoutError(f"{self.target}/get_parameters did not answer")
            threshold, mode = fut.result().values
        finally:
            self.node.destroy_client(cli)
        if mode.string_value != "pair":
            raise CirclatError(f"{self.target} runs in mode {mode.string_value}: ask needs mode pair.")
        return float(threshold.double_value)

    def estimate(self, reference: np.ndarray, current: np.ndarray, timeout: float = 10.0) -> Answer:
        """The node's answer for this pair (uint8 RGB or grey images of any size); TimeoutError where
        none comes (a node not running, or a best-effort subscription that lost an image)."""
        deadline = time.monotonic() + timeout
        if self.threshold is None:
            self.wait_ready(timeout)
        from sensor_msgs.msg import Image

        stamp = (2**30 + next(_STAMPS)) * 10**9
        for pub, img in zip(self.pubs, (reference, current)):
            img = np.asarray(img)
            msg = Image(**image_fields(img, "rgb8" if img.ndim == 3 else "mono8"))
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp // 10**9, 0
            msg.header.frame_id = "circlat_pair_client"
            pub.publish(msg)
        what = f"no answer from {self.target} for the pair within {timeout:g} s"
        try:
            confidence, peak, ambiguous = self._take(self.confidences, stamp, deadline, what)
        except TimeoutError:  # the cause, as the node reports it (blank views, malformed images, ...)
            raise TimeoutError(f"{what}; {self.why()}") from None
        yaw = None
        if confidence >= (self.threshold or 0.0):
            yaw = self._take(self.rotations, stamp, deadline, what + " (its rotation)")
        return Answer(yaw, None if yaw is None else float(fold_half_pi(yaw)), confidence, peak, ambiguous)
