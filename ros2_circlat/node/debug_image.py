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

"""The node's annotated debug image: what the model saw, and what it answered (no ROS import).

Reference and current crops side by side at the model's input, enlarged; on the current one the
reference's +x (blue), an arrow at the estimated turn (red, drawn as seen on the display) and the
pi-folded grasp line (green); the published angles (REP 103) and the confidence written underneath.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ..angles import fold_half_pi

PANEL = 192  # pixels per crop in the debug image


def _panel(img: np.ndarray | None, title: str) -> np.ndarray:
    if img is None:
        out = np.zeros((PANEL, PANEL, 3), np.uint8)
    else:
        rgb = np.repeat(img, 3, axis=2) if img.shape[2] == 1 else img[:, :, :3]
        out = np.asarray(
            cv2.resize(np.ascontiguousarray(rgb), (PANEL, PANEL), interpolation=cv2.INTER_NEAREST), np.uint8
        )
    cv2.putText(out, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 0), 1, cv2.LINE_AA)
    return out


def _arrow(panel: np.ndarray, angle_image: float, colour, length: float, tip: bool = True) -> None:
    """A line from the centre at ``angle_image`` (counter-clockwise on the display, from +x)."""
    c = PANEL / 2
    dx, dy = math.cos(angle_image) * length, -math.sin(angle_image) * length  # image y points down
    p0 = (int(round(c - (0 if tip else dx))), int(round(c - (0 if tip else dy))))
    p1 = (int(round(c + dx)), int(round(c + dy)))
    if tip:
        cv2.arrowedLine(panel, p0, p1, colour, 2, cv2.LINE_AA, tipLength=0.15)
    else:
        cv2.line(panel, p0, p1, colour, 1, cv2.LINE_AA)


def annotate(
    reference: np.ndarray | None,
    current: np.ndarray,
    yaw_image: float,
    grasp_image: float,
    confidence: float,
    ambiguous: bool,
    yaw_published: float,
) -> np.ndarray:
    """(h, w, 3) uint8 RGB: reference | current with the estimate drawn and written."""
    ref = _panel(reference, "reference")
    cur = _panel(current, "current")
    _arrow(ref, 0.0, (0, 160, 255), PANEL * 0.4)
    _arrow(cur, 0.0, (0, 160, 255), PANEL * 0.4)  # where the reference's +x is ...
    _arrow(cur, yaw_image, (255, 60, 60), PANEL * 0.4)  # ... and where it turned to
    _arrow(cur, grasp_image, (60, 255, 60), PANEL * 0.45, tip=False)  # the grasp line (pi-periodic)
    text = np.zeros((44, 2 * PANEL, 3), np.uint8)
    grasp_published = float(fold_half_pi(yaw_published))
    line1 = f"published yaw {math.degrees(yaw_published):+.1f}, grasp {math.degrees(grasp_published):+.1f} deg"
    line2 = f"confidence {confidence:.3f}{'  AMBIGUOUS (180)' if ambiguous else ''}"
    cv2.putText(text, line1, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(
        text,
        line2,
        (6, 37),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.45,
        (255, 200, 0) if ambiguous else (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return np.ascontiguousarray(np.vstack([np.hstack([ref, cur]), text]))
