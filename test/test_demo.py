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

"""The main job end to end: node process + bag player + collector over DDS."""

import pytest

pytest.importorskip("rclpy")


def test_demo_answers_every_pair(tiny_checkpoint, procedural_set, tmp_path, capsys):
    from ros2_circlat.bag.write import make_bag
    from ros2_circlat.cli import main

    bag = make_bag(procedural_set, tmp_path / "pairs", pairs=8, rate=5.0, progress=False)
    rc = main(
        [
            "demo",
            "--model",
            str(tiny_checkpoint),
            "--bag",
            str(bag),
            "--plots",
            str(tmp_path / "plots"),
            "--timeout",
            "120",
            "--confidence-threshold",
            "-1",
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "| 8 | 8 | 0 |" in out and "E_2pi" in out and "latency p50 ms" in out
    # not a terminal: per-pair lines and the summary, no progress-bar redraws
    assert "\r" not in out + captured.err and out.count("\n") < 60
    assert (tmp_path / "plots" / "true_vs_estimated.png").is_file() and (tmp_path / "plots" / "pairs.png").is_file()


def test_demo_with_missing_model_is_one_line(tmp_path, capsys):
    from ros2_circlat.cli import main

    assert main(["demo", "--model", str(tmp_path / "none.pt")]) == 2
    err = capsys.readouterr().err
    assert "none.pt" in err and "Traceback" not in err
