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

"""Which objects fail on which backgrounds: the synthetic test objects on the photographs of things
against the textures, by object and size (issue 10).

    python3 scripts/background_probe.py MODEL.pt --poseset runs/apc80/N5 [--coil COIL20_DIR]
        [--seeds 5 6] [--pairs 200] [--zoom 3 4 5]

Robot-level pairs of the pose set's test objects (``bench.robustness.poseset_pairs``) on one test
photograph at a time (``bench.robustness.level_bank``, as the bench's "robot backgrounds" family):
``coffee`` and ``rocket`` (photographs of things) against ``brick`` and ``grass`` (textures), 2 x
``--pairs`` pairs of each (``--seeds``). Per object, best last: the share of the frame its true mask
covers (mean of the two views), and E_pi (eq. 9) of the model's estimate (the node's readout, with the
model file's own inference settings) on the photographs and on the textures. With ``--coil``, the
frame share of the unseen COIL-20 objects 11-20 at the same level (for comparison). With ``--zoom``,
the model's one pass on the first seed's pairs of each background with ``zoom`` set to each value
(a second pass on a crop about the first pass's mask: ``model.ModelConfig.zoom``; 0 = the one pass).
"""

import argparse
import copy
import dataclasses

import numpy as np
import torch

from ros2_circlat.angles import e_pi
from ros2_circlat.bench.robustness import LatentMethod, coil_pairs, level_bank, poseset_pairs, poseset_test_objects
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT, sweep_families
from ros2_circlat.data.poseset import load_poseset
from ros2_circlat.data.textures import coil_sources, texture_bank

PHOTOS, TEXTURES = ("coffee", "rocket"), ("brick", "grass")

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("model")
ap.add_argument("--poseset", required=True)
ap.add_argument("--coil", help="also the frame share of COIL-20 objects 11-20 from this folder")
ap.add_argument("--seeds", type=int, nargs="+", default=[5, 6])
ap.add_argument("--pairs", type=int, default=200)
ap.add_argument("--zoom", type=float, nargs="*", default=[])
a = ap.parse_args()
torch.set_num_threads(2)
bank = texture_bank("test")
ps = load_poseset(a.poseset)
test_idx, sign, _ = poseset_test_objects(ps)
model, _ = load_checkpoint(a.model)
method = LatentMethod(model)


LEVELS = dict(sweep_families()["robot backgrounds"])  # the bench's levels: the robot level on one photograph


def pairs_on(name: str, seed: int):
    p = LEVELS[name]
    return poseset_pairs(ps, test_idx, p, a.pairs, seed, level_bank(bank, p), sign)


def share(P) -> np.ndarray:
    return (P.ref_mask.mean((1, 2)) + P.cur_mask.mean((1, 2))) / 2


per: dict = {}
for name in PHOTOS + TEXTURES:
    for sd in a.seeds:
        P = pairs_on(name, sd)
        err = e_pi(P.alpha, method(P)["subbin"])
        for o, e, f in zip(P.objects, err, share(P)):
            per.setdefault(ps.objects[o], {"photo": [], "texture": [], "share": []})
            per[ps.objects[o]]["photo" if name in PHOTOS else "texture"].append(e)
            per[ps.objects[o]]["share"].append(f)
print(f"\n{a.model}: robot level, {len(a.seeds)} x {a.pairs} pairs on each of {', '.join(PHOTOS + TEXTURES)}\n")
print(
    f"| object | share of the frame | E_pi on {' + '.join(PHOTOS)} (pairs) | E_pi on {' + '.join(TEXTURES)} (pairs) |"
)
print("|---|---|---|---|")
for o, v in sorted(per.items(), key=lambda kv: -np.mean(kv[1]["photo"] or [0.0])):
    ph, tx = np.array(v["photo"]), np.array(v["texture"])
    print(
        f"| {o} | {np.mean(v['share']):.3f} | {ph.mean() if len(ph) else float('nan'):.4f} ({len(ph)}) | "
        f"{tx.mean() if len(tx) else float('nan'):.4f} ({len(tx)}) |"
    )
if a.coil:
    P = coil_pairs(coil_sources(a.coil, objects=list(range(11, 21))), ROBOT, a.pairs, a.seeds[0], bank)
    f = share(P)
    print(
        f"\nCOIL-20 11-20 at the robot level: share of the frame median {np.median(f):.3f} "
        f"({f.min():.3f}-{f.max():.3f})"
    )
if a.zoom:
    print(f"\n| one pass, E_pi (seed {a.seeds[0]}) | " + " | ".join(PHOTOS + TEXTURES) + " |")
    print("|---|" + "---|" * len(PHOTOS + TEXTURES))
    for z in [0.0, *a.zoom]:
        m = copy.deepcopy(model)
        m.cfg = m.encoder.cfg = dataclasses.replace(m.cfg, zoom=z, verify_candidates=0)
        zm = LatentMethod(m)
        cells = [
            f"{e_pi(P.alpha, zm(P)['subbin']).mean():.4f}" for P in (pairs_on(n, a.seeds[0]) for n in PHOTOS + TEXTURES)
        ]
        print(f"| zoom {z:g} | " + " | ".join(cells) + " |")
