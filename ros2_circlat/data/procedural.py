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

"""A procedural in-plane dataset: rotated textured shapes, generated in memory.

It stands in for COIL-proc where no real data is at hand (tests, smoke runs): every object is
a random non-symmetric textured polygon on black, rotated about the image centre in P steps.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..imaging import rotate_about_centre
from .poseset import PoseSet, make_folds


def random_shape(size: int, rng: np.random.Generator, channels: int = 3) -> np.ndarray:
    """One textured asymmetric object: a polygon with stripes and a marker blob, inside the
    inscribed circle so that every rotation fits."""
    c = (size - 1) / 2.0
    n = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = rng.uniform(0.25, 0.45, n) * size
    pts = np.stack([c + rad * np.cos(ang), c + rad * np.sin(ang)], 1).astype(np.int32)
    mask = np.zeros((size, size), np.uint8)
    cv2.fillPoly(mask, [pts], 255)
    yy, xx = np.mgrid[:size, :size].astype(np.float32)
    th = rng.uniform(0, np.pi)
    freq = rng.uniform(0.08, 0.3)
    stripes = 0.5 + 0.5 * np.sin(freq * (xx * np.cos(th) + yy * np.sin(th)))
    col_a, col_b = rng.uniform(40, 255, 3), rng.uniform(40, 255, 3)
    tex = stripes[..., None] * col_a + (1 - stripes[..., None]) * col_b
    img = (tex * (mask[..., None] / 255.0)).astype(np.uint8)
    k = int(rng.integers(len(pts)))
    cv2.circle(
        img,
        tuple(int(v) for v in (0.6 * pts[k] + 0.4 * c)),
        max(2, size // 12),
        tuple(int(v) for v in rng.uniform(100, 255, 3)),
        -1,
    )
    if channels == 1:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)[..., None]
    return img


def make_procedural(
    n_objects: int = 12, poses: int = 36, size: int = 32, channels: int = 3, seed: int = 0, k_folds: int = 4
) -> PoseSet:
    rng = np.random.default_rng(seed)
    images = np.empty((n_objects, poses, size, size, channels), np.uint8)
    for o in range(n_objects):
        base = random_shape(size, rng, channels)
        for p in range(poses):
            images[o, p] = rotate_about_centre(base, 360.0 * p / poses)
    objects = [f"shape{o:03d}" for o in range(n_objects)]
    return PoseSet(
        images,
        objects,
        "procedural",
        make_folds(objects, k_folds, seed),
        {"source": "procedural", "seed": seed, "axis": "image plane, counter-clockwise"},
    )
