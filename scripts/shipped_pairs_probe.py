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

"""The numbers behind the shipped default's tests in test/test_shipped_default.py, for any checkpoints.

    python3 scripts/shipped_pairs_probe.py MODEL.pt [MODEL.pt ...] --coil COIL20_DIR

The same pairs as the tests (unseen COIL-20 objects 11-20): offset +-10 % and scale +-15 % (60 pairs,
seed 11), unseen texture photographs (100, seed 11), the robot level (100, seed 0) with one pass,
``mask_rotations:=4``, ``placement_search:=27`` and ``verify_candidates:=6`` with its two options off
and on (these with their confidence's AUROC for "within 10 deg", the number of answers beyond it and
eq. 7 as written on the same latents). The sub-bin readout the tests score. Use it to set the tests'
MEASURED_* constants for a new default (test/test_shipped_default.py, test/test_registration.py).
"""

import argparse
import copy

import numpy as np
import torch

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT, Perturbation
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.metrics import angle_error_summary, auroc


def summary(s: dict) -> str:
    return (
        f"E_2pi {s['E_2pi']:.5f}, E_pi {s['E_pi']:.5f}, median {s['median_deg']:.2f} deg, "
        f"within 10 {s['within_10']:.3f}, flips {s['flip_rate']:.3f}"
    )


def with_setting(model, **setting):
    m = copy.deepcopy(model)
    m.cfg.inference = m.cfg.with_inference(**setting).inference  # the encoder shares the config
    return m


VERIFY = {"verify_candidates": 6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--coil", required=True)
    a = ap.parse_args()
    torch.set_num_threads(2)
    srcs = coil_sources(a.coil, objects=list(range(11, 21)))
    offset_scale = coil_pairs(srcs, Perturbation(offset=0.10, scale=0.15), 60, 11, None)
    texture = coil_pairs(srcs, Perturbation(background="texture"), 100, 11, texture_bank("test"))
    robot = coil_pairs(srcs, ROBOT, 100, 0, texture_bank("test"))
    for path in a.models:
        model, _ = load_checkpoint(path)
        print(path)
        for name, pairs, m in (
            ("offset and scale", offset_scale, model),
            ("texture photographs", texture, model),
            ("robot, one pass", robot, model),
            ("robot, mask_rotations:=4", robot, with_setting(model, mask_rotations=4)),
        ):
            print(f"  {name}: {summary(angle_error_summary(pairs.alpha, LatentMethod(m)(pairs)['subbin']))}")
        for name, setting in (
            ("placement_search:=27", {"placement_search": 27}),
            ("verify_candidates:=6, options off", VERIFY | {"verify_fourier_mellin": False, "verify_window": False}),
            ("verify_candidates:=6, options on", VERIFY | {"verify_fourier_mellin": True, "verify_window": True}),
        ):
            out = LatentMethod(with_setting(model, **setting))(robot)
            right = np.abs(wrap_pi(out["subbin"] - robot.alpha)) < np.deg2rad(10)
            rated = (
                f"AUROC {auroc(out['confidence'], right):.3f} (peak {auroc(out['peak'], right):.3f})"
                if (~right).any()
                else "no AUROC (every answer within 10 deg)"
            )
            print(
                f"  robot, {name}: {summary(angle_error_summary(robot.alpha, out['subbin']))}, {rated}, "
                f"{int((~right).sum())} beyond 10 deg; eq. 7 as written "
                f"E_pi {angle_error_summary(robot.alpha, out['eq7'])['E_pi']:.5f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
