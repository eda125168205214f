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

"""``circlat bag evaluate``: the estimator straight over a bag's pairs (no DDS), against its truth."""

from __future__ import annotations

import numpy as np

from ..angles import angle_error_summary
from ..errors import CirclatError
from ..estimator import Estimator
from .read import iter_triples


def evaluate_bag(bag, checkpoint, batch: int = 32, **topics) -> dict:
    est = Estimator(checkpoint)
    truth, yaw, amb, conf = [], [], [], []
    buf: list = []

    def flush():
        res = est.estimate([t.reference for t in buf], [t.current for t in buf])
        truth.extend(t.yaw for t in buf)
        yaw.extend(res.yaw)
        amb.extend(res.ambiguous)
        conf.extend(res.confidence)
        buf.clear()

    for tr in iter_triples(bag, **topics):
        if tr.yaw is None:
            raise CirclatError(f"bag {bag} has no ground-truth topic; bag evaluate needs one.")
        buf.append(tr)
        if len(buf) == batch:
            flush()
    if buf:
        flush()
    if not truth:
        raise CirclatError(f"bag {bag} holds no complete pairs.")
    s = angle_error_summary(np.array(truth), np.array(yaw))
    s.update(
        ambiguous_rate=float(np.mean(amb)),
        mean_confidence=float(np.mean(conf)),
        bag=str(bag),
        checkpoint=str(checkpoint),
    )
    return s


def format_summary(s: dict) -> str:
    keys = [
        ("n", "pairs"),
        ("E_2pi", "E_2pi"),
        ("E_pi", "E_pi"),
        ("median_deg", "median deg"),
        ("within_5", "<=5 deg"),
        ("flip_rate", "flip rate"),
        ("ambiguous_rate", "ambiguous"),
    ]
    head = "| " + " | ".join(h for _, h in keys) + " |"
    row = "| " + " | ".join(str(s[k]) if k == "n" else f"{s[k]:.4f}" for k, _ in keys) + " |"
    return "\n".join([head, "|" + "---|" * len(keys), row])
