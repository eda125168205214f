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

"""Angles and the paper's error measures (eqs. 2, 8, 9).

All angles are radians. ``yaw`` is wrapped to [-pi, pi); the grasp angle of a two-finger
gripper is pi-periodic (a grasp at a and at a + pi is the same grasp) and folded to
[-pi/2, pi/2).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------- conventions
# The estimator (inverse network, eq. 7) returns the yaw in the *image* convention: positive turns
# the object counter-clockwise on the displayed image (the direction in which the training poses
# advance). A camera's optical frame (REP 103: x right, y down, z forward) is right-handed, so a
# positive rotation about its +z turns clockwise on the display: the same physical turn is -yaw.
# The node publishes REP 103 angles (about +axis of the image's frame); bags store their truth so.


def image_to_rep103(yaw_image) -> np.ndarray:
    """Image-convention yaw (counter-clockwise on the display) -> right-hand angle about the
    camera's viewing axis (+z of an optical frame, REP 103)."""
    return wrap_pi(-np.asarray(yaw_image, dtype=np.float64))


def rep103_to_image(yaw_rep103) -> np.ndarray:
    """The inverse of :func:`image_to_rep103` (the conversion is its own inverse)."""
    return wrap_pi(-np.asarray(yaw_rep103, dtype=np.float64))


def axis_quaternion(axis: str, angle: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``angle`` about the unit ``axis`` (x, y or z)."""
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    return {"x": (s, 0.0, 0.0, c), "y": (0.0, s, 0.0, c), "z": (0.0, 0.0, s, c)}[axis]


def axis_angle(q) -> float:
    """The angle of a quaternion (fields x, y, z, w) that turns about one of x, y, z: the inverse of
    :func:`axis_quaternion` for any of its axes (the other two components are zero)."""
    return float(2 * math.atan2(q.x + q.y + q.z, q.w))


def quaternion_yaw(q) -> float:
    """The angle about z of a quaternion with fields x, y, z, w (any rotation: its yaw; for a rotation
    about z alone, the inverse of ``axis_quaternion("z", .)``)."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def shift_to_angle(r, R: int) -> np.ndarray:
    """Eq. 2: alpha = 2 pi r / R (works for fractional r from sub-bin estimates)."""
    return TWO_PI * np.asarray(r, dtype=np.float64) / R


def wrap_pi(a) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + math.pi) % TWO_PI - math.pi


def fold_half_pi(a) -> np.ndarray:
    """Fold a pi-periodic (grasp) angle to [-pi/2, pi/2)."""
    return (np.asarray(a, dtype=np.float64) + math.pi / 2) % math.pi - math.pi / 2
