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

"""crop:=grabcut's segmenter (:mod:`ros2_circlat.grabcut`) on hand-built scenes: a red part with a
known outline on a noisy two-tone checkered table."""

import cv2
import numpy as np
import pytest

from ros2_circlat.grabcut import GrabCutError, area_agreement, find_object, object_from_box, object_from_probability


def table(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    t = ((xx // 16 + yy // 16) % 2).astype(np.float32)
    img = np.stack([60 + 40 * t, 120 + 50 * t, 70 + 20 * t], -1) + rng.normal(0, 6, (h, w, 3))
    return img.clip(0, 255).astype(np.uint8)


def scene(h: int, w: int, cx: float, cy: float, size: float, deg: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """The table with a T-shaped red part of half-width ``size`` at (cx, cy), turned by ``deg``: (image, its mask)."""
    img, m = table(h, w), np.zeros((h, w), np.uint8)
    t = np.array([[-1, -0.4], [1, -0.4], [1, 0.4], [0.2, 0.4], [0.2, 1], [-0.2, 1], [-0.2, 0.4], [-1, 0.4]])
    a = np.radians(deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    cv2.fillPoly(m, [(t * size @ rot.T + [cx, cy]).astype(np.int32)], 255)
    img[m > 0] = (200, 60, 50)
    return img, m > 0


def iou(got: np.ndarray, truth: np.ndarray) -> float:
    g = got > 0
    return float((g & truth).sum() / (g | truth).sum())


def test_the_object_in_the_frames_centre_is_found_on_a_textured_table():
    img, truth = scene(160, 160, 80, 80, 30)
    mask = object_from_box(img)
    assert mask.shape == truth.shape and mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 255}
    assert iou(mask, truth) > 0.95  # measured: 1.0


def test_a_box_finds_an_object_off_centre_that_the_centre_misses():
    img, truth = scene(160, 160, 35, 40, 20)
    assert iou(object_from_box(img, (5, 10, 60, 60)), truth) > 0.95  # measured: 1.0
    with pytest.raises(GrabCutError, match="no object in the box"):
        object_from_box(img)  # the centre holds only table


def test_a_large_frame_is_cut_at_the_working_size():
    img, truth = scene(480, 640, 320, 240, 100)
    mask = object_from_box(img)
    assert mask.shape == (480, 640) and iou(mask, truth) > 0.9  # measured: 0.95 (the upsampled edge)


@pytest.mark.parametrize(
    "img, box, says",
    [
        (np.full((100, 100, 3), 128, np.uint8), None, "no object in the box"),
        (table(100, 100), (98, 98, 10, 10), "leaves under 4x4 pixels"),
        (np.zeros((50, 50, 3), np.float32), None, "8-bit"),
    ],
)
def test_no_object_is_a_clear_error_in_one_line(img, box, says):
    with pytest.raises(GrabCutError, match=says) as e:
        object_from_box(img, box)
    assert "\n" not in str(e.value)


def coarse_head(truth: np.ndarray, cell: int = 5) -> np.ndarray:
    """What a mask head gives: the object's mask at 1/``cell`` of the resolution, blurred, upsampled
    (its edge soft and blocky, a few pixels off)."""
    h, w = truth.shape
    small = cv2.resize(truth.astype(np.float32), (w // cell, h // cell), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), 0.7)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def test_the_head_seed_draws_the_objects_edge_at_the_frames_resolution():
    img, truth = scene(160, 160, 35, 122, 20, deg=35)  # off-centre: the centre box misses it
    prob = coarse_head(truth)
    rough = iou(prob > 0.5, truth)
    mask = object_from_probability(img, prob)
    assert mask.shape == truth.shape and mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 255}
    # measured 1.0 against the head's own 0.86
    assert iou(mask, truth) > 0.95 and iou(mask, truth) > rough + 0.05, (iou(mask, truth), rough)
    assert np.array_equal(object_from_probability(img, prob), mask)  # deterministic
    # find_object, as the node calls it: an ROI wins; without one, the head's seed
    assert np.array_equal(find_object(img, None, lambda im: prob), mask)
    with pytest.raises(GrabCutError, match="no object in the box"):
        find_object(img, None, None)  # the frame's centre holds only table
    assert iou(find_object(img, (5, 92, 60, 60), lambda im: np.zeros(im.shape[:2], np.float32)), truth) > 0.95


def test_a_large_frame_is_seeded_at_the_working_size():
    img, truth = scene(480, 640, 200, 300, 90)
    mask = object_from_probability(img, coarse_head(truth, 15))
    assert mask.shape == (480, 640) and iou(mask, truth) > 0.9  # measured: 0.97


@pytest.mark.parametrize(
    "prob, says",
    [
        (np.zeros((160, 160), np.float32), "found no object"),
        (np.ones((160, 160), np.float32), "no background"),
        (np.zeros((80, 80), np.float32), "probability map is 80x80"),
    ],
)
def test_a_head_that_found_nothing_is_a_clear_error_in_one_line(prob, says):
    img, _ = scene(160, 160, 80, 80, 30)
    with pytest.raises(GrabCutError, match=says) as e:
        object_from_probability(img, prob)
    assert "\n" not in str(e.value)


def test_area_agreement_is_the_squared_ratio_of_the_smaller_share_to_the_larger():
    assert area_agreement(0.1, 0.2) == pytest.approx(0.25)
    assert area_agreement(0.2, 0.1) == pytest.approx(0.25)
    assert area_agreement(0.3, 0.3) == 1.0
    assert area_agreement(0.0, 0.3) == 0.0
