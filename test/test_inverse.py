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

"""The inverse network's readout (:mod:`ros2_circlat.inverse`): the confidence is the softmax mass near
eq. 7's peak, against hand-computed values."""

import math

import numpy as np
import pytest


def test_confidence_is_the_softmax_mass_near_the_peak():
    from ros2_circlat.inverse import posterior_mass

    R = 36  # 10-degree bins: "within 10 degrees" is the peak and its two neighbours
    sim = np.zeros((2, R))
    sim[0, 5] = 1.0  # one sharp peak
    sim[1, 5] = sim[1, 23] = 1.0  # the same peak and a 180-degree rival
    e, T = math.e, 0.1
    p_peak = e**10 / (e**10 + (R - 1))
    got = posterior_mass(sim, np.array([5, 5]), temperature=T, within_deg=10.0)
    assert got[0] == pytest.approx(p_peak + 2 / (e**10 + R - 1))
    assert got[1] == pytest.approx((e**10 + 2) / (2 * e**10 + R - 2))  # about one half
