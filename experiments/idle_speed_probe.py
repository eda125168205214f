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

"""Why a pair costs more in the node than in `circlat bench speed`'s offline rows (issue 12): the
node encodes a pair every 16.7 ms at 60 Hz and its threads sleep in between, the offline rows encode
back to back. This encodes one pair of 128 px frames as the node does (one torch thread; with
``parallel_pair`` the second image on the estimator's helper thread) after each of four waits:
none (back to back), ``--gap`` ms asleep (as between camera frames), ``--gap`` ms of this thread
spinning (its core kept busy; the helper's still idle), and ``--gap`` ms of this thread polling with
``os.sched_yield`` (what the node's ``spin_wait_ms`` does), alternating, median of ``--rounds``
rounds of ``--pairs`` pairs; encode time as the node's diagnostics report it (``encode_ms``).

``--cpu-dma-latency``: hold /dev/cpu_dma_latency at 0 us while measuring (root only: Linux PM QoS, the
usual real-time tuning; the kernel then idles its cores by polling instead of halting them, so a
slow wake that remains is not the guest's idle states).

    python3 experiments/idle_speed_probe.py models/circlat_robust.pt [--gap 12] [--rounds 3] [--pairs 100]
        [--cpu-dma-latency]
"""

import argparse
import os
import struct
import time

import numpy as np
import torch

from ros2_circlat.estimator import Estimator

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("checkpoint")
ap.add_argument("--gap", type=float, default=12.0, help="ms between pairs")
ap.add_argument("--rounds", type=int, default=3)
ap.add_argument("--pairs", type=int, default=100)
ap.add_argument("--cpu-dma-latency", action="store_true", help="hold /dev/cpu_dma_latency at 0 (root)")
a = ap.parse_args()
if a.cpu_dma_latency:  # held while this process lives (the kernel drops the request when the file closes)
    qos_fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    os.write(qos_fd, struct.pack("i", 0))
torch.set_num_threads(1)  # the node's threads:=0 on 2 cores
estimators = {
    "parallel_pair (the node's default)": Estimator(a.checkpoint, parallel_pair=True),
    "one thread, one batch of two": Estimator(a.checkpoint, parallel_pair=False),
}
frames = list(np.random.default_rng(0).integers(0, 255, (2, 128, 128, 3), dtype=np.uint8))


def spin(s: float) -> None:
    t = time.perf_counter()
    while time.perf_counter() - t < s:
        pass


def yield_spin(s: float) -> None:
    t = time.perf_counter()
    while time.perf_counter() - t < s:
        os.sched_yield()


waits = {
    "back to back": None,
    f"{a.gap:g} ms asleep": lambda: time.sleep(a.gap / 1e3),
    f"{a.gap:g} ms spinning": lambda: spin(a.gap / 1e3),
    f"{a.gap:g} ms polling (sched_yield)": lambda: yield_spin(a.gap / 1e3),
}
for est in estimators.values():
    for _ in range(20):
        est.encode_pair(frames[:1], frames[1:])
got: dict = {}
for _ in range(a.rounds):
    for name, est in estimators.items():
        for wname, wait in waits.items():
            ms = []
            for _ in range(a.pairs):
                if wait is not None:
                    wait()
                tm: dict = {}
                est.encode_pair(frames[:1], frames[1:], tm)
                ms.append(tm["encode_ms"])
            got.setdefault((name, wname), []).append(float(np.median(ms)))
print(f"encode of one pair, ms: median of {a.rounds} rounds (each the median of {a.pairs} pairs)\n")
print("| estimator | " + " | ".join(waits) + " |")
print("|---|" + "---|" * len(waits))
for name in estimators:
    cells = [f"{np.median(got[(name, w)]):.2f} ({', '.join(f'{v:.2f}' for v in got[(name, w)])})" for w in waits]
    print(f"| {name} | " + " | ".join(cells) + " |")
for est in estimators.values():
    est.close()
