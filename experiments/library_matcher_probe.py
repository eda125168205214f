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

"""Which scan matcher reads turntable views best? Variants of the library's crops and readout.

    python3 experiments/library_matcher_probe.py COIL20_DIR SYNTH_VAL [--robot-seeds 100,101]

Validation only: COIL-20 objects 1-10 as queries (all 20 in the library; those ten trained the
default model) clean and at the robot level on the *training* texture bank (not the bench's test
photographs), and ``circlat data synth-scans SYNTH_VAL --objects 12 --poses 72 --seed 11`` (every
camera). Per variant: E_pi, median degrees, identity, and the objects that carry the error.
Variants: the crop's side, the features (appearance + silhouette; + gradients), the readout
(parabola through the scores; the best blend of the two neighbouring stored views), a small search
of the query's crop centre and scale.
"""

import argparse
from collections import defaultdict

import cv2
import numpy as np

from ros2_circlat.data.scans import read_scan_views
from ros2_circlat.library import CROP_SCALE, blend_weight, dark_background_mask, grey, wrap
from ros2_circlat.metrics import e_pi


def crop_features(img, mask, size=48, dx=0.0, dy=0.0, ds=1.0, grad=0.0, sil_w=1.0):
    """Like library.normalised_crop, sub-pixel (warpAffine on a pre-blurred image), the crop centre
    moved by (dx, dy) crop pixels and its side scaled by ds; -> one unit feature row."""
    g = grey(img)
    m = (dark_background_mask(img) if mask is None else np.asarray(mask)) > 0
    if m.ndim == 3:
        m = m[:, :, 0]
    ys, xs = np.nonzero(m)
    side = CROP_SCALE * max(xs.max() - xs.min() + 1, ys.max() - ys.min() + 1) * ds
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    k = side / size
    cx, cy = cx + dx * k, cy + dy * k
    sigma = max(0.0, 0.5 * (k - 1))
    gm, mf = g * m, m.astype(np.float32)
    if sigma > 0.05:
        gm = cv2.GaussianBlur(gm, (0, 0), sigma)
        mf = cv2.GaussianBlur(mf, (0, 0), sigma)
    # output pixel (u, v) <- input (cx + (u + 0.5 - size/2) k - 0.5, ...)
    M = np.array([[k, 0, cx - size / 2 * k + 0.5 * k - 0.5], [0, k, cy - size / 2 * k + 0.5 * k - 0.5]], np.float32)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    a = cv2.warpAffine(gm, M, (size, size), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    w = cv2.warpAffine(mf, M, (size, size), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    inside = w > 0.5
    app = np.where(inside, a / np.maximum(w, 1e-6), 0.0)
    vals = app[inside]
    app = np.where(inside, (app - vals.mean()) / (vals.std() + 1e-3), 0.0)
    parts = [unit(app), sil_w * unit(w - w.mean())]
    if grad:
        gy, gx = np.gradient(app * w)
        parts += [grad * unit(np.concatenate([gx.ravel(), gy.ravel()]))]
    return unit(np.concatenate([p.ravel() for p in parts]))


def library_row(img, mask):
    from ros2_circlat.library import feature_rows, normalised_crop

    a, s = normalised_crop(img, mask)
    return unit(feature_rows(a[None], s[None])[0])


def unit(x):
    x = np.asarray(x, np.float32)
    return x / (float(np.linalg.norm(x)) + 1e-12)


def robot(views, seed):
    """Queries at the robot level on the training texture bank (validation, not the bench's test photographs)."""
    import ros2_circlat.bench.library as bl
    from ros2_circlat.data import textures

    orig = textures.texture_bank
    textures.texture_bank = lambda split="test", **kw: orig("train", n_procedural=16, seed=seed)
    try:
        return bl.robot_queries(views, seed)
    finally:
        textures.texture_bank = orig


def evaluate(lib_views, queries, variant):
    size, grad, sil_w, readout, jitter = (variant.get(k) for k in ("size", "grad", "sil_w", "readout", "jitter"))
    feat = crop_features if not variant.get("library") else (lambda im, m, *a, **k: library_row(im, m))
    F = np.stack([feat(v.image, v.mask, size, grad=grad, sil_w=sil_w) for v in lib_views])
    objs = np.array([v.object for v in lib_views])
    cams = np.array([v.camera for v in lib_views])
    angs = np.array([v.angle for v in lib_views])
    moves = [(0.0, 0.0, 1.0)]
    if jitter:
        d = jitter
        moves = [(x, y, s) for x in (-d, 0, d) for y in (-d, 0, d) for s in (0.95, 1.0, 1.05)]
    est, ids, per_obj = [], [], defaultdict(list)
    for q in queries:
        Q = np.stack([feat(q.image, q.mask, size, *mv, grad=grad, sil_w=sil_w) for mv in moves])
        S = Q @ F.T  # (moves, T)
        sc = S.max(0)
        ids.append(objs[np.argmax(sc)] == q.object)
        own = np.flatnonzero(objs == q.object)
        t = own[np.argmax(sc[own])]
        grp = own[cams[own] == cams[t]]
        grp = grp[np.argsort(angs[grp])]
        Fv = F
        if variant.get("centre"):  # the angle from what changes with it: the scan's mean view removed
            mu = F[grp].mean(0)
            Fv = F.copy()
            Fv[grp] = (F[grp] - mu) / (np.linalg.norm(F[grp] - mu, axis=1, keepdims=True) + 1e-12)
            Qc = Q - mu
            Q = Qc / (np.linalg.norm(Qc, axis=1, keepdims=True) + 1e-12)
            S = Q @ Fv.T
            sc = S.max(0)
            t = grp[np.argmax(sc[grp])]
        i = int(np.flatnonzero(grp == t)[0])
        n = len(grp)
        lo, hi = grp[(i - 1) % n], grp[(i + 1) % n]
        if readout == "parabola":
            x = np.array([wrap(angs[lo] - angs[t]), 0.0, wrap(angs[hi] - angs[t])])
            y = np.array([sc[lo], sc[t], sc[hi]])
            c2, c1, _ = np.polyfit(x, y, 2)
            dx = -c1 / (2 * c2) if c2 < 0 else 0.0
            a = angs[t] + float(np.clip(dx, x[0] / 2, x[2] / 2))
        else:  # the best blend of the peak view and one neighbour, for the query's best move
            qv = Q[int(np.argmax(S[:, t]))]
            best = (sc[t], 0.0)
            for j in (lo, hi):
                w, c = blend_weight(qv, Fv[t], Fv[j])
                if c > best[0]:
                    best = (c, w * float(wrap(angs[j] - angs[t])))
            a = angs[t] + best[1]
        est.append(a)
        per_obj[q.object].append(float(e_pi(q.angle, a)))
    truth = np.array([q.angle for q in queries])
    err = np.degrees(np.abs(wrap(np.array(est) - truth)))
    worst = sorted(((np.mean(v), k) for k, v in per_obj.items()), reverse=True)[:3]
    return {
        "E_pi": float(e_pi(truth, np.array(est)).mean()),
        "median_deg": float(np.median(err)),
        "id": float(np.mean(ids)),
        "worst": " ".join(f"{k}:{v:.3f}" for v, k in worst),
    }


VARIANTS = {
    "base48": dict(size=48, grad=0.0, sil_w=1.0, readout="parabola", jitter=0, library=True),
    "sub48": dict(size=48, grad=0.0, sil_w=1.0, readout="parabola", jitter=0),
    "blend48": dict(size=48, grad=0.0, sil_w=1.0, readout="blend", jitter=0),
    "libblend": dict(size=48, grad=0.0, sil_w=1.0, readout="blend", jitter=0, library=True),
    "centre48": dict(size=48, grad=0.0, sil_w=1.0, readout="blend", jitter=0, centre=True),
    "blend64": dict(size=64, grad=0.0, sil_w=1.0, readout="blend", jitter=0),
    "grad48": dict(size=48, grad=1.0, sil_w=1.0, readout="blend", jitter=0),
    "jit48": dict(size=48, grad=0.0, sil_w=1.0, readout="blend", jitter=1.0),
}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("coil")
    p.add_argument("synth", help="synth-scans folders, comma-separated")
    p.add_argument("--sets", default="", help="only the sets whose name contains this")
    p.add_argument("--robot-seeds", default="100")
    p.add_argument("--variants", default=",".join(VARIANTS))
    a = p.parse_args()
    coil_lib = read_scan_views(a.coil, 10.0)
    val = [f"obj{k}" for k in range(1, 11)]
    coil_q = [q for q in read_scan_views(a.coil, 10.0, queries=True) if q.object in val]
    sets = {"coil val clean": (coil_lib, coil_q)}
    for s in a.robot_seeds.split(","):
        sets[f"coil val robot s{s}"] = (coil_lib, robot(coil_q, int(s)))
    for src in a.synth.split(","):
        for cam in ("N1", "N3", "N5"):
            sets[f"{src.rstrip('/').split('/')[-1]} {cam}"] = (
                read_scan_views(src, 10.0, cameras=cam[1]),
                read_scan_views(src, 10.0, cameras=cam[1], queries=True),
            )
    for name in a.variants.split(","):
        for sname, (lib, qs) in sets.items():
            if a.sets not in sname:
                continue
            r = evaluate(lib, qs, VARIANTS[name])
            print(
                f"{name:8s} {sname:20s} E_pi {r['E_pi']:.4f} median {r['median_deg']:.2f} deg "
                f"id {100 * r['id']:.1f} %  worst {r['worst']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
