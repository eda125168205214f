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


"""Scan libraries (issue 40): build and evaluate on rendered turntable scans with known angles, the
file's checks, the node's library mode over DDS, and COIL-20's real turntable."""

import json
import math

import numpy as np
import pytest
from conftest import COIL20, needs_coil20

pytest.importorskip("pybullet")

OBJECTS = "synth_000,synth_002"  # seed 5's two asymmetric objects (synth_001 is a thin upright rod)


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """Three pybullet turntable scans, cameras N2 and N4, 72 poses (5 degrees apart), 160 x 128 px."""
    from ros2_circlat.data.synth import render_scans

    return render_scans(
        tmp_path_factory.mktemp("scan") / "scans", 3, "N2,N4", 72, 160, 128, seed=5, workers=2, progress=False
    )


@pytest.fixture(scope="module")
def scan_library(scans, tiny_checkpoint, tmp_path_factory):
    from ros2_circlat.cli import main

    out = tmp_path_factory.mktemp("lib") / "lib.npz"
    argv = ["library", "build", "--checkpoint", str(tiny_checkpoint), "--images", str(scans)]
    assert main(argv + ["--objects", OBJECTS, "--out", str(out)]) == 0
    return out


def evaluate(lib, images, tmp_path, *extra):
    from ros2_circlat.cli import main

    out = tmp_path / "eval.json"
    assert (
        main(["library", "evaluate", "--library", str(lib), "--images", str(images), "--json", str(out), *extra]) == 0
    )
    return json.loads(out.read_text())


def test_scan_library_holds_every_10_degree_view_and_what_built_it(scan_library, scans, tiny_checkpoint):
    from ros2_circlat.library import load_library, model_fingerprint

    lib = load_library(scan_library)
    assert lib.is_scan and lib.names == ["synth_000", "synth_002"]
    assert len(lib) == 2 * 2 * 36 and sorted(set(lib.camera)) == ["N2", "N4"]
    assert np.allclose(np.sort(np.degrees(lib.angle[:36]) % 360), np.arange(0, 360, 10))
    assert lib.model == model_fingerprint(tiny_checkpoint) and lib.latents.shape == (144, lib.R)


def test_views_between_the_scanned_poses_read_to_a_few_degrees(scan_library, scans, tmp_path):
    r = evaluate(scan_library, scans, tmp_path, "--objects", OBJECTS)
    m = r["matcher"]
    # measured: E_pi 0.00047, median 0.45 degrees, identity 100 % of 144 queries (the 5-degree poses)
    assert r["queries"] == 144
    assert m["E_pi"] < 0.0015 and m["median_deg"] < 1.5 and m["identity_top1"] >= 0.97
    # interpolation: plain correlation's best template is 5 degrees off each query
    assert abs(r["plain_correlation"]["median_deg"] - 5.0) < 0.5


def test_robot_level_queries_hold_where_plain_correlation_breaks(scan_library, scans, tmp_path):
    r = evaluate(scan_library, scans, tmp_path, "--objects", OBJECTS, "--perturb", "robot", "--seed", "3")
    # measured: the matcher E_pi 0.00052, identity 100 %; plain correlation of the frames E_pi 0.55
    assert r["matcher"]["E_pi"] < 0.0016 and r["matcher"]["identity_top1"] >= 0.97
    assert r["plain_correlation"]["E_pi"] > 0.2


def test_a_blend_of_two_stored_views_gives_its_weight_back():
    """The readout between two scanned poses: a query that is (1 - w) u + w v scores best at w, with a
    cosine of 1; a query nearer u than any blend gives w 0 (the best view itself)."""
    from ros2_circlat.library import blend_weight

    rng = np.random.default_rng(0)
    u, v = rng.normal(size=(2, 200))
    for w in (0.0, 0.25, 0.5, 0.9, 1.0):
        q = (1 - w) * u + w * v
        got, c = blend_weight(q / np.linalg.norm(q), u, v)
        assert abs(got - w) < 1e-6 and abs(c - 1.0) < 1e-9
    got, _ = blend_weight(u - 0.5 * v, u, v)
    assert got == 0.0


def test_a_library_of_another_model_or_version_is_refused_in_one_line(scan_library, tmp_path):
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.library import load_library

    lib = load_library(scan_library)
    with pytest.raises(CirclatError, match="built with model") as e:
        load_library(scan_library, lib.R, "0123456789abcdef")
    assert "\n" not in str(e.value)
    with np.load(scan_library) as d:
        arrays = dict(d)
    arrays["version"] = np.array(99)
    future = tmp_path / "future.npz"
    np.savez(future, **arrays)
    with pytest.raises(CirclatError, match="version 99") as e:
        load_library(future)
    assert "\n" not in str(e.value)


def test_a_version_1_library_still_loads_as_a_pose_library(tmp_path):
    from ros2_circlat.library import load_library

    old = tmp_path / "old.npz"
    z = np.arange(12, dtype=np.float32).reshape(2, 6)
    np.savez(old, names=np.array(["cup", "duck"]), latents=z, R=np.array(6))
    lib = load_library(old, R=6)
    assert not lib.is_scan and lib.names == ["cup", "duck"] and np.array_equal(lib.default_latent("duck"), z[1])


def test_node_library_mode_recognises_the_object_and_reads_its_turn(harness_factory, scan_library, scans):
    import cv2
    from diagnostic_msgs.msg import DiagnosticArray
    from rosharness import image_msg
    from sensor_msgs.msg import Image
    from std_msgs.msg import Float64, String

    from ros2_circlat.data.apc import read_mask

    cur_topic = "/circlat/current/image_raw"
    h = harness_factory(mode="library", library_path=str(scan_library), crop="mask", crop_scale=1.5)
    h.collect(Float64, "/circlat/yaw")
    h.collect(String, "/circlat/object")
    h.collect(DiagnosticArray, "/diagnostics")
    img_pub, mask_pub = h.publisher(Image, cur_topic), h.publisher(Image, cur_topic + "/mask")
    h.wait_matched([img_pub, mask_pub])
    view = cv2.cvtColor(cv2.imread(str(scans / "synth_002" / "N4_45.jpg")), cv2.COLOR_BGR2RGB)
    mask = read_mask(scans / "synth_002" / "masks" / "N4_45_mask.pbm").astype(np.uint8) * 255
    img_pub.publish(image_msg(view, 1000))
    mask_pub.publish(image_msg(mask, 1000, "mono8"))
    assert h.wait_for(lambda: h.received["/circlat/yaw"] and h.received["/circlat/object"])
    assert h.received["/circlat/object"][0].data == "synth_002"
    # the turntable's angle from the object's pose 0 (45 degrees lies between two scanned poses)
    assert abs(math.degrees(h.received["/circlat/yaw"][0].data) - 45.0) < 6.0

    def identity_in_diagnostics():
        for arr in h.received["/diagnostics"]:
            values = {kv.key: kv.value for st in arr.status for kv in st.values}
            if values.get("object") == "synth_002":
                return float(values["identity_margin"]) > 0
        return False

    assert h.wait_for(identity_in_diagnostics)


def test_node_refuses_a_library_built_with_another_model(scan_library, tiny_checkpoint, tmp_path):
    import rclpy
    from rclpy.parameter import Parameter

    from ros2_circlat.errors import CirclatError
    from ros2_circlat.library import load_library, save_library
    from ros2_circlat.node.lifecycle import CirclatNode

    lib = load_library(scan_library)
    lib.model = "0123456789abcdef"
    other = tmp_path / "other.npz"
    save_library(lib, other)
    params = {"model_path": str(tiny_checkpoint), "mode": "library", "library_path": str(other)}
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(CirclatError, match="built with model 0123456789abcdef, not this one"):
            CirclatNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    finally:
        rclpy.shutdown(context=ctx)


@needs_coil20
def test_coil20_turntable_every_object_from_its_10_degree_scan():
    """All 20 real objects in one library of their 10-degree scans; the 720 views at the 5-degree
    poses between are read against it."""
    from ros2_circlat.bench.library import evaluate_library
    from ros2_circlat.data.scans import read_scan_views
    from ros2_circlat.library import build_scan_library

    lib = build_scan_library(None, read_scan_views(COIL20, 10.0), progress=False)
    r = evaluate_library(lib, read_scan_views(COIL20, 10.0, queries=True), progress=False)["matcher"]
    # measured: E_pi 0.0024, median 0.54 degrees, identity 100 %; the queries not flagged ambiguous
    # (77 %) E_pi 0.0002, none beyond 10 degrees
    assert r["E_pi"] < 0.0075 and r["median_deg"] < 1.6 and r["identity_top1"] >= 0.99
    assert r["E_pi_unflagged"] < 0.001 and r["beyond_10deg_unflagged"] <= 3
