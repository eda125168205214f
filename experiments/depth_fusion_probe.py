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

"""Probe: fusions of the crop:=depth estimates of `circlat bench scenes` (per-pair JSON) on a validation set.

circlat bench scenes SCENES_VAL --out runs/scenes_val
python3 experiments/depth_fusion_probe.py runs/scenes_val/scenes.json
"""

import json
import sys

import numpy as np

from ros2_circlat.angles import wrap_pi
from ros2_circlat.metrics import auroc, e_2pi, e_pi

with open(sys.argv[1]) as f:
    res = json.load(f)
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
flip = d(mm + np.pi, pm) < d(mm, pm)
show("crop:=mask: model, half turn if the colour polar says so", np.where(flip, mm + np.pi, mm))
# the medoid's angle with the half turn of the rule above (both polars), and with the height polar's
votes_p = (d(pick + np.pi, ph) < d(pick, ph)).astype(int) + (d(pick + np.pi, pr) < d(pick, pr)).astype(int)
show("medoid, half turn if both polars say so", np.where(votes_p == 2, pick + np.pi, pick))
show("medoid, half turn from the height polar", np.where(d(pick + np.pi, ph) < d(pick, ph), pick + np.pi, pick))
# the confidence of the published medoid: the model's, times exp(-d / 5 deg), d the summed folded
# disagreement with the two others of (a) the model's estimate (the node's peer check), (b) the medoid

fused = np.where(votes_p == 2, pick + np.pi, pick)
err = np.degrees(fold(fused, t))
ok = err <= 10
fa = np.exp(-np.degrees(fold(m, pr) + fold(m, ph)) / 5)
others = np.degrees(score[np.argmin(score, 0), np.arange(len(t))])
fb = np.exp(-others / 5)
for name, c in (("model's agreement", conf * fa), ("medoid's agreement", conf * fb)):
    o = np.argsort(-c)
    ep = e_pi(t, fused)[o]
    print(f"medoid, confidence x {name:20s} AUROC {auroc(c, ok):.3f}  kept 90 % {ep[: int(0.9 * len(o))].mean():.4f}")
# the node's rule: the height polar where the two polars agree (within 5 degrees, folded) and the model
# does not, else the model; then its half turn where both polars see it so
chosen = np.where(agree & (fold(m, pr) > np.radians(5)), ph, m)
votes_c = (d(chosen + np.pi, ph) < d(chosen, ph)).astype(int) + (d(chosen + np.pi, pr) < d(chosen, pr)).astype(int)
show("polars-agree rule, half turn if both say so", np.where(votes_c == 2, chosen + np.pi, chosen))
flip = d(chosen + np.pi, ph) < d(chosen, ph)
show("polars-agree rule, half turn from the height polar", np.where(flip, chosen + np.pi, chosen))
pub = np.where(d(chosen + np.pi, ph) < d(chosen, ph), chosen + np.pi, chosen)
ok = np.degrees(fold(pub, t)) <= 10
for name, c in (
    ("model's agreement", conf * np.exp(-np.degrees(fold(m, pr) + fold(m, ph)) / 5)),
    ("published's agreement", conf * np.exp(-np.degrees(fold(pub, pr) + fold(pub, ph)) / 5)),
):
    o = np.argsort(-c)
    ep = e_pi(t, pub)[o]
    print(f"rule, confidence x {name:22s} AUROC {auroc(c, ok):.3f}  kept 90 % {ep[: int(0.9 * len(o))].mean():.4f}")
