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

"""``circlat estimate`` and the pipeline under it: the node's numbers for image files (over DDS, the
same pairs, each crop), the CSV contract (bad rows, --json, --set checked as the node checks it), and
the pipeline free of ROS (imported with rclpy blocked; no import cycle in the package)."""

from __future__ import annotations

import ast
import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REF, CUR = "/circlat/reference/image_raw", "/circlat/current/image_raw"


def circlat(*args, process: bool = False) -> subprocess.CompletedProcess:
    """``circlat ARGS`` in this process (stdout and stderr captured), or with ``process`` as a program."""
    if process:
        cmd = [sys.executable, "-m", "ros2_circlat.cli", *map(str, args)]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    import contextlib
    import io

    from ros2_circlat.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return subprocess.CompletedProcess(list(args), rc, out.getvalue(), err.getvalue())


def wide(img, x0, y0, h=96, w=128):
    """The object image pasted at (x0, y0) of a larger black frame."""
    f = np.zeros((h, w, 3), np.uint8)
    f[y0 : y0 + img.shape[0], x0 : x0 + img.shape[1]] = img
    return f


def box(x0, y0, h=96, w=128):
    m = np.zeros((h, w), np.uint8)
    m[y0 : y0 + 32, x0 : x0 + 32] = 255
    return m


def table_depth(x0, y0):
    """A tilted table 0.7 m away with a 3 cm block under the pasted object (metres)."""
    vv, uu = np.mgrid[0:96, 0:128]
    d = 1.0 / (1 / 0.7 + 3e-4 * uu - 5e-4 * vv)
    d[y0 : y0 + 32, x0 : x0 + 32] -= 0.03
    return d.astype(np.float32)


PLACES = ((70, 20), (5, 50), (40, 10), (90, 60))


def pairs_of(procedural_set, n=4):
    """n pairs of one object, each view pasted somewhere else in the frame: (ref, cur, ref place, cur place)."""
    ims = procedural_set.images[1]
    rng = np.random.default_rng(5)
    out = []
    for i in range(n):
        p, s = int(rng.integers(36)), int(rng.integers(1, 36))
        a, b = PLACES[i % 4], PLACES[(i + 1) % 4]
        out.append((wide(ims[p], *a), wide(ims[(p + s) % 36], *b), a, b))
    return out


def write_csv(tmp_path, pairs, crop) -> Path:
    import cv2

    rows = []
    for i, (r, c, a, b) in enumerate(pairs):
        row = {}
        for side, img, at in (("ref", r, a), ("cur", c, b)):
            name = f"{i}_{side}.png"
            cv2.imwrite(str(tmp_path / name), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            row[side] = name
            if crop == "mask":
                cv2.imwrite(str(tmp_path / f"{i}_{side}_mask.png"), box(*at))
                row[f"{side}_mask"] = f"{i}_{side}_mask.png"
            if crop == "depth":
                cv2.imwrite(str(tmp_path / f"{i}_{side}_depth.tiff"), table_depth(*at))
                row[f"{side}_depth"] = f"{i}_{side}_depth.tiff"
        rows.append(row)
    path = tmp_path / "pairs.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    return path


def rewrite_csv(path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def estimate_json(path, checkpoint, *sets: str) -> subprocess.CompletedProcess:
    """``circlat estimate --pairs path`` on ``checkpoint``, every angle published, records on stdout."""
    args = [x for kv in (f"model_path={checkpoint}", "confidence_threshold=-1", *sets) for x in ("--set", kv)]
    return circlat("estimate", "--pairs", path, *args, "--json", "-")


@pytest.mark.parametrize("crop", ["none", "mask", "depth"])
def test_node_over_dds_and_circlat_estimate_publish_the_same_numbers(
    crop, harness_factory, tiny_checkpoint, procedural_set, tmp_path
):
    """The same pairs to the node over DDS (images, and their masks or depth images on the side topics)
    and to ``circlat estimate --pairs`` (files): the same yaw, grasp angle and confidence, pair by pair
    (crop mask and depth: through the peer check, as published)."""
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import Vector3Stamped
    from rosharness import image_msg
    from sensor_msgs.msg import Image
    from std_msgs.msg import Float64

    pairs = pairs_of(procedural_set)
    h = harness_factory(crop=crop, crop_scale=1.0)
    for topic in ("/circlat/yaw", "/circlat/grasp_angle"):
        h.collect(Float64, topic)
    h.collect(Vector3Stamped, "/circlat/confidence")
    pubs = [h.publisher(Image, REF), h.publisher(Image, CUR)]
    if crop != "none":
        pubs += [h.publisher(Image, REF + f"/{crop}"), h.publisher(Image, CUR + f"/{crop}")]
    h.wait_matched(pubs)

    def side_msg(at, ns):
        if crop == "mask":
            return image_msg(box(*at), ns, encoding="mono8")
        d = table_depth(*at)
        m = Image(height=96, width=128, encoding="32FC1", is_bigendian=0, step=128 * 4, data=d.tobytes())
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
        m.header.frame_id = "cam"
        return m

    for i, (r, c, a, b) in enumerate(pairs):
        ns = (i + 1) * 10**9
        if crop != "none":
            pubs[2].publish(side_msg(a, ns))
            pubs[3].publish(side_msg(b, ns))
        pubs[0].publish(image_msg(r, ns))
        pubs[1].publish(image_msg(c, ns))
        assert h.wait_for(lambda i=i: len(h.received["/circlat/confidence"]) >= i + 1)
    assert h.wait_for(lambda: len(h.received["/circlat/grasp_angle"]) >= len(pairs))
    node_yaw = [m.data for m in h.received["/circlat/yaw"]]
    node_grasp = [m.data for m in h.received["/circlat/grasp_angle"]]
    node_conf = [m.vector.x for m in h.received["/circlat/confidence"]]

    out = tmp_path / "answers.json"
    run = circlat(
        "estimate", "--pairs", write_csv(tmp_path, pairs, crop), "--set", f"model_path={tiny_checkpoint}",
        "--set", "confidence_threshold=-1", "--set", "crop_scale=1.0", "--json", out,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(out.read_text())
    assert [r["row"] for r in got] == [1, 2, 3, 4] and {r["crop"] for r in got} == {crop}  # crop auto found it
    np.testing.assert_allclose([r["yaw"] for r in got], node_yaw, atol=1e-5)
    np.testing.assert_allclose([r["grasp"] for r in got], node_grasp, atol=1e-5)
    np.testing.assert_allclose([r["confidence"] for r in got], node_conf, atol=1e-5)
    assert "| row | yaw deg |" in run.stdout and len(run.stdout.splitlines()) == 2 + len(pairs)


def test_a_bad_row_is_one_line_and_the_others_are_answered(tiny_checkpoint, procedural_set, tmp_path):
    """A row whose file is missing, one whose mask is empty, one whose mask has another size: each named
    on one stderr line with its row number; the good rows still answered, the records in row order."""
    import cv2

    pairs = pairs_of(procedural_set, 2)
    path = write_csv(tmp_path, pairs, "mask")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cv2.imwrite(str(tmp_path / "empty.png"), np.zeros((96, 128), np.uint8))
    cv2.imwrite(str(tmp_path / "small.png"), np.full((10, 10), 255, np.uint8))
    rows += [
        {**rows[0], "cur": "missing.png"},
        {**rows[0], "cur_mask": "empty.png"},
        {**rows[0], "ref_mask": "small.png"},
    ]
    rewrite_csv(path, rows)
    run = estimate_json(path, tiny_checkpoint)
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert [r["row"] for r in got] == [1, 2, 3, 4, 5]
    assert all(r["yaw"] is not None and "error" not in r for r in got[:2])
    assert all(r["yaw"] is None and r["grasp"] is None and r["error"] for r in got[2:])
    lines = [ln for ln in run.stderr.splitlines() if ln.startswith("circlat estimate: row")]
    assert [ln.split(":")[1].strip() for ln in lines] == ["row 3", "row 4", "row 5"], run.stderr
    assert "missing.png" in lines[0] and "10x10" in lines[2]


def test_one_pair_from_the_command_line_is_the_first_row_of_the_csv(tiny_checkpoint, procedural_set, tmp_path):
    pairs = pairs_of(procedural_set, 1)
    path = write_csv(tmp_path, pairs, "mask")
    a = json.loads(estimate_json(path, tiny_checkpoint).stdout)
    one = circlat(
        "estimate", tmp_path / "0_ref.png", tmp_path / "0_cur.png", "--ref-mask", tmp_path / "0_ref_mask.png",
        "--cur-mask", tmp_path / "0_cur_mask.png", "--set", f"model_path={tiny_checkpoint}",
        "--set", "confidence_threshold=-1", "--json", "-",
        process=True,
    )  # fmt: skip
    assert one.returncode == 0, one.stderr
    b = json.loads(one.stdout)
    assert len(b) == 1 and b[0]["crop"] == "mask" and b[0]["yaw"] == pytest.approx(a[0]["yaw"], abs=1e-6)


@pytest.mark.parametrize(
    "setting,named",
    [
        ("crop=box", "crop"),
        ("confidence_treshold=0.5", "did you mean 'confidence_threshold'"),
        ("confidence_threshold=2", "outside [-1, 1]"),
        ("peer_check=maybe", "not a bool"),
        ("accuracy=slow", "accuracy"),
        ("mask_rotations=4", "unknown parameter"),
        ("mode=library", "mode pair"),
        ("crop", "NAME=VALUE"),
    ],
)
def test_set_is_checked_as_the_node_checks_it(setting, named, tiny_checkpoint, procedural_set, tmp_path):
    pairs = pairs_of(procedural_set, 1)
    path = write_csv(tmp_path, pairs, "none")
    run = estimate_json(path, tiny_checkpoint, setting)
    assert run.returncode == 2 and named in run.stderr, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr


def test_confidence_threshold_withholds_the_angle_as_the_node_does(tiny_checkpoint, procedural_set, tmp_path):
    pairs = pairs_of(procedural_set, 4)
    path = write_csv(tmp_path, pairs, "none")
    free = json.loads(estimate_json(path, tiny_checkpoint).stdout)
    cut = float(np.median([r["confidence"] for r in free]))
    run = estimate_json(path, tiny_checkpoint, f"confidence_threshold={cut}")
    held = json.loads(run.stdout)
    for f, g in zip(free, held):
        assert g["confidence"] == pytest.approx(f["confidence"])
        assert (g["yaw"] is None) == (f["confidence"] < cut)
        if g["yaw"] is not None:
            assert g["yaw"] == pytest.approx(f["yaw"]) and abs(g["grasp"]) <= math.pi / 2


def test_a_truth_column_is_scored_with_the_metrics_of_the_records(tiny_checkpoint, procedural_set, tmp_path):
    """A ``truth`` column: each record carries it and the closing stderr line scores the published
    angles as metrics.angle_error_summary does on the records (pairs/s beside it)."""
    from ros2_circlat.metrics import angle_error_summary

    pairs = pairs_of(procedural_set, 4)
    path = write_csv(tmp_path, pairs, "mask")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for i, r in enumerate(rows):
        r["truth"] = f"{0.1 * i:.3f}"
    rewrite_csv(path, rows)
    run = estimate_json(path, tiny_checkpoint)
    got = json.loads(run.stdout)
    assert [r["truth"] for r in got] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    e = angle_error_summary([r["truth"] for r in got], [r["yaw"] for r in got])
    last = run.stderr.strip().splitlines()[-1]
    assert "4 pairs in" in last and "pairs/s" in last and f"4 published: E_pi {e['E_pi']:.4f}" in last, last


def test_the_pipeline_imports_without_ros():
    """The pipeline and everything under it (the estimate CLI, the benches' product rows) import where
    rclpy cannot be imported."""
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('rclpy', 'rcl_interfaces', 'sensor_msgs', 'std_msgs'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import ros2_circlat.pipeline, ros2_circlat.commands.estimate, ros2_circlat.bag.evaluate\n"
        "import ros2_circlat.bench.scenes, ros2_circlat.bench.robustness, ros2_circlat.params\n"
        "from ros2_circlat.errors import startup_error\n"
        "print(startup_error(ValueError('x')))\n"
        "assert not [m for m in sys.modules if m.startswith('rclpy')]\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "ValueError: x"


def module_imports(path: Path, package: str) -> set[str]:
    """The package modules ``path`` imports at module level (function-level imports are lazy by design)."""
    tree = ast.parse(path.read_text())
    here = package.split(".")
    out = set()
    for n in tree.body:
        if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test):
            continue
        for node in ast.walk(n) if isinstance(n, ast.Try | ast.If) else [n]:
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here[: len(here) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                out.add(mod)
                out.update(f"{mod}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                out.update(x for x in names if x.startswith("ros2_circlat"))
    return out


def test_the_package_has_no_import_cycle():
    pkg = ROOT / "ros2_circlat"
    mods = {}
    for f in pkg.rglob("*.py"):
        rel = f.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        mods[name] = f
    graph = {}
    for name, f in mods.items():
        package = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        graph[name] = {m for m in module_imports(f, package) if m in mods and m != name}
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:  # on the current path: a cycle
                path = stack + [m]
                return path[path.index(d) :] + [d]
            if d not in state:
                found = visit(d, stack + [m])
                if found:
                    return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            cycle = visit(m, [])
            assert cycle is None, f"import cycle: {' -> '.join(cycle)}"


def test_top_level_stays_small():
    mods = [p for p in (ROOT / "ros2_circlat").glob("*.py") if p.name != "__init__.py"]
    assert len(mods) <= 20, sorted(p.name for p in mods)
    probes = list((ROOT / "experiments").glob("*.py"))
    assert len(probes) <= 15, sorted(p.name for p in probes)


@pytest.fixture(autouse=True)
def _env(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def test_the_pipeline_settings_are_the_parameter_tables():
    """Every field of pipeline.Settings (but the inference mapping) is a node parameter with the same
    default and type, and from_params takes the node's resolved dict as it is."""
    import dataclasses

    from ros2_circlat.params import BY_NAME
    from ros2_circlat.pipeline import Settings

    fields = [f for f in dataclasses.fields(Settings) if f.name != "inference"]
    assert len(fields) >= 15
    for f in fields:
        assert f.name in BY_NAME, f.name
        assert f.default == BY_NAME[f.name].default and type(f.default) is type(BY_NAME[f.name].default), f.name
    s = Settings.from_params({p: BY_NAME[p].default for p in BY_NAME} | {"crop": "depth", "peer_check": False})
    assert s.crop == "depth" and not s.peer_check
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.crop = "mask"  # type: ignore[misc]
