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

"""Probe: fusions of the crop:=depth estimates of `circlat bench scenes` (per-pair JSON) on a validation set."""

import json
import sys

import numpy as np

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi

res = json.load(open(sys.argv[1]))
pp = res["per_pair"]
t = np.asarray(pp["yaw"])
E = {k: np.asarray(v) for k, v in pp["estimates"].items()}
conf = np.asarray(pp["confidence"]["model, one pass | depth"])
m, pr, ph = E["model, one pass | depth"], E["polar correlation | depth"], E["polar correlation on height | depth"]


def show(name, est):
    print(f"{name:48s} E_pi {e_pi(t, est).mean():.4f}  E_2pi {e_2pi(t, est).mean():.4f}")


def d(a, b):
    return np.abs(wrap_pi(a - b))


def fold(a, b):  # distance modulo a half turn (E_pi's sense)
    x = d(a, b)
    return np.minimum(x, np.pi - x)


for k in ("model, one pass | depth", "polar correlation | depth", "polar correlation on height | depth"):
    show(k, E[k])
cands = np.stack([m, pr, ph])
# the candidate nearest the other two (modulo a half turn), then the model's own half turn where it is one
score = np.stack([fold(c, cands).sum(0) for c in cands])
pick = cands[np.argmin(score, 0), np.arange(len(t))]
show("medoid of three (folded)", pick)
agree = fold(pr, ph) < np.radians(5)
show("model unless the two polars agree and it does not", np.where(agree & (fold(m, pr) > np.radians(5)), ph, m))
for thr in (0.2, 0.4, 0.6):
    show(f"model if confidence > {thr} else height polar", np.where(conf > thr, m, ph))
oracle = cands[np.argmin(np.stack([fold(c, t) for c in cands]), 0), np.arange(len(t))]
show("oracle of three", oracle)
# the model's angle, its half turn decided by the height map's polar correlation
flip = d(m + np.pi, ph) < d(m, ph)
show("model, half turn from the height polar", np.where(flip, m + np.pi, m))
show("polar rgb, half turn from the height polar", np.where(d(pr + np.pi, ph) < d(pr, ph), pr + np.pi, pr))
# the half turn by the majority of the two polars (height and colour), the model's angle kept
votes = (d(m + np.pi, ph) < d(m, ph)).astype(int) + (d(m + np.pi, pr) < d(m, pr)).astype(int)
show("model, half turn if both polars say so", np.where(votes == 2, m + np.pi, m))
mm, pm = E["model, one pass | mask"], E["polar correlation | mask"]
show("crop:=mask: model", mm)
show("crop:=mask: model, half turn if the colour polar says so", np.where(d(mm + np.pi, pm) < d(mm, pm), mm + np.pi, mm))
