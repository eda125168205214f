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

"""The single-image use of section 4: stored default-pose latents of known objects.

``circlat library build`` encodes each object's default-pose image once and saves the
latents; at run time the inverse network compares a current image with the latent of the named
object and gives its pose. Saved atomically as a .npz with the checkpoint's R.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np

from .atomic import atomic_file
from .errors import CirclatError


def build_library(estimator, images: dict[str, np.ndarray]) -> dict:
    names = sorted(images)
    z = estimator.encode([images[n] for n in names])
    if z.ndim == 3:  # a placement search: the library keeps each object's own placement
        z = z[:, 0]
    return {"names": names, "latents": z, "R": estimator.R}


def library_from_folder(estimator, folder, pose: int = 0) -> dict:
    """A pose-set folder (default pose ``pose`` of every object) or a folder of <object>.png images."""
    folder = Path(folder)
    if (folder / "manifest.yaml").is_file():
        from .data.poseset import load_poseset

        ps = load_poseset(folder)
        return build_library(estimator, {n: ps.images[i, pose] for i, n in enumerate(ps.objects)})
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not files:
        raise CirclatError(f"{folder} has neither a manifest.yaml nor any .png/.jpg images to build a library from.")
    imgs = {}
    for f in files:
        im = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if im is None:
            raise CirclatError(f"{f} is not a readable image.")
        imgs[f.stem] = cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
    return build_library(estimator, imgs)


def save_library(lib: dict, path) -> None:
    buf = io.BytesIO()
    np.savez(buf, names=np.array(lib["names"]), latents=lib["latents"], R=np.array(lib["R"]))
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def load_library(path, R: int | None = None) -> dict:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as d:
            lib = {"names": [str(n) for n in d["names"]], "latents": d["latents"].astype(np.float32), "R": int(d["R"])}
    except (OSError, KeyError, ValueError) as e:
        raise CirclatError(f"object library {path} cannot be read: {e}") from None
    if R is not None and lib["R"] != R:
        raise CirclatError(
            f"object library {path} has R={lib['R']} but the model has R={R}; rebuild it with this model."
        )
    return lib
