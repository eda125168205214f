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

"""Probe: would agreement with the classical peers on the same crop make the crop:=depth confidence
say when it failed? AUROC for "grasp within 10 degrees" on `circlat bench scenes` per-pair JSON.

    circlat bench scenes SCENES_VAL --out runs/scenes_val
    python3 experiments/depth_confidence_probe.py runs/scenes_val/scenes.json
"""

import json
import sys

import numpy as np

from ros2_circlat.angles import wrap_pi
from ros2_circlat.metrics import auroc

with open(sys.argv[1]) as f:
    pp = json.load(f)["per_pair"]
t = np.asarray(pp["yaw"])
E = {k: np.asarray(v) for k, v in pp["estimates"].items()}
for crop in ("depth", "mask"):
    m, pr = E[f"model, one pass | {crop}"], E[f"polar correlation | {crop}"]
    conf = np.asarray(pp["confidence"][f"model, one pass | {crop}"])
    deg = np.degrees(np.abs(wrap_pi(m - t)))
    good = np.minimum(deg, 180 - deg) <= 10

    def folded(a, b):
        x = np.degrees(np.abs(wrap_pi(a - b)))
        return np.minimum(x, 180 - x)

    agree = folded(m, pr)
    print(crop, "confidence", round(auroc(conf, good), 3))
    print(crop, "agreement with polar (folded)", round(auroc(-agree, good), 3))
    for s in (2.0, 5.0, 10.0):
        print(crop, f"confidence x exp(-agreement/{s})", round(auroc(conf * np.exp(-agree / s), good), 3))
    if crop == "depth":
        ph = E["polar correlation on height | depth"]
        a2 = np.minimum(folded(m, pr), folded(m, ph))
        print(crop, "confidence x exp(-min agreement/5)", round(auroc(conf * np.exp(-a2 / 5), good), 3))
        a3 = folded(m, pr) + folded(m, ph)
        print(crop, "confidence x exp(-sum agreement/5)", round(auroc(conf * np.exp(-a3 / 5), good), 3))
