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

"""``circlat demo``: the shipped model on the sample bag, over DDS.

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations


def _demo(a):
    from ..node.demo import main_demo

    main_demo(
        model=a.model,
        bag=a.bag,
        rate=a.rate,
        plots=a.plots,
        timeout=a.timeout,
        crop=a.crop,
        confidence_threshold=a.confidence_threshold,
    )


def register(sub) -> None:
    d = sub.add_parser("demo", help="the shipped model on the sample bag, over DDS, with a summary")
    d.add_argument("--model", help="checkpoint (default: the shipped models/circlat_robust.pt)")
    d.add_argument("--bag", help="bag of pairs (default: bags/synth_n5_pairs)")
    d.add_argument("--rate", type=float, default=1.0, help="playback rate multiplier")
    d.add_argument("--plots", metavar="DIR", help="save true-vs-estimated and pair PNGs here")
    d.add_argument("--timeout", type=float, default=180.0)
    d.add_argument(
        "--crop",
        choices=("auto", "none", "depth", "grabcut"),
        default="auto",
        help="the node's crop: auto (default: depth where the bag has depth images, as bags/scenes_rgbd); "
        "grabcut for colour alone",
    )
    d.add_argument(
        "--confidence-threshold",
        type=float,
        help="the node's confidence_threshold (default: the node's; -1 publishes every angle)",
    )
    d.set_defaults(func=_demo)
