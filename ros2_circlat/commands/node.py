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
hands it over before argparse runs (:func:`ros2_circlat.cli.main`); this only lists it in the help.
``circlat dds-profile``: the path of the shipped Fast DDS profile for camera-sized images."""

from __future__ import annotations


def register(sub) -> None:
    sub.add_parser("node", help="run the ROS 2 node (arguments after `node` go to rclpy: --ros-args -p k:=v)")
    p = sub.add_parser(
        "dds-profile",
        help="print the shipped Fast DDS profile's path: export FASTRTPS_DEFAULT_PROFILES_FILE=$(circlat dds-profile)",
    )
    p.set_defaults(func=print_dds_profile)


def print_dds_profile(args) -> int:
    from pathlib import Path

    from ..errors import CirclatError
    from ..resources import dds_profile_path

    path = dds_profile_path()
    if not Path(path).is_file():
        raise CirclatError(f"the Fast DDS profile is not installed (looked for {path}).")
    print(path)
    return 0
