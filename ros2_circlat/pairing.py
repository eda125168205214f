"""Pair reference and current images by header stamp (a small message_filters stand-in).

Exact matching (``slop`` 0) or approximate: the nearest opposite message within ``slop``
seconds. Queues are bounded; what cannot be paired is dropped and counted, and messages older
than the last emitted pair are dropped as late. No ROS imports: the node feeds it stamps.
"""
from __future__ import annotations

from collections import OrderedDict


class StampPairer:
    SIDES = ("reference", "current")

    def __init__(self, slop_s: float = 0.0, queue_size: int = 10):
        self.slop_ns = int(round(slop_s * 1e9))
        self.queue_size = max(1, int(queue_size))
        self.queues = {s: OrderedDict() for s in self.SIDES}  # stamp_ns -> item
        self.last_emitted_ns = -1
        self.unpaired_dropped = 0
        self.late_dropped = 0

    def set_slop(self, slop_s: float) -> None:
        self.slop_ns = int(round(slop_s * 1e9))

    def add(self, side: str, stamp_ns: int, item):
        """Offer one message; returns (stamp_ns, reference_item, current_item) when it completes a pair."""
        if stamp_ns <= self.last_emitted_ns:
            self.late_dropped += 1
            return None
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
            q[stamp_ns] = item
            while len(q) > self.queue_size:
                q.popitem(last=False)
                self.unpaired_dropped += 1
            return None
        other_item = other.pop(match)
        # everything older than this pair on either side can no longer pair: drop and count it
        newest = max(stamp_ns, match)
        for q in self.queues.values():
            for t in [t for t in q if t <= newest]:
                del q[t]
                self.unpaired_dropped += 1
        self.last_emitted_ns = newest
        ref, cur = (item, other_item) if side == "reference" else (other_item, item)
        return (stamp_ns if side == "current" else match), ref, cur
