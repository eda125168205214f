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

"""A real-DDS test harness: the node under test and a peer node in one isolated rclpy context."""

from __future__ import annotations

import contextlib
import subprocess
import threading
import time

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy


class Harness:
    def __init__(self, params: dict, namespace: str = "circlat"):
        from ros2_circlat.node.lifecycle import CirclatNode

        # every angle published: the tests compare them (the node's default withholds the unsure ones)
        params = {"confidence_threshold": -1.0, **params}
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = CirclatNode(
            context=self.ctx,
            namespace=namespace,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        self.peer = rclpy.create_node("circlat_test_peer", context=self.ctx)
        self.ex = MultiThreadedExecutor(num_threads=4, context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.peer)
        self.received: dict[str, list] = {}
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.ex.spin()
        except Exception:
            pass

    def collect(self, msg_type, topic, depth=1000):
        self.received[topic] = []
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.peer.create_subscription(msg_type, topic, lambda m: self.received[topic].append(m), qos)

    def publisher(self, msg_type, topic):
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        pub = self.peer.create_publisher(msg_type, topic, qos)
        return pub

    def wait_matched(self, pubs, timeout=10.0):
        """Until the node's subscriptions see ``pubs`` and the node's outputs see this harness's
        listeners (an output nobody is known to hear is not published: ``Outputs._wanted``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs) and self._outputs_heard() and self._inputs_heard(pubs):
                return True
            time.sleep(0.05)
        raise TimeoutError("the node's subscriptions, or its outputs' listeners, were not discovered")

    def _inputs_heard(self, pubs) -> bool:
        """The reverse discovery too: each of the node's subscriptions on a topic of ``pubs`` sees a publisher."""
        topics = {p.topic_name for p in pubs}
        return all(s.get_publisher_count() > 0 for s in getattr(self.node, "subs", []) if s.topic_name in topics)

    def _outputs_heard(self) -> bool:
        out = getattr(self.node, "out", None)
        if out is None:  # not configured (a lifecycle test): nothing to publish yet
            return True
        return all(p.get_subscription_count() > 0 for p in out.pubs.values() if p.topic_name in self.received)

    def wait_for(self, cond, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.05)
        return False

    def close(self):
        self.ex.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)  # the spin thread has left before the nodes go
        self.node.destroy_node()
        self.peer.destroy_node()
        rclpy.shutdown(context=self.ctx)


def image_msg(img, stamp_ns, encoding="rgb8", frame_id="cam"):
    from sensor_msgs.msg import Image

    from ros2_circlat.imgcodec import image_fields

    f = image_fields(img, encoding)
    m = Image(
        height=f["height"],
        width=f["width"],
        encoding=f["encoding"],
        is_bigendian=f["is_bigendian"],
        step=f["step"],
        data=f["data"],
    )
    m.header.stamp.sec, m.header.stamp.nanosec = stamp_ns // 10**9, stamp_ns % 10**9
    m.header.frame_id = frame_id
    return m


@contextlib.contextmanager
def node_process(argv: list[str], probe_name: str, env: dict | None = None):
    """A node program started with ``argv`` (its stdout and stderr together, as text) and a probe node
    in a context of its own: yields (process, probe). On the way out the process is killed if it is
    still running, and the probe and its context go."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node(probe_name, context=ctx)
    try:
        yield proc, probe
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
