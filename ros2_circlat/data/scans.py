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


"""The object libraries' inputs: scan folders (a COIL folder, an APC-layout scan) read as views, and
pose libraries from a pose set or a folder of images. The library format and its matcher are
:mod:`ros2_circlat.library` (the node's runtime); these readers are the data side."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from ..errors import CirclatError
from ..library import Library, ScanView, build_library, wrap


def library_from_folder(estimator, folder, pose: int = 0, model: str = "") -> Library:
    """A pose library from a pose-set folder (pose ``pose`` of every object) or a folder of <object>.png images."""
    folder = Path(folder)
    if (folder / "manifest.yaml").is_file():
        from .poseset import load_poseset

        ps = load_poseset(folder)
        return build_library(estimator, {n: ps.images[i, pose] for i, n in enumerate(ps.objects)}, model)
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not files:
        raise CirclatError(f"{folder} has neither a manifest.yaml nor any .png/.jpg images to build a library from.")
    imgs = {}
    for f in files:
        im = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if im is None:
            raise CirclatError(f"{f} is not a readable image.")
        imgs[f.stem] = cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
    return build_library(estimator, imgs, model)


def is_scan_folder(src) -> bool:
    """A COIL folder (objK__i.png) or an APC-layout scan (<object>/N{c}_{a}.jpg)."""
    from .coil import NAME

    src = Path(src)
    if not src.is_dir() or (src / "manifest.yaml").is_file():
        return False
    if any(NAME.match(f.name) for f in src.iterdir()):
        return True
    return any(any(d.glob("N[1-5]_*.jpg")) for d in src.iterdir() if d.is_dir())


def read_scan_views(
    src, step_deg: float | None = 10.0, cameras: str = "all", objects: list[str] | None = None, queries: bool = False
) -> list[ScanView]:
    """The turntable views of a scan folder: COIL (``objK__i.png``, 72 poses 5 degrees apart) or the
    APC layout (``<object>/N{c}_{a}.jpg`` with ``masks/``; ours from ``circlat data synth-scans``).

    ``step_deg``: the views nearest to every multiple of it (the library's scan); None: all views.
    ``queries``: the other views instead (those a library of that step lacks)."""
    src = Path(src)
    if not src.is_dir():
        raise CirclatError(f"scan source {src} is not a folder.")
    from .coil import NAME

    if any(NAME.match(f.name) for f in src.iterdir()):
        listing = _coil_listing(src)
    else:
        listing = _apc_listing(src, cameras)
    if objects:
        unknown = sorted(set(objects) - {o for o, _, _, _ in listing})
        if unknown:
            raise CirclatError(f"objects {unknown} are not in {src}.")
        listing = [row for row in listing if row[0] in objects]
    chosen = _select(listing, step_deg, queries)
    if not chosen:
        raise CirclatError(f"{src}: no views {'between' if queries else 'at'} the {step_deg}-degree scan poses.")
    views = []
    for obj, cam, deg, paths in chosen:
        im = cv2.imread(str(paths[0]), cv2.IMREAD_UNCHANGED)
        if im is None:
            raise CirclatError(f"{paths[0]} is not a readable image.")
        if im.ndim == 3:
            im = cv2.cvtColor(im[:, :, :3], cv2.COLOR_BGR2RGB)
        mask = None
        if paths[1] is not None:
            from .apc import read_mask

            mask = read_mask(paths[1])
            if mask.shape != im.shape[:2]:
                raise CirclatError(f"mask {paths[1]} does not match the size of {paths[0]}.")
        views.append(ScanView(obj, cam, math.radians(deg), im, mask))
    return views


def _coil_listing(src: Path) -> list[tuple]:
    from .coil import detect_naming, scan_coil

    found = scan_coil(src)
    naming = detect_naming(found)
    rows = []
    for obj in sorted(found, key=lambda o: int(o[3:])):
        poses = found[obj]
        for a in sorted(poses):
            deg = float(a) if naming == "angle" else 5.0 * a
            rows.append((obj, "", deg, (poses[a], None)))
    return rows


def _apc_listing(src: Path, cameras: str) -> list[tuple]:
    from .apc import image_path, list_objects, mask_path, parse_cameras

    rows = []
    for obj in list_objects(src):
        for cam in parse_cameras(cameras):
            angles = sorted(int(p.stem.split("_")[1]) for p in (src / obj).glob(f"N{cam}_*.jpg"))
            for a in angles:
                mp = mask_path(src, obj, cam, a)
                rows.append((obj, f"N{cam}", float(a), (image_path(src, obj, cam, a), mp if mp.is_file() else None)))
    if not rows:
        raise CirclatError(f"{src} holds no COIL images (objK__i.png) and no APC-layout views (<object>/N1_0.jpg).")
    return rows


def _select(listing: list[tuple], step_deg: float | None, queries: bool) -> list[tuple]:
    """The rows nearest to each multiple of step_deg, per object and camera (or, with queries, the rest)."""
    if step_deg is None:
        return [] if queries else listing
    if not step_deg > 0:
        raise CirclatError(f"--step-deg {step_deg}: use a positive number of degrees.")
    groups: dict[tuple, list[tuple]] = {}
    for row in listing:
        groups.setdefault((row[0], row[1]), []).append(row)
    out: list[tuple] = []
    for rows in groups.values():
        degs = np.array([r[2] for r in rows])
        keep = set()
        for k in range(int(round(360 / step_deg))):
            d = np.abs(wrap(np.radians(degs - k * step_deg)))
            keep.add(int(np.argmin(d)))
        out.extend(r for i, r in enumerate(rows) if (i in keep) != queries)
    return out


# --------------------------------------------------------------------------- matching
