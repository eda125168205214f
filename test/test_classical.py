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

"""The classical estimators' peer check (``peer_check``): known values on a real photograph turned by OpenCV."""

import math

import cv2
import numpy as np
import pytest

skdata = pytest.importorskip("skimage.data")

from ros2_circlat.angles import wrap_pi  # noqa: E402
from ros2_circlat.classical import fourier_mellin, peer_agreement  # noqa: E402


def turned_pair(deg):
    """The cat's face as a disc on black, and the same turned ``deg`` counter-clockwise on the display."""
    face = cv2.resize(skdata.chelsea()[30:210, 170:350], (96, 96), interpolation=cv2.INTER_AREA)
    disc = np.zeros((96, 96), np.uint8)
    cv2.circle(disc, (48, 48), 44, 255, -1)
    ref = face * (disc[:, :, None] > 0)
    M = cv2.getRotationMatrix2D((47.5, 47.5), deg, 1.0)
    return ref, cv2.warpAffine(ref, M, (96, 96))


def test_agreement_is_one_where_the_peer_agrees_and_falls_with_the_disagreement():
    ref, cur = turned_pair(40.0)
    right, (peer,) = peer_agreement(math.radians(40.0), [(ref, cur)])
    assert abs(math.degrees(peer) - 40.0) < 1.0  # polar correlation reads the turn
    assert right > 0.8  # within a degree: exp(-1/5) at worst
    off, _ = peer_agreement(math.radians(70.0), [(ref, cur)])
    assert off == pytest.approx(right * math.exp(-30.0 / 5.0), rel=0.05)  # 30 degrees more: e^-6
    # a half turn is no disagreement: the grasp is the same
    assert peer_agreement(math.radians(220.0), [(ref, cur)])[0] == pytest.approx(right, rel=1e-6)


def test_every_peer_view_counts():
    ref, cur = turned_pair(-25.0)
    one, _ = peer_agreement(math.radians(-25.0), [(ref, cur)])
    two, angles = peer_agreement(math.radians(-25.0), [(ref, cur), (ref, cur)])
    assert len(angles) == 2 and two == pytest.approx(one * one, rel=1e-6)


def test_the_shape_peer_decides_unless_the_model_and_the_colour_peer_agree_against_it():
    """fuse_peers on known angles (degrees here): which angle, and which half turn."""
    from ros2_circlat.classical import fuse_peers

    r = math.radians
    # all three agree: the shape peer's angle (the finest of the three), the model not outvoted
    yaw, replaced, turned = fuse_peers(r(30.0), r(31.0), r(29.0))
    assert yaw == pytest.approx(r(29.0)) and not replaced and not turned
    # the model alone elsewhere: the shape peer's angle, the model outvoted
    yaw, replaced, turned = fuse_peers(r(30.0), r(61.0), r(58.0))
    assert yaw == pytest.approx(r(58.0)) and replaced and not turned
    yaw, replaced, _ = fuse_peers(r(30.0), r(241.0), r(58.0))  # the colour peer flipped: the same
    assert yaw == pytest.approx(r(58.0)) and replaced
    # no two agree: the shape peer's angle, in the half turn two of the three see (model and colour)
    yaw, replaced, turned = fuse_peers(r(30.0), r(90.0), r(212.0))
    assert yaw == pytest.approx(r(32.0)) and not replaced and turned
    assert fuse_peers(r(30.0), r(90.0), r(40.0))[:2] == (pytest.approx(r(40.0)), True)
    # the model and the colour peer agree, the shape peer does not (a round can with a label): the
    # model's angle; the shape alone seeing the other half turn does not turn it
    yaw, replaced, turned = fuse_peers(r(30.0), r(31.0), r(80.0))
    assert yaw == pytest.approx(r(30.0)) and not replaced and not turned
    yaw, replaced, turned = fuse_peers(r(30.0), r(31.0), r(260.0))
    assert yaw == pytest.approx(r(30.0)) and not replaced and not turned
    # ... but where the colour peer sees it too, two of the three do: turned
    yaw, replaced, turned = fuse_peers(r(30.0), r(211.0), r(260.0))
    assert yaw == pytest.approx(r(-150.0)) and not replaced and turned
    # shape_turns (crop:=grabcut): the half turn is the one nearer the shape peer's angle, whatever
    # the model and the colour peer see
    yaw, replaced, turned = fuse_peers(r(30.0), r(90.0), r(212.0), shape_turns=True)
    assert yaw == pytest.approx(r(-148.0)) and not replaced and not turned
    yaw, replaced, turned = fuse_peers(r(30.0), r(31.0), r(260.0), shape_turns=True)
    assert yaw == pytest.approx(r(-150.0)) and not replaced and turned
    assert fuse_peers(r(30.0), r(31.0), r(80.0), shape_turns=True)[0] == pytest.approx(r(30.0))


def test_the_half_turn_is_read_from_a_real_turned_pair():
    """The estimate off by half a turn on a real photograph: the peers see it the other way round."""
    from ros2_circlat.classical import fuse_peers

    ref, cur = turned_pair(70.0)
    _, (colour, height) = peer_agreement(math.radians(70.0 + 180.0), [(ref, cur), (ref, cur)])
    yaw, replaced, _ = fuse_peers(math.radians(250.0), colour, height)
    assert not replaced and abs(math.degrees(yaw) - 70.0) < 3.0
    assert not fuse_peers(math.radians(70.0), colour, height)[2]


# --------------------------------------------------------------------------- Fourier-Mellin
def test_fourier_mellin_known_rotations_with_scale_and_shift():
    import skimage.data

    obj = cv2.resize(skimage.data.astronaut(), (96, 96), interpolation=cv2.INTER_AREA)
    canvas = np.zeros((192, 192, 3), np.uint8)
    canvas[48:144, 48:144] = obj
    for deg, s, dx in ((10, 1.0, 0), (-40, 1.1, 12), (100, 0.9, -8), (170, 1.0, 5)):
        M = cv2.getRotationMatrix2D((96, 96), deg, s)
        M[:, 2] += (dx, 4)
        cur = cv2.warpAffine(canvas, M, (192, 192))
        est = math.degrees(fourier_mellin(canvas, cur))
        assert abs(math.degrees(wrap_pi(math.radians(est - deg)))) < 0.6, (deg, est)  # measured <= 0.2


def test_fourier_mellin_survives_flat_and_empty_images():
    flat = np.full((64, 64, 3), 77, np.uint8)  # nothing to correlate: a spurious scale must not break it
    assert math.isfinite(fourier_mellin(flat, flat))
    assert math.isfinite(fourier_mellin(np.zeros((64, 64, 3), np.uint8), flat))


def test_the_peer_check_is_one_function_for_every_crop():
    """peer_check: the colour crops alone = polar correlation's agreement alone; with the views'
    second crops (height maps, silhouettes) the two peers, then their vote; grabcut's shares times the
    masks' size agreement (what the node, bag evaluate and the scenes bench all publish)."""
    from ros2_circlat.classical import PeerView, fuse_peers, peer_check

    ref, cur = turned_pair(-25.0)
    yaw = math.radians(-40.0)
    alone, angles = peer_agreement(yaw, [(ref, cur)])
    got = peer_check(yaw, "mask", ref, cur)
    assert got.factor == pytest.approx(alone) and got.yaw == yaw and not (got.replaced or got.turned)
    got = peer_check(yaw, "grabcut", ref, cur, (PeerView(share=0.1), PeerView(share=0.2)))
    assert got.factor == pytest.approx(alone * 0.25) and got.yaw == yaw
    two, both = peer_agreement(yaw, [(ref, cur), (ref, cur)])
    for crop in ("depth", "mask"):
        got = peer_check(yaw, crop, ref, cur, (PeerView(ref), PeerView(cur)))
        assert got.factor == pytest.approx(two)
        assert (got.yaw, got.replaced, got.turned) == pytest.approx(fuse_peers(yaw, *both))
        assert got.replaced and abs(math.degrees(got.yaw) + 25.0) < 3.0  # two peers at -25 outvote -40
    got = peer_check(yaw, "grabcut", ref, cur, (PeerView(ref, 0.1), PeerView(cur, 0.2)))
    assert got.factor == pytest.approx(two * 0.25) and got.replaced
