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

"""The texture banks (:mod:`ros2_circlat.data.textures`): disjoint train and test splits, recoloured
copies, object masks; training never takes a bench photograph."""

import cv2
import numpy as np
import pytest
import torch

from ros2_circlat.data.textures import (
    EXTRA_TRAIN_TEXTURES,
    TEST_TEXTURES,
    TRAIN_TEXTURES,
    object_mask,
    recoloured,
    texture_bank,
)
from ros2_circlat.errors import CirclatError


# --------------------------------------------------------------------------- textures, masks
def test_texture_splits_are_disjoint_and_load():
    assert not set(TEST_TEXTURES) & set(TRAIN_TEXTURES)
    bank = texture_bank("test", size=64)
    assert bank.shape == (len(TEST_TEXTURES), 3, 64, 64) and 0.05 < float(bank.mean()) < 0.95


def test_recoloured_turns_the_hue_tints_grey_and_inverts_every_other_copy():
    """A colour photograph: copy 0 keeps every pixel's value (HSV V) and turns every hue by the same
    angle; copy 1 inverts the value (V -> 255 - V). A grey one (R = G = B = v): each copy maps v
    linearly between two colours (copy 1 maps 255 - v). Built from hand-made pixels, checked through
    OpenCV's HSV."""
    v = np.arange(64, 256, 3, dtype=np.uint8)  # 64 values
    red = np.zeros((1, 8, 8, 3), np.uint8)
    red[0, :, :, 0] = v.reshape(8, 8)  # hue 0, saturation 255, value v
    c0, c1 = recoloured(red, 2, seed=3)
    h0, h1 = (cv2.cvtColor(c, cv2.COLOR_RGB2HSV).astype(int) for c in (c0, c1))
    assert np.abs(h0[..., 2] - v.reshape(8, 8)).max() <= 1
    assert np.abs(h1[..., 2] - (255 - v.reshape(8, 8))).max() <= 1
    hue = h0[..., 0]
    assert hue.max() - hue.min() <= 1 and 20 <= hue[0, 0] <= 160  # one turn of 20-160 steps for all
    grey = np.repeat(v.reshape(1, 8, 8, 1), 3, 3)
    g0, g1 = recoloured(grey, 2, seed=3).astype(float)
    lo, hi = g0[0, 0], g0[-1, -1]  # v = 64 and v = 253
    t = (v.reshape(8, 8, 1).astype(float) - 64) / (253 - 64)
    assert np.abs(g0 - (lo + t * (hi - lo))).max() <= 1.5  # linear in v, per channel (uint8 rounding)
    assert np.abs(hi - lo).max() > 10  # a tint, not a constant
    assert np.abs(g1 - (g1[0, 0] + t * (g1[-1, -1] - g1[0, 0]))).max() <= 1.5  # linear in 255 - v, so in v
    assert np.array_equal(recoloured(grey, 2, seed=3), recoloured(grey, 2, seed=3))


def test_texture_bank_adds_extra_photographs_and_recoloured_copies():
    n = len(TRAIN_TEXTURES) + len(EXTRA_TRAIN_TEXTURES)
    bank = texture_bank("train", size=32, n_procedural=2, extra_photos=True, n_recoloured=2)
    assert bank.shape == (3 * n + 2, 3, 32, 32)
    plain = texture_bank("train", size=32, n_procedural=2)
    assert plain.shape[0] == len(TRAIN_TEXTURES) + 2  # the banks of earlier configs are unchanged
    assert torch.equal(plain[: len(TRAIN_TEXTURES)], bank[: len(TRAIN_TEXTURES)])
    assert torch.equal(plain[-2:], bank[-2:])


def test_object_mask_fills_holes_and_drops_specks():
    img = np.zeros((40, 40), np.uint8)
    cv2.circle(img, (20, 20), 10, 255, -1)
    cv2.circle(img, (20, 20), 3, 0, -1)  # a dark hole inside the object
    img[8, 32] = 255  # a speck
    m = object_mask(img)
    assert m[20, 20] == 1 and m[8, 32] == 0 and m[20, 31] == 0 and m[20, 29] == 1


def test_training_does_not_take_a_bench_photograph():
    """``perturb.texture`` names a test photograph: a training config that sets it is refused in one line."""
    from ros2_circlat.training.train import TrainConfig

    with pytest.raises(CirclatError, match="unknown key 'texture' in perturb; known: .*offset"):
        TrainConfig().set("perturb.texture", "brick")
