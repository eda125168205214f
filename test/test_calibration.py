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

"""The calibrated confidence: Platt scaling and ECE against known values, the calibration of a tiny
model on rendered scenes scored on scenes it was not fitted on, the maps carried by a checkpoint into
the pipeline, and the default threshold withholding the angle but not the confidence."""

import json
import math

import numpy as np
import pytest

from ros2_circlat.metrics import expected_calibration_error, platt, platt_apply, reliability


def test_platt_recovers_the_map_that_made_the_labels():
    rng = np.random.default_rng(0)
    conf = rng.uniform(0.01, 0.99, 20000)
    truth = platt_apply(conf, 2.0, 1.0)  # P(right) = sigmoid(2 logit(c) + 1)
    ok = rng.random(len(conf)) < truth
    a, b = platt(conf, ok)
    assert a == pytest.approx(2.0, abs=0.1) and b == pytest.approx(1.0, abs=0.1)
    assert expected_calibration_error(platt_apply(conf, a, b), ok) < 0.02  # calibrated after
    assert expected_calibration_error(conf, ok) > 0.1  # not before: the raw one is too shy


def test_ece_and_reliability_by_hand():
    conf = np.array([0.05, 0.15, 0.15, 0.95, 0.95, 0.95, 0.95])
    ok = np.array([0, 0, 1, 1, 1, 1, 0])
    mean_c, share, n = reliability(conf, ok)
    assert n[0] == 1 and n[1] == 2 and n[9] == 4 and n.sum() == 7
    assert share[1] == 0.5 and share[9] == 0.75 and math.isnan(share[5])
    # |0 - .05| * 1 + |.5 - .15| * 2 + |.75 - .95| * 4, over 7
    assert expected_calibration_error(conf, ok) == pytest.approx((0.05 + 0.7 + 0.8) / 7)


def test_a_nearly_separable_set_stays_finite():
    """Few failures, all at a raw confidence near 0 (as the peer check leaves them): no runaway fit."""
    conf = np.r_[np.full(5, 1e-6), np.linspace(0.05, 0.95, 295)]
    ok = np.r_[np.zeros(5, bool), np.ones(295, bool)]
    a, b = platt(conf, ok)
    assert abs(a) < 10 and abs(b) < 20
    assert platt_apply(np.array([0.5]), a, b)[0] > 0.95


MEASURED_ECE = 0.12  # the tiny model's crop-depth map fitted on 48 scenes, scored on the other 48 (raw: 0.85)


def test_the_calibration_of_a_tiny_model_holds_on_scenes_it_was_not_fitted_on(tiny_checkpoint, tmp_path):
    pytest.importorskip("pybullet")
    from ros2_circlat.bench.calibrate import fit, raw_answers
    from ros2_circlat.data.scenes import render_scenes

    src = render_scenes(tmp_path / "s", 96, 128, 128, seed=5, workers=2, progress=False) or tmp_path / "s"
    got = raw_answers(src, str(tiny_checkpoint), ["depth"], ["fast"], progress=False)
    conf, ok = got["depth/fast"]
    assert len(conf) >= 80
    half = len(conf) // 2
    res = fit({"depth/fast": (conf[:half], ok[:half])})
    m = res["maps"]["depth/fast"]
    held = platt_apply(conf[half:], m["a"], m["b"])
    after, before = expected_calibration_error(held, ok[half:]), expected_calibration_error(conf[half:], ok[half:])
    assert after <= 3 * MEASURED_ECE and after < before, (after, before)


def test_a_checkpoints_calibration_is_what_the_pipeline_publishes(tiny_checkpoint, procedural_set, tmp_path):
    """circlat export --calibration: the maps in the file's meta; the pipeline's confidence is the map of
    the raw one (kept as raw_confidence); the default threshold withholds the angle, not the confidence."""
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.cli import main
    from ros2_circlat.pipeline import PairPipeline, Settings, ViewInput

    cal = tmp_path / "calibration.json"
    cal.write_text(json.dumps({"maps": {"none/fast": {"a": 1.0, "b": -3.0}}, "source": "test"}))
    out = tmp_path / "calibrated.pt"
    assert main(["export", "--checkpoint", str(tiny_checkpoint), "--out", str(out), "--calibration", str(cal)]) == 0
    assert load_checkpoint(out)[1]["meta"]["calibration"] == {"none/fast": {"a": 1.0, "b": -3.0}}
    ims = procedural_set.images[0]
    pairs = [(ViewInput(ims[0]), ViewInput(ims[s])) for s in (3, 9, 20)]
    pipe = PairPipeline(Settings(model_path=str(out), crop="none", accuracy="fast"))
    try:
        got = pipe.run(pairs)
    finally:
        pipe.close()
    for a in got:
        assert a.confidence == pytest.approx(float(platt_apply(a.raw_confidence, 1.0, -3.0)), abs=1e-9)
        assert a.confidence < 0.97 and a.yaw is None and a.grasp is None  # the default threshold withholds it
        assert a.record()["confidence"] is not None and a.record()["yaw"] is None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"maps": {"none/fast": {"x": [0.1], "p": [0.5]}}}))
    assert main(["export", "--checkpoint", str(tiny_checkpoint), "--out", str(out), "--calibration", str(bad)]) == 2
