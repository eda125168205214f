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

"""``circlat node``: the ROS 2 node. Everything after ``node`` goes to rclpy, so the entry point
hands it over before argparse runs (:func:`ros2_circlat.cli.main`); this only lists it in the help."""

from __future__ import annotations


def register(sub) -> None:
    sub.add_parser("node", help="run the ROS 2 node (arguments after `node` go to rclpy: --ros-args -p k:=v)")
