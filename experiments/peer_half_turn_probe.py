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

"""Does the colour peer settle the half turn with a crop? From a `circlat bench scenes --out DIR` run.

    python3 experiments/peer_half_turn_probe.py runs/scenes_val_bench/scenes.json

For the model's one pass and accurate path on the mask and depth crops: E_2pi and E_pi as they are,
turned by half a turn wherever polar correlation on the same crops lies nearer the half turn, and only
where it lies within 20 degrees of it; polar correlation's own beside them. On the validation scenes
(seed 1): every variant within a few half turns of 400 of the others (docs/experiments.md).
"""

import json
import sys

import numpy as np

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi


def main(path: str) -> None:
    d = json.load(open(path))
    est = {k: np.array(v) for k, v in d["per_pair"]["estimates"].items()}
    t = np.array(d["per_pair"]["yaw"])

    def row(name, y):
        print(f"{name:52s} E_2pi {e_2pi(t, y).mean():.4f} E_pi {e_pi(t, y).mean():.4f}")

    for crop in ("mask", "depth"):
        p = est[f"polar correlation | {crop}"]
        for m in ("model, one pass", "model, accurate"):
            y = est[f"{m} | {crop}"]
            row(f"{m} | {crop}", y)
            nearer = np.abs(wrap_pi(p - y - np.pi)) < np.abs(wrap_pi(p - y))
            row("  turned where polar correlation is nearer the half turn", np.where(nearer, wrap_pi(y + np.pi), y))
            close = np.abs(wrap_pi(p - y - np.pi)) < np.radians(20)
            row("  turned where it is within 20 degrees of it", np.where(close, wrap_pi(y + np.pi), y))
        row(f"polar correlation | {crop}", p)


if __name__ == "__main__":
    main(sys.argv[1])
