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

"""Read rosbag2 bags (MCAP or sqlite3, split or not, compressed or not) with clear errors.

``open_bag`` turns every low-level failure into a :class:`CirclatError` naming the bag;
``iter_triples`` yields synchronised (reference, current, truth) pairs from a bag made by
``circlat bag make`` (or any bag with two image topics and a QuaternionStamped truth).
"""
from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import yaml

from ..angles import quaternion_yaw, rep103_to_image
from ..errors import CirclatError
from ..imgcodec import decode_image
from . import topics as T


def bag_folder(path) -> Path:
    """The bag folder for a folder or for one of its storage files (``bag_0.mcap`` -> ``bag/``)."""
    path = Path(path)
    if path.is_file() and path.suffix in (".mcap", ".db3"):
        if (path.parent / "metadata.yaml").is_file():
            return path.parent
        raise CirclatError(f"{path} is a storage file without its metadata.yaml; pass the bag folder, or rebuild "
                           f"one with `circlat bag recover {path} NEW_BAG`.")
    return path


@contextlib.contextmanager
def open_bag(path):
    """A rosbags Reader, opened; errors name the bag and the problem."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    path = bag_folder(path)
    if not path.exists():
        raise CirclatError(f"bag {path} does not exist.")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise CirclatError(f"{path} is not a rosbag2 bag: it has no metadata.yaml.")
    try:
        reader = Reader(path)
        reader.open()
    except ReaderError as e:
        raise CirclatError(f"bag {path} cannot be read: {e}") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, yaml.YAMLError) as e:
        raise CirclatError(f"bag {path} cannot be read ({type(e).__name__}: {e}); if it was cut short, "
                           f"`circlat bag recover {path} NEW_BAG` keeps its complete chunks.") from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def iter_messages(reader, topics=None):
    """(connection, timestamp_ns, rawdata) in log-time order per storage file.

    Connections are matched by topic and type, not by their full QoS record: bags written by
    real rosbag2 may record slightly different QoS in metadata.yaml and in the storage file,
    which makes ``Reader.messages`` silently skip them.
    """
    from rosbags.rosbag2.errors import ReaderError

    wanted = {(c.topic, c.msgtype): c for c in reader.connections if topics is None or c.topic in topics}
    try:
        inner = reader.storage  # the rosbag2 folder reader, which holds one storage per file
        for storage in inner.storages:
            conns = {x.id: wanted[(x.topic, x.msgtype)] for x in storage.connections if (x.topic, x.msgtype) in wanted}
            if not conns:
                continue
            chosen = [x for x in storage.connections if x.id in conns]
            for sconn, t, raw in storage.messages(chosen):
                if inner.metadata.compression_mode == "message":
                    from rosbags.rosbag2.reader import zstd
                    raw = zstd.decompress(raw)
                yield conns[sconn.id], t, raw
    except (ReaderError, ValueError, KeyError, OSError, EOFError, TypeError, IndexError) as e:
        raise CirclatError(f"bag {reader.path} is corrupt or truncated: {type(e).__name__}: {e} "
                           f"(`circlat bag info --check` names the bad chunk)") from None
    except Exception as e:  # decompressors, sqlite and struct raise their own kinds on garbage
        if type(e).__module__.split(".")[0] in ("apsw", "struct", "zstd", "compression", "backports", "sqlite3") \
                or type(e).__name__ in ("error", "ZstdError"):
            raise CirclatError(f"bag {reader.path} is corrupt or truncated: {type(e).__name__}: {e}") from None
        raise


def custom_data(path) -> dict:
    meta = yaml.safe_load((bag_folder(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return meta.get("custom_data") or {}


@dataclass
class Triple:
    stamp_ns: int
    reference: np.ndarray  # (h, w, c) uint8 RGB or grey
    current: np.ndarray
    yaw: float | None  # true relative yaw, radians, image convention (see angles.image_to_rep103)
    record: dict  # object, camera, poses (from custom_data) where known


def truth_is_rep103(path) -> bool:
    """Bags from `circlat bag make` since the REP 103 change say so in circlat.info; older ones
    stored the image convention."""
    with contextlib.suppress(Exception):
        return json.loads(custom_data(path).get(T.INFO_KEY, "{}")).get("yaw_convention", "").startswith("rep103")
    return False


def iter_triples(path, reference_topic: str = T.REFERENCE, current_topic: str = T.CURRENT,
                 truth_topic: str = T.TRUTH) -> Iterator[Triple]:
    """Pairs synchronised by header stamp; the truth is optional (None when absent)."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    path = bag_folder(path)
    records = {}
    rep103 = truth_is_rep103(path)
    with contextlib.suppress(Exception):
        records = {r["stamp_ns"]: r for r in json.loads(custom_data(path).get(T.PAIRS_KEY, "[]"))}
    with open_bag(path) as reader:
        have = {c.topic for c in reader.connections}
        for t in (reference_topic, current_topic):
            if t not in have:
                raise CirclatError(f"bag {path} has no topic {t} (topics: {sorted(have)}).")
        types = {c.topic: c.msgtype for c in reader.connections}
        for t in (reference_topic, current_topic):
            if types[t] != T.IMAGE_TYPE:
                raise CirclatError(f"bag {path}: topic {t} holds {types[t]}, not {T.IMAGE_TYPE}.")
        if truth_topic in types and types[truth_topic] != T.TRUTH_TYPE:
            raise CirclatError(f"bag {path}: the truth topic {truth_topic} holds {types[truth_topic]}, "
                               f"not {T.TRUTH_TYPE}.")
        with_truth = truth_topic in have
        pending: dict[int, dict] = {}
        for conn, _, raw in iter_messages(reader, {reference_topic, current_topic, truth_topic}):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            slot = pending.setdefault(stamp, {})
            if conn.topic == truth_topic:
                q = quaternion_yaw(msg.quaternion)
                slot["yaw"] = float(rep103_to_image(q)) if rep103 else q  # Triple.yaw: image convention
            else:
                slot["ref" if conn.topic == reference_topic else "cur"] = decode_image(msg)
            if "ref" in slot and "cur" in slot and ("yaw" in slot or not with_truth):
                del pending[stamp]
                yield Triple(stamp, slot["ref"], slot["cur"], slot.get("yaw"), records.get(stamp, {}))
