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

"""Which flips can the accurate path flag? The masks' agreement at the answer against at its half turn.

    python3 experiments/half_turn_flag_probe.py COIL20_DIR SCENES_VAL

On validation pairs only (COIL-20 objects 1-10, which trained the model, at the robot level on the
bench's photographs, seed 1000, 300 pairs; and `circlat data scenes SCENES_VAL --scenes 400 --seed 1
--split val` cropped by the renderer's masks), the accurate path's answers, its ``ambiguous`` flag
without the silhouette check, and the flag with "the silhouettes agree at least as well turned by
half a turn, less delta": the flips left unflagged and the share of right answers flagged.
"""

import sys

import numpy as np

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import coil_pairs, coil_sources, texture_bank
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.estimator import Estimator
from ros2_circlat.imaging import crop_mask
from ros2_circlat.resources import default_model_path


def run(est, refs, curs, yaw, batch=16):
    errs, amb, agree, half = [], [], [], []
    for i in range(0, len(yaw), batch):
        readout: dict = {}
        est.encode_pair(refs[i : i + batch], curs[i : i + batch], readout=readout)
        r = est.estimate(refs[i : i + batch], curs[i : i + batch])
        errs += list(np.degrees(np.abs(wrap_pi(np.asarray(r.yaw) - yaw[i : i + batch]))))
        # the flag as it was: eq. 7's half-turn margin alone
        amb += list(r.ambiguous & ~(readout["half_turn_agreement"] >= readout["agreement"]))
        agree += list(readout["agreement"])
        half += list(readout["half_turn_agreement"])
    return np.array(errs), np.array(amb, bool), np.array(agree), np.array(half)


def main(coil: str, scenes: str) -> None:
    est = Estimator(default_model_path(), mask_rotations=4, verify_candidates=6)
    sets = {}
    p = coil_pairs(coil_sources(coil, objects=list(range(1, 11))), ROBOT, 300, 1000, texture_bank("test"))
    sets["COIL-20 1-10, robot level"] = (list(p.ref), list(p.cur), p.alpha)
    meta, a, b, y = load_scenes(scenes), [], [], []
    for s in meta["scenes"]:
        va, vb = read_view(scenes, s["scene"], "a"), read_view(scenes, s["scene"], "b")
        if (va[2] == 1).any() and (vb[2] == 1).any():
            a.append(crop_mask(va[0], np.where(va[2] == 1, 255, 0).astype(np.uint8)))
            b.append(crop_mask(vb[0], np.where(vb[2] == 1, 255, 0).astype(np.uint8)))
            y.append(s["yaw"])
    sets["scenes val, perfect masks"] = (a, b, np.array(y))
    for name, (refs, curs, yaw) in sets.items():
        e, amb, agree, half = run(est, refs, curs, yaw)
        flip = e > 90
        for delta in (None, 0.0, 0.02, 0.05):
            flag = amb if delta is None else amb | (half >= agree - delta)
            print(
                f"{name}: delta {delta}: {len(e)} pairs, {flip.sum()} flips, {(flip & ~flag).sum()} unflagged, "
                f"right answers flagged {(flag & ~flip).mean():.3f}"
            )


if __name__ == "__main__":
    main(*sys.argv[1:3])
