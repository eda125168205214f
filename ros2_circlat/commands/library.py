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

"""``circlat library``: the object library of the node's library mode (section 4).

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations


def _library_build(a):
    from ..estimator import Estimator
    from ..library import library_from_folder, save_library

    lib = library_from_folder(Estimator(a.checkpoint), a.images, a.pose)
    save_library(lib, a.out)
    print(f"wrote {a.out}: {len(lib['names'])} objects, R={lib['R']}")


def register(sub) -> None:
    lb = sub.add_parser("library", help="object library for the node's library mode (section 4)")
    ls = lb.add_subparsers(dest="library_cmd", required=True)
    b = ls.add_parser("build", help="encode each object's default-pose image")
    b.add_argument("--checkpoint", required=True)
    b.add_argument("--images", required=True, help="a pose-set folder, or a folder of <object>.png images")
    b.add_argument("--pose", type=int, default=0, help="pose-set input: which pose is the default")
    b.add_argument("--out", required=True, help="library file (.npz)")
    b.set_defaults(func=_library_build)
