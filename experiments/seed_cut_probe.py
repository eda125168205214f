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


"""Probe: where GrabCut seeded by the mask head (crop:=grabcut without an ROI) fails, and three cheap
changes to it. Per view of a scenes folder: the seeded cut's IoU with the renderer's mask as
published (sure background 15/160 of the side beyond p > 0.2), with narrower bands (8, 5, 3 / 160),
with GrabCut on Lab colours whose lightness is scaled down (shadows weigh less), and with the head
seeing the frame at 96 and 128 px instead of the model's 64; and the pair's choice among the bands
by how alike the two views' areas are.

python3 experiments/seed_cut_probe.py SCENES [--checkpoint models/circlat_tabletop.pt]"""

import argparse
import dataclasses

import cv2
import numpy as np
import torch

import ros2_circlat.grabcut as gc
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.estimator import Estimator
from ros2_circlat.preprocess import fit_image, to_tensor

BANDS = (15, 8, 5, 3)


def probability(est: Estimator, rgb: np.ndarray, size: int) -> np.ndarray:
    """The head's probability over four quarter turns with the frame fitted to ``size`` px."""
    cfg = dataclasses.replace(est.cfg, image_size=size)
    x = to_tensor(np.stack([fit_image(rgb, cfg)]))
    with torch.inference_mode():
        p = est.model.encoder.mask_probability(est.model.normalise(x), 4)[0, 0].numpy()
    h, w = rgb.shape[:2]
    s = min(h, w)
    full = np.zeros((h, w), np.float32)
    y0, x0 = (h - s) // 2, (w - s) // 2
    full[y0 : y0 + s, x0 : x0 + s] = cv2.resize(p, (s, s), interpolation=cv2.INTER_LINEAR)
    return full


def cut(rgb: np.ndarray, p: np.ndarray, band: int = 15) -> np.ndarray | None:
    gc.SEED_BAND = band / 160
    try:
        return gc.object_from_probability(rgb, p) > 0
    except gc.GrabCutError:
        return None
    finally:
        gc.SEED_BAND = 15 / 160


def lab(rgb: np.ndarray, lightness: float) -> np.ndarray:
    v = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float32)
    v[..., 0] *= lightness
    return np.clip(v, 0, 255).astype(np.uint8)


def iou(m: np.ndarray | None, t: np.ndarray) -> float:
    return 0.0 if m is None else float((m & t).sum() / max(1, (m | t).sum()))


def agree(x: float, y: float) -> float:
    return min(x, y) / max(1.0, x, y)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes")
    ap.add_argument("--checkpoint", default="models/circlat_tabletop.pt")
    a = ap.parse_args()
    est = Estimator(a.checkpoint)
    res: dict[str, list] = {}
    pairs = []
    for s in load_scenes(a.scenes)["scenes"]:
        views = []
        for k in "ab":
            rgb, _depth, inst = read_view(a.scenes, s["scene"], k)[:3]
            t = inst == 1
            if not t.any():
                break
            p = probability(est, rgb, est.cfg.image_size)
            v = {}
            for b in BANDS:
                m = cut(rgb, p, b)
                v[b] = (iou(m, t), 0 if m is None else int(m.sum()))
                res.setdefault(f"band {b}/160", []).append(v[b][0])
            for w in (1.0, 0.7, 0.35):
                res.setdefault(f"Lab, lightness x{w}", []).append(iou(cut(lab(rgb, w), p), t))
            for size in (96, 128):
                res.setdefault(f"head at {size} px", []).append(iou(cut(rgb, probability(est, rgb, size)), t))
            views.append(v)
        if len(views) == 2:
            pairs.append(views)
    chosen = []
    for va, vb in pairs:  # the pair's bands whose areas agree best, where the published ones disagree
        best, sc = (15, 15), agree(va[15][1], vb[15][1])
        if sc < 0.7:
            for i in BANDS:
                for j in BANDS:
                    s2 = agree(va[i][1], vb[j][1]) if va[i][1] and vb[j][1] else 0.0
                    if s2 > sc + 0.05:
                        best, sc = (i, j), s2
        chosen += [va[best[0]][0], vb[best[1]][0]]
    res["pair's bands by area"] = chosen
    res["oracle band"] = [max(v[b][0] for b in BANDS) for pv in pairs for v in pv]
    print(f"{a.checkpoint}: {len(pairs)} pairs of {a.scenes}; mask IoU with the renderer's")
    for k, v in res.items():
        v = np.asarray(v)
        print(f"  {k:24s} mean {v.mean():.3f} median {np.median(v):.3f} under 0.5 {np.mean(v < 0.5):.3f}")


if __name__ == "__main__":
    main()
