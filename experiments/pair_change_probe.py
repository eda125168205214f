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

"""Probe: the pair itself finds the object. Between the two views the target turns and the rest of
the scene stays; register view b onto view a by the whole frame (ECC, affine), and what differs is
the target. That change keeps the pieces of the mask head's mask that the target is. And GrabCut
seeded by the head's probability (``grabcut.object_from_probability``, what crop:=grabcut does
without an ROI), over one or four quarter turns of the head, and the pair's choice among candidate
cuts by how alike the two views' areas are.

python3 experiments/pair_change_probe.py SCENES CKPT [--limit N]

Per variant: the masks' IoU against the renderer's and E_pi of the masked crops as the node
publishes them (crop:=mask with the peer check), beside the head's own mask and the perfect one."""

import argparse

import cv2
import numpy as np
from scipy import ndimage

from ros2_circlat.angles import e_2pi, e_pi, wrap_pi
from ros2_circlat.classical import PeerView, peer_check
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import Estimator
from ros2_circlat.grabcut import object_from_probability
from ros2_circlat.imaging import crop_mask, crop_silhouette


def largest(on: np.ndarray, weight: np.ndarray) -> np.ndarray:
    lab, n = ndimage.label(on)
    if n == 0:
        raise CirclatError("empty mask")
    mass = ndimage.sum(weight, lab, range(1, n + 1))
    return lab == 1 + int(np.argmax(mass))


def grey(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0


def register(ga: np.ndarray, gb: np.ndarray, ignore: np.ndarray | None = None) -> np.ndarray:
    """Affine warp W with gb(W x) ~ ga(x), by ECC (gain and offset drop out)."""
    W = np.eye(2, 3, dtype=np.float32)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 60, 1e-5)
    m = None if ignore is None else (~ignore).astype(np.uint8)
    try:
        _, W = cv2.findTransformECC(ga, gb, W, cv2.MOTION_AFFINE, crit, m, 5)
    except cv2.error:
        W = np.eye(2, 3, dtype=np.float32)
    return W


def local_ncc_change(a: np.ndarray, b: np.ndarray, win: int = 7) -> np.ndarray:
    """1 - the local normalised cross-correlation of a and b (win x win windows); flat windows in both
    count as unchanged, flat in one only as changed."""
    k = (win, win)
    ma, mb = cv2.blur(a, k), cv2.blur(b, k)
    va = cv2.blur(a * a, k) - ma * ma
    vb = cv2.blur(b * b, k) - mb * mb
    cab = cv2.blur(a * b, k) - ma * mb
    eps = 1e-4
    ncc = cab / np.sqrt(np.maximum(va, 0) * np.maximum(vb, 0) + eps * eps)
    flat_a, flat_b = va < eps, vb < eps
    ch = 1 - ncc
    ch[flat_a & flat_b] = np.abs(ma - mb)[flat_a & flat_b] * 4
    return np.clip(ch, 0, 2)


def change_maps(rgb_a: np.ndarray, rgb_b: np.ndarray, pa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The change between the views in a's frame and in b's: the local-NCC change of colour after
    registering b onto a, plus the grey level difference after a global gain fit."""
    ga, gb = grey(rgb_a), grey(rgb_b)
    ga_s, gb_s = cv2.GaussianBlur(ga, (0, 0), 1.0), cv2.GaussianBlur(gb, (0, 0), 1.0)
    W = register(ga_s, gb_s)
    h, w = ga.shape
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    wb = cv2.warpAffine(gb_s, W, (w, h), flags=flags, borderMode=cv2.BORDER_REFLECT)
    valid = cv2.warpAffine(np.ones_like(gb), W, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT) > 0.5
    ch = local_ncc_change(ga_s, wb)
    # the global light change: a gain and an offset over the frame
    A = np.stack([wb[valid], np.ones(valid.sum(), np.float32)], 1)
    coef, *_ = np.linalg.lstsq(A, ga_s[valid], rcond=None)
    d = np.abs(ga_s - (coef[0] * wb + coef[1]))
    ch = np.maximum(ch, d / max(1e-3, np.percentile(d[valid], 90)) * 0.5)
    ch[~valid] = 0
    ch_a = cv2.GaussianBlur(ch, (0, 0), 2.0)
    # into b's frame: the inverse warp
    ch_b = cv2.warpAffine(ch_a, W, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return ch_a, ch_b


def refine(p: np.ndarray, ch: np.ndarray, thr_p: float = 0.5) -> np.ndarray:
    """Of the head's pieces (p > thr_p), the one with the most head mass x mean change."""
    on = p > thr_p
    lab, n = ndimage.label(on)
    if n == 0:
        raise CirclatError("empty mask")
    idx = range(1, n + 1)
    mass = np.asarray(ndimage.sum(p, lab, idx))
    chg = np.asarray(ndimage.mean(ch, lab, idx))
    score = mass * chg
    return lab == 1 + int(np.argmax(score))


def summary(t, e) -> str:
    t, e = np.asarray(t), np.asarray(e)
    d = np.degrees(np.abs(wrap_pi(e - t)))
    return f"E_pi {e_pi(t, e).mean():.4f} E_2pi {e_2pi(t, e).mean():.4f} ({np.median(d):.2f} deg)"


def published(est: Estimator, rgb_a: np.ndarray, rgb_b: np.ndarray, ma: np.ndarray, mb: np.ndarray) -> float:
    m8a, m8b = (ma > 0).astype(np.uint8) * 255, (mb > 0).astype(np.uint8) * 255
    ca, cb = crop_mask(rgb_a, m8a), crop_mask(rgb_b, m8b)
    y = float(est.estimate([ca], [cb]).yaw[0])
    pc = peer_check(y, "mask", ca, cb, (PeerView(crop_silhouette(m8a)), PeerView(crop_silhouette(m8b))))
    return pc.yaw


def pair_area(cands: list) -> tuple:
    """Of each view's candidate masks, the pair whose areas agree best (the first on near ties)."""
    best, score = cands[0], -1.0
    for ma, _ in cands:
        for _, mb in cands:
            r = min(ma.sum(), mb.sum()) / max(1, ma.sum(), mb.sum())
            if r > score + 0.05:
                best, score = (ma, mb), r
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes")
    ap.add_argument("ckpt")
    ap.add_argument("--limit", type=int, default=0)
    a = ap.parse_args()
    scenes = load_scenes(a.scenes)["scenes"]
    scenes = scenes[: a.limit] if a.limit else scenes
    est = Estimator(a.ckpt)
    names = (
        "whole frame",
        "perfect mask",
        "head, largest piece",
        "head + change",
        "head + grabcut, 1 turn",
        "head + grabcut, 4 turns",
        "head + grabcut, 4 turns, pair area",
    )
    got: dict[str, list] = {k: [] for k in names}
    iou: dict[str, list] = {k: [] for k in names[2:]}
    truth = []
    for s in scenes:
        v = {k: read_view(a.scenes, s["scene"], k) for k in "ab"}
        if not all((v[k][2] == 1).any() for k in "ab"):
            continue
        ra, rb = v["a"][0], v["b"][0]
        ta, tb = v["a"][2] == 1, v["b"][2] == 1
        truth.append(s["yaw"])
        got["whole frame"].append(float(est.estimate([ra], [rb]).yaw[0]))
        got["perfect mask"].append(published(est, ra, rb, ta, tb))
        masks = {}
        try:
            p1 = [est.object_probability(r, 1) for r in (ra, rb)]
            p4 = [est.object_probability(r, 4) for r in (ra, rb)]
            masks["head, largest piece"] = tuple(largest(p > 0.5, p) for p in p1)
            ch_a, ch_b = change_maps(ra, rb, p1[0])
            masks["head + change"] = (refine(p1[0], ch_a), refine(p1[1], ch_b))
            masks["head + grabcut, 1 turn"] = tuple(object_from_probability(r, p) > 0 for r, p in zip((ra, rb), p1))
            cut4 = tuple(object_from_probability(r, p) > 0 for r, p in zip((ra, rb), p4))
            masks["head + grabcut, 4 turns"] = cut4
            five = tuple(object_from_probability(r, p, 5) > 0 for r, p in zip((ra, rb), p4))
            masks["head + grabcut, 4 turns, pair area"] = pair_area([cut4, five, masks["head + grabcut, 1 turn"]])
        except CirclatError:
            for k in names[2:]:
                got[k].append(got["whole frame"][-1])
            continue
        for k, (ma, mb) in masks.items():
            got[k].append(published(est, ra, rb, ma, mb))
            for m, t in ((ma, ta), (mb, tb)):
                iou[k].append((m & t).sum() / max(1, (m | t).sum()))
    print(f"{a.ckpt}: {len(truth)} pairs of {a.scenes}")
    for k in names:
        extra = ""
        if k in iou:
            extra = f"  IoU median {np.median(iou[k]):.3f}, under 0.5 {np.mean(np.asarray(iou[k]) < 0.5):.3f}"
        print(f"  {k:36s} {summary(truth, got[k])}{extra}")


if __name__ == "__main__":
    main()
