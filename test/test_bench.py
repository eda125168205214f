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

import math

import numpy as np
import pytest

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.baselines import moments_angle, polar_phase_correlation, train_siamese
from ros2_circlat.data.procedural import make_procedural, random_shape
from ros2_circlat.imaging import rotate_about_centre


@pytest.fixture(scope="module")
def textured():
    rng = np.random.default_rng(3)
    img = random_shape(128, rng)
    yy, xx = np.mgrid[:128, :128]
    inside = (xx - 63.5) ** 2 + (yy - 63.5) ** 2 < 45**2
    img[inside] = np.clip(img[inside].astype(int) + rng.integers(0, 60, (inside.sum(), 3)), 0, 255).astype(np.uint8)
    return img


@pytest.mark.parametrize("deg", [7.0, 45.0, 123.0, 181.0, -90.0, 300.0])
def test_polar_phase_correlation_recovers_exact_rotation(textured, deg):
    est = polar_phase_correlation(textured, rotate_about_centre(textured, deg), centre="image")
    assert abs(math.degrees(wrap_pi(est - math.radians(deg)))) < 1.0


def test_polar_phase_correlation_centres_on_the_object(textured):

    canvas = np.zeros((160, 160, 3), np.uint8)
    canvas[10:138, 25:153] = textured  # object off the image centre
    rot = np.zeros_like(canvas)
    rot[10:138, 25:153] = rotate_about_centre(textured, 60.0)
    est = polar_phase_correlation(canvas, rot, centre="object")
    assert abs(math.degrees(wrap_pi(est - math.radians(60.0)))) < 3.0


def test_moments_recover_rotation_modulo_pi():
    img = np.zeros((96, 96, 3), np.uint8)
    img[40:56, 18:78] = 200  # an elongated bar
    for deg in (20.0, 70.0, 160.0):
        est = moments_angle(img, rotate_about_centre(img, deg))
        assert math.sin(est - math.radians(deg)) ** 2 < 1e-3


def test_siamese_trains_and_predicts():
    ps = make_procedural(n_objects=6, poses=12, size=32, seed=1)
    tr, te = ps.split(0)
    net, info = train_siamese(ps, tr, minutes=1.0, max_steps=20, width=8, feat=16, hidden=32)
    assert info["steps"] == 20 and info["parameters"] > 0
    from ros2_circlat.preprocess import to_tensor

    a = net.angle(to_tensor(ps.images[te, 0]), to_tensor(ps.images[te, 3]))
    assert a.shape == (len(te),) and np.all(np.abs(a) <= math.pi)


def test_accuracy_bench_runs_on_a_tiny_budget(tmp_path, capsys):
    from ros2_circlat.cli import main

    assert main(["data", "procedural", str(tmp_path / "ds"), "--objects", "6", "--poses", "16", "--size", "32"]) == 0
    rc = main(
        [
            "bench",
            "accuracy",
            "--data",
            str(tmp_path / "ds"),
            "--steps",
            "20",
            "--size",
            "32",
            "--pairs",
            "40",
            "--workdir",
            str(tmp_path / "w"),
            "--json",
            str(tmp_path / "a.json"),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    for name in (
        "paper architecture + BatchNorm",
        "polar encoder",
        "untrained control",
        "BatchNorm conv",
        "Siamese",
        "Polar phase",
        "moments",
    ):
        assert name in out
    import json

    res = json.loads((tmp_path / "a.json").read_text())["runs"][0]["results"]
    assert set(res) == {"paper", "ours", "ours-untrained", "ours-fast", "siamese", "polar-corr", "moments"}
    assert all(0 <= v["E_pi"] <= 1 for v in res.values())
    assert {v["pairs"] for v in res.values()} == {40}  # one pair set for every method
    assert json.loads((tmp_path / "a.json").read_text())["runs"][0]["budget"] == {"steps": 20, "minutes": None}


def test_speed_bench_runs(tiny_checkpoint, capsys):
    from ros2_circlat.cli import main

    assert (
        main(
            [
                "bench",
                "speed",
                "--checkpoint",
                str(tiny_checkpoint),
                "--repeats",
                "3",
                "--rates",
                "10",
                "--duration",
                "0.5",
                "--size",
                "96x64",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "node end to end, 10 Hz for 0 s, 96x64 rgb8" in out  # the node got frames of the asked size
    assert "CPU:" in out and "encoder, batch 1" in out and "R=120" in out and "node end to end, 10 Hz" in out
    rows = {ln.split("|")[1].strip(): ln.split("|")[2].strip() for ln in out.splitlines() if ln.startswith("| ")}
    for stage in ("decode (per image)", "pairing", "queue", "preprocess", "encode", "inverse", "publish"):
        assert float(rows[f"in node: {stage}"]) >= 0.0  # the node's breakdown arrived over /diagnostics
    assert float(rows["in node: receipt to publish (total)"]) > 0.0
    node_row = next(ln for ln in out.splitlines() if "node end to end, 10 Hz" in ln)
    assert float(node_row.split("node_cpu_pct ")[1].split()[0].rstrip("|,")) > 0.0  # the node used some CPU
    assert "accurate_pairs 0" in node_row  # the tiny model has no accurate path: every pair one pass


def test_speed_bench_size_is_width_x_height():
    from ros2_circlat.bench.speed import parse_size
    from ros2_circlat.errors import CirclatError

    assert parse_size("640x480") == (640, 480) and parse_size("1280X720") == (1280, 720)
    for bad in ("640", "640x", "x480", "0x480", "640x480x3", "big"):
        with pytest.raises(CirclatError, match="use WxH in pixels, e.g. 640x480"):
            parse_size(bad)


def test_cpu_seconds_reads_what_the_kernel_charged_the_process():
    import math
    import os

    from ros2_circlat.bench.speed import cpu_seconds

    sum(i * i for i in range(300_000))  # some CPU time of our own
    t = os.times()
    assert abs(cpu_seconds(os.getpid()) - (t.user + t.system)) <= 0.05  # the same clock-tick counters
    assert math.isnan(cpu_seconds(2**22 + 12345))  # no such process (pid_max is at most 2^22)


def test_soak_bench_writes_its_series(tiny_checkpoint, tmp_path, capsys):
    import json

    from ros2_circlat.cli import main

    assert (
        main(
            [
                "bench",
                "soak",
                "--checkpoint",
                str(tiny_checkpoint),
                "--minutes",
                "0.1",
                "--rate",
                "10",
                "--out",
                str(tmp_path),
                "--node-param",
                "spin_wait_ms:=5.0",
                "--quiet",
            ]
        )
        == 0
    )
    d = json.loads((tmp_path / "soak.json").read_text())
    s = d["summary"]
    assert s["sent"] == 60 and s["answered"] >= 55  # 6 s at 10 Hz; a pair lost to discovery at most
    assert s["node_params"] == ["spin_wait_ms:=5.0"] and s["node_cpu_pct"] > 0.0  # the node was given it
    assert len(d["rss"]) == 2 and all(kb > 10_000 for _, kb in d["rss"])  # one sample every 5 s, a live process
    assert (tmp_path / "soak.png").stat().st_size > 1000 and "answered / sent" in capsys.readouterr().out
