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

"""``circlat bench scenes``: rendered RGB-D table-top pairs (:mod:`..data.scenes`), every method on the
same input.

Four inputs per pair, as a robot would have them: the whole frame (``crop:=none``), the crop the
depth segmenter gives (``crop:=depth``, :mod:`..depth`), the crop GrabCut gives in the frame's
centre (``crop:=grabcut``, :mod:`..grabcut`, colour only) and the crop of the renderer's own
instance mask (``crop:=mask`` with a perfect mask: the ceiling). On each, the model (one pass, and the
accurate path ``mask_rotations 4, verify_candidates 6``) beside the classical peers (polar
correlation, Fourier-Mellin), and polar correlation on the second peer's crops: the object's height
above its plane (depth), its silhouette (mask, grabcut). Per method: E_pi (eq. 9), E_2pi (eq. 8), the
median error in degrees, the share of half-turn flips (error over 150 degrees), and for the model the
AUROC of its confidence for "grasp within 10 degrees" and the error of its most confident 90 % and
50 %, also with the node's ``peer_check`` (:func:`..classical.peer_check`: the confidence reweighed,
the peers' vote); per texture family the one-pass rows; the depth mask's IoU.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ..angles import wrap_pi
from ..atomic import atomic_file
from ..classical import PEER_SIZE, PeerView, fourier_mellin, polar_phase_correlation
from ..data.scenes import load_scenes, read_view
from ..depth import DepthError
from ..errors import CirclatError
from ..metrics import confidence_summary, e_2pi, e_pi
from ..pipeline import PairPipeline, Settings, View, ViewInput, check_level, cut
from ..resources import GRABCUT_SEED_MODEL


def _fit(img: np.ndarray) -> np.ndarray:
    return cv2.resize(img, (PEER_SIZE, PEER_SIZE), interpolation=cv2.INTER_AREA)


def _summary(truth: np.ndarray, est: np.ndarray, conf: np.ndarray | None = None) -> dict:
    err = np.degrees(np.abs(wrap_pi(est - truth)))
    out = {
        "E_pi": float(e_pi(truth, est).mean()),
        "E_2pi": float(e_2pi(truth, est).mean()),
        "median_deg": float(np.median(err)),
        "flips": float((err > 150).mean()),
        "n": int(len(truth)),
    }
    if conf is not None:
        c = confidence_summary(truth, est, conf, conf)
        out["auroc_grasp_within_10"] = c["auroc_grasp_within_10"]
        out["E_pi_keep_90"] = c["keep_90"]["E_pi"]
        out["E_pi_keep_50"] = c["keep_50"]["E_pi"]
        out.update({k: c[k] for k in ("threshold", "answered", "right_answered", "ece_grasp")})
    return out


def run_scenes(
    src,
    checkpoint: str,
    accurate: bool = True,
    limit: int | None = None,
    progress: bool = True,
    grabcut_seed: str = GRABCUT_SEED_MODEL,
    second_opinion: str = "auto",
) -> dict:
    """Every pair of the scenes folder ``src`` through every method -> the JSON the command writes.
    ``grabcut_seed``, ``second_opinion``: the node's parameters (:func:`~.estimator.grabcut_seed`,
    :func:`~.resources.second_opinion_for`)."""
    meta = load_scenes(src)
    scenes = meta["scenes"][:limit] if limit else meta["scenes"]
    pipe = PairPipeline(
        Settings(
            model_path=str(checkpoint),
            grabcut_seed=grabcut_seed,
            second_opinion=second_opinion,
            accuracy="auto" if accurate else "fast",
        )
    )
    second = pipe.settings.second_opinion
    fast = pipe.fast
    truth, fam, ious, seg_ms, skipped = [], [], [], [], []
    grabcut_ms: list[float] = []
    grabcut_failures = 0
    shown: list[tuple] = []  # the first pairs, for the picture
    est: dict[str, list] = {}
    conf: dict[str, list] = {}
    crops = ("none", "depth", "mask", "grabcut")

    def put(name, value, c=None):
        est.setdefault(name, []).append(float(value))
        if c is not None:
            conf.setdefault(name, []).append(float(c))

    for s in tqdm(scenes, desc="scenes", unit="pair", disable=not progress):
        views: dict[str, dict[str, View]] = {}  # each view as each crop cuts it (the pipeline's crop)
        try:
            for v in "ab":
                rgb, depth, inst = read_view(src, s["scene"], v)
                given = ViewInput(rgb, mask=np.where(inst == 1, 255, 0).astype(np.uint8), depth=depth)
                t0 = time.perf_counter()
                seg = pipe.segment(given, "depth")
                assert seg is not None and seg.mask is not None and given.mask is not None
                seg_ms.append((time.perf_counter() - t0) * 1e3)
                on, tm = seg.mask > 0, given.mask > 0
                ious.append(float((on & tm).sum() / max(1, (on | tm).sum())))
                t0 = time.perf_counter()
                try:  # crop:=grabcut, no ROI: GrabCut seeded by grabcut_seed's mask head
                    gc = pipe.view(given, "grabcut")
                except CirclatError:  # the node drops such a pair; scored here as the frame at confidence 0
                    gc = View(rgb, PeerView(share=0.0))
                    grabcut_failures += 1
                grabcut_ms.append((time.perf_counter() - t0) * 1e3)
                views[v] = {
                    "none": View(rgb),
                    "depth": cut(rgb, "depth", seg, scale=pipe.settings.crop_scale),
                    "mask": pipe.view(given, "mask"),
                    "grabcut": gc,
                }
                check_level(views[v]["depth"], pipe.settings.min_level_range)
        except CirclatError as e:  # no depth segmentation, or the target out of sight (an empty mask)
            skipped.append({"scene": s["scene"], "why": str(e)})
            continue
        truth.append(float(s["yaw"]))
        fam.append(s["family"])
        a, b = [views["a"][c] for c in crops], [views["b"][c] for c in crops]
        readout: dict = {}
        z_ref, z_cur = fast.encode_pair([x.image for x in a], [x.image for x in b], readout=readout)
        plain = pipe.answers(fast, z_ref, z_cur, readout, a, b, crops, "fast", peer_check=False)
        checked = pipe.answers(fast, z_ref, z_cur, readout, a, b, crops, "fast", peer_check=True)
        slow = pipe.estimate(a, b, crops, path="accurate") if pipe.accurate is not None else None
        for i, crop in enumerate(crops):
            put(f"model, one pass | {crop}", plain[i].yaw_image, plain[i].confidence)
            if crop != "none":  # as published: the peer check's vote and factor on the same crops
                put(f"model, one pass + peer check | {crop}", checked[i].yaw_image, checked[i].confidence)
            if crop == "depth" and len(shown) < 4:
                shown.append((a[0].image, b[0].image, a[i].image, b[i].image, truth[-1], plain[i].yaw_image))
            if slow is not None:  # as published (with a crop, the peer check too)
                put(f"model, accurate | {crop}", slow[i].yaw_image, slow[i].confidence)
            ca, cb = _fit(a[i].image), _fit(b[i].image)
            put(f"polar correlation | {crop}", polar_phase_correlation(ca, cb))
            put(f"Fourier-Mellin | {crop}", fourier_mellin(ca, cb))
        for crop, name in (("depth", "height"), ("mask", "silhouette"), ("grabcut", "silhouette")):
            pa, pb = views["a"][crop], views["b"][crop]
            sa = pa.aux.second if pa.aux is not None else None
            sb = pb.aux.second if pb.aux is not None else None
            if sa is None or sb is None:  # no GrabCut mask: the colour crops, as the peer check has then
                sa, sb = pa.image, pb.image
            put(f"polar correlation on {name} | {crop}", polar_phase_correlation(_fit(sa), _fit(sb)))
    pipe.close()
    if not truth:
        raise DepthError(f"{src}: no scene gave a depth segmentation ({skipped[:1]}).")
    t = np.asarray(truth)
    rows = {k: _summary(t, np.asarray(v), np.asarray(conf[k]) if k in conf else None) for k, v in est.items()}
    fams = sorted(set(fam))
    f_arr = np.asarray(fam)
    by_family = {
        k: {f: _summary(t[f_arr == f], np.asarray(est[k])[f_arr == f]) for f in fams}
        for k in est
        if k.startswith("model, one pass") or k.startswith("polar correlation on ")
    }
    return {
        "src": str(src),
        "checkpoint": str(checkpoint),
        "grabcut_seed": grabcut_seed,
        "second_opinion": second or "",
        "pairs": len(truth),
        "skipped": skipped,
        "depth_mask_iou_median": float(np.median(ious)),
        "depth_mask_iou_p10": float(np.percentile(ious, 10)),
        "depth_segment_ms_median": float(np.median(seg_ms)),
        "grabcut_ms_median": float(np.median(grabcut_ms)),
        "grabcut_failures": grabcut_failures,
        "rows": rows,
        "by_family": by_family,
        "per_pair": {"yaw": truth, "family": fam, "estimates": est, "confidence": conf},
        "_shown": shown,
    }


def plot_examples(shown: list[tuple], path) -> None:
    """A PNG of the first pairs: both frames, both crop:=depth crops, the truth and the one-pass estimate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(shown), 4, figsize=(8, 2.1 * len(shown)), squeeze=False)
    for row, (fa, fb, ca, cb, t, y) in zip(axes, shown):
        for ax, im, title in zip(row, (fa, fb, ca, cb), ("view a", "view b", "crop:=depth a", "crop:=depth b")):
            ax.imshow(im)
            ax.set_title(title, fontsize=8)
            ax.axis("off")
        row[3].set_title(f"true {np.degrees(t):.0f}, est {np.degrees(y):.0f} deg", fontsize=8)
    fig.tight_layout()
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    plt.close(fig)


def table(res: dict) -> str:
    lines = [
        f"{res['pairs']} rendered pairs ({res['src']}), {len(res['skipped'])} without a depth segmentation; "
        f"depth mask IoU median {res['depth_mask_iou_median']:.3f}, p10 {res['depth_mask_iou_p10']:.3f}, "
        f"{res['depth_segment_ms_median']:.1f} ms a view; GrabCut (seeded by {res['grabcut_seed']}) "
        f"{res['grabcut_ms_median']:.1f} ms a view, {res['grabcut_failures']} views without an object; "
        f"second opinion: {res.get('second_opinion') or 'none'}",
        "",
        "| method | input | E_pi | E_2pi | median deg | flips | AUROC grasp | ECE grasp | E_pi kept 90 % / 50 % "
        "| answered at the threshold | of them right |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, r in res["rows"].items():
        m, crop = k.split(" | ")
        au = f"{r['auroc_grasp_within_10']:.3f}" if "auroc_grasp_within_10" in r else ""
        kept = f"{r['E_pi_keep_90']:.4f} / {r['E_pi_keep_50']:.4f}" if "E_pi_keep_90" in r else ""
        ece = f"{r['ece_grasp']:.3f}" if "ece_grasp" in r else ""
        risk = f"{r['answered']:.3f} | {r['right_answered']:.3f}" if "answered" in r else " | "
        lines.append(
            f"| {m} | crop:={crop} | {r['E_pi']:.4f} | {r['E_2pi']:.4f} | {r['median_deg']:.2f} | "
            f"{r['flips']:.3f} | {au} | {ece} | {kept} | {risk} |"
        )
    fams = sorted({f for v in res["by_family"].values() for f in v})
    lines += ["", "E_pi by the table's texture family", "", "| method | input | " + " | ".join(fams) + " |"]
    lines.append("|---|---|" + "---|" * len(fams))
    for k, v in res["by_family"].items():
        m, crop = k.split(" | ")
        lines.append(f"| {m} | crop:={crop} | " + " | ".join(f"{v[f]['E_pi']:.4f}" for f in fams) + " |")
    return "\n".join(lines) + "\n"


def main_scenes(
    src,
    checkpoint: str,
    out: str,
    accurate: bool = True,
    limit: int | None = None,
    progress: bool = True,
    grabcut_seed: str = GRABCUT_SEED_MODEL,
    second_opinion: str = "auto",
) -> dict:
    res = run_scenes(src, checkpoint, accurate, limit, progress, grabcut_seed, second_opinion)
    md = table(res)
    Path(out).mkdir(parents=True, exist_ok=True)
    plot_examples(res.pop("_shown"), Path(out) / "examples.png")
    for name, text in (("scenes.json", json.dumps(res, indent=1)), ("scenes.md", md)):
        with atomic_file(Path(out) / name, "w") as f:
            f.write(text)
    print(md, end="")
    print(f"wrote {out}/scenes.md, scenes.json, examples.png")
    return res
