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


"""The second opinion (the node's ``second_opinion``): the pairs the model is unsure of are asked of a
second model and answered by it where it is surer. Known values for the rule; on the shipped sample
bag's real renders, the shipped default beside the table-top model against the two run apart."""

from pathlib import Path

import numpy as np
import pytest

from ros2_circlat.bag.read import iter_triples
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import SECOND_BELOW, SECOND_MARGIN, Estimator, second_opinion
from ros2_circlat.inverse import InverseResult
from ros2_circlat.resources import default_model_path, second_opinion_for

BAG = Path(__file__).resolve().parents[1] / "bags" / "scenes_rgbd"


def _result(yaw, conf) -> InverseResult:
    n = len(yaw)
    z = np.zeros(n)
    return InverseResult(
        shift=z.astype(int),
        shift_subbin=z,
        yaw=np.asarray(yaw, float),
        grasp=np.asarray(yaw, float),
        peak=z + 0.5,
        margin=z,
        ambiguous=np.zeros(n, bool),
        similarity=np.zeros((n, 8)),
        confidence=np.asarray(conf, float),
    )


class _Second:
    """A second model that answers 1.0 rad with the given confidences, and records what it was asked."""

    def __init__(self, conf):
        self.conf, self.asked = conf, None

    def estimate(self, ref, cur):
        self.asked = (list(ref), list(cur))
        return _result([1.0] * len(ref), self.conf[: len(ref)])


def test_the_rule_on_known_values():
    assert (SECOND_BELOW, SECOND_MARGIN) == (0.5, 0.1)
    res = _result([0.1, 0.2, 0.3, 0.4], [0.9, 0.3, 0.45, 0.2])
    second = _Second([0.5, 0.5, 0.25])  # pairs 1, 2, 3 are asked (under 0.5); only pair 1 is surer by 0.1
    out = second_opinion(second, ["r0", "r1", "r2", "r3"], ["c0", "c1", "c2", "c3"], res)
    assert second.asked == (["r1", "r2", "r3"], ["c1", "c2", "c3"])
    np.testing.assert_allclose(out.yaw, [0.1, 1.0, 0.3, 0.4])
    np.testing.assert_allclose(out.confidence, [0.9, 0.5, 0.45, 0.2])
    assert out.second.tolist() == [False, True, False, False]
    np.testing.assert_allclose(res.yaw, [0.1, 0.2, 0.3, 0.4])  # the input is left as it was
    sure = _Second([])
    out = second_opinion(sure, ["r"], ["c"], _result([0.1], [0.8]))  # nobody unsure: nobody asked
    assert sure.asked is None and out.second.tolist() == [False]


def test_auto_is_the_table_top_model_beside_the_default_only():
    assert second_opinion_for("auto", default_model_path()) == "circlat_tabletop.pt"
    assert second_opinion_for("auto", "models/circlat_n5.pt") == ""
    assert second_opinion_for("", default_model_path()) == ""
    assert second_opinion_for("x.pt", "models/circlat_n5.pt") == "x.pt"
    with pytest.raises(CirclatError, match="second_opinion: "):
        Estimator(default_model_path(), second_opinion="no_such_model.pt")


def test_the_default_beside_the_table_top_model_on_real_renders():
    T = list(iter_triples(BAG))
    ref, cur = [t.reference for t in T], [t.current for t in T]
    alone = Estimator(default_model_path()).estimate(ref, cur)
    other = Estimator("circlat_tabletop.pt").estimate(ref, cur)
    both = Estimator(default_model_path(), second_opinion="circlat_tabletop.pt").estimate(ref, cur)
    # the reference, built from the two models run apart: the rule pair by pair
    taken = (alone.confidence < SECOND_BELOW) & (other.confidence > alone.confidence + SECOND_MARGIN)
    assert 2 <= taken.sum() <= len(T) // 2, taken.sum()  # measured: 5 of 40 pairs
    assert both.second.tolist() == taken.tolist()
    for f in ("yaw", "confidence", "grasp", "ambiguous"):
        want = np.where(taken, getattr(other, f), getattr(alone, f))
        np.testing.assert_allclose(getattr(both, f), want, rtol=1e-5, atol=1e-6, err_msg=f)
