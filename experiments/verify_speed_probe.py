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

"""What a verified pair costs, checkpoint against checkpoint: ``Estimator.estimate`` on real robot-level
pairs (unseen COIL-20 objects 11-20, 128 px frames), one pair at a time, the checkpoints alternating
round by round; the median over rounds of each round's mean time a pair.

    python3 scripts/verify_speed_probe.py CKPT [CKPT ...] --coil COIL20_DIR [--threads 2] [--rounds 7] [--pairs 20]
"""

import argparse
import statistics
import time
from pathlib import Path

import torch

from ros2_circlat.bench.robustness import coil_pairs
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.estimator import Estimator

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("checkpoints", nargs="+")
ap.add_argument("--coil", required=True)
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--rounds", type=int, default=7)
ap.add_argument("--pairs", type=int, default=20)
a = ap.parse_args()
torch.set_num_threads(a.threads)
pairs = coil_pairs(coil_sources(a.coil, objects=list(range(11, 21))), ROBOT, a.pairs, 0, texture_bank("test"))
ests = {Path(c).name: Estimator(c) for c in a.checkpoints}
for e in ests.values():
    e.warm_up()
times: dict[str, list[float]] = {k: [] for k in ests}
for _ in range(a.rounds):
    for k, e in ests.items():
        t = time.perf_counter()
        for ref, cur in zip(pairs.ref, pairs.cur):
            e.estimate([ref], [cur])
        times[k].append((time.perf_counter() - t) / len(pairs.ref) * 1e3)
print(f"| checkpoint | ms a pair, median of {a.rounds} rounds | rounds |")
print("|---|---|---|")
for k, v in times.items():
    print(f"| {k} | {statistics.median(v):.1f} | {', '.join(f'{x:.1f}' for x in v)} |")
