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


"""Probe: a mask head for crops about the object (a second pass) instead of the whole frame. The
table-top head over four quarter turns finds the object in the frame (largest piece of p > 0.5); a
square of 2.5 times its box's longer side is cut from the frame; a head sees that crop (the object
large, the table and pieces of others about it); its mask, back in the frame, cuts the views for the
default model and the peer check, as crop:=mask publishes them; alone and as GrabCut's seed. Heads:
one trained on such crops (``experiments/crop_head.yaml``, trained at the commit that added this
probe), the default's and the table-top model's.

python3 experiments/crop_head_probe.py SCENES CROP_HEAD_CKPT [--limit N]"""

import argparse

import numpy as np
from scipy import ndimage

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi
from ros2_circlat.bench.robustness import auroc
from ros2_circlat.classical import PeerView, peer_check
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.estimator import Estimator
from ros2_circlat.grabcut import GrabCutError, object_from_probability
from ros2_circlat.imaging import crop_mask, crop_silhouette, crop_square


def bbox(m: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(m)
    x0, y0 = int(xs.min()), int(ys.min())
    return x0, y0, int(xs.max()) - x0 + 1, int(ys.max()) - y0 + 1


def largest(p: np.ndarray) -> np.ndarray | None:
    lab, n = ndimage.label(p > 0.5)
    if n == 0:
        return None
    return lab == 1 + int(np.argmax(ndimage.sum(p, lab, range(1, n + 1))))


def head_in_crop(img: np.ndarray, head: Estimator, b: tuple, scale: float = 2.5) -> np.ndarray:
    """The head's probability on the square about box ``b``, back in the frame (0 outside it)."""
    x0, y0, w, h = b
    cx, cy = x0 + w / 2 - 0.5, y0 + h / 2 - 0.5
    cr = crop_square(img, cx, cy, scale * max(w, h))
    p = head.object_probability(cr, 4)
    s = cr.shape[0]
    X0, Y0 = int(round(cx - s / 2 + 0.5)), int(round(cy - s / 2 + 0.5))
    H, W = img.shape[:2]
    full = np.zeros((H, W), np.float32)
    sx0, sy0, sx1, sy1 = max(0, X0), max(0, Y0), min(W, X0 + s), min(H, Y0 + s)
    full[sy0:sy1, sx0:sx1] = p[sy0 - Y0 : sy1 - Y0, sx0 - X0 : sx1 - X0]
    return full


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes")
    ap.add_argument("crop_head")
    ap.add_argument("--limit", type=int, default=0)
    a = ap.parse_args()
    est, seed = Estimator("models/circlat_robust.pt"), Estimator("models/circlat_tabletop.pt")
    heads = {"crop-trained": Estimator(a.crop_head), "default": est, "table-top": seed}
    scenes = load_scenes(a.scenes)["scenes"]
    truth, yaw, conf, ious = [], {}, {}, {}
    for s in scenes[: a.limit] if a.limit else scenes:
        v = {k: read_view(a.scenes, s["scene"], k) for k in "ab"}
        if not all((v[k][2] == 1).any() for k in "ab"):
            continue
        truth.append(float(s["yaw"]))
        masks: dict = {}
        for k in "ab":
            img, t = v[k][0], v[k][2] == 1
            m1 = largest(seed.object_probability(img, 4))
            b = bbox(m1) if m1 is not None else bbox(t)
            out = {"table-top head, the frame": m1}
            for name, head in heads.items():
                p = head_in_crop(img, head, b)
                out[f"{name} head in the crop"] = largest(p)
                try:
                    out[f"{name} head in the crop + GrabCut"] = object_from_probability(img, p) > 0
                except GrabCutError:
                    out[f"{name} head in the crop + GrabCut"] = None
            for n, m in out.items():
                ious.setdefault(n, []).append(0.0 if m is None else (m & t).sum() / max(1, (m | t).sum()))
            masks[k] = out
        for n in masks["a"]:
            ma, mb = masks["a"][n], masks["b"][n]
            y, c = 0.0, 0.0
            if ma is not None and mb is not None and ma.any() and mb.any():
                m8a, m8b = ma.astype(np.uint8) * 255, mb.astype(np.uint8) * 255
                ca, cb = crop_mask(v["a"][0], m8a), crop_mask(v["b"][0], m8b)
                r = est.estimate([ca], [cb])
                aux = (
                    PeerView(crop_silhouette(m8a), float(ma.mean())),
                    PeerView(crop_silhouette(m8b), float(mb.mean())),
                )
                pc = peer_check(float(r.yaw[0]), "grabcut", ca, cb, aux)
                y, c = pc.yaw, float(r.confidence[0]) * pc.factor
            yaw.setdefault(n, []).append(y)
            conf.setdefault(n, []).append(c)
    t = np.asarray(truth)
    print(f"{len(t)} pairs of {a.scenes}; mask IoU, then E_pi as published (the default model, peer check)")
    for n, y in yaw.items():
        y, iou = np.asarray(y), np.asarray(ious[n])
        ok = np.degrees(np.abs(wrap_pi(2 * (y - t)) / 2)) <= 10
        print(
            f"  {n:38s} IoU median {np.median(iou):.3f}, under 0.5 {np.mean(iou < 0.5):.3f} | "
            f"E_pi {e_pi(t, y).mean():.4f} E_2pi {e_2pi(t, y).mean():.4f} AUROC {auroc(np.asarray(conf[n]), ok):.3f}"
        )


if __name__ == "__main__":
    main()
