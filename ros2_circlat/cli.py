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

"""``circlat``: one command, one subcommand per job.

Every subcommand is an importable function; errors the user can fix print one line
(``circlat: error: ...``) and exit 2, never a traceback.
"""
from __future__ import annotations

import argparse
import os
import sys

from .errors import CirclatError


def _train(a):
    from .train import TrainConfig, train

    cfg = TrainConfig.from_yaml(a.config)
    for kv in a.set or []:
        import yaml

        k, eq, v = kv.partition("=")
        if not eq or not k:
            raise CirclatError(f"--set {kv!r}: write KEY=VALUE, e.g. steps=500 or model.R=72.")
        try:
            val = yaml.safe_load(v)
        except yaml.YAMLError:
            val = v
        cfg.set(k.strip(), val, where=f"--set {kv}")
    if a.out:
        cfg.out = a.out
    path = train(cfg, resume=a.resume, progress=not a.quiet)
    if os.environ.get("RANK", "0") == "0":  # under torchrun only rank 0 writes the checkpoint
        print(f"wrote {path}")


def _evaluate(a):
    from .evaluate import run_evaluate

    objects = a.objects if a.objects in ("test", "all") else a.objects.split(",")
    run_evaluate(a.checkpoint, a.data, objects, a.every_rot, a.n_forward, a.plots, a.json)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="circlat", description="Rotation estimation with circular latent spaces.")
    sub = p.add_subparsers(dest="cmd", required=True)

    t = sub.add_parser("train", help="train the forward network from a YAML config")
    t.add_argument("--config", required=True, help="training config (see configs/)")
    t.add_argument("--out", help="checkpoint path (overrides the config's `out`)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint at `out`")
    t.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a setting, e.g. steps=500 or model.R=72")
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

    sub.add_parser("node", help="run the ROS 2 node (arguments after `node` go to rclpy: --ros-args -p k:=v)")
    from .cli_extra import REGISTER  # data, bag, library, demo, bench, export

    for register in REGISTER:
        register(sub)
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["node"]:  # everything after `node` belongs to rclpy (--ros-args -p ..., --params-file)
        rest = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
        if "-h" in rest or "--help" in rest:  # help without rclpy, torch or the model
            from .node_params import help_text

            sys.stdout.write(help_text())
            return 0
        from . import node

        return node.main(["circlat_node"] + argv[1:])
    args = build_parser().parse_args(argv)
    try:
        rc = args.func(args)
    except CirclatError as e:
        print(f"circlat: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # permissions, full disk, ...: the message names the file
        print(f"circlat: error: {e.strerror or e} ({e.filename or 'no file name'})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("circlat: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
