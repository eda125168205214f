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

"""PNG plots for evaluations and the demo (matplotlib, Agg backend; no screen needed)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def loss_curves(history: list[dict], path, title: str = "") -> None:
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    if history:
        steps = [h["step"] for h in history]
        for k in ("loss", "mse_rec", "mse_rot", "shift_ce"):
            if k in history[0]:
                ax[0].plot(steps, [h[k] for h in history], label=k)
        ax[1].plot(steps, [h["val_E_2pi"] for h in history], label="E_2pi (held-out)")
        ax[1].plot(steps, [h["val_E_pi"] for h in history], label="E_pi (held-out)")
    for a, t in zip(ax, ("training loss", "validation error")):
        a.set_yscale("log")
        a.set_xlabel("step")
        a.set_title(f"{title} {t}")
        a.legend()
    _save(fig, path)


def error_histogram(errors_deg: np.ndarray, path, title: str = "") -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(errors_deg, bins=list(np.arange(0, 181, 2.5)))
    ax.set_yscale("log")
    ax.set_xlabel("absolute angle error (deg)")
    ax.set_ylabel("pairs")
    ax.set_title(f"{title} error histogram (median {np.median(errors_deg):.2f} deg)")
    _save(fig, path)


def latent_figure(images: np.ndarray, latents: np.ndarray, path, title: str = "", n: int = 6) -> None:
    """As the paper's Figure 8: n rotations of one object and their circular latents."""
    P = len(images)
    poses = [round(i * P / n) % P for i in range(n)]
    fig, ax = plt.subplots(2, n, figsize=(2.2 * n, 4.4), gridspec_kw={"height_ratios": [1.2, 1]})
    for j, p in enumerate(poses):
        im = images[p]
        ax[0, j].imshow(im[:, :, 0] if im.shape[2] == 1 else im, cmap="gray")
        ax[0, j].set_title(f"{360.0 * p / P:.0f} deg")
        ax[0, j].axis("off")
        z = latents[p] - latents[p].mean()
        ax[1, j].bar(np.arange(len(z)), z, width=1.0)
        ax[1, j].set_xticks([])
        ax[1, j].set_yticks([])
    fig.suptitle(title)
    _save(fig, path)


def true_vs_estimated(truth: np.ndarray, est: np.ndarray, path, title: str = "") -> None:
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.scatter(np.degrees(truth), np.degrees(est), s=10)
    ax.plot([-180, 180], [-180, 180], "k--", lw=0.8)
    ax.set_xlim(-180, 180)
    ax.set_ylim(-180, 180)
    ax.set_xlabel("true yaw (deg)")
    ax.set_ylabel("estimated yaw (deg)")
    ax.set_title(title)
    _save(fig, path)


def pair_gallery(pairs, path, n: int = 6) -> None:
    """pairs: list of (ref_img, cur_img, true_rad, est_rad)."""
    pairs = pairs[:n]
    fig, ax = plt.subplots(2, len(pairs), figsize=(2.2 * len(pairs), 4.6), squeeze=False)
    for j, (a, b, t, e) in enumerate(pairs):
        ax[0, j].imshow(a)
        ax[1, j].imshow(b)
        ax[0, j].set_title("reference")
        ax[1, j].set_title(f"true {math.degrees(t):.0f}, est {math.degrees(e):.0f}")
        ax[0, j].axis("off")
        ax[1, j].axis("off")
    _save(fig, path)
