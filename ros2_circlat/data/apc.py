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

"""APC-proc (paper section 5.2): masked, cropped turntable scans, one pose set per camera.

SRC has the Amazon Picking Challenge / BigBIRD layout::

    SRC/<object>/N{c}_{a}.jpg               camera c = 1..5, turntable angle a = 0..357 step 3
    SRC/<object>/masks/N{c}_{a}_mask.pbm    segmentation mask of the object

Every pixel outside the mask is erased (background colour configurable). The crop is a square
that holds the object in all 120 poses of that camera, computed from the masks plus a margin
(the paper's script hard-coded it), then resized to the model size.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from ..atomic import atomic_dir
from ..errors import CirclatError
from .poseset import PoseSet, make_folds

CAMERAS = (1, 2, 3, 4, 5)


def parse_cameras(spec: str) -> list[int]:
    """'N5', '5', '1-5', 'N1,N5', 'all' -> [camera numbers]."""
    spec = str(spec).strip().upper()
    if spec in ("ALL", ""):
        return list(CAMERAS)
    out: list[int] = []
    for part in spec.replace("N", "").split(","):
        try:
            if "-" in part:
                a, b = part.split("-")
                out.extend(range(int(a), int(b) + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise CirclatError(f"camera {spec!r}: use N1..N5, a range 1-5, a list N1,N5 or all.") from None
    bad = [c for c in out if c not in CAMERAS]
    if bad:
        raise CirclatError(f"camera(s) {bad} do not exist; APC has N1..N5.")
    return out


def image_path(src: Path, obj: str, cam: int, angle: int) -> Path:
    return src / obj / f"N{cam}_{angle}.jpg"


def mask_path(src: Path, obj: str, cam: int, angle: int) -> Path:
    return src / obj / "masks" / f"N{cam}_{angle}_mask.pbm"


def read_mask(path: Path, polarity: str = "auto") -> np.ndarray:
    """Boolean object mask. BigBIRD-style PBMs draw the object black on white; ``auto`` takes the
    value that covers less of the image border as the object."""
    m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path.is_file() else None
    if m is None:
        raise CirclatError(f"mask {path} is missing or not a readable PBM image.")
    dark = m < 128
    if polarity == "black":
        return dark
    if polarity == "white":
        return ~dark
    border = np.concatenate([dark[0], dark[-1], dark[:, 0], dark[:, -1]])
    return dark if border.mean() < 0.5 else ~dark


def square_crop_box(masks: list[np.ndarray], margin: float) -> tuple[int, int, int]:
    """(x0, y0, side): a square around the union of all masks, grown by ``margin`` of its side."""
    union = np.logical_or.reduce(masks)
    ys, xs = np.nonzero(union)
    if len(xs) == 0:
        raise CirclatError("every mask is empty: no object pixels to crop around.")
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    side = int(np.ceil(max(x1 - x0, y1 - y0) * (1 + 2 * margin)))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return int(round(cx - side / 2)), int(round(cy - side / 2)), side


def crop_padded(img: np.ndarray, x0: int, y0: int, side: int, fill) -> np.ndarray:
    """Crop a square that may extend past the image; outside pixels get ``fill``."""
    h, w = img.shape[:2]
    out = np.empty((side, side) + img.shape[2:], img.dtype)
    out[...] = fill
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x0 + side, w), min(y0 + side, h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = img[sy0:sy1, sx0:sx1]
    return out


def list_objects(src: Path) -> list[str]:
    if not src.is_dir():
        raise CirclatError(f"APC source {src} is not a folder.")
    objs = sorted(d.name for d in src.iterdir() if d.is_dir() and not d.name.startswith("."))
    if not objs:
        raise CirclatError(f"{src} holds no object folders (expected SRC/<object>/N1_0.jpg ...).")
    return objs


def process_object(
    src: Path, obj: str, cam: int, angles: list[int], size: int, margin: float, background, polarity: str
) -> np.ndarray:
    """(poses, size, size, 3) uint8 of one object and camera; raises CirclatError naming a bad file."""
    masks = []
    for a in angles:
        mp = mask_path(src, obj, cam, a)
        masks.append(read_mask(mp, polarity))
        if masks[-1].shape != masks[0].shape:  # before the union of all masks, which needs one size
            raise CirclatError(
                f"mask {mp} is {masks[-1].shape[1]}x{masks[-1].shape[0]}, the first mask of {obj} "
                f"N{cam} {masks[0].shape[1]}x{masks[0].shape[0]}: a scan's masks and images share one size."
            )
    x0, y0, side = square_crop_box(masks, margin)
    out = np.empty((len(angles), size, size, 3), np.uint8)
    for i, a in enumerate(angles):
        ip = image_path(src, obj, cam, a)
        im = cv2.imread(str(ip), cv2.IMREAD_COLOR) if ip.is_file() else None
        if im is None:
            raise CirclatError(f"image {ip} is missing or not a readable JPEG.")
        if im.shape[:2] != masks[i].shape:
            raise CirclatError(
                f"image {ip} is {im.shape[1]}x{im.shape[0]} but its mask is {masks[i].shape[1]}x{masks[i].shape[0]}."
            )
        im = cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
        im[~masks[i]] = background
        crop = crop_padded(im, x0, y0, side, background)
        out[i] = cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA if side > size else cv2.INTER_LINEAR)
    return out


def scan_poses(src: Path) -> int:
    """Turntable poses of a scan folder: SRC/synth.yaml's ``poses`` (our renderer), else 120 (APC)."""
    meta = src / "synth.yaml"
    if not meta.is_file():
        return 120
    n = (yaml.safe_load(meta.read_text()) or {}).get("poses", 120)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise CirclatError(f"{meta}: poses {n!r} is not a positive whole number.")
    return n


def build_apc_proc(
    src,
    cameras="all",
    size: int = 128,
    margin: float = 0.05,
    background=(0, 0, 0),
    poses: int | None = None,
    skip_missing: bool = False,
    mask_polarity: str = "auto",
    n_test: int | None = None,
    seed: int = 0,
    progress: bool = True,
    report: dict | None = None,
) -> dict[int, PoseSet]:
    """{camera: PoseSet}. Missing/unreadable files raise, or with ``skip_missing`` drop that object
    (counted in ``report['skipped']``). ``poses`` None: the ``poses`` that ``circlat data synth-scans``
    wrote in SRC/synth.yaml, else the APC layout's 120 (3-degree steps)."""
    src = Path(src)
    objs = list_objects(src)
    poses = poses or scan_poses(src)
    angles = [round(i * 360 / poses) for i in range(poses)]
    report = report if report is not None else {}
    report.setdefault("skipped", [])
    result = {}
    for cam in parse_cameras(cameras):
        names, stacks = [], []
        for obj in tqdm(objs, desc=f"apc-proc N{cam}", disable=not progress):
            try:
                stacks.append(process_object(src, obj, cam, angles, size, margin, background, mask_polarity))
                names.append(obj)
            except CirclatError as e:
                if not skip_missing:
                    raise
                report["skipped"].append({"object": obj, "camera": f"N{cam}", "reason": str(e)})
        if len(names) < 2:
            raise CirclatError(f"camera N{cam}: only {len(names)} complete object(s) in {src}; need at least 2.")
        folds = make_folds(names, 1, seed, n_test=n_test if n_test is not None else max(1, round(len(names) * 7 / 27)))
        result[cam] = PoseSet(
            np.stack(stacks),
            names,
            f"apc-proc-N{cam}",
            folds,
            {"camera": f"N{cam}", "source": str(src), "axis": "turntable", "step_deg": 360 / poses, "margin": margin},
        )
    return result


def write_apc_proc(sets: dict[int, PoseSet], dst, overwrite: bool = False) -> Path:
    """DST/N{c}/ one pose set per camera; the whole DST appears at once (atomic rename)."""
    dst = Path(dst)
    with atomic_dir(dst, overwrite=overwrite) as tmp:
        for cam, ps in sets.items():
            ps.save(tmp / f"N{cam}")
    return dst
