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

"""``circlat bench``: accuracy against peers (Table 3), robustness, speed, soak.

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

from ..errors import CirclatError
from ..resources import GRABCUT_SEED_MODEL
from .argtypes import positive_float, positive_int


def _bench_accuracy(a):
    from ..bench.accuracy import main_accuracy

    main_accuracy(
        a.data,
        a.camera,
        a.methods.split(",") if a.methods else None,
        a.budget,
        a.steps,
        a.size,
        a.pairs,
        a.seed,
        a.workdir,
        a.json,
    )


def _bench_soak(a):
    from ..bench.speed import soak
    from ..resources import default_model_path

    r = soak(
        a.checkpoint or str(default_model_path()),
        a.minutes,
        a.rate,
        a.out,
        progress=not a.quiet,
        node_params=a.node_param,
    )
    print(
        "| minutes | Hz | answered / sent | p50 ms | p95 ms | RSS start MiB | RSS end MiB | RSS max MiB "
        "| node CPU % of a core |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print(
        f"| {r['minutes']:g} | {r['hz']:g} | {r['answered']} / {r['sent']} | {r['latency_p50_ms']:.1f} | "
        f"{r['latency_p95_ms']:.1f} | {r['rss_start_kb'] / 1024:.1f} | {r['rss_end_kb'] / 1024:.1f} | "
        f"{r['rss_max_kb'] / 1024:.1f} | {r['node_cpu_pct']:.0f} |"
    )
    print(f"wrote {a.out}/soak.json, soak.png")


def _bench_speed(a):
    from ..bench.speed import main_speed

    main_speed(
        a.checkpoint,
        a.repeats,
        tuple(int(r) for r in a.rates.split(",")),
        a.duration,
        a.threads,
        a.no_node,
        a.json,
        a.node_param,
        a.runtime,
        a.size,
    )


def _bench_robustness(a):
    from ..bench.robustness import main_robustness
    from ..resources import default_model_path

    models = {}
    for spec in a.model or []:
        label, sep, path = spec.rpartition("=")  # the last "=": a label may hold one (":=")
        if not sep or not label or not path:
            raise CirclatError(
                f"--model {spec!r}: use LABEL=CHECKPOINT, e.g. --model default=models/circlat_robust.pt."
            )
        models[label] = path
    if not models:
        models = {"default model": str(default_model_path())}
    fams = [f.strip() for f in a.families.split(",")] if a.families else None
    if a.pairs < 10:
        raise CirclatError(f"--pairs {a.pairs}: use at least 10 pairs per level.")
    main_robustness(
        a.coil,
        a.poseset,
        models,
        a.pairs,
        a.seed,
        fams,
        a.out,
        progress=not a.quiet,
        coil_objects=a.coil_objects,
        mask_rotations=a.mask_rotations,
        placement_search=a.placement_search,
        verify_candidates=a.verify_candidates,
        second_opinion=a.second_opinion,
    )


def _bench_scenes(a):
    from ..bench.scenes import main_scenes
    from ..resources import default_model_path

    ck = a.checkpoint or str(default_model_path())
    main_scenes(a.scenes, ck, a.out, not a.fast_only, a.limit, not a.quiet, a.grabcut_seed, a.second_opinion)


def _bench_calibrate(a):
    from ..bench.calibrate import main_calibrate
    from ..resources import default_model_path

    ck = a.checkpoint or str(default_model_path())
    main_calibrate(a.scenes, ck, a.out, a.crops.split(","), a.paths.split(","), a.target, a.floor, a.limit, not a.quiet)


def register(sub) -> None:
    b = sub.add_parser("bench", help="benchmarks: accuracy vs peers (Table 3), robustness, speed, soak")
    bs = b.add_subparsers(dest="bench_cmd", required=True)
    a = bs.add_parser("accuracy", help="train+evaluate five methods on one split with one time budget each")
    a.add_argument("--data", required=True, nargs="+", help="pose-set folder(s), or an apc-proc root with --camera")
    a.add_argument("--camera", help="with an apc-proc root: N1,N5")
    a.add_argument(
        "--steps",
        type=positive_int,
        default=2000,
        help="optimiser steps per trained method (batch 64), the same on any machine",
    )
    a.add_argument("--budget", type=positive_float, help="training minutes per trained method instead of --steps")
    a.add_argument("--size", type=int, default=64, help="model input size")
    a.add_argument("--pairs", type=int, default=2000, help="test pairs per dataset")
    a.add_argument("--methods", help="comma list of paper,ours,ours-untrained,ours-fast,siamese,polar-corr,moments")
    a.add_argument("--workdir", default="runs/bench")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--json", metavar="FILE")
    a.set_defaults(func=_bench_accuracy)
    r = bs.add_parser("robustness", help="every image of a pair perturbed on its own: sweeps, peers, confidence ROC")
    r.add_argument("--coil", help="COIL-20/100 image folder (objK__i.png): real objects turned in-plane")
    r.add_argument("--coil-objects", help="COIL object numbers, e.g. 11-20 (those a model never saw); default all")
    r.add_argument("--poseset", help="pose-set folder (e.g. runs/apc80/N5): its test objects at their own poses")
    r.add_argument(
        "--model",
        action="append",
        metavar="LABEL=CHECKPOINT",
        help="repeatable; the first is the default model (untrained control, confidence); default: shipped",
    )
    r.add_argument("--pairs", type=int, default=200, help="pairs per perturbation level (same pairs for every method)")
    r.add_argument(
        "--families",
        help="comma list (default all): offset,scale,light,white balance,noise,blur,jpeg,background,occlusion,robot,"
        "robot backgrounds (the robot level on each test photograph alone)",
    )
    r.add_argument("--seed", type=int, default=0)
    r.add_argument(
        "--mask-rotations",
        type=int,
        choices=(0, 2, 4),
        default=4,
        help="also score an object-centred default model with the node's mask_rotations:=N (0 = not)",
    )
    r.add_argument(
        "--placement-search",
        type=int,
        choices=(0, 9, 27, 75),
        default=0,
        help="also score an object-centred default model with the node's placement_search:=K (0 = not)",
    )
    r.add_argument(
        "--verify-candidates",
        type=int,
        choices=range(0, 17),
        metavar="{0..16}",
        default=0,
        help="also score an object-centred default model with the node's verify_candidates:=V, alone and with "
        "--mask-rotations (0 = not)",
    )
    r.add_argument(
        "--second-opinion",
        default="",
        metavar="CKPT",
        help="every --model (its row and its crops) asks CKPT about the pairs it is unsure of, as the node's "
        "second_opinion does (the node beside the default: circlat_tabletop.pt); default none",
    )
    r.add_argument("--out", default="runs/robustness", help="folder for robustness.md/.json and PNG plots")
    r.add_argument("--quiet", action="store_true")
    r.set_defaults(func=_bench_robustness)
    s = bs.add_parser("speed", help="encoder, inverse-network and end-to-end node latency")
    s.add_argument("--checkpoint", help="default: the shipped model")
    s.add_argument("--repeats", type=int, default=50)
    s.add_argument("--rates", default="10,30,60")
    s.add_argument("--duration", type=float, default=5.0)
    s.add_argument("--threads", type=int)
    s.add_argument("--no-node", action="store_true", help="skip the DDS end-to-end part")
    s.add_argument("--size", default="128x128", help="the node's frames, WxH (a VGA camera: 640x480)")
    s.add_argument("--node-param", action="append", metavar="NAME:=VALUE", help="a parameter for the node under test")
    s.add_argument("--json", metavar="FILE")
    s.add_argument(
        "--runtime", choices=("torch", "onnx"), default="torch", help="what runs the encoder, offline and in the node"
    )
    s.set_defaults(func=_bench_speed)
    c = bs.add_parser("scenes", help="rendered RGB-D pairs (circlat data scenes): whole frame, crop:=depth, true mask")
    c.add_argument("scenes", help="a folder `circlat data scenes` wrote")
    c.add_argument("--checkpoint", help="default: the shipped model")
    c.add_argument("--limit", type=positive_int, help="the first N pairs only")
    c.add_argument("--fast-only", action="store_true", help="skip the accurate path (mask_rotations 4, verify 6)")
    c.add_argument(
        "--grabcut-seed",
        default=GRABCUT_SEED_MODEL,
        help="crop:=grabcut's seed, as the node's grabcut_seed: a checkpoint whose mask head seeds GrabCut, or "
        f"'model' (the --checkpoint's own head); default {GRABCUT_SEED_MODEL}",
    )
    c.add_argument(
        "--second-opinion",
        default="auto",
        help="the node's second_opinion: a checkpoint asked where the model is unsure; auto (default) = "
        "circlat_tabletop.pt beside the shipped default, none beside another; '' = none",
    )
    c.add_argument("--out", default="runs/scenes_bench", help="folder for scenes.md and scenes.json")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=_bench_scenes)
    cal = bs.add_parser(
        "calibrate", help="validation scenes: the confidence made P(grasp within 10 deg), and the threshold"
    )
    cal.add_argument("scenes", help="a validation folder `circlat data scenes --split val` wrote")
    cal.add_argument("--checkpoint", help="default: the shipped model")
    cal.add_argument("--crops", default="none,depth,mask", help="the crops to calibrate (comma list)")
    cal.add_argument("--paths", default="fast,accurate", help="the paths to calibrate (comma list)")
    cal.add_argument("--target", type=float, default=0.99, help="share of all published grasps within 10 degrees")
    cal.add_argument("--floor", type=float, default=0.97, help="the same share for each crop and path")
    cal.add_argument("--limit", type=positive_int, help="the first N pairs only")
    cal.add_argument("--out", default="runs/calibration", help="folder for calibration.json/.md, reliability.png")
    cal.add_argument("--quiet", action="store_true")
    cal.set_defaults(func=_bench_calibrate)
    k = bs.add_parser("soak", help="the node under a steady load for minutes: RSS, answered/sent, latency")
    k.add_argument("--checkpoint", help="default: the shipped model")
    k.add_argument("--minutes", type=positive_float, default=10.0)
    k.add_argument("--rate", type=positive_float, default=30.0, help="pairs per second")
    k.add_argument("--out", default="runs/soak", help="folder for soak.json and soak.png")
    k.add_argument("--node-param", action="append", metavar="NAME:=VALUE", help="a parameter for the node under test")
    k.add_argument("--quiet", action="store_true")
    k.set_defaults(func=_bench_soak)
