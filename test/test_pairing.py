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

"""Stamp pairing (``pairing.StampPairer``): exact and approximate stamps, late and future messages,
backward jumps and loops, zero stamps, bounds in messages and bytes."""

from ros2_circlat.node.pairing import StampPairer


def test_pairer_exact_approximate_late_and_bounded():
    p = StampPairer(slop_s=0.0, queue_size=3)
    assert p.add("reference", 10, "r10") is None
    assert p.add("current", 10, "c10") == (10, "r10", "c10")
    assert p.add("current", 5, "late") is None and p.late_dropped == 1
    for t in (20, 21, 22, 23):
        p.add("reference", t, t)
    assert p.unpaired_dropped == 1  # the queue holds 3
    assert p.add("current", 24, "c") is None  # exact: no match for 24
    p.set_slop(0.002)
    pair = p.add("current", 3_000_022, "c")  # 3 ms from the nearest reference: outside the 2 ms slop
    assert pair is None
    p2 = StampPairer(slop_s=0.005)
    p2.add("reference", 1_000_000_000, "r")
    assert p2.add("current", 1_004_000_000, "c") == (1_004_000_000, "r", "c")  # 4 ms apart
    p2.add("reference", 2_000_000_000, "r2")
    assert p2.add("current", 2_006_000_000, "c2") is None  # 6 ms > 5 ms slop


def test_pairer_recovers_from_a_backward_jump_and_a_future_stamp():
    s = 10**9
    p = StampPairer(slop_s=0.0, queue_size=3, jump_tolerance_s=1.0)
    p.add("reference", 100 * s, "r")
    assert p.add("current", 100 * s, "c") == (100 * s, "r", "c")
    # a bag replayed from its start (50 s earlier): the first pair of the new loop is answered
    assert p.add("reference", 50 * s, "r2") is None and p.resets == 1 and p.late_dropped == 0
    assert p.add("current", 50 * s, "c2") == (50 * s, "r2", "c2")
    # one pair stamped at the end of time, then ordinary stamps: the very next pair is answered
    future = (2**31 - 1) * s
    p.add("reference", future, "rf")
    assert p.add("current", future, "cf") is not None
    p.add("reference", 51 * s, "r3")
    assert p.add("current", 51 * s, "c3") == (51 * s, "r3", "c3") and p.resets == 2
    # a small step back (within the tolerance) is an ordinary late message
    assert p.add("current", 51 * s - 1000, "late") is None and p.late_dropped == 1 and p.resets == 2


def test_pairer_short_loop_resets_when_two_late_messages_pair():
    # a loop shorter than the jump tolerance: stamps repeat 0.2 s back. A straggler's partner is
    # gone; two late messages that pair with each other are a replay: the pairer starts again
    s = 10**9
    p = StampPairer(queue_size=2, jump_tolerance_s=1.0)
    for t in (1, 2, 3):
        p.add("reference", t * s // 10, t)
        p.add("current", t * s // 10, t)
    loop2 = [p.add(side, t * s // 10, t) for t in (1, 2, 3) for side in ("reference", "current")]
    assert loop2 == [None, (s // 10, 1, 1), None, (2 * s // 10, 2, 2), None, (3 * s // 10, 3, 3)]
    assert p.resets == 1 and p.late_dropped == 0
    assert p.add("current", 2 * s // 10, "straggler") is None and p.late_dropped == 1 and p.resets == 1


def test_pairer_resets_after_a_run_of_late_messages_that_never_pair():
    s = 10**9
    p = StampPairer(queue_size=2, jump_tolerance_s=1.0)
    p.add("reference", 9 * s // 10, "r")
    p.add("current", 9 * s // 10, "c")
    got = [p.add("reference", k * s // 100, k) for k in range(1, 8)]  # one camera replays, the other is silent
    assert got == [None] * 7 and p.late_dropped == 5 and p.resets == 1  # the 6th late message resets


def test_pairer_zero_stamps_pair_in_arrival_order():
    p = StampPairer()
    for k in range(3):
        p.add("reference", 0, f"r{k}")
        assert p.add("current", 0, f"c{k}") == (0, f"r{k}", f"c{k}")
    assert p.late_dropped == 0


def test_pairer_bounded_in_bytes():
    p = StampPairer(queue_size=100, max_bytes=250, size_of=lambda item: item)
    for t in range(1, 6):
        p.add("reference", t, 100)  # 100 bytes each: at most two fit
    assert len(p.queues["reference"]) == 2 and p.bytes == 200 and p.unpaired_dropped == 3
    assert list(p.queues["reference"]) == [4, 5]  # the oldest went first
    p.add("current", 99, 400)  # one message larger than the bound is dropped, nothing else
    assert p.bytes == 200 and p.unpaired_dropped == 4
    assert p.add("current", 5, 50) == (5, 100, 50) and p.bytes == 0
