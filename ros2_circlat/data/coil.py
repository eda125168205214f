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

"""COIL-proc (paper section 5.1): in-plane rotations of one canonical pose per object.

SRC holds COIL images ``objK__A.png``: in COIL-100 A is the turntable angle in degrees
(0..355 step 5); in COIL-20's processed set A is the pose index (0..71, 5 degrees apart).
Each object's canonical image is padded onto a canvas twice its size (so every rotation fits),
rotated about the centre in 72 steps of 5 degrees and resized to the model size.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from ..errors import CirclatError
from ..imaging import rotate_about_centre
from .poseset import PoseSet, make_folds

NAME = re.compile(r"^obj(\d+)__(\d+)\.png$", re.IGNORECASE)
CANONICAL_COIL100 = Path(__file__).with_name("coil100_canonical.yaml")


def scan_coil(src: Path) -> dict[str, dict[int, Path]]:
    """{objK: {suffix A: path}} for every COIL-named file in src."""
    if not src.is_dir():
        raise CirclatError(f"COIL source {src} is not a folder.")
    found: dict[str, dict[int, Path]] = {}
    for f in src.iterdir():
        m = NAME.match(f.name)
        if m:
            found.setdefault(f"obj{int(m.group(1))}", {})[int(m.group(2))] = f
    if not found:
        raise CirclatError(f"{src} holds no COIL images named objK__A.png.")
    return found


def detect_naming(found: dict[str, dict[int, Path]]) -> str:
    """'angle' (COIL-100: suffixes are degrees, multiples of 5 up to 355) or 'index' (COIL-20: 0..71)."""
    suffixes = {a for poses in found.values() for a in poses}
    if max(suffixes) >= 72 and all(a % 5 == 0 for a in suffixes):
        return "angle"
    if max(suffixes) < 72:
        return "index"
    raise CirclatError(f"cannot tell COIL naming from suffixes {sorted(suffixes)[:10]}...; pass --naming angle|index.")


def load_canonical_map(path: Path | None, naming: str) -> dict[str, float] | None:
    """object -> canonical angle in degrees. The COIL-100 default (``coil100_canonical.yaml``) is the
    24-object map of the paper authors' published code (github.com/3lis/neuro-circ-latent); the
    paper's text names the objects but not the angles."""
    if path is None:
        if naming != "angle":
            return None
        path = CANONICAL_COIL100
    try:
        d = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise CirclatError(f"canonical-pose map {path} cannot be read: {e}") from None
    if not isinstance(d, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in d.values()):
        raise CirclatError(f"canonical-pose map {path} must map object names to angles in degrees (obj5: 0).")
    bad = [k for k, v in d.items() if not math.isfinite(v)]
    if bad:
        raise CirclatError(
            f"canonical-pose map {path}: the angle of {bad[0]} is {d[bad[0]]}; use a finite number of degrees."
        )
    return {str(k): float(v) for k, v in d.items()}


def pad_rotate_resize(img: np.ndarray, deg: float, size: int) -> np.ndarray:
    """Pad onto a canvas twice the size (black), rotate about the centre, resize to size."""
    h, w = img.shape[:2]
    canvas = np.zeros((2 * h, 2 * w) + img.shape[2:], img.dtype)
    canvas[h // 2 : h // 2 + h, w // 2 : w // 2 + w] = img
    rot = rotate_about_centre(canvas, deg)
    out = cv2.resize(rot, (size, size), interpolation=cv2.INTER_AREA)
    return out.reshape(size, size, *img.shape[2:])


def build_coil_proc(
    src,
    naming: str = "auto",
    canonical: str | None = None,
    objects: list[str] | str | None = None,
    size: int = 128,
    poses: int = 72,
    k_folds: int = 4,
    seed: int = 0,
    grey: bool = False,
    progress: bool = True,
) -> PoseSet:
    src = Path(src)
    found = scan_coil(src)
    naming = detect_naming(found) if naming == "auto" else naming
    if naming not in ("angle", "index"):
        raise CirclatError(f"naming {naming!r}: use auto, angle or index.")
    cmap = load_canonical_map(Path(canonical) if canonical else None, naming)
    by_number = lambda names: sorted(names, key=lambda n: int(n[3:]))  # noqa: E731
    if objects == "all":  # every object in SRC; the map's canonical pose where it has one, else the first
        names = by_number(found)
    else:
        names = list(objects) if objects else by_number(cmap if cmap else found)
    missing = [n for n in names if n not in found]
    if missing:
        raise CirclatError(f"objects {missing} have no images in {src}.")
    step = 360.0 / poses
    imgs = []
    colour = None
    for n in tqdm(names, desc="coil-proc", disable=not progress):
        ang = (cmap or {}).get(n, None)
        if ang is None:
            key = min(found[n])
        else:
            key = int(round(ang)) if naming == "angle" else int(round(ang / 5.0))
        f = found[n].get(key)
        if f is None:
            raise CirclatError(f"canonical pose {ang} of {n} is missing: no {n}__{key}.png in {src}.")
        im = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if im is None:
            raise CirclatError(f"{f} is not a readable image.")
        if im.ndim == 2 or grey:
            im = im if im.ndim == 2 else cv2.cvtColor(im[:, :, :3], cv2.COLOR_BGR2GRAY)
            im = im[:, :, None]
        else:
            im = cv2.cvtColor(im[:, :, :3], cv2.COLOR_BGR2RGB)
        if colour is None:
            colour = im.shape[2]
        elif im.shape[2] != colour:
            im = np.repeat(im, 3, axis=2) if colour == 3 else cv2.cvtColor(im, cv2.COLOR_RGB2GRAY)[:, :, None]
        if im.dtype != np.uint8:
            im = (im / 257).astype(np.uint8)
        imgs.append(np.stack([pad_rotate_resize(im, p * step, size) for p in range(poses)]))
    arr = np.stack(imgs)
    return PoseSet(
        arr,
        list(names),
        "coil-proc",
        make_folds(list(names), k_folds, seed),
        {
            "source": str(src),
            "naming": naming,
            "canonical": {n: (cmap or {}).get(n) for n in names},
            "axis": "image plane, counter-clockwise",
            "step_deg": step,
        },
    )


def build_coil_turntable(
    src, size: int = 128, grey: bool = False, seed: int = 0, k_folds: int = 4, progress: bool = True
) -> PoseSet:
    """COIL's own 72 turntable views per object as a pose set (out-of-plane rotation, no padding)."""
    src = Path(src)
    found = scan_coil(src)
    naming = detect_naming(found)
    names = sorted(found, key=lambda n: int(n[3:]))
    keys = list(range(0, 360, 5)) if naming == "angle" else list(range(72))
    imgs = []
    for n in tqdm(names, desc="coil-turntable", disable=not progress):
        row = []
        for k in keys:
            f = found[n].get(k)
            im = None if f is None else cv2.imread(str(f), cv2.IMREAD_COLOR)
            if im is None:
                raise CirclatError(f"{src / f'{n}__{k}.png'} is missing or unreadable.")
            im = cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)[:, :, None] if grey else cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
            row.append(cv2.resize(im, (size, size), interpolation=cv2.INTER_AREA).reshape(size, size, -1))
        imgs.append(np.stack(row))
    return PoseSet(
        np.stack(imgs),
        names,
        "coil-turntable",
        make_folds(names, k_folds, seed),
        {"source": str(src), "naming": naming, "axis": "turntable (out of plane)", "step_deg": 5.0},
    )
