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
import platform
import subprocess
import sys
import time

import numpy as np
import torch


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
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


def encoder_rows(checkpoint: str, repeats: int) -> list[dict]:
    from ..checkpoint import Estimator

    est = Estimator(checkpoint)
    s, c = est.cfg.image_size, est.cfg.channels
    rng = np.random.default_rng(0)
    rows = []
    for b in (1, 2):
        imgs = list(rng.integers(0, 255, (b, s, s, c), dtype=np.uint8))
        med, p95 = timeit(lambda: est.encode(imgs), repeats)
        rows.append({"what": f"encoder, batch {b} ({'1 image' if b == 1 else 'one pair'})", "median_ms": med,
                     "p95_ms": p95})
    imgs = list(rng.integers(0, 255, (2, s, s, c), dtype=np.uint8))
    med, p95 = timeit(lambda: est.estimate(imgs[:1], imgs[1:]), repeats)
    rows.append({"what": f"pair estimate (2 encodes + eq. 7), {s} px inputs", "median_ms": med, "p95_ms": p95})
    frames = list(rng.integers(0, 255, (2, 128, 128, c), dtype=np.uint8))
    med, p95 = timeit(lambda: est.estimate(frames[:1], frames[1:]), repeats)
    rows.append({"what": "pair estimate from 128 px frames (resize to the input included)", "median_ms": med,
                 "p95_ms": p95})
    big = list(rng.integers(0, 255, (128, s, s, c), dtype=np.uint8))
    med, _ = timeit(lambda: est.estimate(big[:64], big[64:]), max(3, repeats // 10))
    rows.append({"what": "batched throughput, 64 pairs", "median_ms": med, "p95_ms": float("nan"),
                 "pairs_per_s": 64 / (med / 1e3)})
    return rows


def inverse_rows(repeats: int) -> list[dict]:
    from ..inverse import inverse_estimate

    rows = []
    for R in (72, 120):
        for b in (1, 1024):
            z1, z2 = torch.randn(b, R), torch.randn(b, R)
            med, p95 = timeit(lambda: inverse_estimate(z1, z2), repeats)
            rows.append({"what": f"inverse network (FFT, sub-bin, confidence), R={R}, batch {b}",
                         "median_ms": med, "p95_ms": p95, "us_per_pair": med * 1e3 / b})
    return rows


def node_rows(checkpoint: str, rates=(10, 30, 60), duration: float = 5.0) -> list[dict]:
    import threading

    import rclpy
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from ..imgcodec import image_fields

    s = 128  # what a camera crop would send; the node resizes to the model input
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (s, s, 3), dtype=np.uint8)
    f = image_fields(img, "rgb8")
    rows = []
    for hz in rates:
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        # the node runs as its own process, as deployed; this process only publishes and listens
        proc = subprocess.Popen([sys.executable, "-m", "ros2_circlat.cli", "node", "--ros-args", "-r", "__ns:=/circlat",
                                 "-p", f"model_path:={checkpoint}", "-p", "reliable:=true", "-p", "qos_depth:=10"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            peer = rclpy.create_node("bench_peer", context=ctx)
            sent, got = {}, {}
            peer.create_subscription(QuaternionStamped, "/circlat/rotation",
                                     lambda m: got.setdefault(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                                              time.perf_counter()),
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
            pr = peer.create_publisher(Image, "/circlat/reference/image_raw", qos)
            pc = peer.create_publisher(Image, "/circlat/current/image_raw", qos)
            ex = MultiThreadedExecutor(num_threads=2, context=ctx)
            ex.add_node(peer)
            th = threading.Thread(target=ex.spin, daemon=True)
            th.start()
            t_end = time.monotonic() + 30
            while time.monotonic() < t_end and (pr.get_subscription_count() == 0 or pc.get_subscription_count() == 0):
                time.sleep(0.05)
            time.sleep(0.5)
            n = int(duration * hz)
            t0 = time.perf_counter()
            for i in range(n):
                st = 10**9 + i * 10**6
                for pub in (pr, pc):
                    m = Image(**{k: v for k, v in f.items()})
                    m.header.stamp.sec, m.header.stamp.nanosec = st // 10**9, st % 10**9
                    pub.publish(m)
                sent[st] = time.perf_counter()
                delay = t0 + (i + 1) / hz - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            time.sleep(1.0)
            lat = np.array([(got[k] - sent[k]) * 1e3 for k in got if k in sent])
            rows.append({"what": f"node end to end, {hz} Hz for {duration:.0f} s",
                         "median_ms": float(np.median(lat)) if lat.size else math.nan,
                         "p95_ms": float(np.percentile(lat, 95)) if lat.size else math.nan,
                         "sent": n, "answered": len(lat), "not_answered": n - len(lat)})
            ex.shutdown(timeout_sec=2)
            peer.destroy_node()
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
            rclpy.shutdown(context=ctx)
    return rows


def main_speed(a) -> None:
    from ..resources import default_model_path

    ck = a.checkpoint or default_model_path()
    if a.threads:
        torch.set_num_threads(a.threads)
    print(f"CPU: {cpu_name()} ({__import__('os').cpu_count()} logical cores), torch {torch.__version__}, "
          f"threads {torch.get_num_threads()}\ncheckpoint: {ck}\n")
    rows = encoder_rows(ck, a.repeats) + inverse_rows(a.repeats)
    if not a.no_node:
        rows += node_rows(ck, tuple(int(r) for r in a.rates.split(",")), a.duration)
    print("| measurement | median ms | p95 ms | extra |")
    print("|---|---|---|---|")
    for r in rows:
        extra = ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()
                          if k not in ("what", "median_ms", "p95_ms"))
        print(f"| {r['what']} | {r['median_ms']:.3f} | {r['p95_ms']:.3f} | {extra} |")
    if a.json:
        from ..atomic import atomic_file
        with atomic_file(a.json, "w") as f:
            json.dump({"cpu": cpu_name(), "threads": torch.get_num_threads(), "rows": rows}, f, indent=2)
