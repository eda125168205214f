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

"""Background textures and object sources for :mod:`.perturb`.

Textures are real photographs that ``skimage.data`` ships (no download), split so that the bench
never shows a model a background it was trained on:

- ``TEST_TEXTURES`` (bench): brick, grass, gravel, coffee, rocket;
- ``TRAIN_TEXTURES`` (training): the other shipped photographs, plus procedural textures
  (random sinusoid gratings, blobs and noise in random colours); optionally ``EXTRA_TRAIN_TEXTURES``
  (two more photographs of things) and recoloured copies of every training photograph
  (:func:`recoloured`).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import torch

from ..errors import CirclatError
from ..imaging import object_mask

TEST_TEXTURES = ("brick", "grass", "gravel", "coffee", "rocket")
TRAIN_TEXTURES = (
    "camera",
    "astronaut",
    "chelsea",
    "coins",
    "moon",
    "page",
    "text",
    "immunohistochemistry",
    "retina",
    "colorwheel",
    "cell",
    "clock",
    "hubble_deep_field",
    "checkerboard",
)

# photographs of man-made things (a motorcycle among tools, a cat on a rug) that the ``extra_photos``
# training option adds; not in TRAIN_TEXTURES, so the banks of earlier training configs stay as they were
EXTRA_TRAIN_TEXTURES = ("stereo_motorcycle", "cat")


def _load(name: str, size: int) -> np.ndarray:
    import skimage.data

    try:
        im = getattr(skimage.data, name)()
        im = np.asarray(im[0] if isinstance(im, tuple) else im)  # stereo_motorcycle: (left, right, disparity)
    except Exception as e:  # a name missing from this scikit-image version, or one that needs a download
        raise CirclatError(f"texture {name!r} is not available from skimage.data ({type(e).__name__}).") from None
    if im.dtype != np.uint8:
        im = (255 * (im.astype(np.float64) - im.min()) / max(1e-9, float(np.ptp(im)))).astype(np.uint8)
    if im.ndim == 2:
        im = np.repeat(im[:, :, None], 3, 2)
    im = im[:, :, :3]
    s = min(im.shape[:2])
    y0, x0 = (im.shape[0] - s) // 2, (im.shape[1] - s) // 2
    return cv2.resize(np.ascontiguousarray(im[y0 : y0 + s, x0 : x0 + s]), (size, size), interpolation=cv2.INTER_AREA)


def procedural_textures(n: int, size: int, seed: int = 0) -> np.ndarray:
    """(n, size, size, 3) uint8: gratings, blobs and noise at random scales and colours."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    out = np.empty((n, size, size, 3), np.uint8)
    for i in range(n):
        acc = np.zeros((size, size, 3), np.float32)
        for _ in range(rng.integers(2, 6)):
            kind = rng.integers(3)
            col = rng.random(3).astype(np.float32)
            if kind == 0:
                f, a = rng.uniform(2, 30), rng.uniform(0, math.pi)
                v = 0.5 + 0.5 * np.sin(2 * math.pi * f * (xx * math.cos(a) + yy * math.sin(a)) + rng.uniform(0, 6.3))
            elif kind == 1:
                g = rng.random((int(rng.integers(4, 32)),) * 2).astype(np.float32)
                v = cv2.resize(g, (size, size), interpolation=cv2.INTER_CUBIC).clip(0, 1)
            else:
                v = cv2.GaussianBlur(rng.random((size, size)).astype(np.float32), (0, 0), rng.uniform(0.5, 3))
                v = (v - v.min()) / max(1e-6, float(np.ptp(v)))
            acc += v[:, :, None] * col[None, None]
        acc = acc / max(1e-6, float(acc.max()))
        out[i] = (255 * acc).astype(np.uint8)
    return out


def structured_textures(n: int, size: int, seed: int = 0) -> np.ndarray:
    """(n, size, size, 3) uint8: man-made and granular surfaces (bricks and tiles with mortar,
    Voronoi cells like gravel or pebbles, fine multi-octave noise like grass or carpet) in random
    colours, each with shading and grain; none of them is a bench texture."""
    rng = np.random.default_rng(seed + 7919)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    out = np.empty((n, size, size, 3), np.uint8)
    for i in range(n):
        kind = i % 3
        base = rng.random(3).astype(np.float32)
        if kind == 0:  # bricks / tiles: staggered rectangles, per-cell colour, mortar lines
            bh, bw = rng.uniform(6, 40), rng.uniform(8, 80)
            row = np.floor(yy / bh)
            shift = (row % 2) * bw * rng.uniform(0, 1)
            col = np.floor((xx + shift) / bw)
            cell = (row * 1009 + col * 7) % 997
            jit = rng.uniform(0.05, 0.4)
            tone = (np.sin(cell * 12.9898) * 43758.5453) % 1.0
            img = base[None, None] * (1 - jit + 2 * jit * tone[:, :, None])
            mortar = rng.uniform(1, 3)
            line = (np.mod(yy, bh) < mortar) | (np.mod(xx + shift, bw) < mortar)
            img[line] = rng.random(3).astype(np.float32)
        elif kind == 1:  # Voronoi cells: gravel, pebbles, cobbles
            k = int(rng.integers(30, 400))
            pts = rng.random((k, 2)).astype(np.float32) * size
            d = (yy[None] - pts[:, 0, None, None]) ** 2 + (xx[None] - pts[:, 1, None, None]) ** 2
            lab = d.argmin(0)
            d.sort(0)
            edge = np.sqrt(d[1]) - np.sqrt(d[0])
            cols = base[None] * rng.uniform(0.3, 1.2, (k, 1)).astype(np.float32) + rng.normal(0, 0.1, (k, 3))
            img = cols[lab] * np.clip(edge / rng.uniform(1, 6), 0.2, 1)[:, :, None]
        else:  # fine multi-octave noise in two colours: grass, carpet, sand
            acc = np.zeros((size, size), np.float32)
            for o in range(int(rng.integers(2, 5))):
                g = rng.random((int(size / 2**o / rng.uniform(1, 3)) + 2,) * 2).astype(np.float32)
                acc += cv2.resize(g, (size, size), interpolation=cv2.INTER_LINEAR) / 2**o
            if rng.random() < 0.5:  # streaks, as grass blades
                acc = np.asarray(cv2.blur(acc, (1, int(rng.integers(3, 15)))), np.float32)
            acc = (acc - acc.min()) / max(1e-6, float(np.ptp(acc)))
            other = rng.random(3).astype(np.float32)
            img = base[None, None] * acc[:, :, None] + other[None, None] * (1 - acc[:, :, None])
        img = img * (0.7 + 0.3 * rng.random()) + rng.normal(0, rng.uniform(0, 0.06), img.shape)
        shade = 1 + rng.uniform(-0.3, 0.3) * (xx / size - 0.5) + rng.uniform(-0.3, 0.3) * (yy / size - 0.5)
        out[i] = (255 * np.clip(img * shade[:, :, None], 0, 1)).astype(np.uint8)
    return out


def recoloured(ims: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """(m, size, size, 3) uint8 photographs -> (m * n, size, size, 3): ``n`` recoloured copies of each,
    its hue turned by a random angle (OpenCV's 180-step hue circle), its saturation scaled by 0.6-1.4,
    and in every other copy its value inverted (dark things light); a grey photograph (mean saturation
    under 20 of 255) is instead tinted, its grey levels mapped between two random colours. The same
    shapes and structure in colours and contrasts the photograph does not have, so that a mask head
    cannot learn the test objects' colour (or the training photographs' palette) as "object"."""
    rng = np.random.default_rng(seed + 104729)
    out = []
    for im in ims:
        hsv = cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_RGB2HSV).astype(np.int32)
        grey = hsv[..., 1].mean() < 20
        for k in range(n):
            val = 255 - hsv[..., 2] if k % 2 else hsv[..., 2]
            if grey:
                lo, hi = rng.random(3), rng.random(3)
                v = val[..., None] / 255.0
                out.append((255 * (lo * (1 - v) + hi * v)).astype(np.uint8))
                continue
            h = (hsv[..., 0] + int(rng.integers(20, 160))) % 180
            sat = np.clip(hsv[..., 1] * rng.uniform(0.6, 1.4), 0, 255)
            out.append(
                np.asarray(cv2.cvtColor(np.stack([h, sat, val], -1).astype(np.uint8), cv2.COLOR_HSV2RGB), np.uint8)
            )
    return np.stack(out) if out else np.zeros((0, *ims.shape[1:]), np.uint8)


def texture_bank(
    split: str = "test",
    size: int = 256,
    n_procedural: int = 32,
    seed: int = 0,
    n_structured: int = 0,
    extra_photos: bool = False,
    n_recoloured: int = 0,
) -> torch.Tensor:
    """(n, 3, size, size) float [0, 1] texture bank of the ``train`` or ``test`` split; the ``train``
    split holds the training photographs (with ``extra_photos`` also ``EXTRA_TRAIN_TEXTURES``),
    ``n_recoloured`` :func:`recoloured` copies of each of them, ``n_procedural``
    :func:`procedural_textures` and ``n_structured`` :func:`structured_textures`."""
    if split == "test":
        ims = [_load(n, size) for n in TEST_TEXTURES]
    elif split == "train":
        photos = [_load(n, size) for n in TRAIN_TEXTURES + (EXTRA_TRAIN_TEXTURES if extra_photos else ())]
        ims = photos + (list(recoloured(np.stack(photos), n_recoloured, seed)) if n_recoloured else [])
        ims += list(procedural_textures(n_procedural, size, seed))
        if n_structured:
            ims += list(structured_textures(n_structured, size, seed))
    else:
        raise CirclatError(f"texture split {split!r}; use 'train' or 'test'.")
    return torch.from_numpy(np.stack(ims)).permute(0, 3, 1, 2).float() / 255.0


def make_sources(images: np.ndarray, pad: float = 1.0, size: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Object images on black (n, h, w, c) uint8 -> premultiplied sources (n, c, S, S) and masks (n, 1, S, S).

    ``pad`` > 1 places each image on a black canvas ``pad`` times larger (so rotations and offsets
    keep the object in frame); ``size`` resizes the canvas.
    """
    out_i, out_m = [], []
    for im in images:
        if im.ndim == 2:
            im = im[:, :, None]
        m = object_mask(im)
        h, w = m.shape
        H = int(round(max(h, w) * pad))
        canvas = np.zeros((H, H, im.shape[2]), np.uint8)
        mc = np.zeros((H, H), np.uint8)
        y0, x0 = (H - h) // 2, (H - w) // 2
        canvas[y0 : y0 + h, x0 : x0 + w] = im * m[:, :, None]
        mc[y0 : y0 + h, x0 : x0 + w] = m
        if size and size != H:
            canvas = cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA).reshape(size, size, -1)
            mc = np.asarray(cv2.resize(mc.astype(np.float32), (size, size), interpolation=cv2.INTER_AREA))
        out_i.append(canvas)
        out_m.append(mc.astype(np.float32))
    imgs = torch.from_numpy(np.stack(out_i)).permute(0, 3, 1, 2).float() / 255.0
    masks = torch.from_numpy(np.stack(out_m))[:, None].float()
    return imgs * masks, masks


def parse_objects(spec: str | None) -> list[int] | None:
    """'11-20' or '1,3,5-7' -> object numbers; None -> all."""
    if not spec:
        return None
    out = []
    try:
        for part in spec.split(","):
            a, _, b = part.partition("-")
            out += list(range(int(a), int(b or a) + 1))
    except ValueError:
        raise CirclatError(f"object list {spec!r}: use numbers and ranges such as 11-20 or 1,3,5-7.") from None
    return out


def coil_sources(
    src: str, views: tuple = (0, 18, 36, 54), objects: list[int] | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Real COIL-20 objects (``objK__i.png``), several turntable views each as in-plane sources,
    padded 2x as COIL-proc does: (n, 3, 256, 256) premultiplied and masks."""
    folder = Path(src)
    ims = []
    for k in objects or range(1, 101):
        for v in views:
            f = folder / f"obj{k}__{v}.png"
            if f.is_file():
                g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
                if g is None:
                    raise CirclatError(f"{f} is not a readable image.")
                ims.append(np.repeat(g[:, :, None], 3, 2))
    if not ims:
        raise CirclatError(f"{src} holds no COIL images objK__i.png.")
    size = max(max(i.shape[:2]) for i in ims)
    ims = [cv2.resize(i, (size, size)) for i in ims]
    return make_sources(np.stack(ims), pad=2.0)
