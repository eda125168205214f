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

"""Angle helpers (:mod:`ros2_circlat.angles`) against hand-computed values."""

import math
from types import SimpleNamespace

import pytest

from ros2_circlat.angles import axis_angle, axis_quaternion


def test_axis_angle_reads_the_turn_of_a_quaternion_about_one_axis():
    h = math.sqrt(0.5)
    q = SimpleNamespace  # the fields of geometry_msgs/Quaternion
    assert axis_angle(q(x=h, y=0.0, z=0.0, w=h)) == pytest.approx(math.pi / 2)  # 90 degrees about x
    assert axis_angle(q(x=0.0, y=0.0, z=-0.5, w=math.sqrt(0.75))) == pytest.approx(-math.pi / 3)  # -60 about z
    for axis in "xyz":  # and the inverse of axis_quaternion, past a half turn too
        for a in (-3.0, -0.4, 0.0, 1.2, 3.1):
            x, y, z, w = axis_quaternion(axis, a)
            assert axis_angle(q(x=x, y=y, z=z, w=w)) == pytest.approx(a, abs=1e-12), (axis, a)
