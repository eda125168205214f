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

"""``circlat train`` and ``circlat evaluate``: the forward network from a YAML config, and its
metrics on held-out objects (Tables 1/2).

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

import os


def _train(a):
    from ..training.train import TrainConfig, train

    cfg = TrainConfig.from_yaml(a.config)
    cfg.apply_overrides(a.set or [])
    if a.out:
        cfg.out = a.out
    path = train(cfg, resume=a.resume, progress=not a.quiet)
    if os.environ.get("RANK", "0") == "0":  # under torchrun only rank 0 writes the checkpoint
        print(f"wrote {path}")


def _evaluate(a):
    from ..training.evaluate import run_evaluate

    objects = a.objects if a.objects in ("test", "all") else a.objects.split(",")
    run_evaluate(a.checkpoint, a.data, objects, a.every_rot, a.n_forward, a.plots, a.json)


def register(sub) -> None:
    t = sub.add_parser("train", help="train the forward network from a YAML config")
    t.add_argument("--config", required=True, help="training config (see train_configs/)")
    t.add_argument("--out", help="checkpoint path (overrides the config's `out`)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint at `out`")
    t.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a setting, e.g. steps=500 or model.R=72"
    )
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="forward and inverse metrics on held-out objects (Tables 1/2)")
    e.add_argument("--checkpoint", required=True, action="append", help="repeat for one row per fold/camera")
    e.add_argument("--data", required=True, help="processed pose-set folder")
    e.add_argument("--objects", default="test", help="'test' (the checkpoint's held-out objects), 'all', or a,b,c")
    e.add_argument("--every-rot", type=int, help="shift subsampling (default: the training config's)")
    e.add_argument("--n-forward", type=int, default=256, help="pairs for MSE/SSIM (0 skips the forward metrics)")
    e.add_argument("--plots", metavar="DIR", help="write PNG plots here")
    e.add_argument("--json", metavar="FILE", help="write the numbers as JSON")
    e.set_defaults(func=_evaluate)
