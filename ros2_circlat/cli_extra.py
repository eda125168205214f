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

"""Subcommands beyond train/evaluate: data, bag, node, library, demo, bench.

Each registration adds one subparser; the work itself lives in the module named by the
handler, imported only when the subcommand runs (so ``circlat data ...`` never imports rclpy).
"""
from __future__ import annotations

import argparse
import json

from .errors import CirclatError


# --------------------------------------------------------------------------- argument types
def _finite(text: str) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (nan, inf and negatives are refused at parsing)."""
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return v


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0")
    return v


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be at least 1")
    return v


def fraction(text: str) -> float:
    """argparse type: a finite number in [0, 0.5)."""
    v = nonnegative_float(text)
    if v >= 0.5:
        raise argparse.ArgumentTypeError(f"{text} must be in [0, 0.5)")
    return v


def rgb_triple(text: str) -> str:
    """argparse type: 'R,G,B' with three integers in 0..255 (kept as the text the library parses)."""
    parts = text.split(",")
    if len(parts) != 3 or not all(p.strip().isdigit() and 0 <= int(p) <= 255 for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r}: use R,G,B with three integers in 0..255, e.g. 0,0,0")
    return text


# --------------------------------------------------------------------------- data
def _data_procedural(a):
    from .data.procedural import make_procedural

    ps = make_procedural(a.objects, a.poses, a.size, 1 if a.grey else 3, a.seed, a.folds)
    ps.save(a.dst, overwrite=a.overwrite)
    print(f"wrote {a.dst}: {len(ps.objects)} objects x {ps.n_poses} poses, {ps.size} px, {len(ps.folds)} folds")


def _data_coil(a):
    from .data.coil import build_coil_proc, build_coil_turntable

    if a.turntable:
        ps = build_coil_turntable(a.src, a.size, a.grey, a.seed, a.folds)
    else:
        objects = a.objects if a.objects in (None, "all") else a.objects.split(",")
        ps = build_coil_proc(a.src, a.naming, a.canonical, objects, a.size, 72, a.folds, a.seed, a.grey)
    ps.save(a.dst, overwrite=a.overwrite)
    print(f"wrote {a.dst}: {len(ps.objects)} objects x {ps.n_poses} poses, {ps.size} px, "
          f"{len(ps.folds)} folds, naming {ps.meta['naming']}")


def _data_apc(a):
    from .data.apc import build_apc_proc, write_apc_proc

    bg = tuple(int(v) for v in a.background.split(","))
    if len(bg) != 3:
        raise CirclatError(f"--background {a.background!r}: give R,G,B such as 0,0,0.")
    report: dict = {}
    sets = build_apc_proc(a.src, a.camera, a.size, a.margin, bg, 120, a.skip_missing, a.mask_polarity,
                          a.n_test, a.seed, report=report)
    write_apc_proc(sets, a.dst, overwrite=a.overwrite)
    for cam, ps in sets.items():
        print(f"N{cam}: {len(ps.objects)} objects x {ps.n_poses} poses, test objects {ps.folds[0]}")
    if report["skipped"]:
        print(f"skipped {len(report['skipped'])} object/camera scan(s) with missing or unreadable files:")
        for s in report["skipped"]:
            print(f"  {s['camera']} {s['object']}: {s['reason']}")
    print(f"wrote {a.dst}")


def _data_synth(a):
    from .data.synth import render_scans

    render_scans(a.dst, a.objects, a.cameras, a.poses, a.width, a.height, a.seed, a.workers, a.overwrite)
    print(f"wrote {a.dst}")


def register_data(sub):
    d = sub.add_parser("data", help="build datasets (COIL-proc, APC-proc, synthetic scans)")
    ds = d.add_subparsers(dest="data_cmd", required=True)

    p = ds.add_parser("procedural", help="rotated textured shapes (tests, smoke runs)")
    p.add_argument("dst")
    p.add_argument("--objects", type=positive_int, default=12)
    p.add_argument("--poses", type=positive_int, default=36)
    p.add_argument("--size", type=positive_int, default=32)
    p.add_argument("--folds", type=positive_int, default=4)
    p.add_argument("--grey", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=_data_procedural)

    c = ds.add_parser("coil-proc", help="COIL-proc (section 5.1) from COIL-100 or COIL-20 images")
    c.add_argument("src", help="folder of objK__A.png images")
    c.add_argument("dst")
    c.add_argument("--naming", default="auto", choices=["auto", "angle", "index"],
                   help="angle: COIL-100 (A in degrees); index: COIL-20 processed (A = pose index)")
    c.add_argument("--canonical", help="YAML map object -> canonical angle in degrees (default: the paper's "
                                       "24-object map for COIL-100, first pose otherwise)")
    c.add_argument("--objects", help="comma list of objects, or 'all' (default: the map's objects, else all)")
    c.add_argument("--size", type=positive_int, default=128)
    c.add_argument("--folds", type=positive_int, default=4)
    c.add_argument("--grey", action="store_true", help="store one grey channel")
    c.add_argument("--turntable", action="store_true", help="keep COIL's own 72 turntable views instead")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--overwrite", action="store_true")
    c.set_defaults(func=_data_coil)

    a = ds.add_parser("apc-proc", help="APC-proc (section 5.2) from APC/BigBIRD-layout scans")
    a.add_argument("src")
    a.add_argument("dst")
    a.add_argument("--camera", default="all", help="N1..N5, a list N1,N5, or all")
    a.add_argument("--size", type=positive_int, default=128)
    a.add_argument("--margin", type=fraction, default=0.05, help="crop margin, share of the crop side")
    a.add_argument("--background", type=rgb_triple, default="0,0,0", help="R,G,B of erased pixels")
    a.add_argument("--mask-polarity", default="auto", choices=["auto", "black", "white"],
                   help="which mask colour is the object")
    a.add_argument("--skip-missing", action="store_true", help="drop objects with missing files, and report them")
    a.add_argument("--n-test", type=int, help="test objects per camera (default 7 of 27, scaled)")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--overwrite", action="store_true")
    a.set_defaults(func=_data_apc)

    s = ds.add_parser("synth-scans", help="render APC-layout turntable scans with pybullet")
    s.add_argument("dst")
    s.add_argument("--objects", type=int, default=10)
    s.add_argument("--cameras", default="1-5")
    s.add_argument("--poses", type=int, default=120)
    s.add_argument("--width", type=int, default=320)
    s.add_argument("--height", type=int, default=256)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--workers", type=int)
    s.add_argument("--overwrite", action="store_true")
    s.set_defaults(func=_data_synth)


REGISTER = [register_data]


# --------------------------------------------------------------------------- bag
def _bag_make(a):
    from .bag.write import make_bag, resolve_source

    ps = resolve_source(a.src, a.camera)
    make_bag(ps, a.dst, a.pairs, a.rate, a.compress, a.seed, a.objects, a.frame_id, a.size,
             a.reference_topic, a.current_topic, a.truth_topic, a.overwrite)
    print(f"wrote {a.dst}: {a.pairs} pairs at {a.rate} Hz from {ps.name}")


def _bag_info(a):
    from .bag.info import bag_info, format_info

    info = bag_info(a.bag, check=a.check)
    print(json.dumps(info, indent=2) if a.json else format_info(info))
    if a.check and not info["check"]["ok"]:
        return 1


def _bag_play(a):
    from .bag.play import main_play

    remap = {}
    for rule in a.remap or []:
        src, sep, dst = rule.partition(":=")
        if not sep or not src or not dst:
            raise CirclatError(f"--remap {rule!r}: write FROM:=TO, e.g. /circlat/current/image_raw:=/cam/image_raw.")
        remap[src] = dst
    clock = False if a.clock is None else (True if a.clock == 0 else a.clock)
    return main_play(a.bag, a.rate, a.loop, a.topics, clock, a.wait_subscribers, remap, a.qos_profile_overrides_path)


def _bag_recover(a):
    from .bag.write import recover_bag

    r = recover_bag(a.src, a.dst, a.overwrite)
    for line in r["skipped"]:
        print(f"skipped: {line}")
    print(f"wrote {a.dst}: {r['messages']} messages recovered "
          f"({', '.join(f'{t} {n}' for t, n in sorted(r['topics'].items()))})")


def _bag_evaluate(a):
    from .bag.evaluate import evaluate_bag, format_summary

    s = evaluate_bag(a.bag, a.checkpoint, reference_topic=a.reference_topic, current_topic=a.current_topic,
                     truth_topic=a.truth_topic)
    print(format_summary(s))
    if a.json:
        from .atomic import atomic_file
        with atomic_file(a.json, "w") as f:
            json.dump(s, f, indent=2)
    print(json.dumps(s))


def _topic_args(p):
    from .bag import topics as T

    p.add_argument("--reference-topic", default=T.REFERENCE)
    p.add_argument("--current-topic", default=T.CURRENT)
    p.add_argument("--truth-topic", default=T.TRUTH)


def register_bag(sub):
    b = sub.add_parser("bag", help="rosbag2 tools: make, info, recover, play, evaluate")
    bs = b.add_subparsers(dest="bag_cmd", required=True)
    m = bs.add_parser("make", help="APC-proc set (or raw APC-layout scans) -> MCAP rosbag2 bag of pairs")
    m.add_argument("src")
    m.add_argument("dst")
    m.add_argument("--camera", default="N5")
    m.add_argument("--pairs", type=positive_int, default=100)
    m.add_argument("--rate", type=positive_float, default=5.0, help="pairs per second")
    m.add_argument("--compress", choices=["zstd", "none"], default="none", help="MCAP chunk compression")
    m.add_argument("--objects", default="test", help="'test' (held-out objects), 'all', or a,b,c")
    m.add_argument("--size", type=positive_int, help="resize images to this side (default: keep)")
    m.add_argument("--frame-id", default="circlat_camera")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--overwrite", action="store_true")
    _topic_args(m)
    m.set_defaults(func=_bag_make)

    i = bs.add_parser("info", help="topics, types, counts, duration, storage of any rosbag2 bag")
    i.add_argument("bag")
    i.add_argument("--json", action="store_true")
    i.add_argument("--check", action="store_true",
                   help="verify every chunk CRC and read every message; exit 1 on any problem")
    i.set_defaults(func=_bag_info)

    r = bs.add_parser("recover", help="the intact chunks of a truncated or damaged MCAP bag -> a new bag")
    r.add_argument("src", help="the damaged bag folder (or its .mcap file)")
    r.add_argument("dst")
    r.add_argument("--overwrite", action="store_true")
    r.set_defaults(func=_bag_recover)

    p = bs.add_parser("play", help="publish a bag over DDS with its recorded QoS (ros2 bag play stand-in)")
    p.add_argument("bag")
    p.add_argument("--rate", type=positive_float, default=1.0)
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", nargs="+")
    p.add_argument("--clock", nargs="?", type=nonnegative_float, const=0.0, default=None, metavar="HZ",
                   help="also publish /clock: with every message, or at HZ (as ros2 bag play --clock HZ)")
    p.add_argument("--remap", nargs="+", metavar="FROM:=TO", help="publish a bag topic under another name")
    p.add_argument("--qos-profile-overrides-path", metavar="YAML",
                   help="per-topic QoS (reliability, durability, history, depth) as ros2 bag play takes it")
    p.add_argument("--wait-subscribers", type=nonnegative_float, default=0.0, metavar="S",
                   help="wait up to S seconds for a subscriber on every topic before playing")
    p.set_defaults(func=_bag_play)

    e = bs.add_parser("evaluate", help="estimator over a bag's pairs (no DDS) vs its ground truth")
    e.add_argument("bag")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--json", metavar="FILE")
    _topic_args(e)
    e.set_defaults(func=_bag_evaluate)


REGISTER.append(register_bag)


# --------------------------------------------------------------------------- library
def _library_build(a):
    from .checkpoint import Estimator
    from .library import library_from_folder, save_library

    lib = library_from_folder(Estimator(a.checkpoint), a.images, a.pose)
    save_library(lib, a.out)
    print(f"wrote {a.out}: {len(lib['names'])} objects, R={lib['R']}")


def register_library(sub):
    lb = sub.add_parser("library", help="object library for the node's library mode (section 4)")
    ls = lb.add_subparsers(dest="library_cmd", required=True)
    b = ls.add_parser("build", help="encode each object's default-pose image")
    b.add_argument("--checkpoint", required=True)
    b.add_argument("--images", required=True, help="a pose-set folder, or a folder of <object>.png images")
    b.add_argument("--pose", type=int, default=0, help="pose-set input: which pose is the default")
    b.add_argument("--out", required=True, help="library file (.npz)")
    b.set_defaults(func=_library_build)


REGISTER.append(register_library)


# --------------------------------------------------------------------------- demo
def _demo(a):
    from .demo import main_demo

    main_demo(a.model, a.bag, a.rate, a.plots, a.timeout)


def register_demo(sub):
    d = sub.add_parser("demo", help="the shipped model on the sample bag, over DDS, with a summary")
    d.add_argument("--model", help="checkpoint (default: the shipped models/circlat_robust.pt)")
    d.add_argument("--bag", help="bag of pairs (default: bags/synth_n5_pairs)")
    d.add_argument("--rate", type=float, default=1.0, help="playback rate multiplier")
    d.add_argument("--plots", metavar="DIR", help="save true-vs-estimated and pair PNGs here")
    d.add_argument("--timeout", type=float, default=180.0)
    d.set_defaults(func=_demo)


REGISTER.append(register_demo)


# --------------------------------------------------------------------------- bench
def _bench_accuracy(a):
    from .bench.accuracy import main_accuracy

    main_accuracy(a.data, a.camera, a.methods.split(",") if a.methods else None, a.budget, a.steps, a.size, a.pairs,
                  a.seed, a.workdir, a.json)


def _bench_soak(a):
    from .bench.speed import soak
    from .resources import default_model_path

    r = soak(a.checkpoint or str(default_model_path()), a.minutes, a.rate, a.out, progress=not a.quiet)
    print("| minutes | Hz | answered / sent | p50 ms | p95 ms | RSS start MiB | RSS end MiB | RSS max MiB |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| {r['minutes']:g} | {r['hz']:g} | {r['answered']} / {r['sent']} | {r['latency_p50_ms']:.1f} | "
          f"{r['latency_p95_ms']:.1f} | {r['rss_start_kb'] / 1024:.1f} | {r['rss_end_kb'] / 1024:.1f} | "
          f"{r['rss_max_kb'] / 1024:.1f} |")
    print(f"wrote {a.out}/soak.json, soak.png")


def _bench_speed(a):
    from .bench.speed import main_speed

    main_speed(a.checkpoint, a.repeats, tuple(int(r) for r in a.rates.split(",")), a.duration, a.threads, a.no_node,
               a.json, a.node_param)


def _bench_robustness(a):
    from .bench.robustness import main_robustness
    from .resources import default_model_path

    models = {}
    for spec in a.model or []:
        label, sep, path = spec.partition("=")
        if not sep or not label or not path:
            raise CirclatError(f"--model {spec!r}: use LABEL=CHECKPOINT, "
                               "e.g. --model default=models/circlat_robust.pt.")
        models[label] = path
    if not models:
        models = {"default model": str(default_model_path())}
    fams = [f.strip() for f in a.families.split(",")] if a.families else None
    if a.pairs < 10:
        raise CirclatError(f"--pairs {a.pairs}: use at least 10 pairs per level.")
    main_robustness(a.coil, a.poseset, models, a.pairs, a.seed, fams, a.out, progress=not a.quiet,
                    coil_objects=a.coil_objects)


def register_bench(sub):
    b = sub.add_parser("bench", help="benchmarks: accuracy vs peers (Table 3), robustness, speed, soak")
    bs = b.add_subparsers(dest="bench_cmd", required=True)
    a = bs.add_parser("accuracy", help="train+evaluate five methods on one split with one time budget each")
    a.add_argument("--data", required=True, nargs="+", help="pose-set folder(s), or an apc-proc root with --camera")
    a.add_argument("--camera", help="with an apc-proc root: N1,N5")
    a.add_argument("--steps", type=positive_int, default=2000,
                   help="optimiser steps per trained method (batch 64), the same on any machine")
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
    r.add_argument("--model", action="append", metavar="LABEL=CHECKPOINT",
                   help="repeatable; the first is the default model (untrained control, confidence); default: shipped")
    r.add_argument("--pairs", type=int, default=200, help="pairs per perturbation level (same pairs for every method)")
    r.add_argument("--families", help="comma list (default all): offset,scale,light,white balance,noise,blur,jpeg,"
                                      "background,occlusion,robot")
    r.add_argument("--seed", type=int, default=0)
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
    s.add_argument("--node-param", action="append", metavar="NAME:=VALUE", help="a parameter for the node under test")
    s.add_argument("--json", metavar="FILE")
    s.set_defaults(func=_bench_speed)
    k = bs.add_parser("soak", help="the node under a steady load for minutes: RSS, answered/sent, latency")
    k.add_argument("--checkpoint", help="default: the shipped model")
    k.add_argument("--minutes", type=positive_float, default=10.0)
    k.add_argument("--rate", type=positive_float, default=30.0, help="pairs per second")
    k.add_argument("--out", default="runs/soak", help="folder for soak.json and soak.png")
    k.add_argument("--quiet", action="store_true")
    k.set_defaults(func=_bench_soak)


REGISTER.append(register_bench)


# --------------------------------------------------------------------------- export
def _export(a):
    from .checkpoint import load_checkpoint, save_checkpoint

    model, ck = load_checkpoint(a.checkpoint)
    for kv in a.set or []:  # inference-side model settings only: the weights stay as trained
        k, sep, v = kv.partition("=")
        if not sep or k not in INFERENCE_FIELDS:
            raise CirclatError(f"--set {kv!r}: export can set {', '.join(INFERENCE_FIELDS)} (as KEY=VALUE).")
        try:
            setattr(model.cfg, k, type(getattr(model.cfg, k))(v))
        except ValueError:
            raise CirclatError(f"--set {kv!r}: {k} needs a {type(getattr(model.cfg, k)).__name__}.") from None
    save_checkpoint(a.out, model, ck.get("train_config"), ck.get("step", 0), None, ck.get("meta"), half=a.half)
    import os
    print(f"wrote {a.out} ({os.path.getsize(a.out) / 1e6:.2f} MB, step {ck.get('step')}, no optimizer state)")


INFERENCE_FIELDS = ("zoom",)


def register_export(sub):
    e = sub.add_parser("export", help="a training checkpoint -> a small shippable one (no optimizer state)")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--out", required=True)
    e.add_argument("--set", action="append", metavar="KEY=VALUE", help="inference setting, e.g. zoom=4")
    e.add_argument("--half", action="store_true", help="store float16 weights")
    e.set_defaults(func=_export)


REGISTER.append(register_export)
