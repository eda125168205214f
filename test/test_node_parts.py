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

"""The node's ROS-free parts: the latest-only worker and the statistics behind /diagnostics."""

import threading
import time

from ros2_circlat.node.stats import NodeStats
from ros2_circlat.node.worker import LatestOnlyWorker


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Pairer:  # what NodeStats.snapshot reads of a StampPairer
    unpaired_dropped, late_dropped, resets, bytes = 2, 1, 0, 3 * 2**20


def test_worker_runs_the_newest_job_and_reports_drops():
    started, release, done = threading.Event(), threading.Event(), []

    def process(job):
        started.set()
        release.wait(5)
        done.append(job)

    w = LatestOnlyWorker(process, on_error=lambda e: True)
    w.start()
    try:
        assert w.submit("a") is False
        assert started.wait(5)  # "a" is in flight; the next three arrive meanwhile
        assert [w.submit(j) for j in ("b", "c", "d")] == [False, True, True]  # b, then c replaced unstarted
        release.set()
        deadline = time.monotonic() + 5
        while len(done) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert done == ["a", "d"]
    finally:
        w.stop()
    assert w.thread is None


def test_worker_survives_a_failing_job_and_stops_when_told():
    errors, done = [], []

    def process(job):
        if job == "bad":
            raise ValueError("boom")
        done.append(job)

    w = LatestOnlyWorker(process, on_error=lambda e: errors.append(str(e)) or True)
    w.start()
    try:
        for job in ("bad", "good"):
            w.submit(job)
            deadline = time.monotonic() + 5
            while w.latest is not None and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(0.05)
        assert errors == ["boom"] and done == ["good"]
    finally:
        w.stop()


def test_stats_snapshot_rates_latencies_and_pairer():
    clock = Clock()
    s = NodeStats(clock)
    for k in range(10):  # 10 reference images in the last 5 s of a node up for 10 s: 2 Hz
        clock.t = 105.0 + 0.5 * k
        s.arrived("reference", clock.t)
    clock.t = 110.0
    for ms in (10.0, 20.0, 30.0):
        s.processed(ms, {"encode": ms / 2, "inverse": None})
    c = s.snapshot(Pairer())
    assert c["reference_rate_hz"] == 2.0 and c["current_rate_hz"] == 0.0
    assert c["pairs_processed"] == 3 and c["latency_p50_ms"] == 20.0 and c["latency_p95_ms"] == 29.0
    assert c["encode_p50_ms"] == 10.0 and c["inverse_p50_ms"] != c["inverse_p50_ms"]  # NaN: never measured
    assert (c["unpaired_dropped"], c["late_dropped"], c["queued_mb"]) == (2, 1, 3.0)


def test_stats_rate_holds_every_arrival_of_the_window():
    """600 images in the last 5 s: 120 Hz (a buffer of the last 200 arrivals over the 5 s window once
    capped the rate at 40 Hz), and the rate follows the window as the stream stops."""
    clock = Clock()
    s = NodeStats(clock)
    clock.t = 110.0
    for k in range(600):
        s.arrived("reference", 105.0 + k / 120)
    assert s.snapshot(Pairer())["reference_rate_hz"] == 120.0
    clock.t = 112.5  # the first half of the arrivals has left the window
    assert s.snapshot(Pairer())["reference_rate_hz"] == 60.0


def test_stats_status_names_the_cause_of_the_last_window():
    clock = Clock()
    s = NodeStats(clock)
    both = ("reference", "current")
    assert s.status(s.snapshot(Pairer()), both, 0.0) == ("OK", "ok")
    s.count("decode_errors", "current: bad encoding 'yuv9'", "errors_encoding")
    level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert level == "WARN" and msg == "malformed images: 1 in the last 5 s (last: current: bad encoding 'yuv9')"
    s.count("estimator_errors", "RuntimeError: x")  # the most serious problem is named first
    assert s.status(s.snapshot(Pairer()), both, 0.0)[0] == "ERROR"
    for _ in range(6):  # the diagnostics timer ticks each second; a window later with nothing new: OK
        clock.t += 1.0
        level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert (level, msg) == ("OK", "ok")
    s.arrived("reference", clock.t)
    s.arrived("current", clock.t)  # both arrive, nothing pairs for more than a window since start
    level, msg = s.status(s.snapshot(Pairer()), both, 0.02)
    assert level == "WARN" and msg.startswith("images arrive but none pair in 5 s") and "slop (0.02 s)" in msg
    for _ in range(7):  # then both inputs stop: what the node published is old
        clock.t += 1.0
        level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert (level, msg) == ("STALE", "no input: no image for 7 s on reference, current (it was arriving before)")
    s.arrived("reference", clock.t)  # one comes back: the other is named
    level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert (level, msg) == ("WARN", "current input stale: no image for 7 s (it was arriving before)")


def test_stats_status_names_a_camera_that_never_arrived_and_a_flood_of_drops():
    clock = Clock()
    s = NodeStats(clock)
    both = ("reference", "current")
    for _ in range(7):  # the reference flows, the current topic never delivers (a wrong name or remap)
        clock.t += 1.0
        s.arrived("reference", clock.t)
        level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert level == "WARN" and msg.startswith("current input silent: no image since start while reference")
    assert s.status(s.snapshot(Pairer()), ("current",), 0.0) == ("OK", "ok")  # library mode needs no reference
    flood = NodeStats(clock)
    for _ in range(7):  # both flow and pair, but 12 of every 15 complete pairs are dropped
        clock.t += 1.0
        for side in both:
            flood.arrived(side, clock.t)
        flood.t_last_pair = clock.t
        for _ in range(12):
            flood.count("pairs_dropped")
        for _ in range(3):
            flood.processed(5.0, {})
        level, msg = flood.status(flood.snapshot(Pairer()), both, 0.0)
    assert level == "WARN" and msg.startswith("60 of 75 pairs dropped in the last 5 s"), msg


def test_worker_with_capacity_keeps_the_newest_jobs_in_order():
    """max_pending > 1 (bag replay): up to capacity jobs wait and run in arrival order; one more
    pushes out the oldest waiting job."""
    started, release, done = threading.Event(), threading.Event(), []

    def process(job):
        started.set()
        release.wait(5)
        done.append(job)

    w = LatestOnlyWorker(process, on_error=lambda e: True, capacity=3)
    w.start()
    try:
        w.submit("a")
        assert started.wait(5)
        assert [w.submit(j) for j in ("b", "c", "d", "e")] == [False, False, False, True]  # "b" pushed out
        assert w.latest == "e"
        release.set()
        deadline = time.monotonic() + 5
        while len(done) < 4 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert done == ["a", "c", "d", "e"]
    finally:
        w.stop()


def test_worker_spinning_between_jobs_still_serves_and_stops(monkeypatch):
    """spin_wait_ms: after a job the thread polls for the next (yielding its core) instead of blocking;
    jobs arriving then are served, and stop() ends the spin at once, not after spin_s (here 60 s)."""
    import os

    yields = []
    real_yield = os.sched_yield
    monkeypatch.setattr(os, "sched_yield", lambda: yields.append(1) or real_yield())
    done = []
    w = LatestOnlyWorker(done.append, on_error=lambda e: True, spin_s=60.0)
    w.start()
    try:
        for job in ("a", "b", "c"):
            w.submit(job)
            deadline = time.monotonic() + 5
            while job not in done and time.monotonic() < deadline:
                time.sleep(0.01)
        assert done == ["a", "b", "c"]
        n = len(yields)
        time.sleep(0.05)
        assert len(yields) > n  # polling, not blocked on the condition
    finally:
        w.stop(timeout=5.0)
    assert w.thread is None and len(done) == 3
    n = len(yields)
    time.sleep(0.05)
    assert len(yields) == n  # the thread is gone: no more polling


def test_stats_status_says_how_many_pairs_were_withheld_and_why():
    """Pairs under confidence_threshold: the status stays OK and names how many of the window's pairs
    went without an angle, and why; a window later with none withheld it is plain ok again."""
    clock = Clock()
    s = NodeStats(clock)
    both = ("reference", "current")
    s.status(s.snapshot(Pairer()), both, 0.0)
    for k in range(4):
        s.arrived("reference", clock.t)
        s.arrived("current", clock.t)
        s.t_last_pair = clock.t
        if k % 2:
            s.count("low_confidence")
            s.processed()
        else:
            s.processed(5.0)
    level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert level == "OK" and msg.startswith("2 of 4 pairs in the last 5 s withheld: confidence under"), msg
    for _ in range(6):
        clock.t += 1.0
        s.arrived("reference", clock.t)
        s.arrived("current", clock.t)
        s.t_last_pair = clock.t
        level, msg = s.status(s.snapshot(Pairer()), both, 0.0)
    assert (level, msg) == ("OK", "ok")
