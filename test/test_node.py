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

"""Topic-level tests of the node over real DDS (Fast DDS, localhost, own domain)."""

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosharness import Harness, image_msg  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from ros2_circlat.angles import rep103_to_image, wrap_pi  # noqa: E402
from ros2_circlat.checkpoint import load_checkpoint  # noqa: E402
from ros2_circlat.classical import fuse_peers, peer_agreement  # noqa: E402
from ros2_circlat.estimator import Estimator  # noqa: E402
from ros2_circlat.pipeline import Calibration  # noqa: E402

REF, CUR = "/circlat/reference/image_raw", "/circlat/current/image_raw"


def quat_yaw(q):
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def held_out(tiny_checkpoint, procedural_set):
    names = load_checkpoint(tiny_checkpoint)[1]["meta"]["test_objects"]
    return procedural_set.object_indices(names)


def test_pairs_in_rotation_out(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory()
    h.collect(QuaternionStamped, "/circlat/rotation")
    h.collect(Float64, "/circlat/grasp_angle")
    h.collect(Vector3Stamped, "/circlat/confidence")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ps, objs = procedural_set, held_out(tiny_checkpoint, procedural_set)
    rng = np.random.default_rng(0)
    truth = {}
    for i in range(24):
        o, p, s = int(objs[i % len(objs)]), int(rng.integers(36)), int(rng.integers(36))
        t = 1_000_000_000 + i * 50_000_000
        truth[t] = float(wrap_pi(2 * math.pi * s / 36))
        ref.publish(image_msg(ps.images[o, p], t))
        cur.publish(image_msg(ps.images[o, (p + s) % 36], t, encoding="bgr8"))
        # one pair at a time, so that none is dropped for being behind
        assert h.wait_for(lambda i=i: len(h.received["/circlat/rotation"]) >= i + 1)
    got = h.received["/circlat/rotation"]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert sorted(stamps) == sorted(truth)  # outputs carry the inputs' stamps
    err = np.degrees(np.abs([wrap_pi(rep103_to_image(quat_yaw(m.quaternion)) - truth[s]) for m, s in zip(got, stamps)]))
    assert np.median(err) < 10 and np.mean(err < 20) > 0.8, err
    assert all(-math.pi / 2 <= m.data < math.pi / 2 for m in h.received["/circlat/grasp_angle"])
    assert h.wait_for(lambda: len(h.received["/circlat/confidence"]) >= 24)
    assert all(-1.0 <= m.vector.x <= 1.0 + 1e-6 for m in h.received["/circlat/confidence"])
    d = h.node.diagnostics()
    assert d["pairs_processed"] == 24 and d["pairs_dropped"] == 0 and d["decode_errors"] == 0


def publish_pairs(h, ref, cur, ims, shifts) -> None:
    """Pairs (ims[0], ims[s]) stamped 1 s, 2 s, ..., each answered on /circlat/rotation before the next."""
    for i, s in enumerate(shifts):
        ref.publish(image_msg(ims[0], (i + 1) * 10**9))
        cur.publish(image_msg(ims[s], (i + 1) * 10**9))
        assert h.wait_for(lambda i=i: len(h.received["/circlat/rotation"]) >= i + 1)


def answers_as_the_torch_estimator(h, tiny_checkpoint, procedural_set) -> None:
    """Three pairs of a held-out object over DDS: each published yaw is the one the torch Estimator
    computes for the same pair."""
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    shifts = (3, 9, 20)
    got, _ = published_yaws_and_confidences(h, ims, shifts)
    expected = Estimator(tiny_checkpoint).estimate([ims[0]] * 3, [ims[s] for s in shifts]).yaw
    np.testing.assert_allclose(np.asarray(wrap_pi(got - expected), float), 0.0, atol=1e-4)


def test_runtime_onnx_answers_with_the_torch_estimate(harness_factory, tiny_checkpoint, procedural_set):
    """runtime:=onnx: the encoder under ONNX Runtime, over DDS; each published yaw is the one the
    torch Estimator computes for the same pair."""
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    h = harness_factory(runtime="onnx")
    assert h.node.pipeline.estimator.runtime == "onnx"
    answers_as_the_torch_estimator(h, tiny_checkpoint, procedural_set)


def test_spin_wait_answers_with_the_estimators_estimate(harness_factory, tiny_checkpoint, procedural_set):
    """spin_wait_ms: the inference thread polls between pairs (node_worker); over DDS each pair is still
    answered, with the yaw the Estimator computes for it, and the worker is set to poll that long."""
    h = harness_factory(spin_wait_ms=50.0)
    assert h.node.worker.spin_s == pytest.approx(0.05)
    answers_as_the_torch_estimator(h, tiny_checkpoint, procedural_set)


def published_yaws_and_confidences(h, ims, shifts) -> tuple[np.ndarray, np.ndarray]:
    """Publish the pairs (ims[0], ims[s]) over DDS and read back each published yaw (image
    convention) and confidence x."""
    h.collect(QuaternionStamped, "/circlat/rotation")
    h.collect(Vector3Stamped, "/circlat/confidence")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    publish_pairs(h, ref, cur, ims, shifts)
    got = [rep103_to_image(quat_yaw(m.quaternion)) for m in h.received["/circlat/rotation"]]
    return np.array(got, float), np.array([m.vector.x for m in h.received["/circlat/confidence"]])


def test_placement_search_answers_with_the_estimators_searched_estimate(harness_factory, procedural_set, tmp_path):
    """The shipped object-centred default exported with placement_search 9 (``circlat export --set``: the
    node takes no inference knob), over DDS: each published yaw and confidence is what the Estimator's
    search gives for the same pair."""
    from ros2_circlat.checkpoint import export_checkpoint
    from ros2_circlat.resources import default_model_path

    searched = tmp_path / "searched.pt"
    export_checkpoint(default_model_path(), searched, {"placement_search": "9"})
    h = harness_factory(model_path=str(searched), accuracy="fast")
    assert h.node.pipeline.estimator.cfg.inference.placement_search == 9
    ims, shifts = procedural_set.images[0], (3, 9, 20)
    got, conf = published_yaws_and_confidences(h, ims, shifts)
    est = Estimator(searched)  # another checkpoint than the default: no second opinion, as the node runs it
    res = est.estimate([ims[0]] * 3, [ims[s] for s in shifts])
    assert res.placement is not None and res.placement.shape == (3, 2)
    np.testing.assert_allclose(np.asarray(wrap_pi(got - res.yaw), float), 0.0, atol=1e-4)
    calibrated = [Calibration.of(est)("none", "fast", float(c)) for c in res.confidence]  # the checkpoint's map
    np.testing.assert_allclose(conf, calibrated, atol=1e-5)


def test_accuracy_auto_runs_the_accurate_path_on_a_slow_stream(harness_factory, procedural_set):
    """accuracy:=auto (the default) on the shipped object-centred default, pairs every 0.6 s over DDS: each
    published yaw and confidence is what the Estimator's accurate path (mask_rotations 4, verify_candidates
    6: registration, then eq. 7) gives for the same pair, and /diagnostics counts every pair as accurate."""
    from ros2_circlat.pipeline import ACCURATE_SETTINGS
    from ros2_circlat.resources import default_model_path

    h = harness_factory(model_path=str(default_model_path()))
    assert h.node.pipeline.accurate is not None and h.node.pipeline.accurate.cfg.inference.verify_candidates == 6
    h.collect(QuaternionStamped, "/circlat/rotation")
    h.collect(Vector3Stamped, "/circlat/confidence")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ims, shifts = procedural_set.images[0], (3, 9, 20)
    for i, s in enumerate(shifts):  # a 0.6 s frame period, as a slow camera's
        t_next = time.monotonic() + 0.6
        ref.publish(image_msg(ims[0], (i + 1) * 10**9))
        cur.publish(image_msg(ims[s], (i + 1) * 10**9))
        assert h.wait_for(lambda i=i: len(h.received["/circlat/rotation"]) >= i + 1)
        h.wait_for(lambda t_next=t_next: time.monotonic() >= t_next)
    got = [rep103_to_image(quat_yaw(m.quaternion)) for m in h.received["/circlat/rotation"]]
    conf = [m.vector.x for m in h.received["/circlat/confidence"]]
    est = Estimator(
        default_model_path(), second_opinion="circlat_tabletop.pt", inference=ACCURATE_SETTINGS
    )  # as the node
    res = [est.estimate([ims[0]], [ims[s]]) for s in shifts]  # one pair at a time, as the node does
    np.testing.assert_allclose(np.asarray(wrap_pi(np.array(got) - [r.yaw[0] for r in res]), float), 0.0, atol=1e-4)
    np.testing.assert_allclose(
        conf, [Calibration.of(est)("none", "accurate", float(r.confidence[0])) for r in res], atol=1e-5
    )
    d = h.node.diagnostics()
    assert d["accuracy"] == "auto" and d["accurate_pairs"] == 3 and d["fast_pairs"] == 0, d
    assert d["accurate_ms"] > 0 and d["pair_period_ms"] >= 500, d


def test_camera_elevation_selects_the_shipped_side_model_and_it_answers(harness_factory, procedural_set):
    h = harness_factory(model_path="", camera_elevation_deg=45.0)
    assert h.node.p["model_path"].endswith("models/circlat_n3.pt")  # the 50-degree camera's model
    assert h.node.pipeline.estimator.cfg.channels == 1 and h.node.pipeline.estimator.R == 72  # what that file carries
    h.collect(QuaternionStamped, "/circlat/rotation")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    for i in range(2):
        t = 2_000_000_000 + i * 50_000_000
        ref.publish(image_msg(procedural_set.images[0, 0], t))
        cur.publish(image_msg(procedural_set.images[0, 3], t))
        assert h.wait_for(lambda i=i: len(h.received["/circlat/rotation"]) >= i + 1)
    assert all(np.isfinite(quat_yaw(m.quaternion)) for m in h.received["/circlat/rotation"])


def test_a_body_of_revolution_gets_confidence_0_and_no_estimate_from_the_70_degree_model(harness_factory, tmp_path):
    """Over DDS: a pair of a rendered body of revolution (two turntable poses, the same view) is
    answered with confidence 0, counted as unobservable and, under confidence_threshold:=0.3, not
    published as a rotation; a catalogue object's pair is published as before."""
    pytest.importorskip("pybullet")
    from ros2_circlat.data.apc import build_apc_proc
    from ros2_circlat.data.synth import render_scans

    scan = render_scans(tmp_path / "scan", 1, "4", 4, seed=21, workers=1, progress=False, revolution=1)
    ps = build_apc_proc(scan, "N4", poses=4, n_test=1, progress=False)[4]
    rev, other = ps.images[ps.objects.index("rev_000")], ps.images[ps.objects.index("synth_000")]
    h = harness_factory(model_path="", camera_elevation_deg=70.0, confidence_threshold=0.3)
    h.collect(QuaternionStamped, "/circlat/rotation")
    h.collect(Vector3Stamped, "/circlat/confidence")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    for i, views in enumerate((rev, other)):
        t = 3_000_000_000 + i * 50_000_000
        ref.publish(image_msg(views[0], t))
        cur.publish(image_msg(views[1], t))
        assert h.wait_for(lambda i=i: len(h.received["/circlat/confidence"]) >= i + 1)
    conf = {m.header.stamp.nanosec: m.vector.x for m in h.received["/circlat/confidence"]}
    assert conf[0] == 0.0 and conf[50_000_000] > 0.3
    assert h.wait_for(lambda: len(h.received["/circlat/rotation"]) >= 1)
    # both pairs done; one publisher, in order: a rotation of the first would have come before the second's
    assert h.wait_for(lambda: h.node.diagnostics()["pairs_processed"] == 2)
    assert [m.header.stamp.nanosec for m in h.received["/circlat/rotation"]] == [50_000_000]
    d = h.node.diagnostics()
    assert d["unobservable"] == 1 and d["low_confidence"] == 1 and d["pairs_processed"] == 2


def test_bag_played_over_dds_reaches_the_node(harness_factory, tiny_checkpoint, procedural_set, tmp_path):
    from ros2_circlat.bag.play import play
    from ros2_circlat.bag.read import iter_triples
    from ros2_circlat.bag.write import make_bag

    bag = make_bag(procedural_set, tmp_path / "pairs", pairs=15, rate=20.0, progress=False)
    truth = {t.stamp_ns: t.yaw for t in iter_triples(bag)}
    # a replay lets pairs wait and loses none (README): reliable inputs, a queue for the encoder's slow first calls
    h = harness_factory(max_pending=64, reliable=True)
    h.collect(QuaternionStamped, "/circlat/rotation")
    sent = play(bag, rate=0.25, node=h.peer, wait_subscribers=10.0)  # 5 pairs/s
    assert sent == 45
    # every pair is answered or, if inference fell behind, counted as dropped
    assert h.wait_for(lambda: len(h.received["/circlat/rotation"]) + h.node.diagnostics()["pairs_dropped"] >= 15)
    got = {
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: rep103_to_image(quat_yaw(m.quaternion))
        for m in h.received["/circlat/rotation"]
    }
    assert set(got) <= set(truth) and len(got) == 15, h.node.diagnostics()
    err = np.degrees(np.abs([wrap_pi(got[t] - truth[t]) for t in got]))
    assert np.median(err) < 10


def test_bag_replayed_with_loop_is_answered_in_every_loop(harness_factory, procedural_set, tmp_path):
    """`bag play --loop` starts again at the first stamp: the node must answer loop 2 as loop 1."""
    from ros2_circlat.bag.play import play
    from ros2_circlat.bag.write import make_bag

    bag = make_bag(procedural_set, tmp_path / "loop", pairs=6, rate=10.0, progress=False)
    # a replay lets pairs wait and loses none (README): reliable inputs, a queue for the encoder's slow first calls
    h = harness_factory(max_pending=64, reliable=True)
    h.collect(QuaternionStamped, "/circlat/rotation")
    sent = {"n": 0}
    counted = h.peer  # play publishes on the harness's peer node

    def stop():
        sent["n"] += 1
        return sent["n"] > 2 * 18  # two loops of 18 messages (6 pairs x reference, current, truth)

    play(bag, rate=0.5, node=counted, wait_subscribers=10.0, loop=True, stop=stop)

    def accounted():  # every pair answered, or its two images counted as unpaired or late
        d = h.node.diagnostics()
        lost = (d["unpaired_dropped"] + d["late_dropped"]) / 2
        return len(h.received["/circlat/rotation"]) + d["pairs_dropped"] + lost >= 12

    assert h.wait_for(accounted)
    d = h.node.diagnostics()
    assert d["stamp_resets"] == 1 and d["pairs_dropped"] == 0, d
    # the second loop answered too (6 of 12 before the reset existed); at the loop's seam the two image
    # topics can cross in DDS and cost the pairs there (seen: 1 or 2, unpaired_dropped + late_dropped 2-4)
    assert len(h.received["/circlat/rotation"]) >= 10, d


def test_reference_mode_and_trigger(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory(mode="reference")
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    o = int(held_out(tiny_checkpoint, procedural_set)[0])
    ims = procedural_set.images[o]
    ref.publish(image_msg(ims[0], 1))
    assert h.wait_for(lambda: h.node.inputs.reference_pending is not None)
    for k, s in enumerate((3, 9, 18)):
        cur.publish(image_msg(ims[s], 10 + k))
        assert h.wait_for(lambda k=k: len(h.received["/circlat/yaw"]) == k + 1)
    est = np.array([m.data for m in h.received["/circlat/yaw"]])
    # the node publishes exactly what the estimator computes offline against the one reference
    expected = Estimator(tiny_checkpoint).estimate([ims[0]] * 3, [ims[3], ims[9], ims[18]]).yaw
    assert np.allclose(wrap_pi(rep103_to_image(est) - expected), 0, atol=1e-5), (np.degrees(est), np.degrees(expected))
    cli = h.peer.create_client(Trigger, "/circlat/circlat_node/capture_reference")
    assert cli.wait_for_service(timeout_sec=30.0)  # discovery on busy cores (a wait, not a sleep)
    fut = cli.call_async(Trigger.Request())
    assert h.wait_for(fut.done, 5.0) and fut.result().success
    cur.publish(image_msg(ims[9], 100))  # becomes the new reference: no output
    assert h.wait_for(lambda: h.node.inputs.reference_pending is not None)
    cur.publish(image_msg(ims[18], 101))  # 90 degrees from the new reference
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) >= 4)
    assert len(h.received["/circlat/yaw"]) == 4
    expected = Estimator(tiny_checkpoint).estimate([ims[9]], [ims[18]]).yaw[0]  # against the new reference
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][-1].data) - expected)) < 1e-5


def test_runtime_parameters(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory()
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    ref.publish(image_msg(ims[0], 5))
    cur.publish(image_msg(ims[6], 5))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    r = h.node.set_parameters([Parameter("angle_offset", value=0.5), Parameter("axis_sign", value=-1)])
    assert all(x.successful for x in r)
    ref.publish(image_msg(ims[0], 6))
    cur.publish(image_msg(ims[6], 6))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 2)
    a, b = (m.data for m in h.received["/circlat/yaw"])
    assert abs(wrap_pi(b - (-a + 0.5))) < 1e-6  # took effect immediately
    bad = h.node.set_parameters([Parameter("slop", value=-1.0)])[0]
    assert not bad.successful and "slop" in bad.reason
    ro = h.node.set_parameters([Parameter("model_path", value="/x.pt")])[0]
    assert not ro.successful and "set it while the node is unconfigured (it is active" in ro.reason
    assert h.node.set_parameters([Parameter("slop", value=0.02)])[0].successful
    ref.publish(image_msg(ims[0], 7_000_000_000))
    cur.publish(image_msg(ims[6], 7_010_000_000))  # 10 ms apart
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 3)


def test_malformed_messages_are_counted_and_survived(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory(qos_depth=1000)  # a burst waits in the subscription queue: none lost to timing
    h.collect(Float64, "/circlat/yaw")
    h.collect(DiagnosticArray, "/diagnostics")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    n = 100  # of each kind; this DDS delivers them here at 40-60 ms each: one burst well within its wait
    for i in range(n):
        m = image_msg(procedural_set.images[0, 0], 2 + i)
        m.encoding = "yuv422_weird"
        ref.publish(m)
        m = image_msg(procedural_set.images[0, 0], 2 + i)
        m.step = 3  # smaller than a row
        cur.publish(m)
        m = image_msg(procedural_set.images[0, 0], 2 + i)
        m.data = bytes(m.data)[: len(m.data) // 2]
        ref.publish(m)
    assert h.wait_for(lambda: h.node.diagnostics()["decode_errors"] >= 3 * n, timeout=60)
    d = h.node.diagnostics()
    assert d["errors_encoding"] == n and d["errors_size"] == n and d["errors_truncated"] == n
    ims = procedural_set.images[0]
    # a blank pair (a lens cap: levels 3..9 of 255, under min_level_range 12) is counted, not estimated
    dark = np.random.default_rng(0).integers(3, 10, ims[0].shape).astype(np.uint8)
    ref.publish(image_msg(dark, 9 * 10**9))
    cur.publish(image_msg(dark, 9 * 10**9))
    assert h.wait_for(lambda: h.node.diagnostics()["blank_views"] == 2)
    ref.publish(image_msg(ims[0], 10**10))
    cur.publish(image_msg(ims[3], 10**10))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)  # still serving; the blank pair got none
    assert h.wait_for(
        lambda: any(
            kv.key == "decode_errors" and int(kv.value) >= 3 * n
            for a in h.received["/diagnostics"]
            for s in a.status
            for kv in s.values
        )
    )


def test_unpaired_late_and_dropped_are_counted(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory(queue_size=5)
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ims = procedural_set.images[0]
    for i in range(8):  # references nobody pairs: the queue of 5 overflows
        ref.publish(image_msg(ims[0], 100 + i))
    assert h.wait_for(lambda: h.node.diagnostics()["unpaired_dropped"] == 3)  # all 8 in
    ref.publish(image_msg(ims[0], 1000))
    cur.publish(image_msg(ims[2], 1000))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    cur.publish(image_msg(ims[2], 500))  # older than the last pair: late
    assert h.wait_for(lambda: h.node.diagnostics()["late_dropped"] == 1)
    d = h.node.diagnostics()
    assert d["unpaired_dropped"] == 8  # 3 overflowed, 5 superseded by the pair at 1000
    # a burst far faster than inference: only the newest pairs are processed, the rest counted
    for i in range(60):
        t = 2000 + i
        ref.publish(image_msg(ims[0], t))
        cur.publish(image_msg(ims[5], t))

    def accounted(d):  # a pair is processed, dropped for being behind, or (reordered burst) unpaired
        return d["pairs_processed"] + d["pairs_dropped"] + (d["unpaired_dropped"] - 8)

    # every pair accounted for, and the newest of the burst answered (it may still be in the worker
    # when the others are counted)
    assert h.wait_for(lambda: accounted(d := h.node.diagnostics()) >= 61 and d["pairs_processed"] >= 2, 30)
    d = h.node.diagnostics()
    assert d["pairs_processed"] + d["pairs_dropped"] <= 61


def test_library_mode(harness_factory, tiny_checkpoint, procedural_set, tmp_path):
    from ros2_circlat.cli import main

    ds = tmp_path / "ds"
    procedural_set.save(ds)
    lib = tmp_path / "lib.npz"
    assert main(["library", "build", "--checkpoint", str(tiny_checkpoint), "--images", str(ds), "--out", str(lib)]) == 0
    o = int(held_out(tiny_checkpoint, procedural_set)[0])
    name = procedural_set.objects[o]
    h = harness_factory(mode="library", library_path=str(lib), object_id=name)
    h.collect(Float64, "/circlat/yaw")
    cur = h.publisher(Image, CUR)
    h.wait_matched([cur])
    cur.publish(image_msg(procedural_set.images[o, 9], 42))  # 90 degrees from the stored default pose
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    # the node publishes exactly what the estimator computes offline against the stored default pose
    expected = Estimator(tiny_checkpoint).estimate([procedural_set.images[o, 0]], [procedural_set.images[o, 9]]).yaw[0]
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - expected)) < 1e-5
    bad = h.node.set_parameters([Parameter("object_id", value="no_such_object")])[0]
    assert not bad.successful and "not in the library" in bad.reason


def test_compressed_transport(harness_factory, tiny_checkpoint, procedural_set):
    import cv2
    from sensor_msgs.msg import CompressedImage

    h = harness_factory(image_transport="compressed")  # image_transport's own parameter name
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(CompressedImage, REF + "/compressed"), h.publisher(CompressedImage, CUR + "/compressed")
    h.wait_matched([ref, cur])
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    for pub, im in ((ref, ims[0]), (cur, ims[6])):
        m = CompressedImage(format="png", data=cv2.imencode(".png", cv2.cvtColor(im, cv2.COLOR_RGB2BGR))[1].tobytes())
        m.header.stamp.sec = 3
        pub.publish(m)
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    assert abs(math.degrees(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - math.pi / 3))) < 20
    m = CompressedImage(format="jpeg", data=b"garbage")
    ref.publish(m)
    assert h.wait_for(lambda: h.node.diagnostics()["errors_truncated"] == 1)


def test_node_subprocess_with_params_file(tiny_checkpoint, tmp_path):
    import os
    import subprocess
    import sys

    import rclpy.executors

    params = tmp_path / "p.yaml"  # keyed /** as the shipped file: it applies to a renamed node too
    params.write_text(f"/**:\n  ros__parameters:\n    model_path: {tiny_checkpoint}\n    mode: reference\n")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ros2_circlat.cli",
            "node",
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            "slop:=0.01",
            "-r",
            "__node:=renamed",
            "-r",
            "__ns:=/arm",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ),
    )
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        peer = rclpy.create_node("probe", context=ctx)
        cli = peer.create_client(Trigger, "/arm/renamed/capture_reference")
        assert cli.wait_for_service(timeout_sec=30.0)  # reference mode came from the params file
        fut = cli.call_async(Trigger.Request())
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(peer)
        ex.spin_until_future_complete(fut, timeout_sec=10.0)
        assert fut.result().success
        peer.destroy_node()
        rclpy.shutdown(context=ctx)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert "mode reference" in out and "Traceback" not in out
    # the effective settings, the checkpoint's where no parameter overrides them
    assert "accuracy auto (one pass only: no accurate path for this model or mode)" in out
    assert "one pass: mask_rotations 1, placement_search 1, grid_radius rms, verify_candidates 0" in out


def wide_frame(img, x0, y0, h=96, w=128):
    """The object image pasted at (x0, y0) of a larger black camera frame."""
    f = np.zeros((h, w, 3), np.uint8)
    f[y0 : y0 + img.shape[0], x0 : x0 + img.shape[1]] = img
    return f


def crop_setup(harness_factory, crop, side_type, suffix, **params):
    """A node in crop mode, yaw collected, publishers of both images and both side inputs, matched."""
    h = harness_factory(crop=crop, crop_scale=1.0, **params)
    h.collect(Float64, "/circlat/yaw")
    pubs = [
        h.publisher(Image, REF),
        h.publisher(Image, CUR),
        h.publisher(side_type, REF + suffix),
        h.publisher(side_type, CUR + suffix),
    ]
    h.wait_matched(pubs)
    return (h, *pubs)


def test_crop_roi_mode_cuts_the_object_out_of_wide_frames(harness_factory, tiny_checkpoint, procedural_set):
    from sensor_msgs.msg import RegionOfInterest

    h, ref, cur, rref, rcur = crop_setup(harness_factory, "roi", RegionOfInterest, "/roi")
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    rref.publish(RegionOfInterest(x_offset=70, y_offset=20, width=32, height=32))
    rcur.publish(RegionOfInterest(x_offset=5, y_offset=50, width=32, height=32))
    assert h.wait_for(lambda: None not in h.node.inputs.rois.values())
    ref.publish(image_msg(wide_frame(ims[0], 70, 20), 7))
    cur.publish(image_msg(wide_frame(ims[6], 5, 50), 7))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    # a square ROI at crop_scale 1 is exactly the pasted image: the estimate of the bare images
    expected = Estimator(tiny_checkpoint).estimate([ims[0]], [ims[6]]).yaw[0]
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - expected)) < 1e-5
    assert h.node.diagnostics()["crop_missing"] == 0


def test_crop_mask_mode_pairs_masks_by_stamp(harness_factory, tiny_checkpoint, procedural_set):
    h, ref, cur, mref, mcur = crop_setup(harness_factory, "mask", Image, "/mask")
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]

    def mask(x0, y0):
        m = np.zeros((96, 128), np.uint8)
        m[y0 : y0 + 32, x0 : x0 + 32] = 255
        return m

    mref.publish(image_msg(mask(70, 20), 9, encoding="mono8"))  # mask before its image
    ref.publish(image_msg(wide_frame(ims[0], 70, 20), 9))
    cur.publish(image_msg(wide_frame(ims[9], 5, 50), 9))
    assert h.wait_for(lambda: "current" in h.node.stats.t_last_image)  # (the node's callbacks run one at a time)
    mcur.publish(image_msg(mask(5, 50), 9, encoding="mono8"))  # mask after its image
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    from ros2_circlat.classical import PeerView, peer_check
    from ros2_circlat.imaging import crop_silhouette

    # the model on the bare images, then the peer check's vote with the silhouettes as the second peer
    yaw = float(Estimator(tiny_checkpoint).estimate([ims[0]], [ims[9]]).yaw[0])
    sil = (PeerView(crop_silhouette(mask(70, 20), 1.0)), PeerView(crop_silhouette(mask(5, 50), 1.0)))
    expected = peer_check(yaw, "mask", ims[0], ims[9], sil).yaw
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - expected)) < 1e-5
    mref.publish(image_msg(np.zeros((96, 128), np.uint8), 10, encoding="mono8"))  # empty mask: counted, no output
    ref.publish(image_msg(wide_frame(ims[0], 70, 20), 10))
    assert h.wait_for(lambda: h.node.diagnostics()["crop_errors"] == 1, 5.0)


def test_crop_depth_mode_finds_the_object_standing_out_of_the_table(harness_factory, tiny_checkpoint, procedural_set):
    """crop:=depth over DDS: 32FC1 and 16UC1 depth images of a tilted table with a block on it (where the
    object image is pasted) give the block's mask, so the estimate is that of the bare images; a depth
    image with no return is counted under errors_depth, never published."""
    h, ref, cur, dref, dcur = crop_setup(harness_factory, "depth", Image, "/depth")
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    vv, uu = np.mgrid[0:96, 0:128]
    table = 1.0 / (1 / 0.7 + 3e-4 * uu - 5e-4 * vv)

    def depth(x0, y0, encoding):
        d = table.copy()
        d[y0 : y0 + 32, x0 : x0 + 32] -= 0.03  # a 3 cm block under the pasted object
        if encoding == "16UC1":
            d = np.round(d * 1000).astype(np.uint16)
        m = Image(height=96, width=128, encoding=encoding, is_bigendian=0, step=128 * (4 if encoding == "32FC1" else 2))
        m.data = d.astype(np.float32 if encoding == "32FC1" else np.uint16).tobytes()
        m.header.stamp.sec = 11
        return m

    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import CameraInfo

    h.collect(Vector3Stamped, "/circlat/confidence")
    h.collect(PoseStamped, "/circlat/pose")
    info = h.publisher(CameraInfo, "/circlat/current/camera_info")  # beside current/image_raw
    h.wait_matched([info])
    info.publish(CameraInfo(width=128, height=96, k=[150.0, 0.0, 63.5, 0.0, 160.0, 47.5, 0.0, 0.0, 1.0]))
    assert h.wait_for(lambda: h.node.inputs.intrinsics == (150.0, 160.0, 63.5, 47.5))
    dref.publish(depth(70, 20, "32FC1"))
    ref.publish(image_msg(wide_frame(ims[0], 70, 20), 11 * 10**9))
    cur.publish(image_msg(wide_frame(ims[9], 5, 50), 11 * 10**9))
    dcur.publish(depth(5, 50, "16UC1"))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1 and len(h.received["/circlat/confidence"]) == 1)
    # the pose sits at the block's top: the mean of its pixels (x 5..36, y 50..81) back-projected
    assert h.wait_for(lambda: len(h.received["/circlat/pose"]) == 1)
    z = np.round((table[50:82, 5:37] - 0.03) * 1000) / 1000  # the 16UC1 depth, in metres
    want = (((uu[50:82, 5:37] - 63.5) * z / 150).mean(), ((vv[50:82, 5:37] - 47.5) * z / 160).mean(), z.mean())
    p = h.received["/circlat/pose"][0].pose.position
    assert (p.x, p.y, p.z) == pytest.approx(want, abs=0.002), ((p.x, p.y, p.z), want)
    res = Estimator(tiny_checkpoint).estimate([ims[0]], [ims[9]])
    # peer_check (its factor has known-value tests in test_classical.py): the confidence times the
    # agreement with polar correlation on the two crops and on the two height maps' crops
    from ros2_circlat.depth import depth_metres, object_from_depth
    from ros2_circlat.imaging import crop_mask

    hs = []
    for x0, y0, enc in ((70, 20, "32FC1"), (5, 50, "16UC1")):
        mask, height = object_from_depth(depth_metres(depth(x0, y0, enc)))
        hs.append(crop_mask(height, mask, 1.0))
    factor, angles = peer_agreement(float(res.yaw[0]), [(ims[0], ims[9]), tuple(hs)])
    # the estimate of the bare images, outvoted by the two peers or turned by half a turn as they say
    want = fuse_peers(float(res.yaw[0]), *angles)[0]
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - want)) < 1e-5
    assert h.received["/circlat/confidence"][0].vector.x == pytest.approx(
        res.confidence[0] * factor, rel=1e-4, abs=1e-9
    )
    blank = depth(70, 20, "32FC1")
    blank.data = np.full((96, 128), np.nan, np.float32).tobytes()
    dref.publish(blank)
    assert h.wait_for(lambda: h.node.diagnostics()["errors_depth"] == 1, 5.0)
    assert h.node.diagnostics()["crop_errors"] == 1 and len(h.received["/circlat/yaw"]) == 1


def test_crop_grabcut_mode_cuts_the_object_out_of_its_box_or_the_frames_centre(harness_factory, tiny_checkpoint):
    """crop:=grabcut over DDS: the reference side's object found by GrabCut in its ROI (off-centre), the
    current side's in the frame's centre (no ROI): the estimate is the model's on those two crops and
    the peers' vote (colours, silhouettes), the confidence times their agreement and the masks' sizes'; a frame of one
    colour is counted under errors_grabcut, never published."""
    from sensor_msgs.msg import RegionOfInterest
    from test_grabcut import scene

    from ros2_circlat.grabcut import area_agreement, object_from_box
    from ros2_circlat.imaging import crop_mask, crop_silhouette

    # grabcut_seed model: the tiny model's own head, which it has not: the frame's centre
    h, ref, cur, rref, _ = crop_setup(harness_factory, "grabcut", RegionOfInterest, "/roi", grabcut_seed="model")
    h.collect(Vector3Stamped, "/circlat/confidence")
    a, _ = scene(96, 128, 30, 30, 14, deg=20)
    b, _ = scene(96, 128, 64, 48, 14, deg=55)
    rref.publish(RegionOfInterest(x_offset=5, y_offset=5, width=50, height=50))
    assert h.wait_for(lambda: h.node.inputs.rois["reference"] is not None)
    ref.publish(image_msg(a, 12))
    cur.publish(image_msg(b, 12))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1 and len(h.received["/circlat/confidence"]) == 1)
    ma, mb = object_from_box(a, (5, 5, 50, 50)), object_from_box(b)
    ca, cb = crop_mask(a, ma, 1.0), crop_mask(b, mb, 1.0)
    res = Estimator(tiny_checkpoint).estimate([ca], [cb])
    # the two peers (colours, silhouettes) vote, the confidence times their agreement and the sizes'
    factor, angles = peer_agreement(float(res.yaw[0]), [(ca, cb), (crop_silhouette(ma, 1.0), crop_silhouette(mb, 1.0))])
    # with grabcut the silhouettes set the half turn
    want = fuse_peers(float(res.yaw[0]), angles[0], angles[1], shape_turns=True)[0]
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - want)) < 1e-5
    factor *= area_agreement((ma > 0).mean(), (mb > 0).mean())
    assert h.received["/circlat/confidence"][0].vector.x == pytest.approx(
        res.confidence[0] * factor, rel=1e-4, abs=1e-9
    )
    cur.publish(image_msg(np.full((96, 128, 3), 90, np.uint8), 13))
    assert h.wait_for(lambda: h.node.diagnostics()["errors_grabcut"] == 1, 5.0)
    assert h.node.diagnostics()["crop_errors"] == 1 and len(h.received["/circlat/yaw"]) == 1


def test_crop_grabcut_without_an_roi_is_seeded_by_the_table_top_models_mask_head(harness_factory):
    """crop:=grabcut over DDS, the default model, no ROI: each view's object is GrabCut seeded by the
    mask head of grabcut_seed (by default the table-top model's), then as with a box: the default
    model on the two crops and the peers' vote."""
    from test_grabcut import scene

    from ros2_circlat.classical import PeerView, peer_check
    from ros2_circlat.grabcut import find_object
    from ros2_circlat.imaging import crop_mask, crop_silhouette
    from ros2_circlat.resources import default_model_path, shipped_file

    h = harness_factory(crop="grabcut", crop_scale=1.0, model_path=str(default_model_path()))
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    (a, ta), (b, tb) = scene(160, 160, 110, 50, 25, deg=20), scene(160, 160, 106, 54, 25, deg=65)
    ref.publish(image_msg(a, 12))
    cur.publish(image_msg(b, 12))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    est = Estimator(default_model_path(), second_opinion="circlat_tabletop.pt")  # second_opinion auto, as the node
    seed = Estimator(shipped_file("models", "circlat_tabletop.pt"))
    ma, mb = (find_object(v, None, seed.object_probability) for v in (a, b))
    for m, t in ((ma, ta), (mb, tb)):
        assert ((m > 0) & t).sum() / ((m > 0) | t).sum() > 0.95  # the part itself (measured 1.0; in the
        # frame's centre 0.90 and 0.97)
    ca, cb = crop_mask(a, ma, 1.0), crop_mask(b, mb, 1.0)
    y = float(est.estimate([ca], [cb]).yaw[0])
    aux = tuple(PeerView(crop_silhouette(m, 1.0), float((m > 0).mean())) for m in (ma, mb))
    want = peer_check(y, "grabcut", ca, cb, aux).yaw
    assert abs(wrap_pi(rep103_to_image(h.received["/circlat/yaw"][0].data) - want)) < 1e-5
    # and it is the part's turn: 45 degrees clockwise on the display (scene() turns with y down)
    assert abs(wrap_pi(want + np.radians(45))) < np.radians(5)


def test_second_opinion_answers_the_pairs_the_default_is_unsure_of(harness_factory):
    """second_opinion auto with the default model over DDS, real renders of the shipped RGB-D bag: a
    pair the default is unsure of (confidence 0.36) is answered by the table-top model (0.82), a sure
    one by the default; each published yaw is the Estimator's with the same second opinion, and
    /diagnostics counts the one."""
    from ros2_circlat.bag.read import iter_triples
    from ros2_circlat.resources import default_model_path, shipped_file

    T = list(iter_triples(shipped_file("bags", "scenes_rgbd")))
    h = harness_factory(model_path=str(default_model_path()), accuracy="fast")
    assert h.node.pipeline.estimator.second is not None and h.node.pipeline.accurate is None
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    alone = Estimator(default_model_path())
    both = Estimator(default_model_path(), second_opinion="circlat_tabletop.pt")
    picks = [39, 0]  # measured: pair 39 the default 0.36, the table-top model 0.82; pair 0 the default sure
    want = []
    for k, i in enumerate(picks):
        r, r0 = both.estimate([T[i].reference], [T[i].current]), alone.estimate([T[i].reference], [T[i].current])
        assert bool(r.second[0]) == (k == 0)  # the table-top model's answer, then the default's own
        assert (abs(wrap_pi(r.yaw[0] - r0.yaw[0])) > 1e-6) == (k == 0)
        want.append(float(r.yaw[0]))
        ref.publish(image_msg(T[i].reference, (k + 1) * 10**9))
        cur.publish(image_msg(T[i].current, (k + 1) * 10**9))
        assert h.wait_for(lambda k=k: len(h.received["/circlat/yaw"]) >= k + 1)
    got = [rep103_to_image(m.data) for m in h.received["/circlat/yaw"]]
    np.testing.assert_allclose(np.asarray(wrap_pi(np.array(got) - want), float), 0.0, atol=1e-4)
    assert h.node.diagnostics()["second_opinions"] == 1


def test_outputs_carry_the_current_images_header(harness_factory, tiny_checkpoint, procedural_set):
    h = harness_factory(slop=0.05)
    h.collect(QuaternionStamped, "/circlat/rotation")
    h.collect(Vector3Stamped, "/circlat/confidence")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    cur.publish(image_msg(ims[3], 2_000_000_000, frame_id="cam_current"))
    assert h.wait_for(lambda: "current" in h.node.stats.t_last_image)
    ref.publish(image_msg(ims[0], 2_010_000_000, frame_id="cam_reference"))  # completes the pair, within slop
    assert h.wait_for(lambda: len(h.received["/circlat/rotation"]) == 1 and len(h.received["/circlat/confidence"]) == 1)
    for m in (h.received["/circlat/rotation"][0], h.received["/circlat/confidence"][0]):
        assert m.header.frame_id == "cam_current"
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (2, 0)


def test_two_instances_in_two_namespaces_answer_only_their_own_pairs(tiny_checkpoint, procedural_set):
    # max_pending 8: the left node's two pairs arrive back to back, and with the live default (1) the
    # first is dropped when the worker has not taken it yet (seen once in a clean-clone run)
    params = {"model_path": str(tiny_checkpoint), "reliable": True, "qos_depth": 100, "max_pending": 8}
    left, right = Harness(params, namespace="left"), Harness(params, namespace="right")
    try:
        for h in (left, right):
            for ns in ("left", "right"):
                h.collect(Float64, f"/{ns}/yaw")
        pubs = {
            ns: (left.publisher(Image, f"/{ns}/reference/image_raw"), left.publisher(Image, f"/{ns}/current/image_raw"))
            for ns in ("left", "right")
        }
        left.wait_matched([p for pair in pubs.values() for p in pair])
        # and the other way: both nodes' outputs discovered by the listener, and both peers' listeners
        # by each node (an output nobody is known to hear is not published: node_outputs.Outputs._wanted;
        # each yaw topic has two, one per harness), so no answer is lost to discovery on a busy machine
        assert left.wait_for(
            lambda: (
                all(left.peer.count_publishers(f"/{ns}/yaw") > 0 for ns in ("left", "right"))
                and all(h.node.out.pubs["yaw"].get_subscription_count() >= 2 for h in (left, right))
            ),
            timeout=20,
        )
        ims = procedural_set.images[0]
        for k, ns in enumerate(("left", "left", "right")):
            ref, cur = pubs[ns]
            ref.publish(image_msg(ims[0], (k + 1) * 10**9))
            cur.publish(image_msg(ims[3], (k + 1) * 10**9))
        assert left.wait_for(lambda: len(left.received["/left/yaw"]) == 2 and len(left.received["/right/yaw"]) == 1)
        # no cross-talk: each node processed its own pairs only (an extra one would be counted here first)
        assert left.node.diagnostics()["pairs_processed"] == 2 and right.node.diagnostics()["pairs_processed"] == 1
        assert len(left.received["/left/yaw"]) == 2 and len(left.received["/right/yaw"]) == 1
        assert left.node.get_fully_qualified_name() == "/left/circlat_node"
    finally:
        left.close()
        right.close()


def arrow_shape(size=128):
    """An asymmetric grey polygon on black (its turn is unambiguous over 360 degrees)."""
    import cv2

    img = np.zeros((size, size, 3), np.uint8)
    pts = np.array(
        [[40, 54], [80, 54], [80, 40], [100, 64], [80, 88], [80, 74], [52, 74], [52, 92], [40, 92]], np.int32
    )
    cv2.fillPoly(img, [pts], (200, 180, 90))
    cv2.circle(img, (46, 60), 4, (30, 60, 230), -1)
    return img


@pytest.mark.parametrize("axis", ["z", "x"])
def test_rep103_sign_rviz_outputs_and_debug_image_for_a_known_rotation(axis):
    """The current image is the reference turned 60 degrees counter-clockwise on the display (OpenCV's
    positive angle): under REP 103 that is -60 degrees about +z of the optical frame."""
    import cv2
    from geometry_msgs.msg import PoseStamped
    from visualization_msgs.msg import Marker

    from ros2_circlat.resources import default_model_path

    ref_img = arrow_shape()
    M = cv2.getRotationMatrix2D((63.5, 63.5), 60.0, 1.0)  # positive = counter-clockwise on the display
    cur_img = cv2.warpAffine(ref_img, M, (128, 128), flags=cv2.INTER_LINEAR)
    from std_msgs.msg import Bool

    h = Harness({"model_path": str(default_model_path()), "reliable": True, "qos_depth": 100, "axis": axis})
    try:
        for t, topic in (
            (QuaternionStamped, "/circlat/rotation"),
            (PoseStamped, "/circlat/pose"),
            (Marker, "/circlat/marker"),
            (Image, "/circlat/circlat_node/debug_image"),
            (QuaternionStamped, "/circlat/grasp"),
            (Float64, "/circlat/grasp_angle"),
            (Bool, "/circlat/ambiguous"),
            (Vector3Stamped, "/circlat/confidence"),
        ):
            h.collect(t, topic)
        ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
        h.wait_matched([ref, cur])
        ref.publish(image_msg(ref_img, 10**9, frame_id="camera_color_optical_frame"))
        cur.publish(image_msg(cur_img, 10**9, frame_id="camera_color_optical_frame"))
        assert h.wait_for(lambda: all(len(h.received[k]) == 1 for k in h.received))
        q = h.received["/circlat/rotation"][0].quaternion
        comp = {"x": q.x, "y": q.y, "z": q.z}
        assert all(abs(v) < 1e-12 for k, v in comp.items() if k != axis)  # about the chosen axis only
        deg = math.degrees(2 * math.atan2(comp[axis], q.w))
        assert abs(deg - (-60.0)) < 1.5, deg  # measured -59.5 here (0.5 deg off; 3x that)
        # the grasp is the same turn folded to [-90, 90) degrees: -59.5 stays -59.5
        g = h.received["/circlat/grasp"][0].quaternion
        g_deg = math.degrees(2 * math.atan2({"x": g.x, "y": g.y, "z": g.z}[axis], g.w))
        assert abs(g_deg - deg) < 1e-9 and abs(math.degrees(h.received["/circlat/grasp_angle"][0].data) - deg) < 1e-9
        conf = h.received["/circlat/confidence"][0].vector
        assert h.received["/circlat/ambiguous"][0].data is False and conf.z == 0.0 and conf.x > 0.9  # measured 0.94
        pose, marker = h.received["/circlat/pose"][0], h.received["/circlat/marker"][0]
        assert pose.header.frame_id == marker.header.frame_id == "camera_color_optical_frame"
        assert (pose.pose.orientation.x, pose.pose.orientation.z, pose.pose.orientation.w) == (q.x, q.z, q.w)
        assert marker.type == Marker.ARROW and marker.pose.orientation == pose.pose.orientation and marker.scale.x > 0
        dbg = h.received["/circlat/circlat_node/debug_image"][0]
        assert (dbg.height, dbg.width, dbg.encoding) == (192 + 44, 384, "rgb8")
        assert dbg.header.stamp.sec == 1
    finally:
        h.close()


def test_debug_image_is_not_built_without_a_subscriber(harness_factory, procedural_set, monkeypatch):
    import ros2_circlat.node.debug_image as D

    calls = []
    monkeypatch.setattr(D, "annotate", lambda *a, **k: calls.append(1))
    h = harness_factory()
    h.collect(Float64, "/circlat/yaw")
    ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
    h.wait_matched([ref, cur])
    ref.publish(image_msg(procedural_set.images[0, 0], 5))
    cur.publish(image_msg(procedural_set.images[0, 3], 5))
    assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
    assert calls == []


def test_outputs_build_and_publish_only_what_is_subscribed(monkeypatch):
    """Outputs against stand-in publishers (no DDS): with only ``rotation`` subscribed, one
    QuaternionStamped goes out, about z by 0.3 rad (hand-computed: z = sin 0.15, w = cos 0.15), and no
    other message is sent or even built (the Marker is counted); with only ``marker`` subscribed, the
    arrow goes out with that orientation and the pose it is built from stays unsent."""
    from std_msgs.msg import Header

    import ros2_circlat.node.outputs as outputs

    built = []

    class CountedMarker(outputs.Marker):
        def __init__(self, **kw):
            built.append(1)
            super().__init__(**kw)

    monkeypatch.setattr(outputs, "Marker", CountedMarker)

    class Pub:
        def __init__(self, topic):
            self.topic, self.subscribers, self.sent = topic, 0, []

        def get_subscription_count(self):
            return self.subscribers

        def publish(self, msg):
            self.sent.append(msg)

    class Node:
        def create_publisher(self, _type, topic, _qos):
            return Pub(topic)

    def run(listened: str):
        out = outputs.Outputs(Node())
        out.pubs[listened].subscribers = 1
        out.confidence(Header(), 0.9, 0.8, False)
        out.orientation(Header(), "z", 0.3, 0.3)
        out.angles(0.3, 0.3)
        return {k: p.sent for k, p in out.pubs.items() if p.sent}

    sent = run("rotation")
    assert list(sent) == ["rotation"] and len(sent["rotation"]) == 1 and built == []
    q = sent["rotation"][0].quaternion
    assert (q.x, q.y) == (0.0, 0.0) and abs(q.z - math.sin(0.15)) < 1e-12 and abs(q.w - math.cos(0.15)) < 1e-12
    sent = run("marker")
    assert list(sent) == ["marker"] and len(built) == 1
    o = sent["marker"][0].pose.orientation
    assert abs(o.z - math.sin(0.15)) < 1e-12 and abs(o.w - math.cos(0.15)) < 1e-12


def lifecycle_clients(h):
    """(state(), transition(id)) through the node's lifecycle_msgs services, as `ros2 lifecycle` uses them."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    get = h.peer.create_client(GetState, "/circlat/circlat_node/get_state")
    change = h.peer.create_client(ChangeState, "/circlat/circlat_node/change_state")
    # service discovery took over 10 s once in a clean-clone run on 2 busy cores: a wait, not a sleep
    assert get.wait_for_service(timeout_sec=30) and change.wait_for_service(timeout_sec=30)

    def call(cli, req):
        fut = cli.call_async(req)
        assert h.wait_for(fut.done, timeout=30)
        return fut.result()

    def state():
        return call(get, GetState.Request()).current_state.id

    def transition(tid):
        return call(change, ChangeState.Request(transition=Transition(id=tid))).success

    return state, transition


def test_lifecycle_transitions_through_the_lifecycle_services(tiny_checkpoint, procedural_set):
    """autostart:=false: a managed node; configure / activate / deactivate / cleanup / shutdown through
    lifecycle_msgs services, as `ros2 lifecycle set` does; images are answered only while active."""
    from lifecycle_msgs.msg import State, Transition

    h = Harness({"model_path": str(tiny_checkpoint), "reliable": True, "qos_depth": 100, "autostart": False})
    try:
        h.collect(Float64, "/circlat/yaw")
        state, transition = lifecycle_clients(h)
        ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
        assert state() == State.PRIMARY_STATE_UNCONFIGURED and ref.get_subscription_count() == 0
        assert transition(Transition.TRANSITION_CONFIGURE) and state() == State.PRIMARY_STATE_INACTIVE
        assert h.node.pipeline is not None and ref.get_subscription_count() == 0  # model loaded, not listening
        assert transition(Transition.TRANSITION_ACTIVATE) and state() == State.PRIMARY_STATE_ACTIVE
        h.wait_matched([ref, cur])
        ims = procedural_set.images[0]
        ref.publish(image_msg(ims[0], 10**9))
        cur.publish(image_msg(ims[3], 10**9))
        assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
        assert transition(Transition.TRANSITION_DEACTIVATE) and state() == State.PRIMARY_STATE_INACTIVE
        assert h.wait_for(lambda: ref.get_subscription_count() == 0, timeout=10)
        arrived = dict(h.node.stats.counters), h.node.stats.t_last_image.get("current")
        h.collect(Image, CUR)  # a witness: the pair is out on the graph once it has it
        assert h.wait_for(lambda: cur.get_subscription_count() == 1, timeout=10)
        ref.publish(image_msg(ims[0], 2 * 10**9))
        cur.publish(image_msg(ims[3], 2 * 10**9))
        assert h.wait_for(lambda: len(h.received[CUR]) == 1)
        assert len(h.received["/circlat/yaw"]) == 1  # inactive: nothing received, nothing published
        assert (dict(h.node.stats.counters), h.node.stats.t_last_image.get("current")) == arrived
        assert transition(Transition.TRANSITION_CLEANUP) and state() == State.PRIMARY_STATE_UNCONFIGURED
        assert h.node.pipeline is None
        assert transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN) and state() == State.PRIMARY_STATE_FINALIZED
    finally:
        h.close()


def test_lifecycle_reconfigure_after_a_failed_configure(tiny_checkpoint, procedural_set, tmp_path):
    """A managed node whose model_path is wrong: configure fails and /diagnostics says ERROR with the
    reason while it stays unconfigured; `ros2 param set model_path` (settable while unconfigured, as
    every start-up parameter) and configure again load the model; active, it answers; a start-up
    parameter is refused once configured."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from lifecycle_msgs.msg import State, Transition

    missing = tmp_path / "missing.pt"
    h = Harness({"model_path": str(missing), "autostart": False, "reliable": True, "diagnostics_period": 0.2})
    try:
        h.collect(Float64, "/circlat/yaw")
        h.collect(DiagnosticArray, "/diagnostics")
        state, transition = lifecycle_clients(h)

        def status(level, text):
            return any(st.level == level and text in st.message for a in h.received["/diagnostics"] for st in a.status)

        assert h.wait_for(lambda: status(DiagnosticStatus.OK, "unconfigured: not processing images"))
        assert not transition(Transition.TRANSITION_CONFIGURE)
        assert state() == State.PRIMARY_STATE_UNCONFIGURED
        assert h.wait_for(lambda: status(DiagnosticStatus.ERROR, f"configure failed: checkpoint {missing}"))
        assert h.node.set_parameters([Parameter("model_path", value=str(tiny_checkpoint))])[0].successful
        assert transition(Transition.TRANSITION_CONFIGURE) and transition(Transition.TRANSITION_ACTIVATE)
        ref, cur = h.publisher(Image, REF), h.publisher(Image, CUR)
        h.wait_matched([ref, cur])
        ims = procedural_set.images[0]
        ref.publish(image_msg(ims[0], 10**9))
        cur.publish(image_msg(ims[3], 10**9))
        assert h.wait_for(lambda: len(h.received["/circlat/yaw"]) == 1)
        refused = h.node.set_parameters([Parameter("model_path", value=str(missing))])[0]
        assert not refused.successful and "set it while the node is unconfigured (it is active" in refused.reason
    finally:
        h.close()


def test_a_sigint_surfacing_inside_the_start_up_error_handler_still_exits_0(monkeypatch):
    """The race behind a rare clean-clone failure of the test below: SIGINT shuts the context down
    under the constructor (which then raises RCLError "context is invalid"), and the signal's
    KeyboardInterrupt surfaces at the first line of the start-up error handler. That is a stop by
    signal (rc 0), not a traceback."""
    import rclpy

    from ros2_circlat.node import lifecycle as node_mod
    from ros2_circlat.node import main as node_main

    def constructor_under_a_dead_context():
        raise RuntimeError("Failed to create lifecycle state machine: rcl node's context is invalid")

    real_ok, calls = rclpy.ok, []

    def ok_interrupted_once(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return real_ok(*args, **kwargs)

    monkeypatch.setattr(node_mod, "CirclatNode", constructor_under_a_dead_context)
    monkeypatch.setattr(node_main.rclpy, "ok", ok_interrupted_once)
    monkeypatch.setattr(node_main, "_stopped_by_signal", False)
    try:
        rc = node_main.main(["circlat_node", "--ros-args"])
    except KeyboardInterrupt:
        pytest.fail("the KeyboardInterrupt escaped main() (a traceback and rc -2 for the user)")
    assert rc == 0
    assert node_main._stopped_by_signal and len(calls) >= 2  # the handler's check, then leaving the graph
    assert not real_ok()  # the context is shut down: the graph was left


def test_the_programs_sigint_handler_raises_only_until_rclpy_has_its_own(monkeypatch):
    """circlat_node as a program (node_main._sigint): SIGINT is a KeyboardInterrupt until rclpy.init has
    installed its handlers (main sets the flag right after it, before the node is built); from then on
    the Python-level handler does nothing (rclpy's shuts the context down), so no KeyboardInterrupt
    surfaces inside Python code that C++ called, where pybind11 aborts the process (rc -6)."""
    import signal

    import rclpy

    from ros2_circlat.node import lifecycle as node_mod
    from ros2_circlat.node import main as node_main

    monkeypatch.setattr(node_main, "_rclpy_handles_signals", False)
    with pytest.raises(KeyboardInterrupt):
        node_main._sigint(signal.SIGINT, None)
    seen = []

    def constructor_stopped_by_a_signal():
        seen.append(node_main._rclpy_handles_signals)
        assert node_main._sigint(signal.SIGINT, None) is None  # nothing raised while the node is built
        raise KeyboardInterrupt  # as rclpy's shutdown would end it (any stop; main returns 0)

    monkeypatch.setattr(node_mod, "CirclatNode", constructor_stopped_by_a_signal)
    monkeypatch.setattr(node_main, "_stopped_by_signal", False)
    assert node_main.main(["circlat_node", "--ros-args"]) == 0
    assert seen == [True] and not rclpy.ok()


def test_sigint_during_start_up_exits_0_without_a_traceback(tiny_checkpoint):
    """Ctrl-C once the node is in the graph, while it configures (torch's import, the checkpoint)."""
    import os
    import signal
    import sys

    from rosharness import node_process

    argv = [sys.executable, "-m", "ros2_circlat.node", "--ros-args", "-r", "__node:=sigint_target"]
    with node_process(argv + ["-p", f"model_path:={tiny_checkpoint}"], "sigint_probe", dict(os.environ)) as (
        proc,
        probe,
    ):
        deadline = time.monotonic() + 30
        while "sigint_target" not in probe.get_node_names() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the node ended before the signal"
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "error" not in out.lower(), out


def test_pairing_queues_count_every_array_an_item_holds():
    """max_queue_mb bounds what waits for pairing: with crop:=depth an item carries the crop and its
    height map, and a mask pairer holds (mask, height map); each array counts."""
    from ros2_circlat.node.inputs import item_bytes

    img, h = np.zeros((10, 20, 3), np.uint8), np.zeros((10, 20), np.uint8)
    assert item_bytes((None, img, 0.5, None)) == 600
    assert item_bytes((None, img, 0.5, h)) == 800
    assert item_bytes((h, h)) == 400 and item_bytes(h) == 200


def block_depth(x0, y0, ns):
    """A tilted table 0.7 m away with a 3 cm block under the object pasted at (x0, y0): (32FC1 Image
    stamped ``ns``, the metres)."""
    vv, uu = np.mgrid[0:96, 0:128]
    d = (1.0 / (1 / 0.7 + 3e-4 * uu - 5e-4 * vv)).astype(np.float32)
    d[y0 : y0 + 32, x0 : x0 + 32] -= 0.03
    m = Image(height=96, width=128, encoding="32FC1", is_bigendian=0, step=128 * 4, data=d.tobytes())
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
    return m, d


def answers_as_the_node_runs_tiny(tiny_checkpoint, pairs):
    """The pipeline's answers for (ViewInput, ViewInput) pairs, set up as these tests run the node."""
    from ros2_circlat.pipeline import PairPipeline, Settings

    settings = Settings(
        model_path=str(tiny_checkpoint), crop_scale=1.0, second_opinion="", accuracy="fast", confidence_threshold=-1.0
    )
    pipe = PairPipeline(settings)
    try:
        return [pipe.run([pair])[0] for pair in pairs]
    finally:
        pipe.close()


def test_crop_auto_follows_a_depth_topic_as_it_starts_and_stops(harness_factory, tiny_checkpoint, procedural_set):
    """crop:=auto (the default) over DDS: the whole frame while only images arrive; once aligned depth
    images arrive on both sides, crop depth (each answer what the pipeline gives the same pair with crop
    depth); once they stop, the whole frame again, the images that waited for depth included. Each
    switch is counted and shown in /diagnostics."""
    from ros2_circlat.pipeline import ViewInput

    h = harness_factory(crop_scale=1.0, max_pending=64)
    assert h.node.p["crop"] == "auto" and h.node.diagnostics()["crop_in_effect"] == "none"
    h.collect(QuaternionStamped, "/circlat/rotation")
    pubs = [h.publisher(Image, t) for t in (REF, CUR)]
    h.wait_matched(pubs)
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    sent = {}

    def send(i, with_depth):
        ns = i * 10**9
        views = []
        for k, (x0, y0), pose in ((0, (70, 20), 0), (1, (5, 50), i)):
            pub, dpub = pubs[k], (pubs[k + 2] if with_depth else None)
            img = wide_frame(ims[pose % 36], x0, y0)
            msg, d = block_depth(x0, y0, ns)
            if dpub is not None:
                dpub.publish(msg)
            pub.publish(image_msg(img, ns))
            views.append(ViewInput(img, depth=d if with_depth else None))
        sent[ns] = views

    def answered():
        return {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for m in h.received["/circlat/rotation"]}

    send(1, False)
    assert h.wait_for(lambda: 10**9 in answered())
    pubs += [h.publisher(Image, t) for t in (REF + "/depth", CUR + "/depth")]  # an RGB-D camera comes up
    h.wait_matched(pubs)
    send(2, True)  # depth starts: the pair at the switch may be answered either way, or dropped if cut two ways
    assert h.wait_for(lambda: h.node.diagnostics()["crop_in_effect"] == "depth"), h.node.diagnostics()
    send(3, True)
    send(4, True)
    assert h.wait_for(lambda: {3 * 10**9, 4 * 10**9} <= set(answered())), (sorted(answered()), h.node.diagnostics())
    for i in (5, 6, 7, 8):  # depth stops: after 3 images without one the whole frame, those that waited too
        send(i, False)
    want_none = {i * 10**9 for i in (5, 6, 7, 8)}
    assert h.wait_for(lambda: want_none <= set(answered())), (sorted(answered()), h.node.diagnostics())
    d = h.node.diagnostics()
    assert d["crop_in_effect"] == "none" and d["crop_switches"] == 2, d
    got = answered()
    checks = ((10**9, "none"), (3 * 10**9, "depth"), (4 * 10**9, "depth"), (5 * 10**9, "none"), (8 * 10**9, "none"))
    pairs = [tuple(v if crop == "depth" else ViewInput(v.image) for v in sent[ns]) for ns, crop in checks]
    for (ns, crop), want in zip(checks, answers_as_the_node_runs_tiny(tiny_checkpoint, pairs)):
        assert want.crop == crop
        assert abs(float(wrap_pi(quat_yaw(got[ns].quaternion) - want.yaw))) < 1e-4, (ns, crop)


def test_crop_auto_cuts_an_rgbd_cameras_first_pair_by_depth(harness_factory, tiny_checkpoint, procedural_set):
    """crop:=auto with the depth topics' publishers up before the first images: the first pair already
    waits for its depth images and is answered as crop depth answers it (the image may come first)."""
    from ros2_circlat.pipeline import ViewInput

    h = harness_factory(crop_scale=1.0, max_pending=64)
    h.collect(QuaternionStamped, "/circlat/rotation")
    pubs = [h.publisher(Image, t) for t in (REF, CUR, REF + "/depth", CUR + "/depth")]
    h.wait_matched(pubs)
    ims = procedural_set.images[int(held_out(tiny_checkpoint, procedural_set)[0])]
    views = []
    for k, (x0, y0), pose in ((0, (70, 20), 0), (1, (5, 50), 7)):
        img = wide_frame(ims[pose], x0, y0)
        pubs[k].publish(image_msg(img, 10**9))  # the image before its depth image
        m, d = block_depth(x0, y0, 10**9)
        pubs[k + 2].publish(m)
        views.append(ViewInput(img, depth=d))
    assert h.wait_for(lambda: len(h.received["/circlat/rotation"]) == 1)
    assert h.node.diagnostics()["crop_in_effect"] == "depth"
    want = answers_as_the_node_runs_tiny(tiny_checkpoint, [tuple(views)])[0]
    assert want.crop == "depth"
    assert abs(float(wrap_pi(quat_yaw(h.received["/circlat/rotation"][0].quaternion) - want.yaw))) < 1e-4


def test_camera_info_from_a_best_effort_publisher_reaches_a_reliable_node(harness_factory):
    """Camera drivers publish CameraInfo best effort; the node (here reliable:=true for its images)
    subscribes it best effort, so the intrinsics arrive from either kind of publisher."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo

    h = harness_factory(crop="depth", reliable=True)
    pub = h.peer.create_publisher(
        CameraInfo, "/circlat/current/camera_info", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    info = CameraInfo(width=128, height=96, k=[150.0, 0.0, 63.5, 0.0, 160.0, 47.5, 0.0, 0.0, 1.0])

    def arrived():
        pub.publish(info)  # best effort: offered again on every poll until it lands
        return h.node.inputs.intrinsics == (150.0, 160.0, 63.5, 47.5)

    assert h.wait_for(arrived)
