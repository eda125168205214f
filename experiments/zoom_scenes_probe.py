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

"""Probe: the whole frame through the mask head, then the frame cut out by the head's own mask and
run again (a second pass at full resolution), on rendered scenes, for one or more checkpoints.

python3 experiments/zoom_scenes_probe.py SCENES CKPT [CKPT ...] [--limit N]

Per checkpoint: E_pi / E_2pi / median deg of the whole frame (one pass), of the head's-mask crop
(one pass), and of that crop with the peer check (silhouette of the head's mask); the head's mask IoU
against the renderer's (median, share under 0.5)."""

import argparse

import cv2
import numpy as np
import torch
from scipy import ndimage

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi
from ros2_circlat.classical import PeerView, peer_check
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import Estimator
from ros2_circlat.imaging import crop_mask, crop_silhouette
from ros2_circlat.preprocess import fit_image, to_tensor


def head_mask(est: Estimator, rgb: np.ndarray, rotations: int = 1) -> np.ndarray:
    """The head's mask of the whole frame at the frame's resolution, 0/255: p > 0.5, the piece
    with the most probability mass."""
    model = est.model
    x = model.normalise(to_tensor(fit_image(rgb, model.cfg)[None]))
    with torch.inference_mode():
        enc = model.encoder
        if rotations > 1:
            p = enc.mask_probability(x, rotations)
        else:
            p = torch.sigmoid(enc.mask(x))
    p = p[0, 0].numpy().astype(np.float32)
    h, w = rgb.shape[:2]
    s = min(h, w)
    big = cv2.resize(p, (s, s), interpolation=cv2.INTER_LINEAR)
    full = np.zeros((h, w), np.float32)
    y0, x0 = (h - s) // 2, (w - s) // 2
    full[y0 : y0 + s, x0 : x0 + s] = big
    on = full > 0.5
    lab, n = ndimage.label(on)
    if n == 0:
        raise CirclatError("empty head mask")
    mass = ndimage.sum(full, lab, range(1, n + 1))
    return np.where(lab == 1 + int(np.argmax(mass)), 255, 0).astype(np.uint8)


def head_box(est: Estimator, rgb: np.ndarray, side_radii: float) -> np.ndarray:
    """The frame cut to a square about the head's mask centroid, ``side_radii`` times its RMS
    radius a side, the background kept (the second pass segments again, at a finer scale)."""
    model = est.model
    x = model.normalise(to_tensor(fit_image(rgb, model.cfg)[None]))
    with torch.inference_mode():
        p = torch.sigmoid(model.encoder.mask(x))[0, 0].numpy().astype(np.float64)
    h, w = rgb.shape[:2]
    s = min(h, w)
    k = s / p.shape[0]
    ys, xs = np.mgrid[: p.shape[0], : p.shape[1]]
    m = p.sum() + 1e-9
    cy, cx = (p * ys).sum() / m, (p * xs).sum() / m
    rms = np.sqrt((p * ((ys - cy) ** 2 + (xs - cx) ** 2)).sum() / m)
    cx, cy = (cx + 0.5) * k + (w - s) / 2, (cy + 0.5) * k + (h - s) / 2
    half = max(8.0, side_radii * rms * k / 2)
    M = np.float32([[1, 0, half - cx], [0, 1, half - cy]])
    side = int(round(2 * half))
    return cv2.warpAffine(rgb, M, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def summary(t, e) -> str:
    t, e = np.asarray(t), np.asarray(e)
    d = np.degrees(np.abs(wrap_pi(e - t)))
    return f"{e_pi(t, e).mean():.4f} / {e_2pi(t, e).mean():.4f} ({np.median(d):.1f} deg)"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes")
    ap.add_argument("ckpts", nargs="+")
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--rotations", type=int, default=1)
    a = ap.parse_args()
    scenes = load_scenes(a.scenes)["scenes"]
    scenes = scenes[: a.limit] if a.limit else scenes
    for ck in a.ckpts:
        est = Estimator(ck)
        truth, whole, zoom, voted, ious = [], [], [], [], []
        boxed: dict[float, list] = {k: [] for k in (4.0, 6.0)}
        for s in scenes:
            v = {k: read_view(a.scenes, s["scene"], k) for k in "ab"}
            if not all((v[k][2] == 1).any() for k in "ab"):
                continue
            truth.append(s["yaw"])
            whole.append(float(est.estimate([v["a"][0]], [v["b"][0]]).yaw[0]))
            for k, got in boxed.items():
                got.append(float(est.estimate([head_box(est, v["a"][0], k)], [head_box(est, v["b"][0], k)]).yaw[0]))
            try:
                m = {k: head_mask(est, v[k][0], a.rotations) for k in "ab"}
            except CirclatError:
                zoom.append(whole[-1])
                voted.append(whole[-1])
                continue
            for k in "ab":
                tm = v[k][2] == 1
                ious.append(((m[k] > 0) & tm).sum() / max(1, ((m[k] > 0) | tm).sum()))
            ca, cb = crop_mask(v["a"][0], m["a"]), crop_mask(v["b"][0], m["b"])
            y = float(est.estimate([ca], [cb]).yaw[0])
            zoom.append(y)
            pc = peer_check(y, "mask", ca, cb, (PeerView(crop_silhouette(m["a"])), PeerView(crop_silhouette(m["b"]))))
            voted.append(pc.yaw)
        ious = np.asarray(ious)
        print(f"{ck}: {len(truth)} pairs")
        print(f"  whole frame, one pass        {summary(truth, whole)}")
        print(f"  head's mask crop, one pass   {summary(truth, zoom)}")
        for k, got in boxed.items():
            print(f"  head's box {k} radii, again  {summary(truth, got)}")
        print(f"  head's mask crop + peer vote {summary(truth, voted)}")
        print(f"  head mask IoU median {np.median(ious):.3f}, under 0.5: {(ious < 0.5).mean():.3f}")


if __name__ == "__main__":
    main()
