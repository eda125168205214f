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

"""Pair reference and current images by header stamp (a small message_filters stand-in).

Exact matching (``slop`` 0) or approximate: the nearest opposite message within ``slop``
seconds. Queues are bounded in messages and in bytes; what cannot be paired is dropped and
counted, and a message older than the last emitted pair is dropped as late.

Time going backwards is not a late message: a bag replayed with ``--loop``, a restarted camera
driver or a reset simulation clock start again from an earlier stamp. A stamp more than
``jump_tolerance`` seconds before the last pair, or a run of late messages longer than both
queues, or two late messages that pair with each other (a replay sends both sides again; a
straggler's partner is gone), resets the pairer (as message_filters does on a ROS time jump), so
one pair stamped far in the future cannot silence it. Zero stamps (an unstamped driver) pair in
arrival order.
No ROS imports: the node feeds it stamps.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable


class StampPairer:
    SIDES = ("reference", "current")

    def __init__(
        self,
        slop_s: float = 0.0,
        queue_size: int = 10,
        jump_tolerance_s: float = 1.0,
        max_bytes: int | None = None,
        size_of: Callable[[object], int] | None = None,
    ):
        self.slop_ns = int(round(slop_s * 1e9))
        self.queue_size = max(1, int(queue_size))
        self.jump_ns = int(round(jump_tolerance_s * 1e9))
        self.max_bytes = max_bytes
        self.size_of = size_of or (lambda item: 0)
        self.queues: dict[str, OrderedDict] = {s: OrderedDict() for s in self.SIDES}  # stamp_ns -> (item, nbytes)
        self.bytes = 0
        self.last_emitted_ns = -1
        self.late_run = 0  # late messages in a row
        # the last late messages per side: stamp -> item
        self.late: dict[str, OrderedDict] = {s: OrderedDict() for s in self.SIDES}
        self.unpaired_dropped = 0
        self.late_dropped = 0
        self.resets = 0

    def set_slop(self, slop_s: float) -> None:
        self.slop_ns = int(round(slop_s * 1e9))

    def reset(self) -> None:
        """Forget every queued message and the last pair's stamp (counted as unpaired and a reset)."""
        for q in self.queues.values():
            self.unpaired_dropped += len(q)
            q.clear()
        self.bytes = 0
        self.last_emitted_ns = -1
        self.late_run = 0
        for q in self.late.values():
            q.clear()
        self.resets += 1

    def take(self, side: str) -> list:
        """Remove and return every queued message of ``side``, oldest first (not counted as dropped)."""
        q = self.queues[side]
        items = [item for item, _ in q.values()]
        self.bytes -= sum(n for _, n in q.values())
        q.clear()
        return items

    def _drop(self, side: str, stamp: int) -> None:
        _, nbytes = self.queues[side].pop(stamp)
        self.bytes -= nbytes
        self.unpaired_dropped += 1

    def add(self, side: str, stamp_ns: int, item) -> tuple | None:
        """Offer one message; returns (stamp_ns, reference_item, current_item) when it completes a pair."""
        if stamp_ns != 0 and stamp_ns <= self.last_emitted_ns:
            backwards = self.last_emitted_ns - stamp_ns > self.jump_ns
            other_late = self.late[self.SIDES[1 - self.SIDES.index(side)]]
            partner = stamp_ns if stamp_ns in other_late else None
            if partner is None and self.slop_ns > 0 and other_late:
                best = min(other_late, key=lambda t: abs(t - stamp_ns))
                partner = best if abs(best - stamp_ns) <= self.slop_ns else None
            if partner is not None:  # two late messages that pair: a replay, not a straggler
                other_item = other_late.pop(partner)
                self.late_dropped -= 1  # the partner was counted late; it is answered after all
                self.reset()
                newest = max(stamp_ns, partner)
                self.last_emitted_ns = newest
                ref, cur = (item, other_item) if side == "reference" else (other_item, item)
                return (stamp_ns if side == "current" else partner), ref, cur
            if not backwards and self.late_run + 1 < 2 * self.queue_size + 2:
                self.late_dropped += 1
                self.late_run += 1
                mine = self.late[side]
                mine[stamp_ns] = item
                while len(mine) > self.queue_size:
                    mine.popitem(last=False)
                return None
            self.reset()  # time went backwards: start pairing afresh from this message
        self.late_run = 0
        other = self.queues[self.SIDES[1 - self.SIDES.index(side)]]
        match = None
        if stamp_ns in other:
            match = stamp_ns
        elif self.slop_ns > 0 and other:
            best = min(other, key=lambda t: abs(t - stamp_ns))
            if abs(best - stamp_ns) <= self.slop_ns:
                match = best
        if match is None:
            q = self.queues[side]
            if stamp_ns in q:
                self._drop(side, stamp_ns)  # a newer message with the same stamp replaces the queued one
            nbytes = int(self.size_of(item))
            if self.max_bytes is not None and nbytes > self.max_bytes:
                self.unpaired_dropped += 1  # one message larger than the whole bound never queues
                return None
            q[stamp_ns] = (item, nbytes)
            self.bytes += nbytes
            while len(q) > self.queue_size:
                self._drop(side, next(iter(q)))
            while self.max_bytes is not None and self.bytes > self.max_bytes:
                # over the byte bound: drop the oldest other queued message, else this one
                others = [(t, s) for s, d in self.queues.items() for t in d if (s, t) != (side, stamp_ns)]
                t_old, s_old = min(others)
                self._drop(s_old, t_old)
            return None
        other_item, nbytes = other.pop(match)
        self.bytes -= nbytes
        # everything older than this pair on either side can no longer pair: drop and count it
        newest = max(stamp_ns, match)
        for s, q in self.queues.items():
            for t in [t for t in q if t <= newest]:
                self._drop(s, t)
        if newest != 0:
            self.last_emitted_ns = newest
        ref, cur = (item, other_item) if side == "reference" else (other_item, item)
        return (stamp_ns if side == "current" else match), ref, cur
