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

import atexit
import contextlib
import importlib
import json
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from ..angles import quaternion_yaw, rep103_to_image
from ..errors import CirclatError
from ..imgcodec import decode_image
from . import topics as T

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import Reader


def is_bare_mcap(path) -> bool:
    """An MCAP file with no metadata.yaml beside it (one file of a bag, or a copy of one)."""
    path = Path(path)
    return path.is_file() and path.suffix == ".mcap" and not (path.parent / "metadata.yaml").is_file()


def mcap_summary(path) -> tuple[Any, dict]:
    """An MCAP file's summary and the metadata rosbag2 keeps in it (its ``rosbag2`` record's
    ``serialized_metadata``: the inner ``rosbag2_bagfile_information``; {} for a file another tool
    wrote). A file that is not MCAP or has no summary (cut short) is one line pointing to ``bag recover``."""
    from mcap.reader import make_reader

    path = Path(path)
    recover = f"`circlat bag recover {path} NEW_BAG` rebuilds a bag from its intact chunks"
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            stored: Any = {}
            for rec in reader.iter_metadata():
                if rec.name == "rosbag2":
                    stored = yaml.safe_load(rec.metadata.get("serialized_metadata", "")) or {}
    except Exception as e:  # not an MCAP file, a summary or record that does not parse
        why = f"{type(e).__name__}: {str(e)[:120]}"
        raise CirclatError(f"{path}: not a readable MCAP file ({why}); {recover}.") from None
    if summary is None or summary.statistics is None:
        raise CirclatError(f"{path}: an MCAP file without a summary (cut short?); {recover}.")
    return summary, (dict(stored) if isinstance(stored, dict) else {})


def mcap_bag_metadata(path) -> dict:
    """The ``rosbag2_bagfile_information`` of a bare MCAP file, as rosbag2 keeps it inside the file or,
    for a file another tool wrote, made from the file's summary; the counts, times and file list are
    always the summary's (:func:`mcap_summary`)."""
    path = Path(path)
    summary, meta = mcap_summary(path)
    st = summary.statistics
    n = int(st.message_count)
    start = int(st.message_start_time) if n else 0
    duration = {"nanoseconds": int(st.message_end_time) - start if n else 0}
    counts = {c.topic: int(st.channel_message_counts.get(c.id, 0)) for c in summary.channels.values()}
    topics = []
    for c in summary.channels.values():
        schema = summary.schemas.get(c.schema_id)
        qos = yaml.safe_load(c.metadata.get("offered_qos_profiles", "") or "[]") or []
        topics.append(
            {
                "message_count": counts[c.topic],
                "topic_metadata": {
                    "name": c.topic,
                    "type": schema.name if schema is not None else "",
                    "serialization_format": c.message_encoding,
                    "offered_qos_profiles": qos if isinstance(qos, list) else [],
                    "type_description_hash": c.metadata.get("topic_type_hash", ""),
                },
            }
        )
    meta.update(
        version=min(int(meta.get("version", 9) or 9), 9),
        storage_identifier="mcap",
        relative_file_paths=[path.name],
        files=[
            {
                "path": path.name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": duration,
                "message_count": n,
            }
        ],
        duration=duration,
        starting_time={"nanoseconds_since_epoch": start},
        message_count=n,
        topics_with_message_count=topics,
    )
    meta.setdefault("compression_format", "")
    meta.setdefault("compression_mode", "")
    meta.setdefault("custom_data", {})
    meta.setdefault("ros_distro", "")
    return meta


_BARE_FOLDERS: dict[Path, Path] = {}


def _bare_mcap_folder(path: Path) -> Path:
    """A bare MCAP file seen as a bag folder: a temporary folder (removed at exit) holding a link to the
    file and the metadata.yaml of :func:`mcap_bag_metadata`, once per file and process."""
    key = path.resolve()
    folder = _BARE_FOLDERS.get(key)
    if folder is not None and folder.is_dir():
        return folder
    meta = mcap_bag_metadata(path)
    folder = Path(tempfile.mkdtemp(prefix="circlat-mcap-"))
    atexit.register(shutil.rmtree, folder, True)
    (folder / path.name).symlink_to(key)
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}, sort_keys=False))
    _BARE_FOLDERS[key] = folder
    return folder


def bag_folder(path) -> Path:
    """The bag folder for a folder or for one of its storage files (``bag_0.mcap`` -> ``bag/``); a bare
    MCAP file (no metadata.yaml beside it) reads as a bag of its own, as ``ros2 bag`` reads one."""
    path = Path(path)
    if is_bare_mcap(path):
        return _bare_mcap_folder(path)
    if path.is_file() and path.suffix in (".mcap", ".db3"):
        if (path.parent / "metadata.yaml").is_file():
            return path.parent
        raise CirclatError(
            f"{path} is a storage file without its metadata.yaml; pass the bag folder, or rebuild "
            f"one with `circlat bag recover {path} NEW_BAG`."
        )
    return path


@contextlib.contextmanager
def open_bag(path) -> Iterator[Reader]:
    """A rosbags Reader, opened; errors name the bag and the problem."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    folder = bag_folder(path)
    path = Path(path) if is_bare_mcap(path) else folder  # what the messages name
    if not folder.exists():
        raise CirclatError(f"bag {path} does not exist.")
    if folder.is_dir() and not (folder / "metadata.yaml").is_file():
        raise CirclatError(f"{path} is not a rosbag2 bag: it has no metadata.yaml.")
    try:
        reader = Reader(folder)
        reader.open()
    except ReaderError as e:
        raise CirclatError(f"bag {path} cannot be read: {e}") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, yaml.YAMLError) as e:
        raise CirclatError(
            f"bag {path} cannot be read ({type(e).__name__}: {e}); if it was cut short, "
            f"`circlat bag recover {path} NEW_BAG` keeps its complete chunks."
        ) from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def _zstd():
    """The zstd module rosbags itself uses (``compression.zstd`` on Python 3.14+, else ``backports.zstd``)."""
    try:
        return importlib.import_module("compression.zstd")
    except ImportError:
        return importlib.import_module("backports.zstd")


def corruption_errors() -> tuple[type[BaseException], ...]:
    """What reading a damaged bag raises, by type: rosbags' ReaderError, the storage layers' parse
    errors (struct, sqlite3, MCAP records) and the zstd decompressor's (the module rosbags itself
    uses: ``compression.zstd`` on Python 3.14+, ``backports.zstd`` before)."""
    import sqlite3
    import struct

    from rosbags.rosbag2.errors import ReaderError

    errs: list[type[BaseException]] = [
        ReaderError,
        ValueError,
        KeyError,
        OSError,
        EOFError,
        TypeError,
        IndexError,
        struct.error,
        sqlite3.Error,
    ]
    try:
        errs.append(_zstd().ZstdError)
    except (ImportError, AttributeError):
        pass
    return tuple(errs)


def iter_messages(reader, topics=None) -> Iterator[tuple[Connection, int, bytes]]:
    """(connection, timestamp_ns, rawdata) in log-time order per storage file.

    Connections are matched by topic and type only. rosbags' public ``Reader.messages`` also
    requires the QoS record of metadata.yaml to equal the storage file's, and real rosbag2 bags
    differ there (metadata.yaml writes infinite deadlines as 0, the MCAP file as 2^31-1 s): it
    yields nothing for them (tested on ../shared/data/rosbag2-real). So with rosbags 0.11 (the
    pinned range) the per-file readers are used; where they are not there, the public API is the
    fallback (tested)."""
    chosen = [c for c in reader.connections if topics is None or c.topic in topics]
    if not chosen:  # an empty list would mean "every connection" to rosbags
        return
    storages = getattr(getattr(reader, "storage", None), "storages", None)
    try:
        if storages is None:
            yield from reader.messages(connections=chosen)
            return
        wanted = {(c.topic, c.msgtype): c for c in chosen}
        message_compressed = reader.compression_mode == "message"
        for storage in storages:
            conns = {x.id: wanted[(x.topic, x.msgtype)] for x in storage.connections if (x.topic, x.msgtype) in wanted}
            if not conns:
                continue
            for sconn, t, raw in storage.messages([x for x in storage.connections if x.id in conns]):
                yield conns[sconn.id], t, (_zstd().decompress(raw) if message_compressed else raw)
    except corruption_errors() as e:
        raise CirclatError(
            f"bag {reader.path} is corrupt or truncated: {type(e).__name__}: {e} "
            f"(`circlat bag info --check` names the bad chunk)"
        ) from None


def custom_data(path) -> dict:
    """metadata.yaml's ``custom_data`` (empty when there is none); malformed metadata is an error
    naming the bag."""
    folder = bag_folder(path)
    if not folder.exists():
        raise CirclatError(f"bag {folder} does not exist.")
    f = folder / "metadata.yaml"
    try:
        meta = yaml.safe_load(f.read_text())["rosbag2_bagfile_information"]
    except (OSError, ValueError, yaml.YAMLError, KeyError, TypeError) as e:  # ValueError: not UTF-8 text
        raise CirclatError(
            f"bag {f.parent}: metadata.yaml cannot be read ({type(e).__name__}: {str(e)[:200]})."
        ) from None
    data = meta.get("custom_data") if isinstance(meta, dict) else None
    return data if isinstance(data, dict) else {}


def custom_json(path, key: str, default: Any) -> Any:
    """One JSON value of ``custom_data`` (``default`` when the key is absent); a value that is not
    valid JSON is an error naming the bag and the key, not silently ignored."""
    text = custom_data(path).get(key)
    if text is None:
        return default
    try:
        return json.loads(text)
    except (json.JSONDecodeError, TypeError) as e:
        raise CirclatError(
            f"bag {bag_folder(path)}: custom_data {key!r} is not valid JSON ({e}); "
            f"rewrite the bag with `circlat bag make`, or remove the key."
        ) from None


@dataclass
class Triple:
    stamp_ns: int
    reference: np.ndarray  # (h, w, c) uint8 RGB or grey
    current: np.ndarray
    yaw: float | None  # true relative yaw, radians, image convention (see angles.image_to_rep103)
    record: dict  # object, camera, poses (from custom_data) where known
    reference_depth: np.ndarray | None = (
        None  # (h, w) metres, NaN = no return: <image topic>/depth where the bag has it
    )
    current_depth: np.ndarray | None = None


TRUTH_CONVENTIONS = ("rep103", "image")


def truth_convention(path) -> str | None:
    """How the bag's truth quaternion turns, as its circlat.info says: ``rep103`` (right-hand about +z of
    the optical frame, as the node publishes; `circlat bag make`), ``image`` (counter-clockwise on the
    display: bags made before the REP 103 change say so by saying nothing else), None: no circlat.info
    at all (a bag copied or written by another tool), so the reader must be told."""
    info = custom_json(path, T.INFO_KEY, None)
    if not isinstance(info, dict):
        return None
    return "rep103" if str(info.get("yaw_convention", "")).startswith("rep103") else "image"


def iter_triples(
    path,
    reference_topic: str = T.REFERENCE,
    current_topic: str = T.CURRENT,
    truth_topic: str = T.TRUTH,
    depth: bool = False,
    convention: str | None = None,
) -> Iterator[Triple]:
    """Pairs synchronised by header stamp; the truth is optional (None when absent). ``depth``: also
    each view's aligned depth from ``<image topic>/depth`` (a bag without them is refused).
    ``convention`` (rep103 or image) says how the truth turns where the bag does not; a bag with a
    truth topic that says nothing and no ``convention`` is refused rather than read by a guess."""
    from rosbags.typesys import Stores, get_typestore

    if convention not in (None, *TRUTH_CONVENTIONS):
        raise CirclatError(f"truth convention {convention!r}; use rep103 or image.")
    ts = get_typestore(Stores.ROS2_JAZZY)
    path = Path(path) if is_bare_mcap(path) else bag_folder(path)  # the messages name what was given
    said = truth_convention(path)
    rep103 = (convention or said) == "rep103"
    pairs = custom_json(path, T.PAIRS_KEY, [])
    if not isinstance(pairs, list) or not all(isinstance(r, dict) and "stamp_ns" in r for r in pairs):
        raise CirclatError(f"bag {path}: custom_data {T.PAIRS_KEY!r} is not a list of pair records with stamp_ns.")
    records = {r["stamp_ns"]: r for r in pairs}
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
            raise CirclatError(
                f"bag {path}: the truth topic {truth_topic} holds {types[truth_topic]}, not {T.TRUTH_TYPE}."
            )
        with_truth = truth_topic in have
        if with_truth and said is None and convention is None:
            raise CirclatError(
                f"bag {path} does not say how its truth on {truth_topic} turns (no circlat.info): pass "
                "--truth-convention rep103 (right-hand about +z of the optical frame, as the node publishes) "
                "or image (counter-clockwise on the display)."
            )
        slots = {reference_topic: "ref", current_topic: "cur"}
        if depth:
            from ..depth import DepthError, depth_metres

            for t, name in ((reference_topic + "/depth", "ref_depth"), (current_topic + "/depth", "cur_depth")):
                if t not in have:
                    raise CirclatError(f"bag {path} has no depth topic {t} (topics: {sorted(have)}).")
                slots[t] = name
        pending: dict[int, dict] = {}
        for conn, _, raw in iter_messages(reader, {*slots, truth_topic}):
            msg: Any = ts.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            slot = pending.setdefault(stamp, {})
            if conn.topic == truth_topic:
                q = quaternion_yaw(msg.quaternion)
                slot["yaw"] = float(rep103_to_image(q)) if rep103 else q  # Triple.yaw: image convention
            elif slots[conn.topic].endswith("depth"):
                try:
                    slot[slots[conn.topic]] = depth_metres(msg)
                except DepthError as e:
                    raise CirclatError(f"bag {path}, {conn.topic} at {stamp} ns: {e}") from None
            else:
                slot[slots[conn.topic]] = decode_image(msg)
            if all(v in slot for v in slots.values()) and ("yaw" in slot or not with_truth):
                del pending[stamp]
                yield Triple(
                    stamp,
                    slot["ref"],
                    slot["cur"],
                    slot.get("yaw"),
                    records.get(stamp, {}),
                    slot.get("ref_depth"),
                    slot.get("cur_depth"),
                )
