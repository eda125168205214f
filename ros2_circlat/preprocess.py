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

"""The model's input: any uint8 camera image -> the checkpoint's square, size and channels (no ROS,
no model): :func:`fit_image` per image, :func:`to_tensor` per batch."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from .model import ModelConfig


def centre_square(img: np.ndarray) -> np.ndarray:
    """The image's largest centred square (the image itself when square)."""
    h, w = img.shape[:2]
    s = min(h, w)
    y0, x0 = (h - s) // 2, (w - s) // 2
    return img[y0 : y0 + s, x0 : x0 + s]


def square_crop(img: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """The part of the image the model sees: the centred square (``center_crop``) or all of it."""
    return centre_square(img) if cfg.input_fit == "center_crop" else img


def fit_image(img: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """Any uint8 image (h, w), (h, w, 1|3|4) -> the model's (size, size, channels) uint8 input.

    Colour images are RGB(A) order. Grey models take luminance; RGB models replicate grey.
    """
    return resize_square(square_crop(with_channels(img, cfg.channels), cfg), cfg.image_size)


def with_channels(img: np.ndarray, channels: int) -> np.ndarray:
    """(h, w) or (h, w, 1|3|4) uint8, RGB(A) order -> (h, w, channels): luminance for 1, grey
    replicated for 3 (alpha dropped)."""
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] == 4:
        img = img[:, :, :3]
    if channels == 1 and img.shape[2] == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)[:, :, None]
    elif channels == 3 and img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return img


def resize_square(img: np.ndarray, size: int) -> np.ndarray:
    """(h, w, c) -> (size, size, c): area averaging when shrinking (no aliasing), linear when growing."""
    if img.shape[0] != size or img.shape[1] != size:
        shrink = img.shape[0] > size
        img = cv2.resize(
            np.ascontiguousarray(img), (size, size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
        )
        if img.ndim == 2:
            img = img[:, :, None]
    return np.ascontiguousarray(img)


def to_tensor(batch_uint8: np.ndarray) -> torch.Tensor:
    """(b, h, w, c) uint8 -> (b, c, h, w) float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(batch_uint8)).permute(0, 3, 1, 2).float().div_(255.0)
