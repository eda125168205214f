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

"""The shipped default model on real photographs, on any fresh clone (no data shipped): discs cut out of
scikit-image's own photographs (a face, a cat, a cup, a rocket, a cameraman, a motorcycle, a tissue
slide), each turned in the image plane at continuous angles with OpenCV and laid centred on black, as
COIL-proc lays its objects. The pairs are built here, independently of the package's data tools."""

import math

import cv2
import numpy as np
import pytest

skdata = pytest.importorskip("skimage.data")

from ros2_circlat.classical import polar_phase_correlation  # noqa: E402
from ros2_circlat.estimator import Estimator  # noqa: E402
from ros2_circlat.metrics import e_2pi, e_pi  # noqa: E402
from ros2_circlat.resources import default_model_path  # noqa: E402

# (photograph, centre (x, y) of the thing in it, radius): none of them is an object the model trained on
DISCS = [
    ("astronaut", (230, 130), 90),
    ("chelsea", (260, 120), 90),
    ("coffee", (290, 200), 150),
    ("rocket", (330, 200), 150),
    ("camera", (250, 170), 120),
    ("stereo_motorcycle", (380, 260), 200),
    ("immunohistochemistry", (256, 256), 180),
]


def disc(name, centre, radius, side=80):
    im = getattr(skdata, name)()
    im = np.asarray(im[0] if isinstance(im, tuple) else im)
    im = np.repeat(im[:, :, None], 3, 2) if im.ndim == 2 else im[:, :, :3]
    cx, cy = centre
    patch = cv2.resize(
        im[cy - radius : cy + radius, cx - radius : cx + radius], (side, side), interpolation=cv2.INTER_AREA
    )
    mask = np.zeros((side, side), np.uint8)
    cv2.circle(mask, (side // 2, side // 2), side // 2 - 2, 255, -1)
    return patch, mask


def view(patch, mask, deg, frame=128):
    """The object turned by ``deg`` (counter-clockwise on the display) about its centre, centred on black."""
    s = patch.shape[0]
    M = cv2.getRotationMatrix2D(((s - 1) / 2, (s - 1) / 2), deg, 1.0)
    p = cv2.warpAffine(patch, M, (s, s), flags=cv2.INTER_LINEAR)
    m = cv2.warpAffine(mask, M, (s, s), flags=cv2.INTER_LINEAR)
    out = np.zeros((frame, frame, 3), np.uint8)
    o = (frame - s) // 2
    out[o : o + s, o : o + s] = (p * (m[:, :, None] / 255.0)).astype(np.uint8)
    return out


def test_the_default_model_reads_turns_of_real_photographs():
    rng = np.random.default_rng(0)
    est = Estimator(default_model_path(), second_opinion="circlat_tabletop.pt")  # the node's default
    truth, yaw, peer = [], [], []
    for name, centre, radius in DISCS:
        patch, mask = disc(name, centre, radius)
        for _ in range(24):
            a0, turn = rng.uniform(0, 360), rng.uniform(-180, 180)
            ref, cur = view(patch, mask, a0), view(patch, mask, a0 + turn)
            yaw.append(est.estimate([ref], [cur]).yaw[0])
            peer.append(polar_phase_correlation(ref, cur))
            truth.append(math.radians(turn))
    t, y, p = np.asarray(truth), np.asarray(yaw), np.asarray(peer)
    # measured on these 168 pairs: E_pi 0.0019, E_2pi 0.0052 (the second opinion answers 4; the default
    # alone 0.0017 / 0.0053), one pair (a rocket) turned half a turn; polar correlation 0.00002 / 0.000003
    assert e_pi(t, y).mean() < 0.005
    assert e_2pi(t, y).mean() < 0.016
    flips = int((np.degrees(np.abs(np.angle(np.exp(1j * (y - t))))) > 150).sum())
    assert flips <= 3  # the flip regression: a real photograph read half a turn off
    # the reference, built here without the model: the pairs are what they claim to be
    assert e_2pi(t, p).mean() < 1e-4
