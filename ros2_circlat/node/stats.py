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

"""The node's counters, rates, latencies and status (no ROS): what ``/diagnostics`` says.

:class:`NodeStats` is filled by the node's callbacks and worker (thread-safe) and read by its
diagnostics timer: :meth:`NodeStats.snapshot` gives the published key/values, :meth:`NodeStats.status`
the level and a message naming the real cause from what changed in the last ``RATE_WINDOW`` seconds.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import numpy as np

RATE_WINDOW = 5.0  # seconds over which rates and recent problems are judged
# where a pair's time goes inside the node: decode (per image, in its callback), pairing (the first
# image's wait for its partner), queue (complete pair -> worker), preprocess (crop, resize),
# encode (the encoder), inverse (eq. 7 and confidence), publish (all outputs)
STAGES = ("decode", "crop", "pairing", "queue", "preprocess", "encode", "inverse", "publish")
PROBLEMS = {  # counter -> (level, what it means), most serious first
    "estimator_errors": ("ERROR", "estimation failing"),
    "non_finite": ("WARN", "non-finite latents or scores (not published)"),
    "callback_errors": ("WARN", "messages that could not be handled"),
    "decode_errors": ("WARN", "malformed images"),
    "crop_errors": ("WARN", "crop failures"),
    "blank_views": ("WARN", "blank views (nothing to estimate: see min_level_range)"),
}
COUNTERS = (
    "pairs_processed",
    "pairs_dropped",
    "decode_errors",
    "low_confidence",
    "peer_replaced",  # peer_check: estimates outvoted (the shape peer's angle published, over 5 degrees off)
    "peer_half_turns",  # peer_check: estimates turned by half a turn because two of the three saw it so
    "second_opinions",  # second_opinion: pairs the model was unsure of, answered by the surer second model
    "unobservable",  # pairs with a view that shows no turn (the model's observable_min check): confidence 0
    "errors_encoding",
    "errors_size",
    "errors_truncated",
    "errors_depth",
    "errors_grabcut",  # crop grabcut: views in which GrabCut found no object
    "estimator_errors",
    "non_finite",
    "callback_errors",
    "crop_missing",
    "crop_errors",
    "blank_views",  # views whose levels span less than min_level_range: never estimated
    "crop_switches",  # crop auto: how often the crop in effect changed (crop_in_effect says which it is)
    "crop_switch_dropped",  # crop auto: pairs whose two views were cut two ways at a switch (never estimated)
)
SIDES = ("reference", "current")


class NodeStats:
    """Counters (with the last message of each problem), arrival times per side, end-to-end latency
    and the per-stage breakdown (the last 500 of each)."""

    def __init__(self, clock=time.monotonic, window: float = RATE_WINDOW):
        self.clock = clock
        self.window = window  # seconds over which rates and recent problems are judged
        self.lock = threading.Lock()
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.last_problem: dict[str, str] = {}  # counter -> the last message of that kind
        self.t_start = clock()
        self.t_last_pair: float | None = None  # when a job was last completed (paired)
        self.t_last_image: dict[str, float] = {}  # side -> when its last image arrived (stale input)
        self.frame_id = ""  # the last image's frame: the camera /diagnostics names as its hardware_id
        self.arrivals: dict[str, deque] = {s: deque() for s in SIDES}  # arrival times, the last window
        self.latency_ms: deque = deque(maxlen=500)
        self.stage_ms: dict[str, deque] = {s: deque(maxlen=500) for s in STAGES}
        self.history: deque = deque()  # (time, snapshot) at each status() call, the last window
        self.identity: dict[str, Any] = {}  # library mode: the last recognised object, its score and margin
        self.crop_in_effect = ""  # the crop the pairs get now (crop auto: what arrives; else the parameter)

    def count(self, counter: str, problem: str | None = None, *also: str) -> None:
        """One more of ``counter`` (and of each of ``also``); ``problem`` is remembered for the status."""
        with self.lock:
            for c in (counter, *also):
                self.counters[c] = self.counters.get(c, 0) + 1
            if problem is not None:
                self.last_problem[counter] = problem

    def note_identity(self, name: str, score: float, margin: float) -> None:
        """Library mode: the object the last view matched, its score and its margin over the next object."""
        with self.lock:
            self.identity = {"object": name, "identity_score": round(score, 4), "identity_margin": round(margin, 4)}

    def arrived(self, side: str, t: float) -> None:
        with self.lock:
            self.arrivals[side].append(t)
            self.t_last_image[side] = t

    def stage(self, name: str, ms: float | None) -> None:
        if ms is not None:
            self.stage_ms[name].append(ms)

    def processed(self, latency_ms: float | None = None, stages: dict[str, float | None] | None = None) -> None:
        """A pair answered (or, without ``latency_ms``, judged and not published: low confidence)."""
        with self.lock:
            self.counters["pairs_processed"] += 1
            if latency_ms is not None:
                self.latency_ms.append(latency_ms)
            for name, ms in (stages or {}).items():
                self.stage(name, ms)

    def snapshot(self, pairer) -> dict[str, Any]:
        """Every counter, the pairer's drops and queue, input rates over RATE_WINDOW, p50 per stage and
        the end-to-end latency p50/p95 (NaN before the first pair)."""
        now = self.clock()
        with self.lock:
            c: dict[str, Any] = dict(self.counters)
            c["unpaired_dropped"] = pairer.unpaired_dropped
            c["late_dropped"] = pairer.late_dropped
            c["stamp_resets"] = pairer.resets
            c["queued_mb"] = round(pairer.bytes / 2**20, 3)
            c.update(self.identity)
            c["crop_in_effect"] = self.crop_in_effect
            lat = np.array(self.latency_ms) if self.latency_ms else None
            for side, q in self.arrivals.items():
                while q and now - q[0] > self.window:
                    q.popleft()
                span = min(self.window, now - self.t_start)
                c[f"{side}_rate_hz"] = round(len(q) / span, 3) if q and span > 0 else 0.0
            stages = {s: np.array(q) for s, q in self.stage_ms.items()}
        for s, a in stages.items():
            c[f"{s}_p50_ms"] = round(float(np.median(a)), 3) if a.size else float("nan")
        c["latency_p50_ms"] = round(float(np.percentile(lat, 50)), 3) if lat is not None else float("nan")
        c["latency_p95_ms"] = round(float(np.percentile(lat, 95)), 3) if lat is not None else float("nan")
        return c

    def status(self, c: dict, needs: tuple[str, ...], slop: float) -> tuple[str, str]:
        """(level, message) from what changed in the last ``window`` seconds: the real cause, named.
        ``needs``: the sides that must arrive (both in pair mode); ``slop``: for the pairing hint."""
        now = self.clock()
        if not self.history:  # what came before the first status counts too (a node just started)
            self.history.append((self.t_start, dict.fromkeys(c, 0)))
        self.history.append((now, c))
        while len(self.history) > 1 and now - self.history[0][0] > self.window:
            self.history.popleft()
        old = self.history[0][1]
        for key, (level, what) in PROBLEMS.items():
            new = c[key] - old[key] if len(self.history) > 1 else c[key]
            if new > 0:
                last = self.last_problem.get(key, "")
                return level, f"{what}: {new} in the last {self.window:g} s (last: {last})"[:400]
        stale = {}
        for side in needs:  # an input that was flowing and stopped: the camera or its driver went away
            t_last = self.t_last_image.get(side)
            if t_last is not None and now - t_last > self.window:
                stale[side] = now - t_last
        if stale and len(stale) == len(needs):  # nothing arrives any more: what is published is old
            return (
                "STALE",
                f"no input: no image for {min(stale.values()):.0f} s on {', '.join(needs)} (it was arriving before)",
            )
        if stale:
            side, gone = next(iter(stale.items()))
            return "WARN", f"{side} input stale: no image for {gone:.0f} s (it was arriving before)"
        up = now - self.t_start > self.window
        silent = [side for side in needs if side not in self.t_last_image]
        if up and silent and len(silent) < len(needs):  # one camera arrives, the other never did
            others = ", ".join(n for n in needs if n not in silent)
            return "WARN", (
                f"{silent[0]} input silent: no image since start while {others} arrives "
                "(check the topic name and remaps)"
            )
        if len(self.history) > 1:  # a flood: most complete pairs dropped because the model cannot keep up
            dropped = c["pairs_dropped"] - old["pairs_dropped"]
            done = c["pairs_processed"] - old["pairs_processed"]
            if dropped >= 10 and dropped > done:
                return "WARN", (
                    f"{dropped} of {dropped + done} pairs dropped in the last {self.window:g} s: the model cannot keep "
                    "up with the input rate (lower it, crop earlier, or max_pending for a replay)"
                )
        arriving = all(c[f"{side}_rate_hz"] > 0 for side in needs)
        quiet = self.t_last_pair is None or now - self.t_last_pair > self.window
        if arriving and quiet and up:
            return "WARN", (
                f"images arrive but none pair in {self.window:g} s: check the stamps of both topics and slop ({slop} s)"
            )
        withheld = c["low_confidence"] - (old["low_confidence"] if len(self.history) > 1 else 0)
        if withheld > 0:  # by design, not a fault: the planner still gets each pair's confidence
            done = c["pairs_processed"] - (old["pairs_processed"] if len(self.history) > 1 else 0)
            return "OK", (
                f"{withheld} of {max(done, withheld)} pairs in the last {self.window:g} s withheld: confidence under "
                "confidence_threshold (their confidence is published, no angle)"
            )
        return "OK", "ok"
