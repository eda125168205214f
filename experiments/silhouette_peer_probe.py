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

"""The second peer of ``crop:=mask`` and ``crop:=grabcut``: rules for the vote between the model, polar
correlation on the colour crops and polar correlation on the silhouettes, scored on the per-pair
estimates of ``circlat bench scenes`` (its JSON holds all three). Rules: the model alone, the
silhouette alone, ``fuse_peers`` (shipped), and "the silhouette unless model and colour agree". (A
view without a GrabCut mask counts here with the silhouette row's stand-in, the colour crops; the
bench's peer-check row keeps the model's estimate there.)

    python3 experiments/silhouette_peer_probe.py runs/val1/scenes.json runs/val6/scenes.json
"""

import json
import math
import sys

import numpy as np

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi
from ros2_circlat.classical import FUSE_DEG, fuse_peers


def folded(a: float, b: float) -> float:
    d = abs(float(wrap_pi(a - b)))
    return min(d, math.pi - d)


def half_turn_of(o: float, ref: float) -> float:
    return float(wrap_pi(o + math.pi)) if abs(float(wrap_pi(o + math.pi - ref))) < abs(float(wrap_pi(o - ref))) else o


def silhouette_unless_two_agree(m: float, c: float, s: float) -> float:
    tol = math.radians(FUSE_DEG)
    return half_turn_of(m if folded(m, c) < tol and folded(m, s) > tol else s, s)


for path in sys.argv[1:]:
    with open(path) as f:
        pp = json.load(f)["per_pair"]
    y = np.asarray(pp["yaw"])
    for crop in ("mask", "grabcut"):
        m = pp["estimates"][f"model, one pass | {crop}"]
        c = pp["estimates"][f"polar correlation | {crop}"]
        s = pp["estimates"][f"polar correlation on silhouette | {crop}"]
        rules = {
            "model": m,
            "silhouette": s,
            "fuse_peers": [fuse_peers(*v)[0] for v in zip(m, c, s)],
            "silhouette unless two agree": [silhouette_unless_two_agree(*v) for v in zip(m, c, s)],
        }
        row = "  ".join(f"{k} {e_pi(y, v).mean():.4f}/{e_2pi(y, v).mean():.4f}" for k, v in rules.items())
        print(f"{path} {crop}: {row}")
