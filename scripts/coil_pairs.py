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

"""A `circlat estimate --pairs` CSV from a COIL folder: each pair one object's pose turned in the image
plane by two continuous angles (on its dark background), with both views' masks and the true yaw as
the node publishes it (REP 103, axis_sign 1).

    python3 scripts/coil_pairs.py COIL20_DIR runs/coil_pairs --pairs 1000 --objects 11-20 --seed 16
    circlat estimate --pairs runs/coil_pairs/pairs.csv --set accuracy=fast --json runs/coil_pairs/answers.json
"""

import argparse
import csv
import math
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ros2_circlat.angles import image_to_rep103
from ros2_circlat.data.coil import scan_coil
from ros2_circlat.library import dark_background_mask


def turned(img: np.ndarray, deg: float) -> np.ndarray:
    """``img`` turned counter-clockwise on the display by ``deg`` about its centre (dark corners)."""
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), deg, 1.0)
    return cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)


ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("coil", type=Path)
ap.add_argument("out", type=Path)
ap.add_argument("--pairs", type=int, default=1000)
ap.add_argument("--objects", default="11-20", help="COIL object numbers, a range A-B")
ap.add_argument("--seed", type=int, default=16)
a = ap.parse_args()
lo, hi = (int(v) for v in a.objects.split("-"))
found = scan_coil(a.coil)
objects = [f"obj{k}" for k in range(lo, hi + 1) if f"obj{k}" in found]
if not objects:
    raise SystemExit(f"{a.coil}: no COIL objects {a.objects}")
rng = np.random.default_rng(a.seed)
a.out.mkdir(parents=True, exist_ok=True)
rows = []
for i in tqdm(range(a.pairs), desc="pairs"):
    obj = objects[int(rng.integers(len(objects)))]
    poses = found[obj]
    path = poses[sorted(poses)[int(rng.integers(len(poses)))]]
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    base, turn = rng.uniform(0, 360), rng.uniform(-180, 180)
    row = {"truth": f"{float(image_to_rep103(math.radians(turn))):.6f}"}
    for side, deg in (("ref", base), ("cur", base + turn)):
        view = turned(img, deg)
        cv2.imwrite(str(a.out / f"{i:05d}_{side}.png"), view)
        cv2.imwrite(str(a.out / f"{i:05d}_{side}_mask.png"), dark_background_mask(view).astype(np.uint8) * 255)
        row[side], row[f"{side}_mask"] = f"{i:05d}_{side}.png", f"{i:05d}_{side}_mask.png"
    rows.append(row)
with open(a.out / "pairs.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=["ref", "cur", "ref_mask", "cur_mask", "truth"])
    w.writeheader()
    w.writerows(rows)
print(f"wrote {len(rows)} pairs to {a.out / 'pairs.csv'}")
