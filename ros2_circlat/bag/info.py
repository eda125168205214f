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

"""``circlat bag info``: topics, types, counts, duration and storage of any rosbag2 bag."""

from __future__ import annotations

from pathlib import Path

from .read import custom_data, open_bag


def _deserialise_all(messages) -> tuple[int, dict[str, int], list[str]]:
    """Each (type name, CDR bytes) deserialised as its type: (messages read, {unknown type: count},
    problems). A type the Jazzy typestore does not know is counted and named, not a failure."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    n, unknown, problems = 0, dict[str, int](), []
    for msgtype, raw in messages:
        if msgtype not in ts.fielddefs:
            unknown[msgtype] = unknown.get(msgtype, 0) + 1
            continue
        try:
            ts.deserialize_cdr(raw, msgtype)
        except Exception as e:  # a message that does not deserialise as its type
            problems.append(f"message {n} does not deserialise: {type(e).__name__}: {e}")
            break
        n += 1
    return n, unknown, problems


def _unknown_notes(unknown: dict[str, int]) -> list[str]:
    return [
        f"{c} messages of type {t} not deserialised: the Jazzy typestore does not know it" for t, c in unknown.items()
    ]


def check_bag(path) -> dict:
    """Every CRC of every MCAP file, then every message read and deserialised: {ok, problems, notes,
    chunks, messages_read}; a CRC of 0 (not computed) and a message type the typestore does not know
    are notes, not problems."""
    from ..errors import CirclatError
    from .mcap_check import check_mcap
    from .read import bag_folder, iter_messages

    path = bag_folder(path)
    problems, notes, chunks = [], [], 0
    for f in sorted(path.glob("*.mcap")):
        rep = check_mcap(f)
        chunks += rep.chunks
        problems += [f"{f.name}: {p}" for p in rep.problems]
        notes += [f"{f.name}: {p}" for p in rep.notes]
    n, unknown = 0, dict[str, int]()
    try:
        with open_bag(path) as r:
            n, unknown, bad = _deserialise_all((conn.msgtype, raw) for conn, _, raw in iter_messages(r))
            problems += bad
    except CirclatError as e:
        problems.append(str(e))
    notes += _unknown_notes(unknown)
    return {"ok": not problems, "problems": problems, "notes": notes, "chunks": chunks, "messages_read": n}


def mcap_file_info(path, check: bool = False) -> dict:
    """``bag info`` of a bare MCAP file (no metadata.yaml beside it), as ``ros2 bag info`` reads one: from
    the file's own summary (channels, schemas, counts, times, chunk compression) and, for a file rosbag2
    wrote, the custom data of its ``rosbag2`` metadata record. ``check``: every CRC (:func:`check_mcap`)."""
    from .mcap_check import check_mcap
    from .read import mcap_summary

    path = Path(path)
    summary, meta = mcap_summary(path)
    st = summary.statistics
    counts = st.channel_message_counts
    topics = [
        {
            "topic": c.topic,
            "type": summary.schemas[c.schema_id].name if c.schema_id in summary.schemas else "",
            "count": int(counts.get(c.id, 0)),
            "serialization": c.message_encoding,
        }
        for c in summary.channels.values()
    ]
    n = int(st.message_count)
    compression = sorted({ci.compression for ci in summary.chunk_indexes if ci.compression})
    info = {
        "path": str(path),
        "duration_s": (st.message_end_time - st.message_start_time) / 1e9 if n else 0.0,
        "start_ns": st.message_start_time if n else None,
        "end_ns": st.message_end_time if n else None,
        "messages": n,
        "compression": f"chunks {', '.join(compression)}" if compression else "none",
        "ros_distro": meta.get("ros_distro", ""),
        "topics": topics,
        "storage": "mcap",
        "version": "bare MCAP file (no metadata.yaml)",
        "files": [path.name],
        "custom_data_keys": sorted(meta.get("custom_data") or {}),
    }
    if check:  # the same checks as a bag folder's: every CRC, then every message of the intact chunks
        from .mcap_check import recover_messages

        rep = check_mcap(path)
        n, unknown, bad = _deserialise_all((ch.schema_name, raw) for ch, _, raw in recover_messages(path))
        problems = rep.problems + bad
        notes = rep.notes + _unknown_notes(unknown)
        info["check"] = {"ok": not problems, "problems": problems, "notes": notes, "chunks": rep.chunks}
        info["check"]["messages_read"] = n
    return info


def bag_info(path, check: bool = False) -> dict:
    from .read import bag_folder

    p = Path(path)
    if p.is_file() and p.suffix == ".mcap" and not (p.parent / "metadata.yaml").is_file():
        return mcap_file_info(p, check)
    path = bag_folder(path)
    with open_bag(path) as r:
        topics = [
            {
                "topic": c.topic,
                "type": c.msgtype,
                "count": c.msgcount,
                "serialization": getattr(c.ext, "serialization_format", ""),
            }
            for c in r.connections
        ]
        info = {
            "path": str(path),
            "duration_s": r.duration / 1e9 if r.message_count else 0.0,
            "start_ns": r.start_time if r.message_count else None,
            "end_ns": r.end_time if r.message_count else None,
            "messages": r.message_count,
            "compression": f"{r.compression_mode or 'none'} {r.compression_format or ''}".strip(),
            "ros_distro": r.ros_distro,
            "topics": topics,
        }
    import yaml

    meta = yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    info["storage"] = meta.get("storage_identifier")
    info["version"] = meta.get("version")
    info["files"] = list(meta.get("relative_file_paths") or [])
    info["custom_data_keys"] = sorted(custom_data(path))
    if check:
        info["check"] = check_bag(path)
    return info


def format_info(info: dict) -> str:
    lines = [
        f"Bag:          {info['path']}",
        f"Version:      {info['version']}",
        f"Storage:      {info['storage']} ({', '.join(info['files'])})",
        f"Compression:  {info['compression']}",
        f"Duration:     {info['duration_s']:.3f} s",
        f"Messages:     {info['messages']}",
    ]
    if info.get("ros_distro"):
        lines.append(f"ROS distro:   {info['ros_distro']}")
    w = max([len(t["topic"]) for t in info["topics"]] + [5])
    lines.append("Topics:")
    for t in info["topics"]:
        lines.append(f"  {t['topic']:<{w}}  {t['type']:<40}  {t['count']:>7}  {t['serialization']}")
    if info["custom_data_keys"]:
        lines.append(f"Custom data:  {', '.join(info['custom_data_keys'])}")
    if "check" in info:
        c = info["check"]
        lines.append(
            f"Check:        {'ok' if c['ok'] else 'FAILED'} ({c['chunks']} chunks, {c['messages_read']} messages read)"
        )
        lines += [f"  {p}" for p in c["problems"]]
        lines += [f"  note: {p}" for p in c.get("notes", [])]
    return "\n".join(lines)
