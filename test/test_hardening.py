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

"""The node under hostile input over real DDS: it never goes silent, never publishes garbage, never dies.

Every malformed kind, stamp jumps, start-up mistakes, shutdown during inference. Each test process
has its own ROS_DOMAIN_ID (conftest) and stays on localhost.
"""

import math
import os
import signal
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rosharness import image_msg  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from ros2_circlat.errors import CirclatError  # noqa: E402

REF, CUR = "/circlat/reference/image_raw", "/circlat/current/image_raw"
YAW = "/circlat/yaw"
SEC = 10**9


def set_stamp(m, ns):
    m.header.stamp.sec, m.header.stamp.nanosec = ns // SEC, ns % SEC
    return m


def send_pair(h, ref, cur, a, b, ns, topic="/circlat/yaw"):
    """Publish one pair and wait for its answer; True when it came."""
    n = len(h.received[topic])
    ref.publish(image_msg(a, ns))
    cur.publish(image_msg(b, ns))
    return h.wait_for(lambda: len(h.received[topic]) > n, timeout=10)


# ---------------------------------------------------------------------------- stamps
def test_backward_jump_future_and_zero_stamps_never_silence_the_node(harness_factory, procedural_set):
    h = harness_factory()
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    a, b = procedural_set.images[0, 0], procedural_set.images[0, 4]
    for t in (100, 101, 102):  # loop 1 of a bag
        assert send_pair(h, ref, cur, a, b, t * SEC)
    for t in (100, 101):  # loop 2 starts again at the same stamps: answered from its first pair
        assert send_pair(h, ref, cur, a, b, t * SEC), f"no answer after the stamps jumped back to {t} s"
    assert send_pair(h, ref, cur, a, b, (2**31 - 1) * SEC)  # one pair stamped at the end of time ...
    assert send_pair(h, ref, cur, a, b, 103 * SEC)  # ... and the next ordinary pair is answered
    assert send_pair(h, ref, cur, a, b, 0) and send_pair(h, ref, cur, a, b, 0)  # unstamped driver
    d = h.node.diagnostics()
    assert d["stamp_resets"] == 2 and d["late_dropped"] == 0
    assert len(h.received["/circlat/yaw"]) == 9


def warnings(h, text: str) -> list[str]:
    """The WARN messages received on /diagnostics that contain ``text``."""
    return [
        s.message
        for a in h.received["/diagnostics"]
        for s in a.status
        if s.level == DiagnosticStatus.WARN and text in s.message
    ]


def diagnostics_harness(harness_factory, procedural_set):
    """A node judging its status over a 1 s window, /diagnostics collected, both publishers matched."""
    h = harness_factory()
    h.node.stats.window = 1.0
    h.collect(DiagnosticArray, "/diagnostics")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    return h, ref, cur, procedural_set.images[0, 0]


def test_diagnostics_warn_when_images_arrive_but_none_pair(harness_factory, procedural_set):
    h, ref, cur, img = diagnostics_harness(harness_factory, procedural_set)
    t_end = time.monotonic() + 15.0
    k = 0
    # the two cameras' stamps never match (slop 0): both keep arriving until the node names the cause
    while time.monotonic() < t_end and not warnings(h, "none pair"):
        k += 1
        ref.publish(image_msg(img, k * SEC))
        cur.publish(image_msg(img, k * SEC + 1000))
        time.sleep(0.05)

    assert warnings(h, "none pair"), warnings(h, "")
    assert "slop" in warnings(h, "none pair")[0]


# ---------------------------------------------------------------------------- fuzz
def png(width, height, rows=b"", colour_type=2):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def bad_raw(img, rng):
    """(kind counter, message) for every malformed raw image kind, in a seeded random order."""

    def m(**kw):
        msg = image_msg(img, int(rng.integers(1, 10**6)))
        for k, v in kw.items():
            setattr(msg, k, v)
        return msg

    return [
        ("errors_encoding", m(encoding="yuv422_weird")),
        ("errors_depth", m(encoding="16UC1")),  # a depth image on the colour topic
        ("errors_depth", m(encoding="32FC1")),
        ("errors_size", m(step=3)),
        ("errors_size", m(width=0)),
        ("errors_size", m(height=100000)),
        ("errors_size", m(height=5000, width=5000, step=15000)),  # above max_pixels (set to 4 M below)
        ("errors_truncated", m(data=bytes(10))),
    ]


def bad_compressed(rng):
    ok, tif64 = __import__("cv2").imencode(".tiff", np.ones((8, 8, 3), np.float64))
    _ok, tif16s = __import__("cv2").imencode(".tiff", np.ones((8, 8, 3), np.int16))
    good = png(4, 4, b"".join(b"\x00" + bytes(12) for _ in range(4)))
    return [
        ("errors_truncated", b"garbage"),
        ("errors_truncated", b""),
        ("errors_truncated", good[:40]),  # a PNG cut short
        ("errors_truncated", b"\xff\xd8\xff\xe0" + bytes(20)),  # a JPEG with no frame
        ("errors_size", png(12000, 12000)),  # 60 bytes declaring 144 M pixels
        ("errors_depth", tif64.tobytes()),  # the crash of the hostile test: float64 3-channel TIFF
        ("errors_depth", tif16s.tobytes()),
    ]


@pytest.mark.parametrize("transport", ["raw", "compressed"])
def test_fuzz_every_malformed_kind_interleaved_with_valid_pairs(harness_factory, procedural_set, transport):
    import cv2

    rng = np.random.default_rng(12)
    h = harness_factory(image_transport=transport, max_pixels=4 * 10**6)
    h.collect(Float64, "/circlat/yaw")
    h.collect(Vector3Stamped, "/circlat/confidence")
    msg_type, suffix = (Image, "") if transport == "raw" else (CompressedImage, "/compressed")
    ref, cur = h.publisher(msg_type, REF + suffix), h.publisher(msg_type, CUR + suffix)
    h.wait_matched([ref, cur])
    ims = procedural_set.images

    def valid(img, ns):
        if transport == "raw":
            return image_msg(img, ns)
        m = CompressedImage(format="png", data=cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))[1].tobytes())
        return set_stamp(m, ns)

    sent = {}
    t0 = time.monotonic()
    n_valid = 0
    for rnd in range(12):
        kinds = (
            bad_raw(ims[0, 0], rng)
            if transport == "raw"
            else [
                (k, set_stamp(CompressedImage(format="png", data=d), int(rng.integers(1, 10**6))))
                for k, d in bad_compressed(rng)
            ]
        )
        for i in rng.permutation(len(kinds)):
            kind, m = kinds[i]
            (ref if rng.random() < 0.5 else cur).publish(m)
            sent[kind] = sent.get(kind, 0) + 1
        o, p, q = int(rng.integers(12)), int(rng.integers(36)), int(rng.integers(36))
        n = len(h.received["/circlat/yaw"])
        ns = (1000 + rnd) * SEC
        ref.publish(valid(ims[o, p], ns))
        cur.publish(valid(ims[o, q], ns))
        n_valid += 1
        assert h.wait_for(lambda n=n: len(h.received["/circlat/yaw"]) > n, timeout=15), f"valid pair {rnd} unanswered"
    total_bad = sum(sent.values())
    assert h.wait_for(lambda: h.node.diagnostics()["decode_errors"] == total_bad, timeout=15)
    d = h.node.diagnostics()
    for kind, k in sent.items():
        assert d[kind] == k, (kind, d[kind], k)
    assert d["callback_errors"] == 0 and d["estimator_errors"] == 0
    assert len(h.received["/circlat/yaw"]) == n_valid
    assert all(math.isfinite(m.data) for m in h.received["/circlat/yaw"])
    assert all(
        math.isfinite(v) for m in h.received["/circlat/confidence"] for v in (m.vector.x, m.vector.y, m.vector.z)
    )
    assert time.monotonic() - t0 < 60


# ---------------------------------------------------------------------------- non-finite and escaping errors
def test_non_finite_latents_are_counted_and_never_published(harness_factory, procedural_set):
    h = harness_factory()
    h.node.stats.window = 2.0
    h.collect(Float64, "/circlat/yaw")
    h.collect(Vector3Stamped, "/circlat/confidence")
    h.collect(DiagnosticArray, "/diagnostics")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    real_encode = h.node.pipeline.estimator.encode
    # as NaN weights would give
    h.node.pipeline.estimator.encode = lambda imgs, *a: np.full_like(real_encode(imgs), np.nan)
    a, b = procedural_set.images[0, 0], procedural_set.images[0, 3]
    ref.publish(image_msg(a, 5 * SEC))
    cur.publish(image_msg(b, 5 * SEC))
    assert h.wait_for(lambda: h.node.diagnostics()["non_finite"] == 1)
    assert h.wait_for(lambda: warnings(h, "non-finite"))
    assert h.received["/circlat/yaw"] == [] and h.received["/circlat/confidence"] == []
    h.node.pipeline.estimator.encode = real_encode
    assert send_pair(h, ref, cur, a, b, 6 * SEC)  # and it serves again


def test_no_exception_escapes_a_subscription_callback(harness_factory, procedural_set):
    h = harness_factory()
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    real_offer = h.node.inputs.offer

    def broken(*a):
        raise RuntimeError("a bug in one message's path")

    h.node.inputs.offer = broken
    ref.publish(image_msg(procedural_set.images[0, 0], SEC))
    assert h.wait_for(lambda: h.node.diagnostics()["callback_errors"] == 1)
    h.node.inputs.offer = real_offer
    assert send_pair(h, ref, cur, procedural_set.images[0, 0], procedural_set.images[0, 1], 2 * SEC)


def test_a_publish_that_loses_the_context_to_a_signal_is_a_quiet_shutdown(tiny_checkpoint, capfd):
    """rclpy's signal handler shuts the context down from its own thread; a callback publishing at
    that instant gets RCLError "publisher's context is invalid": shutting down, not a bad message
    (a clean-clone run once failed test_signal_during_inference_shuts_down_cleanly on this line)."""
    from rclpy.parameter import Parameter

    from ros2_circlat.node.lifecycle import CirclatNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = CirclatNode(
        context=ctx, namespace="circlat", parameter_overrides=[Parameter("model_path", value=str(tiny_checkpoint))]
    )
    publish = node._guarded(node._publish_diagnostics)
    publish()
    rclpy.shutdown(context=ctx)
    with pytest.raises(Exception, match="context is invalid"):
        node._publish_diagnostics()  # what the callback meets
    publish()
    errors = node.diagnostics()["callback_errors"]
    node.destroy_node()
    assert errors == 0
    assert "could not be handled" not in capfd.readouterr().err


def test_checkpoint_with_non_finite_weights_is_refused_at_load(tiny_checkpoint, tmp_path):
    import torch

    from ros2_circlat.estimator import Estimator

    ck = torch.load(tiny_checkpoint, weights_only=True)
    name = next(k for k, v in ck["state_dict"].items() if v.is_floating_point() and v.numel() > 1)
    ck["state_dict"][name][0] = float("nan")
    bad = tmp_path / "nan.pt"
    torch.save(ck, bad)
    with pytest.raises(CirclatError, match="non-finite weights"):
        Estimator(bad)


# ---------------------------------------------------------------------------- start-up and shutdown
def _env():
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


STARTUP_MISTAKES = [
    (["-p", "slop:=-1.0"], "slop"),
    (["-p", "slop:=-1"], "slop"),
    (["-p", "slop:=nan"], "slop"),
    (["-p", "angle_offset:=inf"], "angle_offset"),
    (["-p", "threads:=300"], "threads"),
    (["-p", "qos_depth:=0"], "qos_depth"),
    (["-p", "queue_size:=0"], "queue_size"),
    (["-p", "diagnostics_period:=0.0"], "diagnostics_period"),
    (["-p", "reliable:=maybe"], "reliable"),
    (["-p", "parallel_pair:=2"], "parallel_pair"),
    (["-p", "spin_wait_ms:=-1.0"], "spin_wait_ms"),
    (["-p", "spin_wait_ms:=5"], "spin_wait_ms"),
    (["-p", "model_path:="], "model_path:="),
    (["--params-file", "/nonexistent/p.yaml"], "params file"),
    (["--params-file", "MALFORMED"], "params file"),
    (["-p", "device:=bogus"], "device"),
    (["-r", "::::"], "remap"),
    (["--bogus-flag"], "--bogus-flag"),
    (["-p", "axis_sign:=0"], "axis_sign"),
    (["-p", "mode:=x"], "mode"),
    (["-p", "max_pixels:=0"], "max_pixels"),
    (["-p", "crop:=box"], "crop"),
    (["-p", "mask_rotations:=4"], "circlat export --checkpoint IN --out OUT --set mask_rotations=N"),
    (["-p", "runtime:=tensorrt"], "runtime"),
    (["-p", "placement_search:=9"], "--set placement_search=N"),
    (["-p", "verify_candidates:=6"], "--set verify_candidates=N"),
    (["-p", "transport:=compressed"], "use image_transport"),
    (["-p", "model_path:=DIR"], "is a directory"),
    (["-p", "model_path:=/nonexistent.pt"], "does not exist"),
    (["-p", "camera_elevation_deg:=95.0"], "camera_elevation_deg"),
    (["-p", "camera_elevation_deg:=-0.5"], "camera_elevation_deg"),
    (["-p", "camera_elevation_deg:=45.0"], "model_path and camera_elevation_deg both set"),
    (["-p", "qos_overrides./current/image_raw.subscription.reliability:=bogus"], "reliability"),
    (["-p", "crop:=grabcut", "-p", "grabcut_seed:=TINY"], "no mask head"),
    (["-p", "crop:=grabcut", "-p", "grabcut_seed:=/nonexistent.pt"], "grabcut_seed: checkpoint /nonexistent.pt"),
]


@pytest.mark.parametrize("args,named", STARTUP_MISTAKES, ids=[" ".join(a) for a, _ in STARTUP_MISTAKES])
def test_startup_mistake_is_one_line_naming_it(args, named, tiny_checkpoint, tmp_path):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("circlat_node: [ros__parameters: {\n")
    args = [a.replace("MALFORMED", str(bad_yaml)).replace("DIR", str(tmp_path)) for a in args]
    args = [a.replace("TINY", str(tiny_checkpoint)) for a in args]
    if not any(a.startswith("model_path") for a in args):
        args = ["-p", f"model_path:={tiny_checkpoint}"] + args
    # (the uncalibrated tiny model's start-up warning about its raw confidence is not a mistake)
    args = ["-p", "confidence_threshold:=-1.0"] + args
    proc = subprocess.run(
        [sys.executable, "-m", "ros2_circlat.node", "--ros-args", *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=_env(),
    )
    errors = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(errors) == 1 and errors[0].startswith("circlat_node: error: ") and "Traceback" not in proc.stderr, errors
    assert named in errors[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_signal_during_inference_shuts_down_cleanly(sig, tiny_checkpoint, procedural_set):
    """A publisher floods pairs; the signal lands while the worker is estimating."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosharness import node_process

    argv = [sys.executable, "-m", "ros2_circlat.node", "--ros-args", "-r", "__ns:=/circlat"]
    argv += ["-p", f"model_path:={tiny_checkpoint}", "-p", "reliable:=true", "-p", "confidence_threshold:=-1.0"]
    with node_process(argv, "flood", _env()) as (proc, peer):
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got = []
        peer.create_subscription(Float64, YAW, got.append, qos)
        ref, cur = peer.create_publisher(Image, REF, qos), peer.create_publisher(Image, CUR, qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=peer.context)
        ex.add_node(peer)

        # the node's start-up (torch, the trace, its warm-up) is not part of the flood's 30 s: on a busy
        # CI machine it once took them all (no answer at all, the test alone passing)
        # matched both ways: the node's subscriptions and its yaw publisher (answers before that are lost)
        def matched() -> bool:
            return bool(ref.get_subscription_count() and cur.get_subscription_count() and peer.count_publishers(YAW))

        deadline = time.monotonic() + 60
        while not matched() and time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        assert matched(), f"never matched (node exit code {proc.poll()})"
        deadline = time.monotonic() + 30
        k = 0
        while len(got) < 20 and time.monotonic() < deadline:  # flooding; answers are flowing
            k += 1
            ref.publish(image_msg(procedural_set.images[0, 0], k * SEC))
            cur.publish(image_msg(procedural_set.images[0, 2], k * SEC))
            ex.spin_once(timeout_sec=0.002)
        if len(got) < 20 and proc.poll() is not None:  # the node died: say how
            tail = proc.communicate()[0][-2000:]
            raise AssertionError(f"{len(got)} answers; the node exited {proc.returncode}: {tail}")
        assert len(got) >= 20, f"{len(got)} answers to {k} pairs in 30 s, the node running"
        for _ in range(20):  # keep the worker busy while the signal arrives
            k += 1
            ref.publish(image_msg(procedural_set.images[0, 0], k * SEC))
            cur.publish(image_msg(procedural_set.images[0, 2], k * SEC))
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "estimation failed" not in out and "Traceback" not in out and "RCLError" not in out, out


def test_diagnostics_warn_when_an_input_goes_stale(harness_factory, procedural_set):
    h, ref, cur, img = diagnostics_harness(harness_factory, procedural_set)
    for k in range(1, 6):  # both cameras flowing and pairing ...
        ref.publish(image_msg(img, k * SEC))
        cur.publish(image_msg(img, k * SEC))
        time.sleep(0.1)
    for k in range(6, 30):  # ... then the current camera stops, the reference goes on
        ref.publish(image_msg(img, k * SEC))
        time.sleep(0.1)

    assert h.wait_for(lambda: warnings(h, "current input stale"), timeout=5)
    # diagnostic_updater's convention: the status names the camera (the images' frame) as its hardware
    assert {s.hardware_id for a in h.received["/diagnostics"] for s in a.status} >= {"cam"}


def test_threads_0_means_half_the_logical_cpus(monkeypatch):
    from ros2_circlat import pipeline

    for cpus, want in ((2, 1), (1, 1), (16, 8), (None, 1)):
        monkeypatch.setattr(pipeline.os, "cpu_count", lambda cpus=cpus: cpus)
        assert pipeline.default_threads() == want


def test_two_nodes_with_one_name_are_told_in_diagnostics(tiny_checkpoint):
    """Two nodes named /twins/circlat_node: parameter calls and services reach either; /diagnostics
    says so (WARN) once each sees the other in the graph. A namespace of its own: nodes of earlier
    tests linger in the graph of this process until their DDS lease ends."""
    from rosharness import Harness

    from ros2_circlat.node.diagnostics import same_name_count

    params = {"model_path": str(tiny_checkpoint), "diagnostics_period": 0.2}
    h = Harness(params, namespace="twins")
    twin = None
    try:
        h.collect(DiagnosticArray, "/diagnostics")
        assert h.wait_for(lambda: len(h.received["/diagnostics"]) >= 2)
        assert not warnings(h, "nodes are named")  # alone: no word of it
        twin = Harness(params, namespace="twins")
        assert twin.wait_for(lambda: same_name_count(twin.node) == 2)
        assert h.wait_for(lambda: warnings(h, "2 nodes are named /twins/circlat_node"))
    finally:
        for x in (twin, h):
            if x is not None:
                x.close()


def test_an_unknown_parameter_is_named_with_the_nearest_known_one(harness_factory, capfd):
    harness_factory(slpo=0.1)
    err = capfd.readouterr().err
    assert "unknown parameter 'slpo' is ignored; did you mean 'slop'?" in err


@pytest.mark.parametrize(
    "field, value, named",
    [
        ("model_config", "string", "model config is a str, not a mapping"),
        ("state_dict", [1, 2], "its state_dict is a list, not a mapping of names to tensors"),
        ("R", "36", "model config R='36'; use a whole number"),
        ("width", None, "model config width=None; use a whole number"),
    ],
)
def test_a_malformed_checkpoint_is_one_line_naming_the_file_and_the_field(
    tiny_checkpoint, tmp_path, field, value, named
):
    import torch

    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.errors import CirclatError

    ck = torch.load(tiny_checkpoint, map_location="cpu", weights_only=True)
    if field in ("R", "width"):
        ck["model_config"] = {**ck["model_config"], field: value}
    else:
        ck[field] = value
    bad = tmp_path / "bad.pt"
    torch.save(ck, bad)
    with pytest.raises(CirclatError) as e:
        load_checkpoint(bad)
    assert str(bad) in str(e.value) and named in str(e.value) and "\n" not in str(e.value)


def test_a_library_of_random_bytes_is_not_advised_to_be_unpickled(tmp_path):
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.library import load_library

    junk = tmp_path / "junk.npz"
    junk.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(CirclatError, match="is not a library file") as e:
        load_library(junk)
    assert "pickle" not in str(e.value)
    with pytest.raises(CirclatError, match="does not exist"):
        load_library(tmp_path / "none.npz")


def test_bag_evaluate_names_a_missing_bag_and_a_folder_as_json_before_any_work(tiny_checkpoint, tmp_path, capsys):
    from ros2_circlat.cli import main

    assert main(["bag", "evaluate", str(tmp_path / "nowhere"), "--checkpoint", str(tiny_checkpoint)]) != 0
    assert "bag " + str(tmp_path / "nowhere") + " does not exist." in capsys.readouterr().err
    # a folder as --json is refused up front: the bag need not even exist for the refusal to come first
    assert (
        main(
            [
                "bag",
                "evaluate",
                str(tmp_path / "nowhere"),
                "--checkpoint",
                str(tiny_checkpoint),
                "--json",
                str(tmp_path),
            ]
        )
        != 0
    )
    assert f"output {tmp_path} is a folder; name a file in it." in capsys.readouterr().err


def test_a_write_clears_killed_runs_temporaries_of_other_destinations_in_its_folder(tmp_path):
    import os

    from ros2_circlat.atomic import atomic_file

    dead = 2**22 + 12345  # above Linux's pid_max: no such process
    other_bag = tmp_path / f".bag_a.{dead}-k3j_x.tmp"  # a SIGKILLed `bag make bags/bag_a`
    (other_bag / "sub").mkdir(parents=True)
    (other_bag / "sub" / "data.mcap").write_bytes(b"x" * 1000)
    live = tmp_path / f".bag_b.{os.getpid()}-q1.tmp"  # this process's own, in use
    live.write_bytes(b"y")
    stranger = tmp_path / ".notes.tmp"  # not one of ours
    stranger.write_bytes(b"z")
    with atomic_file(tmp_path / "result.json", "w") as f:
        f.write("{}")
    assert not other_bag.exists() and live.exists() and stranger.exists()


def test_an_image_without_a_frame_id_keeps_the_cameras_hardware_id(harness_factory, procedural_set):
    """/diagnostics' hardware_id names the camera (the images' frame); one message with an empty
    frame_id (a misconfigured driver) does not rename it to the node."""
    h = harness_factory()
    ref = h.publisher(Image, REF)
    h.wait_matched([ref])
    img = procedural_set.images[0, 0]
    ref.publish(image_msg(img, SEC, frame_id="cam_optical_frame"))
    assert h.wait_for(lambda: h.node.stats.frame_id == "cam_optical_frame")
    n = len(h.node.stats.arrivals["reference"])
    ref.publish(image_msg(img, 2 * SEC, frame_id=""))
    assert h.wait_for(lambda: len(h.node.stats.arrivals["reference"]) > n)
    assert h.node.stats.frame_id == "cam_optical_frame"
