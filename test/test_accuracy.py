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

"""accuracy:=auto (:class:`ros2_circlat.pipeline.AccuracyPolicy`) on streams of known rates and costs, with a
fake clock: no timing in the tests."""

import pytest

from ros2_circlat.pipeline import AccuracyPolicy


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def stream(policy: AccuracyPolicy, clock: FakeClock, hz: float, seconds: float, cost_s: dict) -> list[str]:
    """Pairs offered every 1/hz s, each run at once on the path the policy chooses, costing cost_s[path]."""
    paths = []
    for _ in range(round(hz * seconds)):
        policy.offered()
        path = policy.choose()
        policy.record(path, cost_s[path])
        paths.append(path)
        clock.t += 1.0 / hz
    return paths


COST = {"fast": 0.006, "accurate": 0.045}  # about what 2 cores give


def test_a_slow_stream_runs_the_accurate_path_on_every_pair():
    clock = FakeClock()
    policy = AccuracyPolicy("auto", clock=clock)
    paths = stream(policy, clock, 10.0, 20.0, COST)  # 100 ms between pairs, the accurate path 45 ms
    assert paths == ["accurate"] * 200
    s = policy.summary()
    assert s["accurate_pairs"] == 200 and s["fast_pairs"] == 0
    assert s["accurate_ms"] == pytest.approx(45.0) and s["pair_period_ms"] == pytest.approx(100.0)


def test_a_fast_stream_runs_one_pass_and_tries_the_accurate_path_again_now_and_then():
    clock = FakeClock()
    policy = AccuracyPolicy("auto", retry_s=5.0, clock=clock)
    paths = stream(policy, clock, 30.0, 20.0, COST)  # 33 ms between pairs: 45 ms does not fit
    assert paths[0] == "accurate"  # its cost is not known yet: tried
    assert paths[1:10] == ["fast"] * 9
    # one try every 5 s of the 20: the first pair and three more
    assert paths.count("accurate") == 4, [i for i, p in enumerate(paths) if p == "accurate"]
    assert policy.summary()["fast_pairs"] == 596


def test_the_policy_switches_back_when_the_stream_slows_and_again_when_it_speeds_up():
    clock = FakeClock()
    policy = AccuracyPolicy("auto", retry_s=5.0, clock=clock)
    fast = stream(policy, clock, 30.0, 10.0, COST)
    slow = stream(policy, clock, 5.0, 20.0, COST)
    again = stream(policy, clock, 30.0, 10.0, COST)
    assert fast[-1] == "fast"
    # the period's running mean crosses 45 / 0.8 ms within a few slow pairs; from then on every pair
    assert slow[5:] == ["accurate"] * (len(slow) - 5)
    assert again[-100:].count("fast") >= 95


def test_a_machine_that_gets_faster_gets_the_accurate_path_at_the_next_try():
    clock = FakeClock()
    policy = AccuracyPolicy("auto", retry_s=2.0, clock=clock)
    stream(policy, clock, 30.0, 5.0, COST)
    quick = stream(policy, clock, 30.0, 10.0, {"fast": 0.004, "accurate": 0.012})
    assert quick[-30:] == ["accurate"] * 30


@pytest.mark.parametrize("mode", ["fast", "accurate"])
def test_fast_and_accurate_force_their_path(mode):
    clock = FakeClock()
    policy = AccuracyPolicy(mode, clock=clock)
    assert set(stream(policy, clock, 30.0, 3.0, COST)) == {mode}
    assert set(stream(policy, clock, 2.0, 3.0, COST)) == {mode}


def test_a_single_pair_after_a_long_pause_is_accurate():
    """A reference captured on demand, a pick every minute: the period restarts after a long gap."""
    clock = FakeClock()
    policy = AccuracyPolicy("auto", retry_s=1e9, clock=clock)
    stream(policy, clock, 30.0, 2.0, COST)
    clock.t += 120.0
    policy.offered()
    assert policy.choose() == "accurate"


def test_only_the_object_centred_preset_has_an_accurate_path():
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.pipeline import runs_accurate_path

    assert runs_accurate_path("auto", "centred", "m.pt") and runs_accurate_path("accurate", "centred", "m.pt")
    assert not runs_accurate_path("fast", "centred", "m.pt") and not runs_accurate_path("auto", "paper", "m.pt")
    assert not runs_accurate_path("fast", "paper", "m.pt")
    with pytest.raises(CirclatError, match="accuracy=accurate: m.pt is not an object-centred model"):
        runs_accurate_path("accurate", "paper", "m.pt")
    with pytest.raises(CirclatError, match="accuracy='best'; use one of auto, fast, accurate"):
        runs_accurate_path("best", "centred", "m.pt")


def test_an_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="accuracy='best'; use one of auto, fast, accurate"):
        AccuracyPolicy("best")
