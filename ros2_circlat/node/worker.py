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

"""A latest-only inference worker (no ROS): one thread runs the model on the newest jobs.

Callbacks :meth:`LatestOnlyWorker.submit` complete pairs and return at once. At most ``capacity``
jobs wait; when one more arrives the oldest waiting job is dropped (counted by the caller), so with
capacity 1 the estimate never lags behind the camera, and with more a replayed bag is answered pair
by pair. Whatever one job raises goes to ``on_error``; the thread keeps serving.

``spin_s`` > 0: after each job the thread polls for the next one, yielding its core
(``os.sched_yield``: any runnable thread goes first, and the GIL is released), for up to that long
before it blocks. Why: on a virtual machine whose cores are shared, a thread that blocks between
camera frames finds its core cold when it comes back, and a pair then costs up to twice its compute
(docs/experiments.md "Speed"); the price is a core kept busy between frames.
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any


class LatestOnlyWorker:
    def __init__(
        self,
        process: Callable[[Any], None],
        on_error: Callable[[BaseException], bool],
        name: str = "circlat-inference",
        capacity: int = 1,
        spin_s: float = 0.0,
    ):
        """``process(job)`` runs on the worker thread; ``on_error(e)`` returns False to stop the
        thread (shutting down), True to go on; ``capacity``: how many jobs may wait; ``spin_s``: how
        long to poll for the next job before blocking (module docstring)."""
        self.process, self.on_error, self.name = process, on_error, name
        self.spin_s = max(0.0, float(spin_s))
        self.cond = threading.Condition()
        self.capacity = max(1, int(capacity))
        self.jobs: deque = deque()
        self.running = False
        self.thread: threading.Thread | None = None

    def start(self) -> None:
        with self.cond:
            self.running = True
        self.thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self.thread.start()

    @property
    def latest(self) -> Any:
        """The newest waiting job (None when none waits)."""
        with self.cond:
            return self.jobs[-1] if self.jobs else None

    def submit(self, job) -> bool:
        """Hand over a job; True if that pushed out the oldest waiting one (a drop)."""
        with self.cond:
            self.jobs.append(job)
            dropped = len(self.jobs) > self.capacity
            if dropped:
                self.jobs.popleft()
            self.cond.notify()
        return dropped

    def clear(self) -> None:
        with self.cond:
            self.jobs.clear()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop taking jobs; wait for the one in flight (not from the worker thread itself)."""
        with self.cond:
            self.running = False
            self.jobs.clear()
            self.cond.notify_all()
        t = self.thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout=timeout)
        self.thread = None

    def _spin(self) -> None:
        """Poll for a job for up to ``spin_s``, yielding the core each time (no lock taken: a deque's
        length is read atomically, the job itself is taken under the lock)."""
        end = time.monotonic() + self.spin_s
        while self.running and not self.jobs and time.monotonic() < end:
            os.sched_yield()

    def _run(self) -> None:
        while True:
            if self.spin_s > 0:
                self._spin()
            with self.cond:
                while self.running and not self.jobs:
                    self.cond.wait(0.5)
                if not self.running:
                    return
                job = self.jobs.popleft()
            try:
                self.process(job)
            except Exception as e:  # the node keeps serving whatever one job does
                if not self.on_error(e):
                    return
