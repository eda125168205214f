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

"""The shipped default model (``models/circlat_robust.pt``) on COIL-20 objects it never saw (11-20) at
the robot level: one pass, mask rotations and placement search, against constants measured on this
repo's data (thresholds at about 3x). They need ../shared (skipped without it, failing under
CI=true)."""

import numpy as np
from conftest import COIL20, needs_coil20

from ros2_circlat.angles import wrap_pi
from ros2_circlat.data.perturb import Perturbation
from ros2_circlat.data.textures import texture_bank


@needs_coil20
def test_shipped_default_holds_under_offset_and_scale_on_unseen_real_objects():
    """models/circlat_robust.pt on COIL-20 objects it never saw (11-20), each image offset by up to
    10 % of the frame and scaled by up to 15 % on its own, test textures never involved."""
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.metrics import angle_error_summary
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, Perturbation(offset=0.10, scale=0.15), 60, 11, None)
    s = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    assert s["E_pi"] < 3 * MEASURED_SHIPPED_E_PI and s["flip_rate"] == 0.0, s


# measured (scripts/shipped_pairs_probe.py): stage 8 E_pi 2.1e-4, median 0.48 deg, no flip (60 pairs, seed 11;
# stage 7: 3.7e-4, stage 6: 2.7e-4, stage 5: 3.1e-4, stage 4: 3.4e-4)
MEASURED_SHIPPED_E_PI = 0.00021


@needs_coil20
def test_shipped_default_finds_unseen_real_objects_on_unseen_textures():
    """The mask head of stage 5 (train_configs/robust_n5_mask_scenes.yaml) on real texture photographs it never
    saw as backgrounds (the bench's test textures), COIL-20 objects 11-20: the stage-2 model scored E_pi
    0.090 on these very pairs, stage 3 0.016, stage 4 0.0145, stage 5 0.0134, stage 6 0.0167, stage 7
    0.0083, the shipped stage 8 0.0080."""
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.metrics import angle_error_summary
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, Perturbation(background="texture"), 100, 11, texture_bank("test"))
    s = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    assert s["E_pi"] < 3 * MEASURED_SHIPPED_TEXTURE_E_PI, s


MEASURED_SHIPPED_TEXTURE_E_PI = 0.0080  # measured (stage 8): E_pi 0.0080, median 1.06 deg, 4 flips of 100


@needs_coil20
def test_shipped_default_with_mask_rotations_4_beats_one_pass_at_the_robot_level():
    """mask_rotations 4 (circlat export --set) on the shipped default, robot level (offset, scale, light, noise,
    unseen texture photographs), unseen COIL-20 objects 11-20, 200 pairs: measured (stage 8) E_pi
    0.0400 with one pass and 0.0255 with four (the same model, the same pairs; on the bench, median of
    four seeds of 200 pairs, 0.0365 -> 0.0159, better on every seed). Until stage 7 this test drew 100
    pairs, on which stage 7 scored 0.0451 and 0.0310, stage 6 0.0510 and 0.0343, stage 5 0.0258 and
    0.0181, stage 4 0.0724 and 0.0430; stage 8 ties on those 100 (0.0471 and 0.0478, fewer flips with
    four: E_2pi 0.066 -> 0.049)."""
    import copy

    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.perturb import ROBOT
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.metrics import angle_error_summary
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    tta = copy.deepcopy(model)
    tta.cfg.inference.mask_rotations = 4
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, ROBOT, 200, 0, texture_bank("test"))
    one = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    four = angle_error_summary(pairs.alpha, LatentMethod(tta)(pairs)["subbin"])
    assert four["E_pi"] < 3 * MEASURED_ROTATIONS_E_PI, (one, four)
    assert four["E_pi"] < one["E_pi"], (one, four)


MEASURED_ROTATIONS_E_PI = 0.0255  # E_pi 0.0255 (one pass: 0.0400), 200 pairs, seed 0 (stage 8)


@needs_coil20
def test_shipped_default_with_placement_search_27_beats_one_pass_at_the_robot_level():
    """placement_search 27 (circlat export --set) on the shipped default, the robot level's 100 pairs of the
    test above (unseen COIL-20 objects 11-20, unseen texture photographs): eq. 7 maximised over the
    shift and 27 grid placements of each view. Measured (stage 8) E_pi 0.0471 with one pass, 0.0077
    searched, five answers of the 100 beyond 10 degrees. On these pairs the published confidence ranks
    the searched answers only loosely (AUROC 0.853; stage 7: 0.0451, 0.0080, six wrong, AUROC 0.819;
    stage 6: 0.0510, 0.0036, three wrong, AUROC 0.526; stage 5: 0.0258, 0.0137, AUROC 0.855), so the
    count of wrong answers is what is checked."""
    from conftest import shipped_on_robot_pairs

    from ros2_circlat.metrics import angle_error_summary

    pairs, one, out = shipped_on_robot_pairs({"placement_search": 27})
    searched = angle_error_summary(pairs.alpha, out["subbin"])
    right = np.abs(wrap_pi(out["subbin"] - pairs.alpha)) < np.deg2rad(10)
    assert searched["E_pi"] < 3 * MEASURED_SEARCH_E_PI, (one, searched)
    assert searched["E_pi"] < 0.7 * one["E_pi"], (one, searched)
    assert (~right).sum() <= 3 * MEASURED_SEARCH_WRONG, (~right).sum()


MEASURED_SEARCH_E_PI = 0.0077  # E_pi 0.0077 (one pass: 0.0471), 100 pairs, seed 0 (stage 8)
MEASURED_SEARCH_WRONG = 5  # answers beyond 10 degrees of the 100 (scripts/shipped_pairs_probe.py)
