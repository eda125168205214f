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

"""Two cheaper accurate paths and a cheaper one pass, patched in without a code change: bfloat16
(CPU autocast) for the verified path (``registration.verified_latents``) or for the whole encoder,
and fewer re-placed candidates (``registration.RELAID`` 4 -> 2 or 3). ``speed`` times
``encode_pair`` of ``runs/acc.pt`` per variant (5 interleaved medians of 30); ``bench`` runs a
``circlat`` command under a variant.

    python3 experiments/bf16_relaid_probe.py speed base,bf16,r2,bf16r2
    python3 experiments/bf16_relaid_probe.py bench bf16all -- bench robustness --coil COIL20_DIR \\
        --coil-objects 1-10 --model default=models/circlat_robust.pt --model acc=runs/acc.pt \\
        --pairs 300 --families robot --seed 1000 --out runs/var_bf16all_1000 --quiet
"""

import sys
import time

import cv2
import numpy as np
import torch

from ros2_circlat import estimator as est_mod
from ros2_circlat import registration as reg

_real = reg.verified_latents
_real_run = est_mod.Estimator._run_encoder


def _f32(t: object) -> object:
    return t.float() if isinstance(t, torch.Tensor) and t.is_floating_point() else t


def bf16_latents(*a, **k) -> tuple:
    with torch.autocast("cpu", dtype=torch.bfloat16):
        za, zb, info = _real(*a, **k)
    return _f32(za), _f32(zb), {kk: _f32(v) for kk, v in info.items()}


def bf16_encoder(self, x: torch.Tensor) -> torch.Tensor:
    with torch.autocast("cpu", dtype=torch.bfloat16):
        return self.model.encode_latents(x).float()


def apply(variant: str) -> None:
    reg.verified_latents = bf16_latents if "bf16" in variant else _real
    est_mod.Estimator._run_encoder = bf16_encoder if "all" in variant else _real_run
    reg.RELAID = 2 if "r2" in variant else 3 if "r3" in variant else 4


if sys.argv[1] == "speed":
    torch.set_num_threads(2)
    img = np.zeros((128, 128, 3), np.uint8)
    cv2.ellipse(img, (64, 64), (30, 14), 20, 0, 360, (200, 120, 40), -1)
    cv2.circle(img, (80, 60), 6, (250, 250, 250), -1)
    cur = cv2.warpAffine(img, cv2.getRotationMatrix2D((64, 64), 40, 1.0), (128, 128))
    est = est_mod.Estimator("runs/acc.pt")
    variants = sys.argv[2].split(",")
    res: dict[str, list[float]] = {v: [] for v in variants}
    for _ in range(5):
        for v in variants:
            apply(v)
            for _ in range(5):
                est.encode_pair([img], [cur], readout={})
            ts = []
            for _ in range(30):
                t0 = time.perf_counter()
                est.encode_pair([img], [cur], readout={})
                ts.append(time.perf_counter() - t0)
            res[v].append(float(np.median(ts)) * 1e3)
    for v in variants:
        print(f"{v}: median of 5 medians {np.median(res[v]):.2f} ms {np.round(res[v], 2)}")
else:
    apply(sys.argv[2])
    from ros2_circlat.cli import main

    sys.exit(main(sys.argv[4:]))
