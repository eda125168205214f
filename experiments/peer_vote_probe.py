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

"""Rules for the peer check's vote between the model, polar correlation on the colour crops and polar
correlation on a second pair (the object's shape: silhouettes here), on validation pairs only:

- rendered scenes: the per-pair estimates of ``circlat bench scenes`` (its JSON holds all three, on
  the renderer's masks);
- COIL-20 objects 1-10 at the bench's clean, background and robot levels (seeds 1000, 2000, 300
  pairs a level), each view's mask grown or shrunk and shifted by up to 4 px as ``bench
  robustness``'s ``mask +-4 px`` rows.

The angle: the model's unless both peers agree ("vote"), or the shape's unless the model and the
colour peer agree ("shape", shipped); the half turn: the shape's, or that of two of the three
("majority", shipped). Prints E_2pi / E_pi per set.

    python3 experiments/peer_vote_probe.py COIL20_DIR runs/val1/scenes.json runs/val6/scenes.json
"""

import json
import math
import sys

import cv2
import numpy as np

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import LatentMethod, coil_pairs, level_bank, node_crop_and_silhouettes
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.classical import FUSE_DEG, PEER_SIZE, polar_phase_correlation
from ros2_circlat.data.perturb import sweep_families
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.metrics import e_2pi, e_pi

TOL = math.radians(FUSE_DEG)


def folded(a: float, b: float) -> float:
    d = abs(float(wrap_pi(a - b)))
    return min(d, math.pi - d)


def near(a: float, b: float) -> bool:
    return abs(float(wrap_pi(a - b))) <= abs(float(wrap_pi(a + math.pi - b)))


def rule(m: float, c: float, s: float, angle: str, half: str) -> float:
    if angle == "vote":
        out = s if folded(c, s) < TOL and folded(m, c) > TOL else m
    else:
        out = m if folded(m, c) < TOL and folded(m, s) > TOL else s
    ok = near(out, s) if half == "shape" else sum(near(out, v) for v in (m, c, s)) >= 2
    return float(wrap_pi(out if ok else out + math.pi))


def fit(im: np.ndarray) -> np.ndarray:
    return cv2.resize(im, (PEER_SIZE, PEER_SIZE), interpolation=cv2.INTER_AREA)


sets: dict[str, list[tuple[float, float, float, float]]] = {}  # truth, model, colour, shape
for path in sys.argv[2:]:
    with open(path) as f:
        pp = json.load(f)["per_pair"]
    est = pp["estimates"]
    sets[path] = list(
        zip(
            pp["yaw"],
            est["model, one pass | mask"],
            est["polar correlation | mask"],
            est["polar correlation on silhouette | mask"],
        )
    )
model, _ = load_checkpoint("models/circlat_robust.pt")
method = LatentMethod(model, crop="mask-noisy")
srcs = coil_sources(sys.argv[1], objects=list(range(1, 11)))
bank = texture_bank("test")
for seed in (1000, 2000):
    for fam, levels in sweep_families().items():
        if fam not in ("clean", "background", "robot"):
            continue
        for _, p in levels:
            pairs = coil_pairs(srcs, p, 300, seed, level_bank(bank, p))
            yaw = method(pairs)["subbin"]
            (ra, rs), (ca, cs) = (
                node_crop_and_silhouettes(pairs.ref, pairs.ref_mask, "mask-noisy"),
                node_crop_and_silhouettes(pairs.cur, pairs.cur_mask, "mask-noisy"),
            )
            for k in range(len(yaw)):
                if rs[k] is not None and cs[k] is not None:
                    sets.setdefault(f"COIL-20 {fam}", []).append(
                        (
                            float(pairs.alpha[k]),
                            float(yaw[k]),
                            polar_phase_correlation(fit(ra[k]), fit(ca[k])),
                            polar_phase_correlation(fit(rs[k]), fit(cs[k])),
                        )
                    )
for name, rows in sets.items():
    t = np.array([r[0] for r in rows])

    def score(v: list[float], t: np.ndarray = t) -> str:
        return f"{e_2pi(t, v).mean():.4f}/{e_pi(t, v).mean():.4f}"

    cells = [f"model {score([r[1] for r in rows])}", f"colour {score([r[2] for r in rows])}"]
    cells.append(f"shape {score([r[3] for r in rows])}")
    for angle in ("vote", "shape"):
        for half in ("shape", "majority"):
            cells.append(f"{angle}+{half} {score([rule(*r[1:], angle, half) for r in rows])}")
    print(f"{name} ({len(rows)} pairs): " + "  ".join(cells))
