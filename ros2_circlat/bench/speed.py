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

"""``circlat bench speed``: encoder latency, throughput, inverse-network cost, node latency.

Repeated runs; medians and p95; the machine's CPU and torch thread count are printed first.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import time
from typing import Any

import numpy as np
import torch

from ..errors import CirclatError


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def timeit(fn, repeats: int, warmup: int = 3) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ts)), float(np.percentile(ts, 95))


def encoder_rows(checkpoint: str, repeats: int, runtime: str = "torch") -> list[dict]:
    from ..estimator import SECOND_BELOW, Estimator

    est = Estimator(checkpoint, runtime=runtime)
    s, c = est.cfg.image_size, est.cfg.channels
    rng = np.random.default_rng(0)
    rows = []
    for b in (1, 2):
        imgs = list(rng.integers(0, 255, (b, s, s, c), dtype=np.uint8))
        med, p95 = timeit(lambda imgs=imgs: est.encode(imgs), repeats)
        rows.append(
            {"what": f"encoder, batch {b} ({'1 image' if b == 1 else 'one pair'})", "median_ms": med, "p95_ms": p95}
        )
    imgs = list(rng.integers(0, 255, (2, s, s, c), dtype=np.uint8))
    med, p95 = timeit(lambda: est.estimate(imgs[:1], imgs[1:]), repeats)
    rows.append({"what": f"pair estimate (2 encodes + eq. 7), {s} px inputs", "median_ms": med, "p95_ms": p95})
    frames = list(rng.integers(0, 255, (2, 128, 128, c), dtype=np.uint8))
    med, p95 = timeit(lambda: est.estimate(frames[:1], frames[1:]), repeats)
    rows.append(
        {"what": "pair estimate from 128 px frames (resize to the input included)", "median_ms": med, "p95_ms": p95}
    )
    # as the node runs it: parallel_pair, each image with half the threads (threads:=0 on 2 cores: one)
    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, threads // 2))
    par = Estimator(checkpoint, runtime=runtime, parallel_pair=True)
    try:
        med, p95 = timeit(lambda: par.estimate(frames[:1], frames[1:]), repeats)
    finally:
        par.close()
        torch.set_num_threads(threads)
    rows.append(
        {
            "what": f"pair estimate from 128 px frames, parallel_pair: the two images on two threads of "
            f"{max(1, threads // 2)} torch thread(s) each (the node's default)",
            "median_ms": med,
            "p95_ms": p95,
        }
    )
    if est.has_mask_head:  # the node's second_opinion beside the default: asked where it is unsure
        from ..resources import SECOND_OPINION_MODEL

        torch.set_num_threads(max(1, threads // 2))
        both = Estimator(checkpoint, runtime=runtime, parallel_pair=True, second_opinion=SECOND_OPINION_MODEL)
        try:  # noise frames: the model is unsure of every pair, so each pair asks the second model too
            assert float(both.estimate(frames[:1], frames[1:]).confidence[0]) < SECOND_BELOW
            med, p95 = timeit(lambda: both.estimate(frames[:1], frames[1:]), repeats)
        finally:
            both.close()
            torch.set_num_threads(threads)
        rows.append(
            {
                "what": f"the same, a pair the model is unsure of: the second opinion ({SECOND_OPINION_MODEL}) "
                "asked too",
                "median_ms": med,
                "p95_ms": p95,
            }
        )
    big = list(rng.integers(0, 255, (128, s, s, c), dtype=np.uint8))
    med, _ = timeit(lambda: est.estimate(big[:64], big[64:]), max(3, repeats // 10))
    rows.append(
        {
            "what": "batched throughput, 64 pairs",
            "median_ms": med,
            "p95_ms": float("nan"),
            "pairs_per_s": 64 / (med / 1e3),
        }
    )
    return rows


def depth_rows(repeats: int) -> list[dict]:
    """``crop:=depth``'s segmentation (:func:`~.depth.object_from_depth`: the plane, the blob, the
    height map) of a tilted table with a block on it, at camera sizes."""
    from ..depth import object_from_depth

    rows = []
    for w, h in ((640, 480), (1280, 720), (160, 120)):
        vv, uu = np.mgrid[0:h, 0:w]
        depth = 1.0 / (1 / 0.6 + 4e-4 * uu * 160 / w - 9e-4 * vv * 120 / h)  # a table seen tilted, metres
        box = (slice(h * 2 // 5, h * 3 // 5), slice(w * 2 // 5, w * 3 // 5))
        depth[box] -= 0.05  # a block 5 cm tall
        med, p95 = timeit(lambda depth=depth: object_from_depth(depth), repeats)
        rows.append({"what": f"crop:=depth segmentation, {w}x{h} depth image", "median_ms": med, "p95_ms": p95})
    return rows


def grabcut_rows(repeats: int) -> list[dict]:
    """``crop:=grabcut``'s segmentation of a red block on a noisy two-tone checkered table, at camera
    sizes: without an ROI, as the node's default cuts it (GrabCut seeded by the mask head of
    ``grabcut_seed``, its four quarter turns included: :func:`~.grabcut.find_object`)."""
    from ..estimator import grabcut_seed
    from ..grabcut import find_object
    from ..resources import GRABCUT_SEED_MODEL

    head = grabcut_seed(GRABCUT_SEED_MODEL)

    rows = []
    rng = np.random.default_rng(0)
    for w, h in ((640, 480), (160, 160)):
        yy, xx = np.mgrid[0:h, 0:w]
        t = (((xx * 10) // w + (yy * 10) // w) % 2).astype(np.float32)
        img = np.stack([60 + 40 * t, 120 + 50 * t, 70 + 20 * t], -1) + rng.normal(0, 6, (h, w, 3))
        img = img.clip(0, 255).astype(np.uint8)
        img[h * 2 // 5 : h * 3 // 5, w * 2 // 5 : w * 3 // 5] = (200, 60, 50)
        med, p95 = timeit(lambda img=img: find_object(img, probability=head), repeats)
        rows.append({"what": f"crop:=grabcut segmentation, {w}x{h} frame", "median_ms": med, "p95_ms": p95})
    return rows


def inverse_rows(repeats: int) -> list[dict]:
    from ..inverse import inverse_estimate

    rows = []
    for R in (72, 120):
        for b in (1, 1024):
            z1, z2 = torch.randn(b, R), torch.randn(b, R)
            med, p95 = timeit(lambda z1=z1, z2=z2: inverse_estimate(z1, z2), repeats)
            rows.append(
                {
                    "what": f"inverse network (FFT, sub-bin, confidence), R={R}, batch {b}",
                    "median_ms": med,
                    "p95_ms": p95,
                    "us_per_pair": med * 1e3 / b,
                }
            )
    return rows


def rss_kb(pid: int) -> int:
    """Resident memory of a process in kB (Linux /proc), 0 where unreadable."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used, in seconds (Linux /proc), NaN where unreadable."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
    except (OSError, IndexError, ValueError):
        return math.nan


def drive_node(
    checkpoint: str,
    hz: float,
    duration: float,
    size: int | tuple[int, int] = 128,
    rss_every: float = 0.0,
    progress: bool = False,
    node_params: list[str] | None = None,
) -> dict:
    """Start the node as its own process (as deployed), publish ``size`` px rgb8 pairs at ``hz`` for
    ``duration`` seconds from this process, and measure: answered/sent, end-to-end latency per pair,
    the node's /diagnostics, the node's CPU use while the pairs were sent (``node_cpu_pct``: 100 = one
    core busy throughout), and (``rss_every`` > 0) the node's RSS series."""
    import threading

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from tqdm import tqdm

    from ..imgcodec import image_fields
    from ..resources import node_command

    w, h = (size, size) if isinstance(size, int) else size
    img = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)
    f = image_fields(img, "rgb8")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    proc = subprocess.Popen(
        node_command(str(checkpoint), *(node_params or [])),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    out: dict[str, Any] = {
        "hz": hz,
        "duration_s": duration,
        "frame_px": [w, h],
        "rss": [],
        "node_params": list(node_params or []),
    }
    try:
        peer = rclpy.create_node("bench_peer", context=ctx)
        sent: dict[int, float] = {}
        got: dict[int, float] = {}
        diag: dict[str, str] = {}

        def on_rotation(m: Any) -> None:
            got.setdefault(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, time.perf_counter())

        def on_diagnostics(m: Any) -> None:
            diag.update({kv.key: kv.value for st in m.status if "circlat_node" in st.name for kv in st.values})

        peer.create_subscription(
            QuaternionStamped,
            "/circlat/rotation",
            on_rotation,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        peer.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            on_diagnostics,
            10,
        )
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pr = peer.create_publisher(Image, "/circlat/reference/image_raw", qos)
        pc = peer.create_publisher(Image, "/circlat/current/image_raw", qos)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(peer)
        th = threading.Thread(target=ex.spin, daemon=True)
        th.start()
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and (pr.get_subscription_count() == 0 or pc.get_subscription_count() == 0):
            time.sleep(0.05)
        time.sleep(0.5)
        n = int(duration * hz)
        cpu0 = cpu_seconds(proc.pid)
        t0 = time.perf_counter()
        next_rss = 0.0
        bar = tqdm(total=n, desc=f"node at {hz:g} Hz", disable=not progress, unit="pair")
        for i in range(n):
            st = 10**9 + i * 10**6
            for pub in (pr, pc):
                m = Image(**f)
                m.header.stamp.sec, m.header.stamp.nanosec = st // 10**9, st % 10**9
                pub.publish(m)
            sent[st] = time.perf_counter()
            if rss_every and sent[st] - t0 >= next_rss:
                out["rss"].append((round(sent[st] - t0, 2), rss_kb(proc.pid)))
                next_rss += rss_every
            bar.update(1)
            delay = t0 + (i + 1) / hz - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        bar.close()
        out["node_cpu_pct"] = 100.0 * (cpu_seconds(proc.pid) - cpu0) / (time.perf_counter() - t0)
        time.sleep(1.5)  # the last answers, and one more /diagnostics (every second)
        lat = np.array([(got[k] - sent[k]) * 1e3 for k in sorted(got) if k in sent])
        out.update(sent=n, answered=len(lat), latency_ms=lat.tolist(), diagnostics=dict(diag))
        ex.shutdown(timeout_sec=5)
        th.join(timeout=5)  # the spin thread has left before the node goes (no callback on a destroyed node)
        peer.destroy_node()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        rclpy.shutdown(context=ctx)
    return out


def parse_size(text: str) -> tuple[int, int]:
    """``--size`` WxH (e.g. 640x480) -> (w, h); anything else is one line."""
    w, _, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if not (0 < size[0] <= 8192 and 0 < size[1] <= 8192):
        raise CirclatError(f"--size {text!r}: use WxH in pixels, e.g. 640x480.")
    return size


def node_rows(
    checkpoint: str,
    rates=(10, 30, 60),
    duration: float = 5.0,
    node_params: list[str] | None = None,
    size: tuple[int, int] = (128, 128),
) -> list[dict]:
    rows = []
    for hz in rates:
        r = drive_node(checkpoint, hz, duration, size=size, node_params=node_params)
        lat = np.array(r["latency_ms"])
        med = float(np.median(lat)) if lat.size else math.nan
        rows.append(
            {
                "what": f"node end to end, {hz} Hz for {duration:.0f} s, {size[0]}x{size[1]} rgb8",
                "median_ms": med,
                "p95_ms": float(np.percentile(lat, 95)) if lat.size else math.nan,
                "sent": r["sent"],
                "answered": r["answered"],
                "not_answered": r["sent"] - r["answered"],
                "node_cpu_pct": r["node_cpu_pct"],
                # accuracy:=auto: how many pairs the accurate path answered (the rest one pass)
                "accurate_pairs": int(r["diagnostics"].get("accurate_pairs", 0)),
            }
        )
        rows += breakdown_rows(r["diagnostics"], med)
    return rows


def soak(
    checkpoint: str,
    minutes: float,
    hz: float,
    out: str | None = None,
    progress: bool = True,
    node_params: list[str] | None = None,
) -> dict:
    """``circlat bench soak``: N minutes at R Hz; RSS series, answered/sent, latency p50/p95, the node's
    CPU, to JSON and a PNG (RSS and latency over time). ``node_params``: ``name:=value`` settings of the
    node under test."""
    r = drive_node(checkpoint, hz, minutes * 60, rss_every=5.0, progress=progress, node_params=node_params)
    lat = np.array(r["latency_ms"])
    rss = [kb for _, kb in r["rss"]]
    summary = {
        "minutes": minutes,
        "hz": hz,
        "sent": r["sent"],
        "answered": r["answered"],
        "answered_share": r["answered"] / max(1, r["sent"]),
        "latency_p50_ms": float(np.median(lat)) if lat.size else math.nan,
        "latency_p95_ms": float(np.percentile(lat, 95)) if lat.size else math.nan,
        "rss_start_kb": rss[0] if rss else 0,
        "rss_end_kb": rss[-1] if rss else 0,
        "rss_max_kb": max(rss) if rss else 0,
        "node_cpu_pct": r["node_cpu_pct"],
        "node_params": r["node_params"],
        "cpu": cpu_name(),
        "checkpoint": str(checkpoint),
    }
    if out:
        from pathlib import Path

        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..atomic import atomic_file

        Path(out).mkdir(parents=True, exist_ok=True)
        with atomic_file(Path(out) / "soak.json", "w") as fh:
            json.dump(
                {"summary": summary, "rss": r["rss"], "latency_ms": r["latency_ms"], "diagnostics": r["diagnostics"]},
                fh,
            )
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=False)
        a1.plot([t / 60 for t, _ in r["rss"]], [kb / 1024 for _, kb in r["rss"]])
        a1.set_ylabel("node RSS (MiB)")
        a1.set_xlabel("minutes")
        a2.plot(np.arange(lat.size) / hz / 60, lat, ",", alpha=0.5)
        a2.set_ylabel("end-to-end ms")
        a2.set_xlabel("minutes (answered pairs)")
        a2.set_yscale("log")
        fig.suptitle(f"soak: {minutes:g} min at {hz:g} Hz, {summary['answered']}/{summary['sent']} answered")
        fig.tight_layout()
        fig.savefig(Path(out) / "soak.png", dpi=90)
        plt.close(fig)
    return summary


def breakdown_rows(diag: dict, e2e_median_ms: float) -> list[dict]:
    """Where the end-to-end time goes: the node's own stage medians (from its /diagnostics), and the
    rest (DDS transport both ways, the executors, serialisation) as end to end minus the node's part.
    The stage medians are over the node's last 500 pairs, not the same pairs one by one."""
    from ..node.stats import STAGES

    def val(key):
        try:
            return float(diag[key])
        except (KeyError, ValueError):
            return math.nan

    rows = [
        {
            "what": f"  in node: {s}" + (" (per image)" if s in ("decode", "crop") else ""),
            "median_ms": val(f"{s}_p50_ms"),
            "p95_ms": math.nan,
        }
        for s in STAGES
    ]
    node_total = val("latency_p50_ms")
    rows.append(
        {"what": "  in node: receipt to publish (total)", "median_ms": node_total, "p95_ms": val("latency_p95_ms")}
    )
    rows.append(
        {
            "what": "  outside the node: DDS, executors, (de)serialisation",
            "median_ms": e2e_median_ms - node_total,
            "p95_ms": math.nan,
        }
    )
    return rows


def main_speed(
    checkpoint: str | None = None,
    repeats: int = 50,
    rates: tuple[int, ...] = (10, 30, 60),
    duration: float = 5.0,
    threads: int | None = None,
    no_node: bool = False,
    json_path: str | None = None,
    node_params: list[str] | None = None,
    runtime: str = "torch",
    size: str = "128x128",
) -> None:
    """``runtime`` (torch | onnx): what runs the encoder, offline and in the node (its ``runtime``
    parameter, unless ``node_params`` set it). ``size``: the node's frames, WxH (a camera's: 640x480)."""
    frame = parse_size(size)
    from ..resources import dds_profile_in_effect, default_model_path

    ck = checkpoint or default_model_path()
    if threads:
        torch.set_num_threads(threads)
    dds = dds_profile_in_effect()  # the node and this process's publisher both run under it
    print(
        f"CPU: {cpu_name()} ({os.cpu_count()} logical cores), torch {torch.__version__}, "
        f"threads {torch.get_num_threads()}, encoder runtime {runtime}\ncheckpoint: {ck}\n"
        f"DDS profile: {dds or 'none (Fast DDS defaults; see circlat dds-profile)'}\n"
    )
    rows = encoder_rows(ck, repeats, runtime) + inverse_rows(repeats) + depth_rows(repeats) + grabcut_rows(repeats)
    if not no_node:
        params = list(node_params or [])
        if not any(p.startswith("runtime:=") for p in params):
            params.append(f"runtime:={runtime}")
        rows += node_rows(ck, rates, duration, params, frame)
    print("| measurement | median ms | p95 ms | extra |")
    print("|---|---|---|---|")
    for r in rows:
        extra = ", ".join(
            f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}"
            for k, v in r.items()
            if k not in ("what", "median_ms", "p95_ms")
        )
        print(f"| {r['what']} | {r['median_ms']:.3f} | {r['p95_ms']:.3f} | {extra} |")
    if json_path:
        from ..atomic import atomic_file

        with atomic_file(json_path, "w") as f:
            json.dump(
                {
                    "cpu": cpu_name(),
                    "threads": torch.get_num_threads(),
                    "runtime": runtime,
                    "dds_profile": dds,
                    "rows": rows,
                },
                f,
                indent=2,
            )
