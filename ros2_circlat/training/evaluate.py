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

"""Evaluate checkpoints on held-out objects: ``circlat evaluate`` (Tables 1 and 2 of the paper).

Forward network: MSE and SSIM of both outputs (x~ and x~^alpha). Inverse network: E_2pi (eq. 8),
E_pi (eq. 9), plus the median absolute error, the share within 5/10/15 degrees and the
180-degree flip rate. One row per checkpoint (fold or camera), then Mean.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from ..angles import shift_to_angle, wrap_pi
from ..checkpoint import load_checkpoint
from ..data.poseset import PairSampler, PoseSet, degenerate_objects, load_poseset
from ..errors import CirclatError
from ..inverse import estimate_from_similarity
from ..metrics import angle_error_summary
from ..model import ForwardNetwork, circular_similarity
from ..preprocess import to_tensor


@torch.inference_mode()
def encode_objects(model: ForwardNetwork, ps: PoseSet, objects: np.ndarray, batch: int = 256) -> np.ndarray:
    """Latents of every pose of the given objects: (len(objects), poses, R)."""
    dev = next(model.parameters()).device
    imgs = ps.images[objects].reshape(-1, *ps.images.shape[2:])
    out = [model.encode(to_tensor(imgs[i : i + batch]).to(dev)).cpu() for i in range(0, len(imgs), batch)]
    return torch.cat(out).numpy().reshape(len(objects), ps.n_poses, -1)


def inverse_on_pairs(
    latents: np.ndarray, p: np.ndarray, s: np.ndarray, oi: np.ndarray, poses: int, chunk: int = 65536
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The inverse network on (object row oi, pose p, pose shift s) pairs.

    Returns (alpha, eq. 7 as written: integer argmax of the plain cosine over the R shifts; the
    node's readout: mean-centred latents with parabolic sub-bin refinement; its ambiguity flags).
    """
    alpha = shift_to_angle(s, poses)
    eq7, yaw, amb = [], [], []
    for i in range(0, len(p), chunk):
        sl = slice(i, i + chunk)
        zr = torch.from_numpy(latents[oi[sl], p[sl]])
        zc = torch.from_numpy(latents[oi[sl], (p[sl] + s[sl]) % poses])
        R = zr.shape[1]
        eq7.append(wrap_pi(shift_to_angle(circular_similarity(zr, zc, centre=False).numpy().argmax(1), R)))
        res = estimate_from_similarity(circular_similarity(zr, zc).numpy().astype(np.float64))
        yaw.append(res.yaw)
        amb.append(res.ambiguous)
    return alpha, np.concatenate(eq7), np.concatenate(yaw), np.concatenate(amb)


def quick_inverse_eval(model: ForwardNetwork, ps: PoseSet, objects: np.ndarray, every_rot: int = 1) -> dict:
    lat = encode_objects(model, ps, objects)
    smp = PairSampler(ps, np.arange(len(objects)), every_rot)
    oi, p, s = smp.all_pairs()
    alpha, _, yaw, _ = inverse_on_pairs(lat, p, s, oi, ps.n_poses)
    return angle_error_summary(alpha, yaw)


@torch.inference_mode()
def forward_metrics(model: ForwardNetwork, ps: PoseSet, o, p, s, n: int = 256, seed: int = 0) -> dict:
    """MSE and SSIM of x~ = d(e(x)) and x~^alpha = d(S_r e(x)) on up to n random pairs ([0, 1] images)."""
    from skimage.metrics import structural_similarity

    R, P = model.cfg.R, ps.n_poses
    if np.any((np.asarray(s) * R) % P):
        raise CirclatError(f"pose shifts of a {P}-pose set are not whole latent shifts of R={R}.")
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(o), size=min(n, len(o)), replace=False)
    o, p, s = o[pick], p[pick], s[pick]
    dev = next(model.parameters()).device
    x = to_tensor(ps.images[o, p]).to(dev)
    y = to_tensor(ps.images[o, (p + s) % P]).to(dev)
    x_rec, x_rot, _ = model(x, torch.from_numpy(s * R // P).to(dev))
    res = {}
    for name, pred, target in (("rec", x_rec, x), ("rot", x_rot, y)):
        res[f"mse_{name}"] = float(((pred - target) ** 2).mean())
        a = pred.permute(0, 2, 3, 1).cpu().numpy()
        b = target.permute(0, 2, 3, 1).cpu().numpy()
        res[f"ssim_{name}"] = float(
            np.mean([structural_similarity(ai, bi, channel_axis=2, data_range=1.0) for ai, bi in zip(a, b)])
        )
    return res


def evaluate_checkpoint(
    ckpt_path,
    ps: PoseSet,
    objects: str | list[str] = "test",
    every_rot: int | None = None,
    n_forward: int = 256,
    keep_latents: bool = False,
) -> dict:
    """One table row: forward and inverse metrics of one checkpoint on held-out objects.

    ``objects``: "test" (the checkpoint's own held-out objects), "all", or a list of names.
    """
    model, ck = load_checkpoint(ckpt_path)
    meta, tcfg = ck.get("meta", {}), ck.get("train_config", {})
    ps = ps.resized(model.cfg.image_size, model.cfg.channels)
    if objects == "test":
        names = [n for n in meta.get("test_objects", []) if n in ps.objects]
        if not names:
            raise CirclatError(
                f"none of checkpoint {ckpt_path}'s test objects are in pose set {ps.name!r}; "
                f"pass --objects all to evaluate on every object."
            )
    elif objects == "all":
        names = list(ps.objects)
    else:
        names = list(objects)
    idx = ps.object_indices(names)
    every = every_rot or int(tcfg.get("every_rot", 1))
    lat = encode_objects(model, ps, idx)
    oi, p, s = PairSampler(ps, np.arange(len(idx)), every).all_pairs()
    alpha, eq7, yaw, amb = inverse_on_pairs(lat, p, s, oi, ps.n_poses)
    sub = angle_error_summary(alpha, yaw)
    row = {
        "label": meta.get("label") or Path(ckpt_path).stem,
        "checkpoint": str(ckpt_path),
        "objects": names,
        **angle_error_summary(alpha, eq7),
        "ambiguous_rate": float(amb.mean()),
        **{f"subbin_{k}": sub[k] for k in ("E_2pi", "E_pi", "median_deg")},
    }
    if model.cfg.preset in EQUIVARIANT_PRESETS:  # exact by construction in-plane: what does training add?
        torch.manual_seed(0)
        control = ForwardNetwork(model.cfg).eval()
        _, eq7_c, _, _ = inverse_on_pairs(encode_objects(control, ps, idx), p, s, oi, ps.n_poses)
        ctl = angle_error_summary(alpha, eq7_c)
        row.update(untrained_E_2pi=ctl["E_2pi"], untrained_E_pi=ctl["E_pi"])
    if n_forward > 0 and model.has_decoder and not np.any((s * model.cfg.R) % ps.n_poses):
        row.update(forward_metrics(model, ps, idx[oi], p, s, n_forward))
    row["per_object"] = per_object(names, oi, alpha, eq7, amb)
    # objects whose renders carry no shape (an empty or scattered-dot mesh): no method can read their
    # yaw; the row says which, and gives the errors without them as their own columns
    bad = degenerate_objects(PoseSet(ps.images[idx], names, ps.name))
    row["degenerate_objects"] = bad
    if bad and len(bad) < len(names):
        ok = ~np.isin(oi, [names.index(n) for n in bad])
        usable = angle_error_summary(alpha[ok], eq7[ok])
        row.update(usable_E_2pi=usable["E_2pi"], usable_E_pi=usable["E_pi"])
    row["history"] = meta.get("history", [])
    row["_errors"] = np.degrees(np.abs((eq7 - alpha + math.pi) % (2 * math.pi) - math.pi))
    if keep_latents:
        row["_latents"], row["_images"] = lat, ps.images[idx]
    return row


def per_object(names: list[str], oi: np.ndarray, alpha: np.ndarray, eq7: np.ndarray, amb: np.ndarray) -> dict:
    """Eq. 7's errors object by object ({name: E_2pi, E_pi, median_deg, flip_rate, ambiguous_rate,
    share_E_pi}), so a reader sees which objects carry the mean: an object whose yaw cannot be seen
    (a body of revolution, a 180-degree symmetric box) shows as a high E_2pi or flip rate, and its
    ambiguous_rate says whether the confidence flagged it. ``share_E_pi``: its part of the mean E_pi."""
    total = float(np.sum(np.sin(eq7 - alpha) ** 2)) or 1.0
    out = {}
    for k, name in enumerate(names):
        sel = oi == k
        if not sel.any():
            continue
        e = angle_error_summary(alpha[sel], eq7[sel])
        out[name] = {
            **{m: e[m] for m in ("E_2pi", "E_pi", "median_deg", "flip_rate")},
            "ambiguous_rate": float(amb[sel].mean()),
            "share_E_pi": float(np.sum(np.sin(eq7[sel] - alpha[sel]) ** 2)) / total,
        }
    return out


def per_object_table(row: dict, top: int = 10) -> str:
    """The objects that carry a row's mean E_pi, worst first."""
    objs = sorted(row.get("per_object", {}).items(), key=lambda kv: -kv[1]["E_pi"])[:top]
    lines = [
        f"{row['label']}: per object (eq. 7), worst {len(objs)} of {len(row.get('per_object', {}))}",
        "| object | E_2pi | E_pi | median deg | flip rate | flagged ambiguous | share of E_pi |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in objs:
        lines.append(
            f"| {name} | {e['E_2pi']:.4f} | {e['E_pi']:.4f} | {e['median_deg']:.2f} | {e['flip_rate']:.3f} | "
            f"{e['ambiguous_rate']:.3f} | {e['share_E_pi']:.0%} |"
        )
    return "\n".join(lines)


# presets whose polar grid makes an in-plane turn a latent shift by construction: their rows carry the
# untrained control (same architecture, random weights, torch.manual_seed(0))
EQUIVARIANT_PRESETS = ("polar", "centred")
# E_2pi / E_pi / median are eq. 7 as written (the paper's columns); the node's sub-bin readout and the
# untrained control are their own, labelled columns
COLUMNS = [
    ("mse_rec", "MSE x"),
    ("ssim_rec", "SSIM x"),
    ("mse_rot", "MSE x^a"),
    ("ssim_rot", "SSIM x^a"),
    ("E_2pi", "E_2pi (eq. 7)"),
    ("E_pi", "E_pi (eq. 7)"),
    ("median_deg", "median deg"),
    ("within_5", "<=5 deg"),
    ("within_10", "<=10 deg"),
    ("within_15", "<=15 deg"),
    ("flip_rate", "flip rate"),
    ("subbin_E_2pi", "E_2pi sub-bin"),
    ("subbin_E_pi", "E_pi sub-bin"),
    ("untrained_E_2pi", "E_2pi untrained"),
    ("untrained_E_pi", "E_pi untrained"),
    ("usable_E_2pi", "E_2pi without no-shape objects"),
    ("usable_E_pi", "E_pi without no-shape objects"),
]


def mean_row(rows: list[dict]) -> dict:
    out: dict = {"label": "Mean"}
    for k, _ in COLUMNS:
        vals = [r[k] for r in rows if k in r]
        if vals:
            out[k] = float(np.mean(vals))
    return out


def markdown_table(rows: list[dict]) -> str:
    """Tables 1/2 layout: forward metrics, then rotation angle metrics; one row each, then Mean."""
    cols = [(k, h) for k, h in COLUMNS if any(k in r for r in rows)]
    lines = ["| | " + " | ".join(h for _, h in cols) + " |", "|---|" + "---|" * len(cols)]
    for r in rows + ([mean_row(rows)] if len(rows) > 1 else []):
        cells = []
        for k, _ in cols:
            v = r.get(k)
            cells.append("" if v is None else (f"{v:.2f}" if k == "median_deg" else f"{v:.4f}"))
        lines.append(f"| {r['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def public(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("_")}


def run_evaluate(
    checkpoints: list[str],
    data: str,
    objects="test",
    every_rot=None,
    n_forward=256,
    plots: str | None = None,
    json_path: str | None = None,
    log=print,
) -> list[dict]:
    ps = load_poseset(data)
    rows = [evaluate_checkpoint(c, ps, objects, every_rot, n_forward, keep_latents=bool(plots)) for c in checkpoints]
    log(markdown_table(rows))
    for r in rows:
        log("")
        log(per_object_table(r))
        if r.get("degenerate_objects"):
            named = ", ".join(f"{n} ({why})" for n, why in sorted(r["degenerate_objects"].items()))
            n_bad = len(r["degenerate_objects"])
            log(f"{r['label']}: {n_bad} of {len(r['objects'])} objects render no usable shape: {named}")
    result: dict = {"data": str(data), "rows": [public(r) for r in rows]}
    if len(rows) > 1:
        result["mean"] = mean_row(rows)
    if json_path:
        from ..atomic import atomic_file

        with atomic_file(json_path, "w") as f:
            json.dump(result, f, indent=2)
        log(f"wrote {json_path}")
    if plots:
        from . import plots as P

        d = Path(plots)
        d.mkdir(parents=True, exist_ok=True)
        for r in rows:
            tag = str(r["label"]).replace(" ", "_")
            P.loss_curves(r["history"], d / f"loss_{tag}.png", title=str(r["label"]))
            P.error_histogram(r["_errors"], d / f"errors_{tag}.png", title=str(r["label"]))
            P.latent_figure(
                r["_images"][0], r["_latents"][0], d / f"latent_{tag}.png", title=f"{r['label']}: {r['objects'][0]}"
            )
        log(f"wrote plots to {d}")
    return rows
