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

"""``accuracy:=auto``: the accurate path (``mask_rotations 4, verify_candidates 6``) whenever the
pairs leave time for it, one pass otherwise. No ROS and no torch here: the node, ``bag evaluate`` and
the tests share it.

:class:`AccuracyPolicy` keeps the median of the last few times a pair cost on each path (one slow
pair on a busy machine does not decide) and a running mean of the period between the pairs offered;
a pair gets the accurate path when its cost fits ``budget`` times the
period (a 10 Hz camera, a bag replay, a reference or library stream), one pass when it does not (a
30 Hz camera on 2 cores). A path whose cost is not known yet is tried; while one pass runs the
accurate path is tried again every ``retry_s`` seconds, so a machine that got faster (or a stream
that slowed) switches back.
"""

from __future__ import annotations

import statistics
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from .errors import CirclatError

ACCURACIES = ("auto", "fast", "accurate")
# the accurate path of the object-centred preset: the mask head over every quarter turn, eq. 7's six
# best peaks checked by registering the two views (registration.py)
COST_WINDOW = 5  # pairs per path whose median cost decides
ACCURATE_SETTINGS: dict[str, Any] = {"mask_rotations": 4, "verify_candidates": 6}


def runs_accurate_path(accuracy: str, preset: str | None, model: object) -> bool:
    """Whether ``accuracy`` (auto, fast, accurate) gives a model of ``preset`` an accurate path: the
    object-centred preset alone has one (auto is then one pass only); ``accurate`` on another is one
    line naming ``model``, as is an unknown ``accuracy``."""
    if accuracy not in ACCURACIES:
        raise CirclatError(f"accuracy={accuracy!r}; use one of {', '.join(ACCURACIES)}.")
    if accuracy == "accurate" and preset != "centred":
        raise CirclatError(
            f"accuracy=accurate: {model} is not an object-centred model, which alone has the accurate path; "
            "use accuracy auto or fast."
        )
    return accuracy != "fast" and preset == "centred"


class AccuracyPolicy:
    """Which path the next pair takes: ``mode`` auto, fast or accurate (the last two force one).

    ``clock`` () -> seconds (monotonic; a fake one in tests). :meth:`offered` is called for each pair
    as it is queued, :meth:`choose` when the worker takes it, :meth:`record` with what it cost."""

    def __init__(
        self,
        mode: str = "auto",
        budget: float = 0.8,
        retry_s: float = 5.0,
        smoothing: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ):
        if mode not in ACCURACIES:
            raise ValueError(f"accuracy={mode!r}; use one of {', '.join(ACCURACIES)}.")
        self.mode, self.budget, self.retry_s, self.smoothing, self.clock = mode, budget, retry_s, smoothing, clock
        self.costs: dict[str, deque[float]] = {"fast": deque(maxlen=COST_WINDOW), "accurate": deque(maxlen=COST_WINDOW)}
        self.period_s: float | None = None
        self.counts = {"fast": 0, "accurate": 0}
        self._last_offer: float | None = None
        self._last_accurate_try = -float("inf")

    def _mean(self, old: float | None, new: float) -> float:
        return new if old is None else old + self.smoothing * (new - old)

    def offered(self) -> None:
        """A pair was queued now: the period between pairs (a gap of over a minute restarts it)."""
        now = self.clock()
        if self._last_offer is not None:
            gap = now - self._last_offer
            self.period_s = gap if self.period_s is None or gap > 60.0 else self._mean(self.period_s, gap)
        self._last_offer = now

    def cost_s(self, path: str) -> float | None:
        """The median of the last :data:`COST_WINDOW` costs of ``path`` in seconds (None before any)."""
        c = self.costs[path]
        return statistics.median(c) if c else None

    def fits(self) -> bool:
        """Whether the accurate path's known cost fits the pairs' period (no period yet: it fits)."""
        cost = self.cost_s("accurate")
        return cost is None or self.period_s is None or cost <= self.budget * self.period_s

    def choose(self) -> str:
        """fast or accurate for the pair about to run."""
        if self.mode != "auto":
            return self.mode
        now = self.clock()
        if self.fits() or now - self._last_accurate_try >= self.retry_s:
            self._last_accurate_try = now
            return "accurate"
        return "fast"

    def record(self, path: str, seconds: float) -> None:
        """The pair that ran on ``path`` cost ``seconds``."""
        self.counts[path] += 1
        self.costs[path].append(seconds)

    def summary(self) -> dict:
        """What /diagnostics shows: the mode, pairs per path, each path's median ms and the period (NaN
        before it is known)."""
        ms = {k: (float("nan") if (v := self.cost_s(k)) is None else round(v * 1e3, 2)) for k in self.costs}
        return {
            "accuracy": self.mode,
            "accurate_pairs": self.counts["accurate"],
            "fast_pairs": self.counts["fast"],
            "accurate_ms": ms["accurate"],
            "fast_ms": ms["fast"],
            "pair_period_ms": float("nan") if self.period_s is None else round(self.period_s * 1e3, 2),
        }
