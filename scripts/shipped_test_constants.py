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

"""The values behind the shipped default's test constants, measured the way the tests measure them.

    python3 scripts/shipped_test_constants.py COIL20_DIR [--model MODEL.pt]

Each row is one test's computation on the model (default: ``models/circlat_robust.pt``), with the
constant's name in the test file: the tests assert at about 3x these values, so they are re-measured
here whenever the shipped default changes (test/test_robust.py, test/test_registration.py).
"""

import argparse
import copy

import numpy as np
import torch

from ros2_circlat.angles import angle_error_summary, wrap_pi
from ros2_circlat.bench.robustness import LatentMethod, auroc, coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT, Perturbation
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.resources import default_model_path


def tuned(model, **settings):
    m = copy.deepcopy(model)
    for k, v in settings.items():
        setattr(m.cfg, k, v)
    return m


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("coil")
    ap.add_argument("--model", default=str(default_model_path()))
    a = ap.parse_args()
    torch.set_num_threads(2)
    model, _ = load_checkpoint(a.model)
    srcs = coil_sources(a.coil, objects=list(range(11, 21)))
    bank = texture_bank("test")

    def summary(m, pairs, key="subbin"):
        out = LatentMethod(m)(pairs)
        return angle_error_summary(pairs.alpha, out[key]), out

    def show(name, s, extra=""):
        cells = f"{s['E_2pi']:.4f} | {s['E_pi']:.5f} | {s['median_deg']:.2f} | {s['flip_rate']:.3f}"
        print(f"| {name} | {cells} | {extra} |")

    print(f"{a.model}\n\n| constant (pairs) | E_2pi | E_pi | median deg | flip rate | |\n|---|---|---|---|---|---|")
    show(
        "MEASURED_SHIPPED_E_PI (offset 10 %, scale 15 %, 60 pairs, seed 11)",
        summary(model, coil_pairs(srcs, Perturbation(offset=0.10, scale=0.15), 60, 11, None))[0],
    )
    show(
        "MEASURED_SHIPPED_TEXTURE_E_PI (test textures, 100 pairs, seed 11)",
        summary(model, coil_pairs(srcs, Perturbation(background="texture"), 100, 11, bank))[0],
    )
    robot = coil_pairs(srcs, ROBOT, 100, 0, bank)
    one, _ = summary(model, robot)
    show("one pass (robot, 100 pairs, seed 0)", one)
    show("MEASURED_ROTATIONS_E_PI (mask_rotations 4)", summary(tuned(model, mask_rotations=4), robot)[0])
    for name, settings in (
        ("MEASURED_SEARCH_E_PI (placement_search 27)", {"placement_search": 27}),
        (
            "MEASURED_VERIFY_E_PI (verify 6, options off)",
            {"verify_candidates": 6, "verify_fourier_mellin": False, "verify_window": False},
        ),
        (
            "MEASURED_FMW_E_PI / _E_2PI (verify 6, options on)",
            {"verify_candidates": 6, "verify_fourier_mellin": True, "verify_window": True},
        ),
    ):
        s, out = summary(tuned(model, **settings), robot)
        right = np.abs(wrap_pi(out["subbin"] - robot.alpha)) < np.deg2rad(10)
        written = angle_error_summary(robot.alpha, out["eq7"])
        show(name, s, f"AUROC {auroc(out['confidence'], right):.3f}; eq. 7 as written E_pi {written['E_pi']:.4f}")


if __name__ == "__main__":
    main()
