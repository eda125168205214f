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

"""The node's publish stage alone: the outputs of one pair with one subscriber on ``rotation`` (as the
speed bench listens), ``node_outputs.Outputs`` of an earlier commit against the working tree's.

    git show a3fc325:ros2_circlat/node_outputs.py > /tmp/old_outputs.py
    python3 scripts/outputs_probe.py /tmp/old_outputs.py

Both publish on one node (own ROS domain, localhost); 5 alternating rounds of 1000 pairs, the median
time of ``confidence``, ``orientation`` and ``angles`` per pair.
"""

import importlib.util
import os
import statistics
import sys
import time

os.environ.setdefault("ROS_DOMAIN_ID", "87")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import rclpy  # noqa: E402
from geometry_msgs.msg import QuaternionStamped  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from ros2_circlat.node_outputs import Outputs  # noqa: E402


def one_pair(out, header) -> None:
    out.confidence(header, 0.9, 0.8, False)
    out.orientation(header, "z", 0.3, 0.3)
    out.angles(0.3, 0.3)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    import ros2_circlat  # noqa: F401  # the old file's relative imports resolve inside the package

    spec = importlib.util.spec_from_file_location("ros2_circlat._old_outputs", sys.argv[1])
    old = importlib.util.module_from_spec(spec)
    sys.modules["ros2_circlat._old_outputs"] = old
    spec.loader.exec_module(old)
    rclpy.init()
    node = rclpy.create_node("outputs_probe", namespace="/probe")
    node.create_subscription(QuaternionStamped, "/probe/rotation", lambda _m: None, 10)
    outs = {"before": old.Outputs(node), "now": Outputs(node)}
    time.sleep(1.0)  # discovery
    header = Header()
    res: dict[str, list[float]] = {k: [] for k in outs}
    for _ in range(5):
        for name, out in outs.items():
            for _ in range(50):
                one_pair(out, header)
            ts = []
            for _ in range(1000):
                t0 = time.perf_counter()
                one_pair(out, header)
                ts.append(time.perf_counter() - t0)
            res[name].append(statistics.median(ts) * 1e6)
    for name, v in res.items():
        runs = ", ".join(f"{x:.1f}" for x in v)
        print(f"{name}: {statistics.median(v):.1f} us a pair, median of 5 rounds ({runs})")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
