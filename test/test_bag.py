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

import json
import math
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import REAL_BAGS, needs_real_bags

from ros2_circlat.bag import topics as T
from ros2_circlat.bag.info import bag_info
from ros2_circlat.bag.read import iter_messages, iter_triples, open_bag
from ros2_circlat.bag.write import make_bag
from ros2_circlat.cli import main
from ros2_circlat.errors import CirclatError


@pytest.fixture(scope="module")
def small_set():
    from ros2_circlat.data.procedural import make_procedural

    return make_procedural(n_objects=6, poses=24, size=32, seed=4, k_folds=3)


@pytest.fixture(scope="module")
def bag(small_set, tmp_path_factory):
    return make_bag(small_set, tmp_path_factory.mktemp("b") / "pairs", pairs=12, rate=10.0, seed=1, progress=False)


def test_metadata_says_jazzy_with_the_type_hashes_rosbag2_records(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    hashes = {
        t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"]
        for t in meta["topics_with_message_count"]
    }
    # RIHS01 of sensor_msgs/msg/Image as Jazzy's own sensor_msgs install records it (share/.../Image.json)
    assert hashes["sensor_msgs/msg/Image"] == "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"


def test_metadata_is_rosbag2_v9_mcap_with_qos(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["message_count"] == 36
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == {T.REFERENCE, T.CURRENT, T.TRUTH}
    for t in topics.values():
        assert t["message_count"] == 12
        qos = t["topic_metadata"]["offered_qos_profiles"]
        qos = yaml.safe_load(qos) if isinstance(qos, str) else qos
        q = qos[0]  # rosbag2 v9 writes the policies by name
        assert (q["reliability"], q["durability"], q["history"], q["depth"]) == (
            "reliable",
            "volatile",
            "keep_last",
            10,
        )
    assert meta["duration"]["nanoseconds"] == pytest.approx(1.1e9, abs=1e6)  # 12 pairs at 10 Hz
    assert T.PAIRS_KEY in meta["custom_data"]


def test_round_trip_is_bit_exact(bag, small_set):
    records = json.loads(
        yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"][T.PAIRS_KEY]
    )
    triples = list(iter_triples(bag))
    assert len(triples) == 12
    for tr, rec in zip(triples, records):
        o = small_set.objects.index(rec["object"])
        assert tr.stamp_ns == rec["stamp_ns"] and tr.record == rec
        assert np.array_equal(tr.reference, small_set.images[o, rec["reference_pose"]])
        assert np.array_equal(tr.current, small_set.images[o, rec["current_pose"]])
        assert tr.yaw == pytest.approx(rec["yaw"], abs=1e-12)
        s = (rec["current_pose"] - rec["reference_pose"]) % 24
        assert math.isclose(math.cos(tr.yaw), math.cos(2 * math.pi * s / 24), abs_tol=1e-9)
    assert {r["object"] for r in records} <= set(small_set.folds[0])  # only unseen objects


@pytest.mark.parametrize("compress", [None, "zstd"])
def test_mcap_library_reads_it_independently(small_set, tmp_path, compress):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    b = make_bag(small_set, tmp_path / "b", pairs=5, compress=compress, progress=False)
    files = list(b.glob("*.mcap"))
    assert len(files) == 1
    ref = {t.stamp_ns: t.reference for t in iter_triples(b)}
    seen = {}
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic == T.REFERENCE:
                st = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
                assert decoded.encoding == "rgb8"
                img = np.frombuffer(bytes(decoded.data), np.uint8).reshape(decoded.height, decoded.width, 3)
                assert np.array_equal(img, ref[st])
            if channel.topic == T.TRUTH:
                assert schema.name == "geometry_msgs/msg/QuaternionStamped"
    assert {k: len(v) for k, v in seen.items()} == {T.REFERENCE: 5, T.CURRENT: 5, T.TRUTH: 5}
    assert all(np.all(np.diff(v) > 0) for v in seen.values())


def test_writer_is_atomic_and_refuses_overwrite(small_set, tmp_path, monkeypatch):
    make_bag(small_set, tmp_path / "b", pairs=2, progress=False)
    with pytest.raises(CirclatError, match="already exists"):
        make_bag(small_set, tmp_path / "b", pairs=2, progress=False)
    import ros2_circlat.bag.write as W

    calls = {"n": 0}
    real = W.image_fields

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] > 5:
            raise KeyboardInterrupt  # as if the user pressed Ctrl-C mid-write
        return real(*a, **k)

    monkeypatch.setattr(W, "image_fields", flaky)
    with pytest.raises(KeyboardInterrupt):
        make_bag(small_set, tmp_path / "c", pairs=10, progress=False)
    assert not (tmp_path / "c").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no temporary left behind


def test_info_and_errors(bag, tmp_path, capsys):
    info = bag_info(bag)
    assert info["storage"] == "mcap" and info["messages"] == 36 and info["version"] == 9
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert T.REFERENCE in out and "sensor_msgs/msg/Image" in out and "1.100 s" in out
    (tmp_path / "empty").mkdir()
    assert main(["bag", "info", str(tmp_path / "empty")]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
    # a truncated storage file
    import shutil

    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    f = next(cut.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(CirclatError, match="cut"):
        list(iter_triples(cut))
    assert main(["bag", "info", str(cut)]) == 2
    err = capsys.readouterr().err
    assert "cut" in err and "Traceback" not in err
    # garbage
    junk = tmp_path / "junk"
    shutil.copytree(bag, junk)
    next(junk.glob("*.mcap")).write_bytes(b"\x00garbage" * 100)
    assert main(["bag", "info", str(junk)]) == 2
    (tmp_path / "badmeta").mkdir()
    (tmp_path / "badmeta" / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    assert main(["bag", "info", str(tmp_path / "badmeta")]) == 2
    assert "badmeta" in capsys.readouterr().err


@needs_real_bags
def test_info_on_real_rosbag2_bags():
    bags = sorted(p for p in REAL_BAGS.iterdir() if (p / "metadata.yaml").is_file())
    assert bags
    for b in bags:
        info = bag_info(b)
        assert info["messages"] > 0 and info["topics"] and info["storage"] in ("mcap", "sqlite3")
        with open_bag(b) as r:
            assert sum(1 for _ in iter_messages(r)) == info["messages"]
    # why iter_messages does not use rosbags' public Reader.messages: it matches QoS records too,
    # and rosbag2 writes them differently into metadata.yaml and the storage file (this fails when
    # rosbags stops doing that: then switch to the public API)
    with open_bag(REAL_BAGS / "mcap-talker") as r:
        assert sum(1 for _ in r.messages(connections=r.connections)) == 0


def test_bag_evaluate_cli(bag, tiny_checkpoint, tmp_path, capsys):
    assert (
        main(["bag", "evaluate", str(bag), "--checkpoint", str(tiny_checkpoint), "--json", str(tmp_path / "e.json")])
        == 0
    )
    out = capsys.readouterr().out
    assert "E_2pi" in out and "| 12 |" in out
    res = json.loads((tmp_path / "e.json").read_text())
    assert res["n"] == 12 and 0 <= res["E_pi"] <= 1


def test_the_sample_bag_at_the_default_settings_is_read_on_the_accurate_path():
    """`make demo`'s first bag (60 rendered overhead pairs, 5 Hz) offline with the default model and
    accuracy auto: the accurate path runs (no frame period offline), the 3 pairs whose object is
    invisible (levels 0-9 of 255) are left out as blank, as the node drops them. Measured: E_pi 0.0011
    on 57 pairs, 6 half turns of which 1 not flagged ambiguous (a bar whose two ends look alike); one
    pass on the same pairs: E_pi 0.0285, 3 half turns not flagged."""
    from ros2_circlat.bag.evaluate import evaluate_bag
    from ros2_circlat.node.demo import default_bag_path
    from ros2_circlat.resources import default_model_path

    acc = evaluate_bag(default_bag_path(), default_model_path())
    assert acc["path"] == "accurate" and acc["pairs_blank"] == 3 and acc["n"] == 57, acc
    assert acc["E_pi"] < 3 * 0.0011 and acc["unflagged_flips"] <= 3, acc
    fast = evaluate_bag(default_bag_path(), default_model_path(), accuracy="fast")
    assert fast["path"] == "fast" and fast["n"] == 57
    assert acc["E_pi"] < fast["E_pi"], (acc, fast)


def test_bag_make_cli_from_raw_scans(tmp_path, capsys):
    pytest.importorskip("pybullet")
    from ros2_circlat.data.synth import render_scans

    scans = render_scans(
        tmp_path / "scans", n_objects=3, cameras="5", poses=120, width=96, height=80, seed=2, workers=1, progress=False
    )
    assert (
        main(
            [
                "bag",
                "make",
                str(scans),
                str(tmp_path / "bag"),
                "--camera",
                "N5",
                "--pairs",
                "4",
                "--compress",
                "zstd",
                "--size",
                "64",
            ]
        )
        == 0
    )
    triples = list(iter_triples(tmp_path / "bag"))
    assert len(triples) == 4 and triples[0].reference.shape == (64, 64, 3)
    assert triples[0].record["camera"] == "N5"


def test_play_delivers_in_order_over_dds(bag):
    rclpy = pytest.importorskip("rclpy")
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from ros2_circlat.bag.play import play

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("play_test", context=ctx)
        got = {T.REFERENCE: [], T.CURRENT: [], T.TRUTH: []}
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        for topic, typ in ((T.REFERENCE, Image), (T.CURRENT, Image), (T.TRUTH, QuaternionStamped)):
            node.create_subscription(
                typ, topic, lambda m, t=topic: got[t].append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), qos
            )
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        th = threading.Thread(target=ex.spin, daemon=True)
        th.start()
        player = rclpy.create_node("player", context=ctx)
        t0 = time.monotonic()
        assert play(bag, rate=2.0, node=player, wait_subscribers=10.0, clock=True) == 36
        played = time.monotonic() - t0
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and sum(map(len, got.values())) < 36:
            time.sleep(0.05)
        expect = [t.stamp_ns for t in iter_triples(bag)]
        for topic in got:
            assert got[topic] == expect  # every message, in recorded order
        assert played >= 1.1 / 2.0 * 0.9  # recorded spacing at rate 2
        ex.shutdown(timeout_sec=2)
        th.join(timeout=5.0)  # the spin thread has left before the nodes go
        player.destroy_node()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


# ---------------------------------------------------------------------------- integrity, recovery, debris
def test_bag_make_writes_crcs_that_an_independent_reader_verifies(small_set, tmp_path):
    from mcap.reader import make_reader

    from ros2_circlat.bag.mcap_check import check_mcap

    b = make_bag(small_set, tmp_path / "b", pairs=40, compress="zstd", progress=False)
    f = next(b.glob("*.mcap"))
    rep = check_mcap(f)
    assert rep.ok and rep.chunks >= 1, rep.problems
    with open(f, "rb") as fh:  # the mcap library checks chunk CRCs itself when asked
        n = sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages())
    assert n == 120
    raw = f.read_bytes()  # and the first chunk's CRC field is not 0 (the offset from the MCAP spec)
    pos = 8
    while raw[pos] != 0x06:
        pos += 9 + int.from_bytes(raw[pos + 1 : pos + 9], "little")
    assert int.from_bytes(raw[pos + 9 + 24 : pos + 9 + 28], "little") != 0


def _flip_inside_first_chunk(f):
    raw = bytearray(f.read_bytes())
    pos = 8
    while raw[pos] != 0x06:
        pos += 9 + int.from_bytes(raw[pos + 1 : pos + 9], "little")
    raw[pos + 200] ^= 0x10  # inside the compressed records
    f.write_bytes(bytes(raw))


def test_a_bit_flip_inside_a_chunk_is_named_and_never_evaluated(small_set, tiny_checkpoint, tmp_path, capsys):
    b = make_bag(small_set, tmp_path / "b", pairs=30, compress=None, progress=False)
    _flip_inside_first_chunk(next(b.glob("*.mcap")))
    assert main(["bag", "info", str(b), "--check"]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "chunk 0" in out and "CRC mismatch" in out
    assert main(["bag", "evaluate", str(b), "--checkpoint", str(tiny_checkpoint)]) == 2
    assert "corrupt" in capsys.readouterr().err


def test_truncated_bag_is_refused_then_recovered_to_its_complete_chunks(small_set, tmp_path, capsys):
    from ros2_circlat.bag.mcap_check import check_mcap

    b = make_bag(small_set, tmp_path / "b", pairs=30, size=128, compress="zstd", progress=False)
    f = next(b.glob("*.mcap"))
    chunks = check_mcap(f).chunks
    assert chunks >= 3  # rosbags closes a chunk at 1 MiB of records; 30 pairs of 128 px rgb8 are 3 MiB
    want = {t.stamp_ns: t for t in iter_triples(b)}
    raw = f.read_bytes()
    f.write_bytes(raw[: len(raw) * 3 // 4])  # the tail, index and footer are gone
    assert main(["bag", "info", str(b), "--check"]) in (1, 2)
    assert main(["bag", "recover", str(b), str(tmp_path / "r")]) == 0
    assert "recovered" in capsys.readouterr().out
    rec = bag_info(tmp_path / "r", check=True)
    assert rec["check"]["ok"], rec["check"]
    assert 0 < rec["messages"] < 90  # the complete chunks only
    triples = list(iter_triples(tmp_path / "r"))
    assert len(triples) >= 10
    assert all(
        np.array_equal(t.reference, want[t.stamp_ns].reference) and t.yaw == want[t.stamp_ns].yaw for t in triples
    )


def test_header_only_mcap_and_storage_file_paths(bag, tmp_path, capsys):
    import shutil

    f = next(bag.glob("*.mcap"))
    assert bag_info(f)["messages"] == bag_info(bag)["messages"]  # the .mcap file itself just works
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    (cut / f.name).write_bytes(f.read_bytes()[:8])  # only the magic
    for cmd in (["bag", "info", str(cut), "--check"], ["bag", "evaluate", str(cut), "--checkpoint", "x.pt"]):
        rc = main(cmd)
        err = capsys.readouterr().err
        assert rc in (1, 2) and "Traceback" not in err
    # a bare MCAP file (no metadata.yaml), as `ros2 bag info` reads one: its own summary and rosbag2 record
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(f.read_bytes())
    assert main(["bag", "info", str(lone), "--check"]) == 0
    out = capsys.readouterr().out
    assert "bare MCAP file" in out and "circlat.info" in out and "Check:        ok" in out
    want = {t["topic"]: t["count"] for t in bag_info(bag)["topics"]}
    assert {t["topic"]: t["count"] for t in bag_info(lone)["topics"]} == want
    (tmp_path / "cut.mcap").write_bytes(f.read_bytes()[:5000])
    assert main(["bag", "info", str(tmp_path / "cut.mcap")]) == 2
    err = capsys.readouterr().err
    assert "bag recover" in err and "Traceback" not in err


def test_a_bare_mcap_file_is_read_as_its_bag_is(bag, tiny_checkpoint, tmp_path, capsys):
    """A bag's .mcap alone (no metadata.yaml), as `ros2 bag play` takes one: the same pairs and truth as the
    bag folder, and `bag evaluate` gives the same numbers; a bare file written by another tool (no
    rosbag2 record inside: topics from its summary) reads too, its truth convention then given."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    f = next(bag.glob("*.mcap"))
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(f.read_bytes())
    want = [(t.stamp_ns, t.yaw) for t in iter_triples(bag)]
    assert [(t.stamp_ns, t.yaw) for t in iter_triples(lone)] == want and len(want) == 12
    with open_bag(lone) as r:
        assert sum(1 for _ in iter_messages(r)) == bag_info(bag)["messages"]
    for src, out in ((lone, "l.json"), (bag, "b.json")):
        args = ["bag", "evaluate", str(src), "--checkpoint", str(tiny_checkpoint), "--json", str(tmp_path / out)]
        assert main(args) == 0
    got, ref = (json.loads((tmp_path / n).read_text()) for n in ("l.json", "b.json"))
    assert got["n"] == ref["n"] == 12 and got["E_pi"] == pytest.approx(ref["E_pi"])
    # the same messages through the mcap library's own writer: channels and schemas, no rosbag2 record
    other = tmp_path / "other.mcap"
    with open(f, "rb") as src, open(other, "wb") as dst:
        reader, w = make_reader(src), Writer(dst)
        w.start(profile="ros2", library="another tool")
        summary = reader.get_summary()
        schemas = {k: w.register_schema(s.name, s.encoding, s.data) for k, s in summary.schemas.items()}
        chans = {
            k: w.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], c.metadata)
            for k, c in summary.channels.items()
        }
        for _schema, ch, m in reader.iter_messages():
            w.add_message(chans[ch.id], m.log_time, m.data, m.publish_time)
        w.finish()
    capsys.readouterr()
    assert main(["bag", "evaluate", str(other), "--checkpoint", str(tiny_checkpoint)]) == 2
    err = capsys.readouterr().err
    assert "truth-convention" in err and str(other) in err  # no circlat.info to say how the truth turns
    assert [(t.stamp_ns, t.yaw) for t in iter_triples(other, convention="rep103")] == want


@pytest.mark.parametrize(
    "args",
    [
        ["bag", "make", "SRC", "DST", "--rate", "nan"],
        ["bag", "make", "SRC", "DST", "--rate", "inf"],
        ["bag", "make", "SRC", "DST", "--pairs", "-5"],
        ["bag", "make", "SRC", "DST", "--size", "-3"],
        ["bag", "play", "BAG", "--rate", "nan"],
        ["data", "apc-proc", "SRC", "DST", "--background", "a,b,c"],
        ["data", "apc-proc", "SRC", "DST", "--background", "999,0,0"],
        ["data", "apc-proc", "SRC", "DST", "--size", "0"],
        ["data", "apc-proc", "SRC", "DST", "--margin", "-1"],
        ["data", "apc-proc", "SRC", "DST", "--margin", "nan"],
        ["data", "procedural", "DST", "--objects", "0"],
    ],
)
def test_bad_tool_arguments_are_one_line_at_parsing(args, capsys):
    with pytest.raises(SystemExit) as e:
        main(args)
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.strip().splitlines()[-1].startswith("circlat ") and "error: argument" in err


def test_same_topic_twice_and_wrong_truth_type_are_refused(small_set, bag, tiny_checkpoint, tmp_path, capsys):
    with pytest.raises(CirclatError, match="must differ"):
        make_bag(small_set, tmp_path / "x", pairs=2, reference_topic="/a", current_topic="/a", progress=False)
    assert not (tmp_path / "x").exists()
    assert main(["bag", "evaluate", str(bag), "--checkpoint", str(tiny_checkpoint), "--truth-topic", T.REFERENCE]) == 2
    assert "not geometry_msgs/msg/QuaternionStamped" in capsys.readouterr().err


def test_canonical_map_with_nan_is_refused(tmp_path):
    from ros2_circlat.data.coil import load_canonical_map

    m = tmp_path / "m.yaml"
    m.write_text("obj1: .nan\n")
    with pytest.raises(CirclatError, match="finite"):
        load_canonical_map(m, "angle")


@pytest.mark.parametrize(
    "cmd",
    [
        ["bag", "make", "{ps}", "{dst}", "--pairs", "4000", "--rate", "30"],
        ["data", "procedural", "{dst}", "--objects", "200", "--poses", "72", "--size", "64"],
    ],
)
def test_sigkill_leaves_no_debris_after_the_rerun(cmd, small_set, tmp_path):
    """SIGKILL mid-write, then the same command again: the destination is complete, no temporary left."""
    import os
    import signal
    import subprocess
    import sys

    ps = tmp_path / "ps"
    small_set.save(ps)
    dst = tmp_path / "out" / "dest"
    argv = [a.format(ps=ps, dst=dst) for a in cmd]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ros2_circlat.cli", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(tmp_path.glob("out/.dest.*.tmp")):  # writing has begun
        time.sleep(0.05)
    while time.monotonic() < deadline and not list(tmp_path.glob("out/.dest.*.tmp/*")):  # well inside the write
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    debris = list((tmp_path / "out").glob(".dest.*"))
    assert debris and not dst.exists()  # the kill left a temporary, and no half destination
    small = [a if a not in ("4000", "200") else ("20" if a == "4000" else "8") for a in argv]
    r = subprocess.run([sys.executable, "-m", "ros2_circlat.cli", *small], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["dest"]  # the stale temporary is gone


def test_qos_profile_overrides_file_is_validated_and_applied(tmp_path):
    pytest.importorskip("rclpy")
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ros2_circlat.bag.play import apply_qos_override, load_qos_overrides

    good = tmp_path / "q.yaml"
    good.write_text("/circlat/current/image_raw:\n  reliability: best_effort\n  depth: 3\n")
    ov = load_qos_overrides(good)
    q = apply_qos_override(QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), ov[T.CURRENT])
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT and q.depth == 3
    for body, named in (
        ("/t:\n  reliabilty: reliable\n", "unknown key 'reliabilty'"),
        ("/t:\n  reliability: maybe\n", "use reliable or best_effort"),
        ("/t:\n  depth: -1\n", "positive integer"),
        ("- just a list\n", "one mapping per topic"),
    ):
        bad = tmp_path / "b.yaml"
        bad.write_text(body)
        with pytest.raises(CirclatError, match=named):
            load_qos_overrides(bad)


def test_mcap_inside_says_jazzy_and_carries_topic_type_hashes(bag):
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        channels = r.get_summary().channels.values()
        assert yaml.safe_load(meta["rosbag2"]["serialized_metadata"])["ros_distro"] == "jazzy"
        hashes = {c.topic: c.metadata["topic_type_hash"] for c in channels}
        assert all("offered_qos_profiles" in c.metadata for c in channels)
    assert hashes[T.REFERENCE] == "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"
    assert all(h.startswith("RIHS01_") for h in hashes.values())


def test_public_rosbags_api_fallback_reads_the_same_messages(bag):
    """Where rosbags has no per-file readers (a future version), iter_messages falls back to the
    public Reader.messages: on a bag whose QoS records agree it yields the same messages."""

    class PublicOnly:  # the Reader's public surface, without .storage
        def __init__(self, r):
            self.connections, self.path, self.messages = r.connections, r.path, r.messages

    with open_bag(bag) as r:
        internal = [(c.topic, t, bytes(raw)) for c, t, raw in iter_messages(r)]
        public = [(c.topic, t, bytes(raw)) for c, t, raw in iter_messages(PublicOnly(r))]
    assert internal and sorted(public) == sorted(internal)


def test_malformed_custom_data_is_reported_not_ignored(bag, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(bag, broken)
    meta_file = broken / "metadata.yaml"
    meta = yaml.safe_load(meta_file.read_text())
    meta["rosbag2_bagfile_information"]["custom_data"]["circlat.pairs"] = "[{not json"
    meta_file.write_text(yaml.safe_dump(meta))
    with pytest.raises(CirclatError, match="custom_data 'circlat.pairs' is not valid JSON"):
        next(iter_triples(broken))


def test_a_bag_that_does_not_say_its_truth_convention_is_not_read_by_a_guess(bag, tiny_checkpoint, tmp_path, capsys):
    """A copy without circlat.info (another tool's writer): bag evaluate refuses to guess the truth's
    sign (it read the old image sign silently: median 80.9 degrees), and --truth-convention says it."""
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    meta = yaml.safe_load((copy / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"].pop("custom_data", None)
    (copy / "metadata.yaml").write_text(yaml.safe_dump(meta))
    assert main(["bag", "evaluate", str(copy), "--checkpoint", str(tiny_checkpoint)]) == 2
    assert "--truth-convention rep103" in capsys.readouterr().err
    assert (
        main(["bag", "evaluate", str(bag), "--checkpoint", str(tiny_checkpoint), "--json", str(tmp_path / "a.json")])
        == 0
    )
    args = ["bag", "evaluate", str(copy), "--checkpoint", str(tiny_checkpoint), "--truth-convention", "rep103"]
    assert main([*args, "--json", str(tmp_path / "b.json")]) == 0
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a["E_pi"] == b["E_pi"] and a["median_deg"] == b["median_deg"]  # the same reading as the bag's own


def test_unreadable_metadata_text_is_one_line(bag, tiny_checkpoint, tmp_path, capsys):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(bag, bad)
    text = (bad / "metadata.yaml").read_bytes()
    (bad / "metadata.yaml").write_bytes(text.replace(b"circlat.info:", b"circlat.info: \xff\xfe\x80 garbage\n  x:", 1))
    assert b"\xff\xfe" in (bad / "metadata.yaml").read_bytes()
    assert main(["bag", "evaluate", str(bad), "--checkpoint", str(tiny_checkpoint)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "metadata.yaml cannot be read" in err


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--reference-topic", "bad topic"], "not a valid ROS 2 topic name"),
        (["--truth-topic", "/circlat/2truth"], "not a valid ROS 2 topic name"),
        (["--frame-id", "cam\x00era"], "control characters"),
        (["--rate", "1e12"], "at most 1000 pairs a second"),
    ],
)
def test_bag_make_refuses_what_could_never_be_played(small_set, tmp_path, capsys, extra, says):
    small_set.save(tmp_path / "ps")
    assert main(["bag", "make", str(tmp_path / "ps"), str(tmp_path / "b"), "--pairs", "2", *extra]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and not (tmp_path / "b").exists()


def test_bag_play_refuses_a_remap_to_an_invalid_name(bag, capsys):
    pytest.importorskip("rclpy")
    assert main(["bag", "play", str(bag), "--remap", f"{T.CURRENT}:=bad topic"]) == 2
    err = capsys.readouterr().err
    assert "not a valid ROS 2 topic name" in err and "Traceback" not in err


def test_check_reads_a_crc_of_0_as_not_computed_and_a_bare_mcap_as_its_folder(small_set, tmp_path, capsys):
    """The MCAP spec: a chunk CRC of 0 is "not computed" (rosbags' writer leaves it so): a note, the bag
    still passes; the bag's .mcap file checked alone reads the same messages as its folder."""
    b = make_bag(small_set, tmp_path / "b", pairs=10, compress=None, progress=False)
    f = next(b.glob("*.mcap"))
    raw = bytearray(f.read_bytes())
    pos = 8
    while raw[pos] != 0x06:
        pos += 9 + int.from_bytes(raw[pos + 1 : pos + 9], "little")
    raw[pos + 9 + 24 : pos + 9 + 28] = bytes(4)  # the first chunk's uncompressed CRC: 0
    while raw[pos] != 0x0F:  # and the data section's (DataEnd), as a writer that computes none leaves them
        pos += 9 + int.from_bytes(raw[pos + 1 : pos + 9], "little")
    raw[pos + 9 : pos + 13] = bytes(4)
    f.write_bytes(bytes(raw))
    assert main(["bag", "info", str(b), "--check"]) == 0
    out = capsys.readouterr().out
    assert "Check:        ok" in out and "note:" in out and "no CRC written (0: not computed)" in out
    from ros2_circlat.bag.info import bag_info

    folder, bare = bag_info(b, check=True)["check"], bag_info(f, check=True)["check"]
    assert folder["ok"] and bare["ok"] and folder["messages_read"] == bare["messages_read"] == 30
