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

"""Is checkpoint B better than checkpoint A on fresh pairs? A paired comparison with a bootstrap interval.

    python3 scripts/paired_check.py A.pt B.pt --coil COIL20_DIR [--seeds 20 21 22 23 24] [--pairs 200]

Robot-level pairs of unseen COIL-20 objects 11-20 (``coil_pairs``, test textures; other seeds than the
bench's), each model run as the node runs it (``LatentMethod``: its own inference settings), eq. 7 as
written. Prints E_pi and E_2pi of both on the same pairs, per seed and pooled, and the 95 % paired
bootstrap interval (2000 resamples of the pairs) of the pooled difference B - A.
"""

import argparse

import numpy as np
import torch

from ros2_circlat.angles import e_2pi, e_pi
from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, texture_bank

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("a")
ap.add_argument("b")
ap.add_argument("--coil", required=True)
ap.add_argument("--seeds", type=int, nargs="+", default=[20, 21, 22, 23, 24])
ap.add_argument("--pairs", type=int, default=200)
args = ap.parse_args()
torch.set_num_threads(2)
srcs = coil_sources(args.coil, objects=list(range(11, 21)))
bank = texture_bank("test")
methods = [LatentMethod(load_checkpoint(p)[0].eval(), 0.1) for p in (args.a, args.b)]
errs: list[list[tuple[np.ndarray, np.ndarray]]] = [[], []]
for s in args.seeds:
    ps = coil_pairs(srcs, ROBOT, args.pairs, s, bank)
    for k, m in enumerate(methods):
        y = m(ps)["eq7"]
        errs[k].append((e_pi(ps.alpha, y), e_2pi(ps.alpha, y)))
    print(f"seed {s}: E_pi {errs[0][-1][0].mean():.4f} (A) / {errs[1][-1][0].mean():.4f} (B)")
n = sum(len(e[0]) for e in errs[0])
idx = np.random.default_rng(0).integers(0, n, (2000, n))  # the same resamples for both errors
for j, name in ((0, "E_pi"), (1, "E_2pi")):
    a, b = (np.concatenate([e[j] for e in errs[k]]) for k in (0, 1))
    d = b[idx].mean(1) - a[idx].mean(1)
    print(
        f"{name}, {len(a)} pairs: A {a.mean():.4f}, B {b.mean():.4f}; B - A 95 % interval "
        f"[{np.percentile(d, 2.5):+.4f}, {np.percentile(d, 97.5):+.4f}]"
    )
