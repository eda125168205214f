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

"""``circlat bench calibrate``: the published confidence made P(grasp within 10 degrees).

Every pair of a validation scenes folder (``circlat data scenes --split val``) through the node's
pipeline (:class:`~..pipeline.PairPipeline`, its calibration off) with each crop and path; per crop
and path Platt scaling of the raw confidence to the share of grasps within 10 degrees
(:func:`~..metrics.platt`), the expected calibration error before and after (after: two-fold, each
half scored by the map of the other), a reliability diagram (PNG), and the lowest threshold at which
the published grasps of all crops are ``target`` within 10 degrees and those of each crop and path
``floor``, with what each then answers. ``circlat
export --calibration OUT/calibration.json`` puts the maps into a checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..atomic import atomic_file
from ..data.scenes import load_scenes, read_view
from ..metrics import auroc, expected_calibration_error, platt, platt_apply, reliability
from ..pipeline import Calibration, PairPipeline, Settings, ViewInput

BATCH = 64


def grasp_ok(yaw_image, truth, within_deg: float = 10.0) -> np.ndarray:
    """Whether each estimate's grasp (the angle modulo a half turn) is within ``within_deg`` of the truth."""
    err = np.degrees(np.abs((np.asarray(yaw_image) - np.asarray(truth) + math.pi) % (2 * math.pi) - math.pi))
    return np.minimum(err, 180.0 - err) <= within_deg


def raw_answers(src, checkpoint: str, crops, paths, limit=None, progress: bool = True) -> dict:
    """{"crop/path": (raw confidence, grasp within 10 degrees)} over the scenes' pairs that the crop
    answers (a pair it cannot cut is withheld by the node and not part of the fit)."""
    scenes = load_scenes(src)["scenes"][:limit]
    pipe = PairPipeline(Settings(model_path=str(checkpoint)))
    pipe.calibration = Calibration()  # the raw confidence
    base = pipe.settings
    out: dict[str, tuple[list, list]] = {}
    try:
        for start in tqdm(range(0, len(scenes), BATCH), desc="calibrate", disable=not progress):
            chunk = scenes[start : start + BATCH]
            pairs: list[tuple[ViewInput, ViewInput]] = []
            truth = []
            for s in chunk:
                views = []
                for v in "ab":
                    rgb, depth, inst = read_view(src, s["scene"], v)
                    views.append(ViewInput(rgb, mask=np.where(inst == 1, 255, 0).astype(np.uint8), depth=depth))
                pairs.append((views[0], views[1]))
                truth.append(float(s["yaw"]))
            for crop in crops:
                pipe.settings = dataclasses.replace(base, crop=crop)
                for path in paths:
                    if path == "accurate" and pipe.accurate is None:
                        continue
                    got = pipe.run(pairs, path=path)
                    conf, ok = out.setdefault(f"{crop}/{path}", ([], []))
                    for a, t in zip(got, truth):
                        if a.error is None:
                            conf.append(a.raw_confidence)
                            ok.append(bool(grasp_ok(a.yaw_image, t)))
    finally:
        pipe.close()
    return {k: (np.asarray(c), np.asarray(o)) for k, (c, o) in out.items()}


THRESHOLDS = np.round(np.arange(0.50, 0.996, 0.005), 3)


def fit(answers: dict, target: float = 0.99, floor: float = 0.97, seed: int = 0) -> dict:
    """The maps and the report: per key its map, ECE raw / two-fold calibrated, AUROC; the lowest
    threshold on the calibrated confidence at which all published grasps are ``target`` right and each
    key's ``floor`` right, with what each key answers there."""
    rng = np.random.default_rng(seed)
    maps: dict[str, dict] = {}
    rows: dict[str, dict] = {}
    cal: dict[str, np.ndarray] = {}
    for key, (conf, ok) in answers.items():
        if len(conf) < 20:
            continue
        a, b = platt(conf, ok)
        maps[key] = {"a": round(a, 6), "b": round(b, 6)}
        half = rng.permutation(len(conf)) % 2 == 0  # two-fold: each half scored by the other's map
        crossed = np.empty(len(conf))
        for part in (half, ~half):
            crossed[part] = platt_apply(conf[part], *platt(conf[~part], ok[~part]))
        cal[key] = platt_apply(conf, a, b)
        rows[key] = {
            "pairs": len(conf),
            "right": float(ok.mean()),
            "auroc": auroc(conf, ok),
            "ece_raw": expected_calibration_error(conf, ok),
            "ece_calibrated_2fold": expected_calibration_error(crossed, ok),
        }

    def meets(t):
        kept = {k: cal[k] >= t for k in cal}
        every = np.concatenate([answers[k][1][kept[k]] for k in cal])
        each = all(answers[k][1][kept[k]].mean() >= floor for k in cal if kept[k].any())
        return len(every) > 0 and every.mean() >= target and each

    chosen = next((float(t) for t in THRESHOLDS if meets(t)), 1.0)
    for key, r in rows.items():
        kept = cal[key] >= chosen
        ok = answers[key][1]
        r["at_threshold"] = {"answered": float(kept.mean()), "right": float(ok[kept].mean()) if kept.any() else None}
    return {"target": target, "floor": floor, "threshold": chosen, "maps": maps, "rows": rows}


def markdown(res: dict) -> str:
    t = res["threshold"]
    lines = [
        f"confidence_threshold {t:.3f}: {res['target']:.0%} of all published grasps within 10 degrees, "
        f"{res['floor']:.0%} of each crop's and path's (validation, calibrated):",
        "",
        "| crop / path | pairs | grasp within 10 deg | AUROC | ECE raw | ECE calibrated (2-fold) | answered at the "
        "threshold | of them right |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in res["rows"].items():
        a = r["at_threshold"]
        right = "-" if a["right"] is None else f"{a['right']:.3f}"
        lines.append(
            f"| {k} | {r['pairs']} | {r['right']:.3f} | {r['auroc']:.3f} | {r['ece_raw']:.3f} | "
            f"{r['ece_calibrated_2fold']:.3f} | {a['answered']:.3f} | {right} |"
        )
    return "\n".join(lines) + "\n"


def plot(answers: dict, res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(res["maps"])
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(3.2 * max(1, len(keys)), 3.3), squeeze=False)
    for ax, key in zip(axes[0], keys):
        conf, ok = answers[key]
        m = res["maps"][key]
        for values, label in ((conf, "raw"), (platt_apply(conf, m["a"], m["b"]), "calibrated")):
            mc, share, n = reliability(values, ok)
            ax.plot(mc[n > 0], share[n > 0], "o-", ms=3, label=label)
        ax.plot([0, 1], [0, 1], "k:", lw=0.8)
        ax.set_title(key, fontsize=9)
        ax.set_xlabel("confidence")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
    axes[0][0].set_ylabel("grasp within 10 deg")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def main_calibrate(
    src, checkpoint: str, out, crops, paths, target: float, floor: float = 0.97, limit=None, progress=True
) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    answers = raw_answers(src, checkpoint, crops, paths, limit, progress)
    res = fit(answers, target, floor)
    with atomic_file(out / "calibration.json", "w") as f:
        json.dump({"maps": res["maps"], "confidence_threshold": res["threshold"], "source": str(src)}, f, indent=1)
    with atomic_file(out / "calibration_report.json", "w") as f:
        json.dump({k: v for k, v in res.items() if k != "maps"}, f, indent=1)
    text = markdown(res)
    with atomic_file(out / "calibration.md", "w") as f:
        f.write(text)
    plot(answers, res, out / "reliability.png")
    print(text, end="")
    print(f"wrote {out}/calibration.json, calibration.md, reliability.png")
    return res
