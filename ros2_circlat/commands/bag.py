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

"""``circlat bag``: rosbag2 tools (make, info, recover, play, evaluate).

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

import json

from ..errors import CirclatError
from ..resources import GRABCUT_SEED_MODEL
from .argtypes import nonnegative_float, positive_float, positive_int


def _bag_make(a):
    from pathlib import Path

    from ..bag.write import make_bag, make_scene_bag, resolve_source

    if (Path(a.src) / "scenes.yaml").is_file():  # `circlat data scenes`: RGB and depth, the pairs in order
        make_scene_bag(
            a.src,
            a.dst,
            a.pairs,
            a.rate,
            a.compress,
            a.frame_id,
            a.reference_topic,
            a.current_topic,
            a.truth_topic,
            a.overwrite,
        )
        print(f"wrote {a.dst}: up to {a.pairs} RGB-D pairs at {a.rate} Hz from {a.src}")
        return
    ps = resolve_source(a.src, a.camera)
    make_bag(
        ps,
        a.dst,
        a.pairs,
        a.rate,
        a.compress,
        a.seed,
        a.objects,
        a.frame_id,
        a.size,
        a.reference_topic,
        a.current_topic,
        a.truth_topic,
        a.overwrite,
    )
    print(f"wrote {a.dst}: {a.pairs} pairs at {a.rate} Hz from {ps.name}")


def _bag_info(a):
    from ..bag.info import bag_info, format_info

    info = bag_info(a.bag, check=a.check)
    print(json.dumps(info, indent=2) if a.json else format_info(info))
    if a.check and not info["check"]["ok"]:
        return 1


def _bag_play(a):
    from ..bag.play import main_play

    remap = {}
    for rule in a.remap or []:
        src, sep, dst = rule.partition(":=")
        if not sep or not src or not dst:
            raise CirclatError(f"--remap {rule!r}: write FROM:=TO, e.g. /circlat/current/image_raw:=/cam/image_raw.")
        remap[src] = dst
    clock = False if a.clock is None else (True if a.clock == 0 else a.clock)
    return main_play(a.bag, a.rate, a.loop, a.topics, clock, a.wait_subscribers, remap, a.qos_profile_overrides_path)


def _bag_recover(a):
    from ..bag.write import recover_bag

    r = recover_bag(a.src, a.dst, a.overwrite)
    for line in r["skipped"]:
        print(f"skipped: {line}")
    print(
        f"wrote {a.dst}: {r['messages']} messages recovered "
        f"({', '.join(f'{t} {n}' for t, n in sorted(r['topics'].items()))})"
    )


def _bag_evaluate(a):
    from ..atomic import check_writable
    from ..bag.evaluate import evaluate_bag, format_summary

    if a.json:
        check_writable(a.json)  # before the evaluation, not after it
    from ..resources import default_model_path

    s = evaluate_bag(
        a.bag,
        a.checkpoint or str(default_model_path()),
        crop=a.crop,
        grabcut_seed=a.grabcut_seed,
        second_opinion=a.second_opinion,
        accuracy=a.accuracy,
        peer_check=a.peer_check,
        truth_convention=a.truth_convention,
        reference_topic=a.reference_topic,
        current_topic=a.current_topic,
        truth_topic=a.truth_topic,
    )
    print(format_summary(s))
    if a.json:
        from ..atomic import atomic_file

        with atomic_file(a.json, "w") as f:
            json.dump(s, f, indent=2)
    print(json.dumps(s))


def _topic_args(p):
    from ..bag import topics as T

    p.add_argument("--reference-topic", default=T.REFERENCE)
    p.add_argument("--current-topic", default=T.CURRENT)
    p.add_argument("--truth-topic", default=T.TRUTH)


def register(sub) -> None:
    b = sub.add_parser("bag", help="rosbag2 tools: make, info, recover, play, evaluate")
    bs = b.add_subparsers(dest="bag_cmd", required=True)
    m = bs.add_parser(
        "make", help="APC-proc set, raw APC-layout scans or `circlat data scenes` (RGB-D) -> MCAP rosbag2 bag of pairs"
    )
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
    i.add_argument(
        "--check", action="store_true", help="verify every chunk CRC and read every message; exit 1 on any problem"
    )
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
    p.add_argument(
        "--clock",
        nargs="?",
        type=nonnegative_float,
        const=0.0,
        default=None,
        metavar="HZ",
        help="also publish /clock: with every message, or at HZ (as ros2 bag play --clock HZ)",
    )
    p.add_argument("--remap", nargs="+", metavar="FROM:=TO", help="publish a bag topic under another name")
    p.add_argument(
        "--qos-profile-overrides-path",
        metavar="YAML",
        help="per-topic QoS (reliability, durability, history, depth) as ros2 bag play takes it",
    )
    p.add_argument(
        "--wait-subscribers",
        type=nonnegative_float,
        default=0.0,
        metavar="S",
        help="wait up to S seconds for a subscriber on every topic before playing",
    )
    p.set_defaults(func=_bag_play)

    e = bs.add_parser("evaluate", help="estimator over a bag's pairs (no DDS) vs its ground truth")
    e.add_argument("bag")
    e.add_argument("--checkpoint", help="the model (default: the shipped default model)")
    e.add_argument("--json", metavar="FILE")
    e.add_argument(
        "--crop",
        choices=("none", "depth", "grabcut"),
        default="none",
        help="depth: crop each view by its <image topic>/depth as the node's crop:=depth does; grabcut: by "
        "GrabCut seeded by a mask head (--grabcut-seed) as crop:=grabcut does without an ROI",
    )
    e.add_argument(
        "--grabcut-seed",
        default=GRABCUT_SEED_MODEL,
        help="--crop grabcut: the node's grabcut_seed (a checkpoint whose mask head seeds GrabCut, or 'model': "
        f"the --checkpoint's own); default {GRABCUT_SEED_MODEL}",
    )
    e.add_argument(
        "--second-opinion",
        default="auto",
        help="the node's second_opinion: a checkpoint asked where the model is unsure; auto (default) = "
        "circlat_tabletop.pt beside the shipped default, none beside another; '' = none",
    )
    e.add_argument(
        "--no-peer-check",
        dest="peer_check",
        action="store_false",
        help="with a crop: the model's estimate as it is (the node's peer_check false)",
    )
    e.add_argument(
        "--accuracy",
        choices=("auto", "fast", "accurate"),
        default="auto",
        help="the node's accuracy parameter; offline there is no frame period, so auto is the accurate path "
        "(object-centred models; one pass for others)",
    )
    e.add_argument(
        "--truth-convention",
        choices=("rep103", "image"),
        help="how the truth turns where the bag does not say (no circlat.info): rep103 (as the node publishes) "
        "or image (counter-clockwise on the display)",
    )
    _topic_args(e)
    e.set_defaults(func=_bag_evaluate)
