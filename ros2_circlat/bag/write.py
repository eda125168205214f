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

"""``circlat bag make``: image pairs of unseen objects -> a rosbag2 bag (version 9, MCAP, Jazzy).

Each pair is two sensor_msgs/Image (rgb8) on the reference and current topics and a
geometry_msgs/QuaternionStamped with the true relative yaw about z, all three with one header
stamp. Per-pair records (object, camera, poses, yaw) go to the bag's ``custom_data``
(key ``circlat.pairs``, JSON). The bag is written under a temporary name and renamed when done.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm import tqdm

from ..angles import axis_quaternion, image_to_rep103, wrap_pi
from ..atomic import atomic_dir
from ..data.poseset import PoseSet, load_poseset
from ..errors import CirclatError
from ..imgcodec import image_fields
from . import topics as T

START_NS = 1_700_000_000 * 10**9  # a fixed epoch start keeps bags reproducible
YAW_CONVENTION = (
    "rep103: the truth quaternion turns about +z of the image's optical frame (right-hand, "
    "as the node publishes); the records' yaw is the image convention (counter-clockwise "
    "on the display, the direction of increasing pose index)"
)


MAX_RATE = 1000.0  # pairs a second: beyond any camera; stamps closer than a millisecond apart say a typo


def _message_types():
    """The Jazzy typestore and the message classes a bag of pairs is written with."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    return (
        ts,
        t["sensor_msgs/msg/Image"],
        t["std_msgs/msg/Header"],
        t["builtin_interfaces/msg/Time"],
        t["geometry_msgs/msg/QuaternionStamped"],
        t["geometry_msgs/msg/Quaternion"],
    )


def check_bag_args(
    dst,
    overwrite: bool,
    rate: float,
    compress: str | None,
    reference_topic: str,
    current_topic: str,
    truth_topic: str,
    frame_id: str,
) -> Path:
    """What every `bag make` checks before any work: the destination, a camera's rate, the compression,
    the topic names and frame id as ROS 2 takes them -> the destination as a Path."""
    dst = Path(dst)
    if dst.exists() and not overwrite:
        raise CirclatError(f"{dst} already exists; remove it or pass --overwrite.")
    if not (math.isfinite(rate) and rate > 0):
        raise CirclatError(f"--rate {rate}: use a finite number of pairs per second > 0.")
    if compress not in (None, "", "none", "zstd"):
        raise CirclatError(f"--compress {compress!r}: use zstd or none.")
    for what, t in (
        ("--reference-topic", reference_topic),
        ("--current-topic", current_topic),
        ("--truth-topic", truth_topic),
    ):
        T.check_topic_name(t, what)
    if not frame_id or any(ord(ch) < 32 for ch in frame_id):
        raise CirclatError(f"--frame-id {frame_id!r}: use a non-empty name without control characters (NUL, newline).")
    if rate > MAX_RATE:
        raise CirclatError(f"--rate {rate:g}: at most {MAX_RATE:g} pairs a second (stamps a millisecond apart).")
    return dst


def resolve_source(src, camera: str = "N5") -> PoseSet:
    """A pose set folder, an apc-proc output (DST/N{c}/), or raw APC-layout scans (run apc-proc)."""
    src = Path(src)
    cam = camera.upper() if camera.upper().startswith("N") else f"N{camera}"
    if (src / "manifest.yaml").is_file():
        return load_poseset(src)
    if (src / cam / "manifest.yaml").is_file():
        return load_poseset(src / cam)
    if src.is_dir() and any(src.glob(f"*/{cam}_0.jpg")):
        from ..data.apc import build_apc_proc

        return build_apc_proc(src, cam, progress=False)[int(cam[1:])]
    raise CirclatError(
        f"{src} is neither a pose set, an apc-proc folder with {cam}/, nor APC-layout scans with */{cam}_0.jpg."
    )


def make_bag(
    ps: PoseSet,
    dst,
    pairs: int = 100,
    rate: float = 5.0,
    compress: str | None = None,
    seed: int = 0,
    objects: str = "test",
    frame_id: str = "circlat_camera",
    size: int | None = None,
    reference_topic: str = T.REFERENCE,
    current_topic: str = T.CURRENT,
    truth_topic: str = T.TRUTH,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    dst = check_bag_args(dst, overwrite, rate, compress, reference_topic, current_topic, truth_topic, frame_id)
    if pairs < 1:
        raise CirclatError(f"--pairs {pairs}: use at least 1.")
    if size is not None and size < 1:
        raise CirclatError(f"--size {size}: use a positive number of pixels.")
    if len({reference_topic, current_topic, truth_topic}) < 3:
        raise CirclatError(
            f"the reference, current and truth topics must differ (got {reference_topic}, "
            f"{current_topic}, {truth_topic})."
        )
    if size:
        ps = ps.resized(size)
    if objects == "test" and ps.folds:
        names = ps.folds[0]
    else:
        names = list(ps.objects) if objects in ("all", "test") else objects.split(",")
    idx = ps.object_indices(names)
    rng = np.random.default_rng(seed)
    ts, Image, Header, Time, QS, Quat = _message_types()
    qos = [T.camera_qos()]
    records = []
    camera = ps.meta.get("camera") or ""
    with atomic_dir(dst, overwrite=overwrite) as tmpdir:
        tmp = tmpdir / dst.name  # rosbags names the storage file after its folder: <name>_0.mcap
        w = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress == "zstd":
            w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w:
            c_ref = w.add_connection(reference_topic, T.IMAGE_TYPE, typestore=ts, offered_qos_profiles=qos)
            c_cur = w.add_connection(current_topic, T.IMAGE_TYPE, typestore=ts, offered_qos_profiles=qos)
            c_tru = w.add_connection(truth_topic, T.TRUTH_TYPE, typestore=ts, offered_qos_profiles=qos)
            for i in tqdm(range(pairs), desc="bag make", disable=not progress):
                o = int(idx[rng.integers(len(idx))])
                p = int(rng.integers(ps.n_poses))
                s = int(rng.integers(ps.n_poses))
                yaw = float(wrap_pi(2 * math.pi * s / ps.n_poses))
                t = START_NS + int(round(i * 1e9 / rate))
                hdr = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id=frame_id)
                for conn, pose in ((c_ref, p), (c_cur, (p + s) % ps.n_poses)):
                    f = image_fields(ps.images[o, pose], "rgb8")
                    f["data"] = np.frombuffer(f["data"], np.uint8)
                    w.write(conn, t, ts.serialize_cdr(Image(header=hdr, **f), T.IMAGE_TYPE))
                qx, qy, qz, qw = axis_quaternion("z", float(image_to_rep103(yaw)))  # as the node publishes
                q = Quat(x=qx, y=qy, z=qz, w=qw)
                w.write(c_tru, t, ts.serialize_cdr(QS(header=hdr, quaternion=q), T.TRUTH_TYPE))
                records.append(
                    {
                        "stamp_ns": t,
                        "object": ps.objects[o],
                        "camera": camera,
                        "reference_pose": p,
                        "current_pose": (p + s) % ps.n_poses,
                        "yaw": yaw,
                    }
                )
            w.set_custom_data(T.PAIRS_KEY, json.dumps(records, separators=(",", ":")))
            w.set_custom_data(
                T.INFO_KEY,
                json.dumps(
                    {
                        "dataset": ps.name,
                        "camera": camera,
                        "poses": ps.n_poses,
                        "seed": seed,
                        "rate_hz": rate,
                        "objects": names,
                        "reference_topic": reference_topic,
                        "current_topic": current_topic,
                        "truth_topic": truth_topic,
                        "yaw_convention": YAW_CONVENTION,
                    }
                ),
            )
        finish_bag(tmp, tmpdir)
    return dst


def depth_fields(depth_m: np.ndarray) -> dict:
    """Image fields of a depth image in metres (NaN = no return) as 16UC1 millimetres (0 = no return)."""
    mm = np.nan_to_num(np.round(np.asarray(depth_m, np.float64) * 1000.0), nan=0.0).clip(0, 65535).astype("<u2")
    h, w = mm.shape
    return {
        "height": h,
        "width": w,
        "encoding": "16UC1",
        "is_bigendian": 0,
        "step": 2 * w,
        "data": mm.reshape(-1).view(np.uint8),
    }


def make_scene_bag(
    src,
    dst,
    pairs: int | None = None,
    rate: float = 5.0,
    compress: str | None = None,
    frame_id: str = "circlat_camera",
    reference_topic: str = T.REFERENCE,
    current_topic: str = T.CURRENT,
    truth_topic: str = T.TRUTH,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """A folder of `circlat data scenes` -> a bag of its pairs in order: each view's RGB on the image
    topics, its aligned depth (16UC1, mm) on ``<image topic>/depth`` (what ``crop:=depth`` subscribes),
    the true turn on the truth topic, one stamp per pair."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    from ..data.scenes import load_scenes, read_view

    dst = check_bag_args(dst, overwrite, rate, compress, reference_topic, current_topic, truth_topic, frame_id)
    meta = load_scenes(src)
    scenes = meta["scenes"][: pairs or None]
    ts, Image, Header, Time, QS, Quat = _message_types()
    qos = [T.camera_qos()]
    records = []
    with atomic_dir(dst, overwrite=overwrite) as tmpdir:
        tmp = tmpdir / dst.name
        w = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress == "zstd":
            w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w:
            conns = {
                (side, kind): w.add_connection(
                    topic + ("/depth" if kind == "depth" else ""), T.IMAGE_TYPE, typestore=ts, offered_qos_profiles=qos
                )
                for side, topic in (("a", reference_topic), ("b", current_topic))
                for kind in ("rgb", "depth")
            }
            c_tru = w.add_connection(truth_topic, T.TRUTH_TYPE, typestore=ts, offered_qos_profiles=qos)
            for i, sc in enumerate(tqdm(scenes, desc="bag make", disable=not progress)):
                t = START_NS + int(round(i * 1e9 / rate))
                hdr = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id=frame_id)
                for side in "ab":
                    rgb, depth, _ = read_view(src, sc["scene"], side)
                    f = image_fields(rgb, "rgb8")
                    f["data"] = np.frombuffer(f["data"], np.uint8)
                    w.write(conns[side, "rgb"], t, ts.serialize_cdr(Image(header=hdr, **f), T.IMAGE_TYPE))
                    d = depth_fields(depth)
                    w.write(conns[side, "depth"], t, ts.serialize_cdr(Image(header=hdr, **d), T.IMAGE_TYPE))
                yaw = float(wrap_pi(sc["yaw"]))
                qx, qy, qz, qw = axis_quaternion("z", float(image_to_rep103(yaw)))
                w.write(
                    c_tru, t, ts.serialize_cdr(QS(header=hdr, quaternion=Quat(x=qx, y=qy, z=qz, w=qw)), T.TRUTH_TYPE)
                )
                records.append(
                    {"stamp_ns": t, "object": sc["target"], "scene": sc["scene"], "family": sc["family"], "yaw": yaw}
                )
            w.set_custom_data(T.PAIRS_KEY, json.dumps(records, separators=(",", ":")))
            w.set_custom_data(
                T.INFO_KEY,
                json.dumps(
                    {
                        "dataset": str(src),
                        "camera": "rendered RGB-D, overhead",
                        "seed": meta.get("seed"),
                        "split": meta.get("split"),
                        "rate_hz": rate,
                        "reference_topic": reference_topic,
                        "current_topic": current_topic,
                        "depth_topics": [reference_topic + "/depth", current_topic + "/depth"],
                        "truth_topic": truth_topic,
                        "yaw_convention": YAW_CONVENTION,
                    }
                ),
            )
        finish_bag(tmp, tmpdir)
    return dst


def finish_bag(written: Path, final_tmp: Path) -> None:
    """CRCs into every MCAP file of a just-written bag, then its files up into the atomic folder."""
    from .mcap_check import rewrite_as_rosbag2

    meta_path = written / "metadata.yaml"  # rosbags records ros_distro "rosbags"; rosbag2 records the distro
    meta = yaml.safe_load(meta_path.read_text())
    info = meta["rosbag2_bagfile_information"]
    info["ros_distro"] = "jazzy"
    hashes = {
        t["topic_metadata"]["type"]: t["topic_metadata"].get("type_description_hash", "")
        for t in info.get("topics_with_message_count", [])
    }
    for f in sorted(written.glob("*.mcap")):  # CRCs, ros_distro and topic_type_hash inside the file too
        rewrite_as_rosbag2(f, "jazzy", hashes)
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    for f in written.iterdir():
        os.replace(f, final_tmp / f.name)
    written.rmdir()


def recover_bag(src, dst, overwrite: bool = False) -> dict:
    """The messages of every intact chunk of a damaged or truncated MCAP bag -> a new, complete bag.

    Topics and types come from the MCAP file itself, the custom data from the source's
    metadata.yaml when it is readable; every topic is offered with the camera QoS that
    ``bag make`` records. Returns {messages, topics, skipped}.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from .mcap_check import recover_messages

    src = Path(src)
    files = sorted(src.glob("*.mcap")) if src.is_dir() else [src]
    if not files:
        raise CirclatError(f"{src} holds no .mcap file to recover.")
    meta = {}
    try:
        meta = yaml.safe_load((src / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except Exception:  # a killed writer leaves none; the MCAP records are enough
        pass
    ts = get_typestore(Stores.ROS2_JAZZY)
    skipped: list[str] = []
    counts: dict[str, int] = {}
    dst = Path(dst)
    with atomic_dir(dst, overwrite=overwrite) as tmpdir:
        tmp = tmpdir / dst.name
        conns: dict[str, Any] = {}  # topic -> its connection, None for a type the typestore lacks
        with Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            for f in files:
                for ch, t, raw in recover_messages(f, skipped):
                    if ch.topic not in conns:
                        if ch.schema_name not in ts.types:
                            skipped.append(f"topic {ch.topic}: type {ch.schema_name!r} unknown to the Jazzy typestore")
                            conns[ch.topic] = None
                            continue
                        conns[ch.topic] = w.add_connection(
                            ch.topic, ch.schema_name, typestore=ts, offered_qos_profiles=[T.camera_qos()]
                        )
                    if conns[ch.topic] is not None:
                        w.write(conns[ch.topic], t, raw)
                        counts[ch.topic] = counts.get(ch.topic, 0) + 1
            for k, v in (meta.get("custom_data") or {}).items():
                w.set_custom_data(k, v)
        if not counts:
            raise CirclatError(f"no intact message found in {src} ({'; '.join(skipped) or 'no chunk'}).")
        finish_bag(tmp, tmpdir)
    return {"messages": sum(counts.values()), "topics": counts, "skipped": skipped}
