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

"""A latest-only inference worker (no ROS): one thread runs the model on the newest job.

Callbacks :meth:`LatestOnlyWorker.submit` complete pairs and return at once; a job that the model
has not started when a newer one arrives is dropped (counted by the caller), so the estimate never
lags behind the camera. Whatever one job raises goes to ``on_error``; the thread keeps serving.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any


class LatestOnlyWorker:
    def __init__(
        self, process: Callable[[Any], None], on_error: Callable[[BaseException], bool], name: str = "circlat-inference"
    ):
        """``process(job)`` runs on the worker thread; ``on_error(e)`` returns False to stop the
        thread (shutting down), True to go on."""
        self.process, self.on_error, self.name = process, on_error, name
        self.cond = threading.Condition()
        self.latest: Any = None
        self.running = False
        self.thread: threading.Thread | None = None

    def start(self) -> None:
        with self.cond:
            self.running = True
        self.thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self.thread.start()

    def submit(self, job) -> bool:
        """Hand over the newest job; True if it replaced one the model had not started (a drop)."""
        with self.cond:
            dropped = self.latest is not None
            self.latest = job
            self.cond.notify()
        return dropped

    def clear(self) -> None:
        with self.cond:
            self.latest = None

    def stop(self, timeout: float = 5.0) -> None:
        """Stop taking jobs; wait for the one in flight (not from the worker thread itself)."""
        with self.cond:
            self.running = False
            self.latest = None
            self.cond.notify_all()
        t = self.thread
        if t is not None and t.is_alive() and t is not threading.current_thread():
            t.join(timeout=timeout)
        self.thread = None

    def _run(self) -> None:
        while True:
            with self.cond:
                while self.running and self.latest is None:
                    self.cond.wait(0.5)
                if not self.running:
                    return
                job, self.latest = self.latest, None
            try:
                self.process(job)
            except Exception as e:  # the node keeps serving whatever one job does
                if not self.on_error(e):
                    return
