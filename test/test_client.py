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

"""One pair on demand (:mod:`ros2_circlat.node.client`, ``circlat ask``) from a node over real DDS: the
answer is the one the estimator computes offline for the same pair, in the node's convention."""

import math

import cv2
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402

from ros2_circlat.angles import fold_half_pi, rep103_to_image, wrap_pi  # noqa: E402
from ros2_circlat.checkpoint import load_checkpoint  # noqa: E402
from ros2_circlat.estimator import Estimator  # noqa: E402
from ros2_circlat.node.client import PairClient  # noqa: E402


def held_out_views(tiny_checkpoint, procedural_set):
    names = load_checkpoint(tiny_checkpoint)[1]["meta"]["test_objects"]
    return procedural_set.images[int(procedural_set.object_indices(names)[0])]


def test_a_pair_asked_for_gets_the_estimate_of_that_pair(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory()
    ims = held_out_views(tiny_checkpoint, procedural_set)
    offline = Estimator(tiny_checkpoint).estimate([ims[0], ims[0]], [ims[6], ims[27]])
    with PairClient("/circlat", context=h.ctx) as client:
        client.wait_ready()
        assert client.threshold == h.node.p["confidence_threshold"]
        for k, cur in enumerate((ims[6], ims[27])):  # two asks, each its own answer
            a = client.estimate(ims[0], cur)
            assert a.yaw is not None and a.grasp is not None
            assert abs(wrap_pi(rep103_to_image(a.yaw) - offline.yaw[k])) < 1e-5, (a, offline.yaw[k])
            assert a.grasp == pytest.approx(float(fold_half_pi(a.yaw)))
            assert a.confidence == pytest.approx(float(offline.confidence[k]), rel=1e-5)
            assert a.ambiguous == bool(offline.ambiguous[k])
        # under the node's threshold: the confidence, no angle (the node publishes no rotation)
        h.node.set_parameters([Parameter("confidence_threshold", value=1.0)])
        client.wait_ready()
        a = client.estimate(ims[0], ims[6])
        assert a.yaw is None and a.confidence < 1.0


def test_asking_where_no_node_runs_is_a_clear_timeout():
    blank = np.zeros((32, 32, 3), np.uint8)
    with PairClient("/nobody_here") as client, pytest.raises(TimeoutError, match="no circlat node answers on"):
        client.estimate(blank, blank, timeout=0.5)


def test_a_pair_the_node_cannot_answer_times_out_with_the_nodes_own_cause(harness_factory, procedural_set):
    """Two blank views: the node drops them (blank_views) and answers nothing; the client's timeout
    says why, in the node's words from /diagnostics (it said only "no answer")."""
    h = harness_factory()
    blank = np.zeros((32, 32, 3), np.uint8)
    with PairClient("/circlat", context=h.ctx) as client:
        client.wait_ready()
        with pytest.raises(TimeoutError) as e:
            client.estimate(blank, blank, timeout=3.0)
    assert "no answer from /circlat/circlat_node" in str(e.value) and "blank views" in str(e.value), e.value


def test_circlat_ask_prints_the_answer(harness_factory, tiny_checkpoint, procedural_set, tmp_path, capsys):
    from ros2_circlat.cli import main

    harness_factory()
    ims = held_out_views(tiny_checkpoint, procedural_set)
    for name, img in (("ref.png", ims[0]), ("cur.png", ims[9])):
        cv2.imwrite(str(tmp_path / name), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    assert main(["ask", str(tmp_path / "ref.png"), str(tmp_path / "cur.png")]) == 0
    out = capsys.readouterr().out
    want = math.degrees(float(rep103_to_image(Estimator(tiny_checkpoint).estimate([ims[0]], [ims[9]]).yaw[0])))
    assert f"yaw {want:.2f} deg" in out and "confidence" in out, out
    assert main(["ask", str(tmp_path / "nope.png"), str(tmp_path / "cur.png")]) == 2
    assert "nope.png is not an image file" in capsys.readouterr().err
