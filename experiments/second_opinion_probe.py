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


"""Probe: the default model and the table-top model on the same pairs, and rules that pick one's answer
per pair by their confidences: the surer one, the table-top model's where it is surer by a margin, and
that only where the default is unsure (asked below a confidence). Validation: scenes folders, COIL-20
objects 1-10 at the robot level (seeds 1000, 2000), the clean photographs of test/test_real_images.py.

python3 experiments/second_opinion_probe.py SCENES1,SCENES6 COIL20_DIR [--accurate]
(--accurate: both models' accurate exports, runs/acc.pt and runs/acc_tt.pt, `circlat export ... --set
mask_rotations=4 --set verify_candidates=6`)"""

import math
import sys
from pathlib import Path

import numpy as np

from ros2_circlat.bench.robustness import coil_pairs, level_bank
from ros2_circlat.data.perturb import sweep_families
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.estimator import Estimator
from ros2_circlat.metrics import e_pi

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from test_real_images import DISCS, disc, view  # noqa: E402


def report(name, a: Estimator, b: Estimator, ref, cur, t) -> None:
    t = np.asarray(t)
    ra, rb = a.estimate(ref, cur), b.estimate(ref, cur)
    ya, yb, ca, cb = (np.asarray(v) for v in (ra.yaw, rb.yaw, ra.confidence, rb.confidence))
    row = [f"{name:12s} default {e_pi(t, ya).mean():.4f} table-top {e_pi(t, yb).mean():.4f}"]
    row.append(f"surer {e_pi(t, np.where(cb > ca, yb, ya)).mean():.4f}")
    for m in (0.1, 0.2):
        row.append(f"surer by {m} {e_pi(t, np.where(cb > ca + m, yb, ya)).mean():.4f}")
    for g in (0.3, 0.5, 0.7):
        ask = ca < g
        row.append(f"asked under {g} {e_pi(t, np.where(ask & (cb > ca + 0.1), yb, ya)).mean():.4f} ({ask.mean():.2f})")
    print("  ".join(row))


def main() -> None:
    scenes, coil = sys.argv[1].split(","), sys.argv[2]
    acc = "--accurate" in sys.argv
    a = Estimator("runs/acc.pt" if acc else "models/circlat_robust.pt")
    b = Estimator("runs/acc_tt.pt" if acc else "models/circlat_tabletop.pt")
    rng = np.random.default_rng(0)
    ref, cur, t = [], [], []
    for name, centre, radius in DISCS:
        patch, mask = disc(name, centre, radius)
        for _ in range(24):
            a0, turn = rng.uniform(0, 360), rng.uniform(-180, 180)
            ref.append(view(patch, mask, a0))
            cur.append(view(patch, mask, a0 + turn))
            t.append(math.radians(turn))
    report("photographs", a, b, ref, cur, t)
    for src in scenes:
        ref, cur, t = [], [], []
        for s in load_scenes(src)["scenes"]:
            v = {k: read_view(src, s["scene"], k) for k in "ab"}
            if all((v[k][2] == 1).any() for k in "ab"):
                ref.append(v["a"][0])
                cur.append(v["b"][0])
                t.append(float(s["yaw"]))
        report(Path(src).name, a, b, ref, cur, t)
    p = sweep_families()["robot"][0][1]
    srcs = coil_sources(coil, objects=list(range(1, 11)))
    for seed in (1000, 2000):
        pr = coil_pairs(srcs, p, 200, seed, level_bank(texture_bank("test"), p))
        report(f"COIL {seed}", a, b, list(pr.ref), list(pr.cur), pr.alpha)


if __name__ == "__main__":
    main()
