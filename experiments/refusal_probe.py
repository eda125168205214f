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

"""Probe: what the node publishes at its defaults (the calibrated confidence, `confidence_threshold`)
on rendered scenes, per crop, through `circlat estimate`: the share answered, the share of those
answers whose grasp is within 10 degrees, AUROC and ECE of the confidence, E_pi of the answered.

    circlat data scenes runs/scenes_sealed --scenes 300 --seed 23 --split test --families pybullet
    python3 experiments/refusal_probe.py runs/scenes_sealed [--crops none,depth,mask] [--set NAME=VALUE ...]
"""

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from ros2_circlat.data.scenes import load_scenes
from ros2_circlat.metrics import auroc, e_pi, expected_calibration_error

ap = argparse.ArgumentParser()
ap.add_argument("scenes", type=Path)
ap.add_argument("--crops", default="none,depth,mask")
ap.add_argument("--set", action="append", default=[], help="circlat estimate --set NAME=VALUE")
a = ap.parse_args()
a.scenes = a.scenes.resolve()
listed = load_scenes(a.scenes)["scenes"]
work = a.scenes / "refusal_probe"
work.mkdir(exist_ok=True)
truth = np.array([float(-s["yaw"]) for s in listed])  # the scenes' image-convention turn, as published (REP 103)
print("| crop | pairs | answered | grasp within 10 deg, answered | AUROC | ECE | E_pi answered |")
print("|---|---|---|---|---|---|---|")
for crop in a.crops.split(","):
    rows = []
    for s in listed:
        d = a.scenes / s["scene"]
        row = {"ref": str(d / "a_rgb.png"), "cur": str(d / "b_rgb.png")}
        if crop == "depth":
            row |= {"ref_depth": str(d / "a_depth.png"), "cur_depth": str(d / "b_depth.png")}
        if crop == "mask":  # the target's own mask (instance 1), as a segmenter would give it
            for v, side in (("a", "ref"), ("b", "cur")):
                m = work / f"{s['scene']}_{v}_mask.png"
                if not m.is_file():
                    inst = cv2.imread(str(d / f"{v}_instances.png"), cv2.IMREAD_UNCHANGED)
                    cv2.imwrite(str(m), np.where(inst == 1, 255, 0).astype(np.uint8))
                row[f"{side}_mask"] = str(m)
        rows.append(row)
    path = work / f"pairs_{crop}.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = work / f"answers_{crop}.json"
    sets = [x for kv in [f"crop={crop}", *a.set] for x in ("--set", kv)]
    cmd = [sys.executable, "-m", "ros2_circlat.cli", "estimate", "--pairs", str(path), *sets, "--json", str(out)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rec = json.loads(out.read_text())
    conf = np.array([r["confidence"] if r["confidence"] is not None else 0.0 for r in rec])
    shown = np.array([r["yaw"] is not None for r in rec])
    # the estimate before the threshold: the published convention of yaw_image is not in the record, so the
    # answered rows carry it; the withheld ones are scored only through the confidence (AUROC, ECE) by a rerun
    every = json.loads(
        subprocess.run(
            [*cmd[:-2], "--set", "confidence_threshold=-1", "--json", "-"], check=True, capture_output=True, text=True
        ).stdout
    )
    yaw = np.array([r["yaw"] if r["yaw"] is not None else np.nan for r in every])
    err = np.degrees(np.abs((yaw - truth + math.pi) % (2 * math.pi) - math.pi))
    ok = np.minimum(err, 180 - err) <= 10
    right = float(ok[shown].mean()) if shown.any() else float("nan")
    ep = float(e_pi(truth[shown], yaw[shown]).mean()) if shown.any() else float("nan")
    print(
        f"| {crop} | {len(rec)} | {shown.mean():.3f} | {right:.3f} | {auroc(conf, ok):.3f} | "
        f"{expected_calibration_error(conf, ok):.3f} | {ep:.4f} |"
    )
