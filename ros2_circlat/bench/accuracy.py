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

"""``circlat bench accuracy``: five methods, one dataset and object split, one time budget each.

1. the paper's architecture + BatchNorm (eq. 6 only, ``paper`` encoder preset; without BatchNorm it
   collapsed under Adam 1e-3 here, see train_configs/*_paper.yaml)
2. our default model (polar encoder + latent shift-consistency term), and the same architecture
   untrained (the polar grid makes an in-plane turn a shift by construction)
3. siamese CNN regressor (section 4.1), from scratch, comparable parameter count
4. polar phase correlation (no training)
5. principal-axis angle from image moments (pi-periodic: E_pi only)

Every method is scored on the same test pairs; the circular-latent rows are eq. 7 as written.
Trained methods get the same number of optimiser steps (``--steps``; ``--budget`` minutes instead
where wall time is what matters). Prints a Markdown table in the layout of the paper's Table 3 and
writes JSON.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from ..angles import shift_to_angle
from ..data.poseset import PairSampler, load_poseset
from ..errors import CirclatError
from ..metrics import angle_error_summary
from ..preprocess import to_tensor
from ..training.train import TrainConfig, train
from .baselines import moments_angle, polar_phase_correlation, train_siamese

METHODS = ("paper", "ours", "ours-untrained", "ours-fast", "siamese", "polar-corr", "moments")
LABELS = {
    "paper": "Circular latent, paper architecture + BatchNorm (eq. 6)",
    "ours": "Circular latent, ours (polar encoder + shift consistency)",
    "ours-untrained": "Circular latent, ours (polar encoder), untrained control (random weights, seed 0)",
    "ours-fast": "Circular latent, ours (BatchNorm conv encoder + shift consistency)",
    "siamese": "Siamese CNN regressor (sec. 4.1, from scratch)",
    "polar-corr": "Polar phase correlation (no training)",
    "moments": "Principal axis from moments (no training)",
}


def eval_pairs(ps, test_idx, n_pairs: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    smp = PairSampler(ps, test_idx, 1, seed)
    o, p, s = smp.all_pairs()
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(o), size=min(n_pairs, len(o)), replace=False)
    return o[pick], p[pick], s[pick]


def per_pair_ms(fn, ps, o, p, s, n: int = 50) -> float:
    """Median latency of one pair at batch 1, as the node runs it (all methods timed alike)."""
    ts = []
    for oi, pi, si in list(zip(o, p, s))[: n + 5]:
        a, b = ps.images[oi, pi], ps.images[oi, (pi + si) % ps.n_poses]
        t0 = time.perf_counter()
        fn(a, b)
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts[5:] if len(ts) > 5 else ts))


def run_classical(fn, ps, o, p, s) -> tuple[np.ndarray, float]:
    est = np.array([fn(ps.images[oi, pi], ps.images[oi, (pi + si) % ps.n_poses]) for oi, pi, si in zip(o, p, s)])
    return est, per_pair_ms(fn, ps, o, p, s)


def latent_eq7(est, ps, o, p, s, batch: int = 256) -> np.ndarray:
    """Eq. 7 as written (integer argmax of the plain cosine over the R shifts) on the given pairs,
    each image through the Estimator as the node feeds it."""
    from ..angles import wrap_pi
    from ..model import circular_similarity

    out = []
    for i in range(0, len(o), batch):
        sl = slice(i, i + batch)
        zr = torch.from_numpy(est.encode(list(ps.images[o[sl], p[sl]])))
        zc = torch.from_numpy(est.encode(list(ps.images[o[sl], (p[sl] + s[sl]) % ps.n_poses])))
        if zr.ndim == 3:  # a placement search: eq. 7 as written on the own placements
            zr, zc = zr[:, 0], zc[:, 0]
        out.append(wrap_pi(shift_to_angle(circular_similarity(zr, zc, centre=False).numpy().argmax(1), est.R)))
    return np.concatenate(out)


def bench_dataset(
    data: str,
    budget_min: float | None = None,
    size: int = 64,
    n_pairs: int = 2000,
    seed: int = 0,
    methods=METHODS,
    workdir: str = "runs/bench",
    progress: bool = True,
    log=print,
    steps: int | None = 2000,
) -> dict:
    """Every method on the same ``n_pairs`` test pairs. Trained methods get ``steps`` optimiser steps
    (batch 64: pairs seen = 64 x steps), which reproduce on any machine; ``budget_min`` (minutes of
    wall time) replaces that budget when given."""
    if budget_min is None and steps is None:
        raise CirclatError("bench accuracy needs a budget: --steps or --budget.")
    n_steps = int(steps or 0)
    ps_full = load_poseset(data)
    label = ps_full.meta.get("camera") or ps_full.name
    ps = ps_full.resized(size)
    train_idx, test_idx = ps.split(0)
    o, p, s = eval_pairs(ps, test_idx, n_pairs, seed)
    alpha = shift_to_angle(s, ps.n_poses)
    results: dict[str, dict] = {}
    wd = Path(workdir) / label
    for m in methods:
        log(f"[{label}] {m} ...")
        if m in ("paper", "ours", "ours-fast"):
            model = {
                "paper": {"preset": "paper", "batchnorm": True, "paper_dense": [448, 128]},
                "ours": {"preset": "polar", "width": 16, "hidden": 256},
                "ours-fast": {"preset": "fast", "width": 32, "hidden": 256},
            }[m]
            model.update(R=ps.n_poses, image_size=size)
            cfg = TrainConfig(
                data=str(data),
                model=model,
                loss={"lambda_shift": 0.0 if m == "paper" else 1.0},
                every_rot=1,
                steps=10**7 if budget_min else n_steps,
                max_minutes=budget_min,
                lr=1e-3 if m == "paper" else 2e-3,
                lr_schedule="cosine",
                augment={"jitter": 0.15},
                eval_every=10**9,
                ckpt_every=10**9,
                out=str(wd / f"{m}.pt"),
                seed=seed,
                label=label,
            )
            t0 = time.perf_counter()
            ck = train(cfg, progress=progress, log=lambda *a: None)
            t_train = time.perf_counter() - t0
            from ..estimator import Estimator

            est = Estimator(ck)
            row = angle_error_summary(alpha, latent_eq7(est, ps, o, p, s))  # the same pairs as every method
            t_inf = per_pair_ms(lambda a, b, est=est: est.estimate([a], [b]), ps, o, p, s)
            results[m] = {
                "E_2pi": row["E_2pi"],
                "E_pi": row["E_pi"],
                "median_deg": row["median_deg"],
                "flip_rate": row["flip_rate"],
                "parameters": int(sum(v.numel() for v in est.model.parameters())),
                "train_s": t_train,
                "infer_ms_per_pair": t_inf,
            }
        elif m == "ours-untrained":  # the polar preset is equivariant by construction: what does training add?
            from ..estimator import Estimator
            from ..model import ForwardNetwork, ModelConfig

            torch.manual_seed(0)
            net = ForwardNetwork(
                ModelConfig(preset="polar", width=16, hidden=256, R=ps.n_poses, image_size=size, channels=ps.channels)
            ).eval()
            est = Estimator(None, model=net)
            row = angle_error_summary(alpha, latent_eq7(est, ps, o, p, s))
            results[m] = {
                "E_2pi": row["E_2pi"],
                "E_pi": row["E_pi"],
                "median_deg": row["median_deg"],
                "flip_rate": row["flip_rate"],
                "parameters": int(sum(v.numel() for v in net.parameters())),
                "train_s": 0.0,
                "infer_ms_per_pair": per_pair_ms(lambda a, b, est=est: est.estimate([a], [b]), ps, o, p, s),
            }
        elif m == "siamese":
            siamese, info = train_siamese(
                ps, train_idx, budget_min or float("inf"), seed=seed, max_steps=None if budget_min else n_steps
            )
            parts = []
            for i in range(0, len(o), 256):
                sl = slice(i, i + 256)
                a, b = ps.images[o[sl], p[sl]], ps.images[o[sl], (p[sl] + s[sl]) % ps.n_poses]
                parts.append(siamese.angle(to_tensor(a), to_tensor(b)))
            siamese_yaw = np.concatenate(parts)
            t_inf = per_pair_ms(
                lambda a, b, net=siamese: net.angle(to_tensor(a[None]), to_tensor(b[None])), ps, o, p, s
            )
            a = angle_error_summary(alpha, siamese_yaw)
            results[m] = {
                **{k: a[k] for k in ("E_2pi", "E_pi", "median_deg", "flip_rate")},
                "parameters": info["parameters"],
                "train_s": info["train_seconds"],
                "infer_ms_per_pair": t_inf,
            }
        else:
            fn = polar_phase_correlation if m == "polar-corr" else moments_angle
            src = ps_full  # the classical methods see the full-resolution images
            classical_yaw, t_inf = run_classical(fn, src, o, p, s)
            a = angle_error_summary(alpha, classical_yaw)
            results[m] = {
                **{k: a[k] for k in ("E_2pi", "E_pi", "median_deg", "flip_rate")},
                "parameters": 0,
                "train_s": 0.0,
                "infer_ms_per_pair": t_inf,
            }
            if m == "moments":
                results[m]["E_2pi"] = None  # pi-periodic: E_2pi is meaningless
    for r in results.values():
        r["pairs"] = int(len(alpha))  # every method, the same pairs
    return {
        "label": label,
        "data": str(data),
        "test_objects": [ps.objects[i] for i in test_idx],
        "results": results,
        "budget": {"steps": None if budget_min else n_steps, "minutes": budget_min},
    }


def table(runs: list[dict]) -> str:
    head = (
        "| method | "
        + " | ".join(f"{r['label']} E_2pi | {r['label']} E_pi" for r in runs)
        + " | parameters | train s | infer ms/pair |"
    )
    lines = [head, "|---|" + "---|---|" * len(runs) + "---|---|---|"]  # train s / infer: first dataset
    methods = [m for m in METHODS if m in runs[0]["results"]]
    for m in methods:
        cells = []
        for r in runs:
            v = r["results"][m]
            cells += ["n/a" if v["E_2pi"] is None else f"{v['E_2pi']:.4f}", f"{v['E_pi']:.4f}"]
        v0 = runs[0]["results"][m]
        lines.append(
            f"| {LABELS[m]} | "
            + " | ".join(cells)
            + f" | {v0['parameters']:,} | {v0['train_s']:.0f} | {v0['infer_ms_per_pair']:.2f} |"
        )
    return "\n".join(lines)


def main_accuracy(
    data: list[str],
    camera: str | None = None,
    methods: list[str] | None = None,
    budget: float | None = None,
    steps: int = 2000,
    size: int = 64,
    pairs: int = 2000,
    seed: int = 0,
    workdir: str = "runs/bench",
    json_path: str | None = None,
) -> None:
    datas = []
    for d in data:
        p = Path(d)
        if camera and not (p / "manifest.yaml").is_file():
            datas += [str(p / c) for c in camera.split(",")]
        else:
            datas.append(d)
    runs = [bench_dataset(d, budget, size, pairs, seed, methods or METHODS, workdir, steps=steps) for d in datas]
    print(table(runs))
    if json_path:
        from ..atomic import atomic_file

        with atomic_file(json_path, "w") as f:
            json.dump(
                {
                    "budget_min": budget,
                    "steps": None if budget else steps,
                    "torch_threads": torch.get_num_threads(),
                    "runs": runs,
                },
                f,
                indent=2,
            )
        print(f"wrote {json_path}")
