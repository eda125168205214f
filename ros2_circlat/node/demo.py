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

"""``circlat demo``: the shipped model on the sample bag, end to end over DDS.

Starts the node as its own process (as on a robot) on the shipped model, replays the sample bag
into it with the bag player over DDS, collects the node's outputs and diagnostics, prints one line per pair and a
summary table, and optionally saves plots. Exits non-zero if the node answers nothing.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..angles import fold_half_pi, quaternion_yaw, rep103_to_image, wrap_pi
from ..errors import CirclatError
from ..metrics import angle_error_summary


def default_bag_path() -> str:
    from ..resources import shipped_file

    return str(shipped_file("bags", "synth_n5_pairs"))


def run_demo(
    model: str | None = None,
    bag: str | None = None,
    rate: float = 1.0,
    plots: str | None = None,
    timeout: float = 120.0,
    log=print,
    crop: str = "auto",
    confidence_threshold: float | None = None,
) -> dict:
    """Replay ``bag`` into the node (its own process) and score its answers; ``crop`` is the node's crop
    parameter (depth: the bag's ``<image topic>/depth`` topics cut each view out, as on an RGB-D camera)."""
    import subprocess

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ..bag import topics as T
    from ..bag.play import play
    from ..bag.read import iter_triples
    from ..resources import default_model_path, node_command

    model = model or default_model_path()
    bag = bag or default_bag_path()
    if not Path(model).is_file():
        raise CirclatError(f"model {model} does not exist; train one (see models/README.md) or pass --model.")
    triples = {t.stamp_ns: t for t in iter_triples(bag)}
    if not triples:
        raise CirclatError(f"bag {bag} holds no pairs.")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    out: dict[int, dict] = {}
    lock = threading.Lock()
    diag: dict[str, str] = {}
    # the node runs as its own process, as it would on a robot; this process plays the bag and listens
    proc = subprocess.Popen(
        # a replay: answer every pair
        node_command(
            str(model),
            "diagnostics_period:=0.5",
            "max_pending:=64",
            f"crop:={crop}",
            *([f"confidence_threshold:={confidence_threshold!r}"] if confidence_threshold is not None else []),
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        peer = rclpy.create_node("circlat_demo", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

        def on_rot(m):
            st = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            q = m.quaternion
            with lock:
                # the node publishes REP 103 (about +z of the optical frame); the bag's Triple.yaw and
                # this table use the image convention (counter-clockwise on the display)
                out.setdefault(st, {})["yaw"] = float(rep103_to_image(quaternion_yaw(q)))
                out[st]["t_rx"] = time.monotonic()

        def on_conf(m):
            st = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            with lock:
                out.setdefault(st, {}).update(confidence=m.vector.x, peak=m.vector.y, ambiguous=m.vector.z > 0.5)

        def on_diag(m):
            for st in m.status:
                if "circlat_node" in st.name:
                    with lock:
                        diag.update({kv.key: kv.value for kv in st.values})

        peer.create_subscription(QuaternionStamped, "/circlat/rotation", on_rot, qos)
        peer.create_subscription(Vector3Stamped, "/circlat/confidence", on_conf, qos)
        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
        # one thread: the callbacks run inside spin(), so once the spin thread has left none is still
        # running when the nodes go (rclpy's MultiThreadedExecutor.shutdown does not wait for its
        # workers: a message taken as the node went printed "exception was never retrieved")
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(peer)
        spin = threading.Thread(target=ex.spin, daemon=True)
        spin.start()
        player = rclpy.create_node("circlat_demo_player", context=ctx)
        log(f"model {model}\nbag   {bag} ({len(triples)} pairs)\n")
        log(f"{'stamp':>6} {'object':<10} {'true':>7} {'est':>7} {'grasp':>7} {'conf':>6} {'err':>6}")
        # a progress bar only on a terminal: in a log it would interleave redraws with the pair lines
        bar = tqdm(total=len(triples), desc="pairs", leave=False, disable=not sys.stderr.isatty())
        printed = set()

        def report_new():
            with lock:
                ready = [s for s, v in out.items() if "yaw" in v and "peak" in v and s not in printed]
            for s in sorted(ready):
                printed.add(s)
                v, t = out[s], triples.get(s)
                if t is None:
                    continue
                err = abs(math.degrees(wrap_pi(v["yaw"] - t.yaw)))
                grasp = math.degrees(float(fold_half_pi(v["yaw"])))
                bar.write(
                    f"{len(printed):>6} {t.record.get('object', '?'):<10} {math.degrees(t.yaw):>7.1f} "
                    f"{math.degrees(v['yaw']):>7.1f} {grasp:>7.1f} {v['confidence']:>6.3f} {err:>6.1f}"
                    + ("  (180-degree ambiguous)" if v.get("ambiguous") else "")
                )
                bar.update(1)

        done = threading.Event()

        def player_thread():
            topics = [T.REFERENCE, T.CURRENT]
            if crop in ("depth", "auto"):  # auto: the bag's depth topics where it has them
                topics += [T.REFERENCE + "/depth", T.CURRENT + "/depth"]
            play(bag, rate=rate, node=player, wait_subscribers=60.0, topics=topics)  # waits for the node's start-up
            done.set()

        th = threading.Thread(target=player_thread, daemon=True)
        t_start = time.monotonic()
        th.start()
        while time.monotonic() - t_start < timeout and not done.is_set():
            report_new()
            time.sleep(0.05)
        deadline = time.monotonic() + 5.0  # playback ended: give the last pairs a moment
        while time.monotonic() < deadline and len(printed) < len(triples):
            report_new()
            time.sleep(0.05)
        report_new()
        bar.close()
        time.sleep(0.6)  # one more diagnostics message
        ex.shutdown(timeout_sec=5.0)
        spin.join(timeout=5.0)  # the spin thread has left before the nodes go (no wait set on a destroyed node)
        th.join(timeout=5.0)  # and the player, before its node goes
        player.destroy_node()
        peer.destroy_node()
    finally:
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        rclpy.shutdown(context=ctx)
    if proc.returncode not in (0, -15) and not out:
        raise CirclatError(f"the node failed to start: {(err or '').strip().splitlines()[-1:] or proc.returncode}")
    got = [s for s in triples if s in out and "yaw" in out[s]]
    withheld = [s for s in triples if s in out and "yaw" not in out[s] and "confidence" in out[s]]
    if not got:
        raise CirclatError(
            f"the node published no angle ({len(withheld)} pairs withheld under its confidence_threshold); "
            "check the model and the bag topics, or run with --confidence-threshold -1."
        )
    truth = np.array([triples[s].yaw for s in got])
    est = np.array([out[s]["yaw"] for s in got])
    summ = angle_error_summary(truth, est, [bool(out[s].get("ambiguous")) for s in got])
    summ.update(
        accurate_pairs=int(diag.get("accurate_pairs", 0)),
        fast_pairs=int(diag.get("fast_pairs", 0)),
        pairs_sent=len(triples),
        pairs_answered=len(got),
        pairs_withheld=len(withheld),
        latency_p50_ms=float(diag.get("latency_p50_ms", "nan")),
        latency_p95_ms=float(diag.get("latency_p95_ms", "nan")),
        pairs_dropped=int(diag.get("pairs_dropped", 0)),
        decode_errors=int(diag.get("decode_errors", 0)),
        blank_views=int(diag.get("blank_views", 0)),
    )
    log(
        "\n| pairs | answered | withheld | E_2pi | E_pi | median deg | within 5 deg | flip rate | flips not flagged "
        "| accurate / one pass | latency p50 ms | latency p95 ms |"
    )
    log("|---|---|---|---|---|---|---|---|---|---|---|---|")
    log(
        f"| {len(triples)} | {len(got)} | {len(withheld)} | {summ['E_2pi']:.4f} | {summ['E_pi']:.4f} | "
        f"{summ['median_deg']:.2f} | "
        f"{summ['within_5']:.3f} | {summ['flip_rate']:.3f} | {summ['unflagged_flips']} | "
        f"{summ['accurate_pairs']} / {summ['fast_pairs']} | {summ['latency_p50_ms']:.1f} | "
        f"{summ['latency_p95_ms']:.1f} |"
    )
    if plots:
        from ..training import plots as P

        d = Path(plots)
        P.true_vs_estimated(truth, est, d / "true_vs_estimated.png", f"demo: E_pi {summ['E_pi']:.4f}")
        P.pair_gallery(
            [(triples[s].reference, triples[s].current, triples[s].yaw, out[s]["yaw"]) for s in got[:6]],
            d / "pairs.png",
        )
        log(f"wrote plots to {d}")
    return summ


def main_demo(**kwargs) -> None:
    """``circlat demo``: :func:`run_demo` (its keyword arguments) and a note on the pairs without an angle."""
    summ = run_demo(**kwargs)
    if summ["pairs_answered"] < summ["pairs_sent"]:
        print(
            f"note: {summ['pairs_sent'] - summ['pairs_answered']} pair(s) got no angle: {summ['pairs_withheld']} "
            f"withheld (confidence under confidence_threshold), {summ['blank_views']} blank "
            f"view(s) (nothing to estimate: min_level_range), {summ['pairs_dropped']} pair(s) dropped."
        )
