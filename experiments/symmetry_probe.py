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

"""Does the confidence flag an object whose turn cannot be seen? Two identical views of a drawn body
of revolution (a disc from above, a shaded cylinder from the side) for each model: the yaw and the
confidence it publishes (a real "no turn" gets the same answer).

    python3 scripts/symmetry_probe.py models/circlat_robust.pt models/circlat_n3.pt
"""

import sys

import cv2
import numpy as np

from ros2_circlat.estimator import Estimator


def disc(size: int = 128) -> np.ndarray:
    im = np.full((size, size, 3), 20, np.uint8)
    cv2.circle(im, (size // 2, size // 2), 30, (180, 180, 180), -1, lineType=cv2.LINE_AA)
    return im


def cylinder(size: int = 128) -> np.ndarray:
    im = np.zeros((size, size, 3), np.uint8)
    for x in range(44, 84):  # a shaded vertical cylinder seen from the side
        im[30:98, x] = int(60 + 140 * np.sin(np.pi * (x - 44) / 40))
    return im


if len(sys.argv) < 2:
    sys.exit(__doc__)
print("| model | view | yaw deg | confidence | ambiguous |")
print("|---|---|---|---|---|")
for path in sys.argv[1:]:
    est = Estimator(path)
    for name, im in (("disc from above", disc()), ("cylinder from the side", cylinder())):
        r = est.estimate([im], [im])
        print(f"| {path} | {name} | {np.degrees(r.yaw[0]):.1f} | {r.confidence[0]:.3f} | {bool(r.ambiguous[0])} |")
