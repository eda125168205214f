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

"""Baselines a robotics engineer would otherwise pick, on the same pairs as the model: the classical
estimators of :mod:`..classical` (re-exported here) and a siamese CNN regressor as in the paper's
section 4.1, trained from scratch (sin, cos; MSE).

Angles follow the datasets' convention: positive = counter-clockwise in the image.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn as nn

from ..classical import fourier_mellin, moments_angle, object_centre, polar_phase_correlation, principal_axis
from ..model import FastEncoder, ModelConfig, parameter_count
from ..preprocess import to_tensor


class SiameseRegressor(nn.Module):
    """Section 4.1: one encoder on both images, two dense layers, output (sin a, cos a)."""

    def __init__(self, image_size: int = 64, channels: int = 3, width: int = 32, feat: int = 128, hidden: int = 256):
        super().__init__()
        self.cfg = ModelConfig(R=feat, image_size=image_size, channels=channels, width=width, hidden=hidden)
        self.encoder = FastEncoder(self.cfg)
        self.head = nn.Sequential(nn.Linear(2 * feat, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 2))

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        fa, fb = self.encoder((a - 0.5) / 0.25), self.encoder((b - 0.5) / 0.25)
        return self.head(torch.cat([fa, fb], 1))

    def angle(self, a, b) -> np.ndarray:
        with torch.inference_mode():
            out = self(a, b)
        return np.arctan2(out[:, 0].numpy(), out[:, 1].numpy())


def train_siamese(
    ps,
    train_idx,
    minutes: float,
    every_rot: int = 1,
    batch: int = 64,
    lr: float = 1e-3,
    seed: int = 0,
    max_steps: int | None = None,
    **kw,
) -> tuple[SiameseRegressor, dict]:
    from ..data.poseset import PairSampler

    torch.manual_seed(seed)
    model = SiameseRegressor(ps.size, ps.channels, **kw)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    smp = PairSampler(ps, train_idx, every_rot, seed)
    t0, step = time.perf_counter(), 0
    model.train()
    while (time.perf_counter() - t0) / 60 < minutes and (max_steps is None or step < max_steps):
        xa, xb, r = smp.sample(batch)
        a = torch.from_numpy(2 * np.pi * r / ps.n_poses).float()
        target = torch.stack([torch.sin(a), torch.cos(a)], 1)
        loss = ((model(to_tensor(xa), to_tensor(xb)) - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
    model.eval()
    return model, {"steps": step, "train_seconds": time.perf_counter() - t0, "parameters": parameter_count(model)}


__all__ = [
    "SiameseRegressor",
    "fourier_mellin",
    "moments_angle",
    "object_centre",
    "polar_phase_correlation",
    "principal_axis",
    "train_siamese",
]
