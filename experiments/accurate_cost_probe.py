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

"""Where the accurate path's time goes (issue 39's 10 ms target): one 128 px pair (an ellipse and a
spot, the current view turned 40 degrees) through ``encode_pair`` of an accurate checkpoint, and its
parts timed alone on the same normalised inputs: the mask head over the quarter turns (and the head's
convolutions on the 8 images alone), the features, both views' polar stacks, ``verified_latents``
and the ``register`` calls inside it; the one-pass model beside. Medians of 30.

    python3 experiments/accurate_cost_probe.py runs/acc.pt models/circlat_robust.pt [--threads 2]
"""

import argparse
import time

import cv2
import numpy as np
import torch

from ros2_circlat import registration as reg
from ros2_circlat.estimator import Estimator

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("accurate")
ap.add_argument("one_pass")
ap.add_argument("--threads", type=int, default=2)
a = ap.parse_args()
torch.set_num_threads(a.threads)


def median_ms(fn, n=30):
    for _ in range(5):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e3


img = np.zeros((128, 128, 3), np.uint8)
cv2.ellipse(img, (64, 64), (30, 14), 20, 0, 360, (200, 120, 40), -1)
cv2.circle(img, (80, 60), 6, (250, 250, 250), -1)
cur = cv2.warpAffine(img, cv2.getRotationMatrix2D((64, 64), 40, 1.0), (128, 128))
est, one = Estimator(a.accurate), Estimator(a.one_pass)
enc = est.model.encoder
rows = {
    "encode_pair, accurate": median_ms(lambda: est.encode_pair([img], [cur])),
    "encode_pair, one pass": median_ms(lambda: one.encode_pair([img], [cur])),
}
x = est.model.normalise(est._inputs([img, cur]))
with torch.inference_mode():
    rows["mask head over the quarter turns (inference_placement)"] = median_ms(lambda: enc.inference_placement(x))
    rows["  the head's convolutions on the 8 turned images alone"] = median_ms(lambda: enc.mask(torch.cat([x] * 4)))
    pf, c, r = enc.inference_placement(x)
    rows["features"] = median_ms(lambda: enc._features(x, pf))
    f = enc._features(x, pf)
    rows["polar stacks of both views"] = median_ms(lambda: enc._polar_stack(f, c, r))
    rows["verified_latents (all of the above but the encoder's preprocessing)"] = median_ms(
        lambda: reg.verified_latents(enc, x[:1], x[1:], enc.cfg.inference.verify_candidates)
    )
    spent = []
    real = reg.register

    def timed(*args, **kw):
        t0 = time.perf_counter()
        out = real(*args, **kw)
        spent.append(time.perf_counter() - t0)
        return out

    reg.register = timed
    for _ in range(30):
        reg.verified_latents(enc, x[:1], x[1:], enc.cfg.inference.verify_candidates)
    reg.register = real
    rows["  register (every candidate at once)"] = float(np.median(spent)) * 1e3
for k, v in rows.items():
    print(f"{k:<75} {v:6.2f} ms")
