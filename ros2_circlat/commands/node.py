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
``circlat dds-profile``: the path of the shipped Fast DDS profile for camera-sized images. ``circlat ask``:
one pair's answer from a running node (:class:`~ros2_circlat.node.client.PairClient`)."""

from __future__ import annotations


def register(sub) -> None:
    sub.add_parser("node", help="run the ROS 2 node (arguments after `node` go to rclpy: --ros-args -p k:=v)")
    p = sub.add_parser(
        "dds-profile",
        help="print the shipped Fast DDS profile's path: export FASTRTPS_DEFAULT_PROFILES_FILE=$(circlat dds-profile)",
    )
    p.set_defaults(func=print_dds_profile)
    c = sub.add_parser(
        "dds-clean",
        help="remove the stale Fast DDS shared-memory files in /dev/shm (of killed processes; never a live one's)",
    )
    c.add_argument("--dry-run", action="store_true", help="list them only")
    c.set_defaults(func=dds_clean)
    p = sub.add_parser("ask", help="one pair's yaw, grasp and confidence from a running node (pair mode)")
    p.add_argument("reference", help="the reference view (an image file)")
    p.add_argument("current", help="the current view")
    p.add_argument("--namespace", default="/circlat", help="the node's namespace (its input and output topics)")
    p.add_argument("--node-name", default="circlat_node")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node and its answer")
    p.set_defaults(func=ask)


def ask(args) -> int:
    import math

    import cv2

    from ..errors import CirclatError
    from ..node.client import PairClient

    images = []
    for path in (args.reference, args.current):
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            raise CirclatError(f"{path} is not an image file OpenCV can read.")
        images.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    with PairClient(args.namespace, args.node_name) as client:
        try:
            a = client.estimate(images[0], images[1], timeout=args.timeout)
        except TimeoutError as e:
            raise CirclatError(str(e)) from None
    flags = ", ambiguous (half turn)" if a.ambiguous else ""
    if a.yaw is None or a.grasp is None:
        print(f"confidence {a.confidence:.3f} is under the node's confidence_threshold: no angle{flags}")
        return 1
    print(
        f"yaw {math.degrees(a.yaw):.2f} deg, grasp {math.degrees(a.grasp):.2f} deg (REP 103), "
        f"confidence {a.confidence:.3f}, peak {a.peak:.3f}{flags}"
    )
    return 0


def dds_clean(args) -> int:
    from ..node.shm import SHM, clean_stale, stale_files

    if args.dry_run:
        files = stale_files()
        for f in files:
            print(f)
        print(f"{len(files)} stale Fast DDS files in {SHM}")
        return 0
    n, freed = clean_stale()
    print(f"removed {n} stale Fast DDS files from {SHM} ({freed / 2**20:.1f} MiB)")
    return 0


def print_dds_profile(args) -> int:
    from pathlib import Path

    from ..errors import CirclatError
    from ..resources import dds_profile_path

    path = dds_profile_path()
    if not Path(path).is_file():
        raise CirclatError(f"the Fast DDS profile is not installed (looked for {path}).")
    print(path)
    return 0
