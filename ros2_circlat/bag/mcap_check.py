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

"""MCAP integrity: verify the CRCs, recover the complete chunks of a damaged file, and rewrite a
rosbags-written file as Jazzy's rosbag2 writes it.

rosbags' MCAP writer leaves every CRC at 0 ("not available"), so a bit flip inside a compressed
chunk could pass as data, and it records ``ros_distro: rosbags`` and no ``topic_type_hash``.
:func:`rewrite_as_rosbag2` rewrites the file with the ``mcap`` library (chunk, data-section and
summary CRCs, the rosbag2 metadata and channel metadata Jazzy writes); :func:`check_mcap` verifies
every CRC by the MCAP specification (https://mcap.dev/spec) and names the bad chunk;
:func:`recover_messages` walks a truncated or damaged file record by record and yields the messages
of every complete, intact chunk (what ``mcap recover`` does).
"""

from __future__ import annotations

import struct
from binascii import crc32
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CirclatError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL = 0x01, 0x02, 0x03, 0x04
OP_MESSAGE, OP_CHUNK, OP_DATA_END = 0x05, 0x06, 0x0F


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            from compression import zstd  # Python 3.14
        except ImportError:
            from backports import zstd  # what rosbags installs
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return decompress(data)
    raise ValueError(f"unknown chunk compression {compression!r}")


def _records(buf, start: int = len(MAGIC)) -> Iterator[tuple[int, int, int, int]]:
    """(opcode, record offset, body offset, body length) until the footer; stops at a truncated record."""
    pos = start
    while pos + 9 <= len(buf):
        op = buf[pos]
        (n,) = struct.unpack_from("<Q", buf, pos + 1)
        if pos + 9 + n > len(buf):
            return
        yield op, pos, pos + 9, n
        if op == OP_FOOTER:
            return
        pos += 9 + n


@dataclass
class Chunk:
    """One Chunk record: where it is and its parsed header fields."""

    index: int
    offset: int
    crc_offset: int  # where the uncompressed CRC (uint32) sits
    stored_crc: int
    compression: str
    uncompressed_size: int
    payload: tuple[int, int]  # (start, end) of the compressed records

    def records(self, buf) -> bytes:
        raw = _decompress(bytes(buf[self.payload[0] : self.payload[1]]), self.compression, self.uncompressed_size)
        if len(raw) != self.uncompressed_size:
            raise ValueError(f"size {len(raw)} != {self.uncompressed_size}")
        return raw


def _chunk(buf, index: int, off: int, b0: int) -> Chunk:
    usize, ucrc = struct.unpack_from("<QI", buf, b0 + 16)
    (clen,) = struct.unpack_from("<I", buf, b0 + 28)
    comp = bytes(buf[b0 + 32 : b0 + 32 + clen]).decode()
    (rlen,) = struct.unpack_from("<Q", buf, b0 + 32 + clen)
    p0 = b0 + 40 + clen
    return Chunk(index, off, b0 + 24, ucrc, comp, usize, (p0, p0 + rlen))


def _open(path) -> bytearray:
    buf = bytearray(Path(path).read_bytes())
    if buf[: len(MAGIC)] != MAGIC:
        raise CirclatError(f"{path} is not an MCAP file (no MCAP magic; {len(buf)} bytes).")
    return buf


@dataclass
class CheckReport:
    path: str
    chunks: int = 0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what is not a fault (a CRC of 0: not computed)
    complete: bool = False  # the footer was reached

    @property
    def ok(self) -> bool:
        return self.complete and not self.problems


def check_mcap(path) -> CheckReport:
    """Verify every CRC of an MCAP file (a stored 0 means 'not computed' by the MCAP specification: a
    note, not a problem)."""
    buf = _open(path)
    rep = CheckReport(str(path))
    for op, off, b0, _n in _records(buf):
        if op == OP_CHUNK:
            ch = _chunk(buf, rep.chunks, off, b0)
            rep.chunks += 1
            try:
                got = crc32(ch.records(buf))
            except Exception as e:  # the decompressor's own error on garbage
                rep.problems.append(f"chunk {ch.index} at byte {off}: cannot be decompressed ({type(e).__name__}: {e})")
                continue
            if ch.stored_crc == 0:  # the MCAP spec: 0 = not computed (rosbags' writer leaves it so)
                rep.notes.append(f"chunk {ch.index} at byte {off}: no CRC written (0: not computed); it decompresses")
            elif got != ch.stored_crc:
                rep.problems.append(
                    f"chunk {ch.index} at byte {off}: CRC mismatch (stored {ch.stored_crc:#010x}, computed {got:#010x})"
                )
        elif op == OP_DATA_END:
            (stored,) = struct.unpack_from("<I", buf, b0)
            if stored and stored != crc32(buf[:off]):
                rep.problems.append(f"data section CRC mismatch (DataEnd at byte {off})")
        elif op == OP_FOOTER:
            rep.complete = True
            summary_start, _, stored = struct.unpack_from("<QQI", buf, b0)
            if summary_start and stored and stored != crc32(buf[summary_start : b0 + 16]):
                rep.problems.append(f"summary CRC mismatch (summary at byte {summary_start})")
    if not rep.complete:
        rep.problems.append(f"truncated: no footer ({len(buf)} bytes; {rep.chunks} complete chunks before the end)")
    return rep


@dataclass
class Channel:
    id: int
    topic: str
    schema_name: str
    encoding: str


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def recover_messages(path, report: list | None = None) -> Iterator[tuple[Channel, int, bytes]]:
    """(channel, log time ns, CDR bytes) of every message in an intact chunk, in file order.

    Damaged chunks (bad CRC, undecodable) and a truncated tail are skipped and described in
    ``report`` when given. Schemas and channels are taken from wherever they appear.
    """
    buf = _open(path)
    schemas: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    n_chunk = 0

    def walk(data, base_records):
        for op, _off, b0, n in base_records:
            if op == OP_SCHEMA:
                (sid,) = struct.unpack_from("<H", data, b0)
                schemas[sid], _ = _string(data, b0 + 2)
            elif op == OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", data, b0)
                topic, pos = _string(data, b0 + 4)
                enc, _ = _string(data, pos)
                channels[cid] = Channel(cid, topic, schemas.get(sid, ""), enc)
            elif op == OP_MESSAGE:
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", data, b0)
                if cid in channels:
                    yield channels[cid], log_time, bytes(data[b0 + 22 : b0 + n])

    for op, off, b0, n in _records(buf):
        if op == OP_CHUNK:
            ch = _chunk(buf, n_chunk, off, b0)
            n_chunk += 1
            try:
                raw = ch.records(buf)
                if ch.stored_crc and crc32(raw) != ch.stored_crc:
                    raise ValueError("CRC mismatch")
            except Exception as e:
                if report is not None:
                    report.append(f"chunk {ch.index} at byte {off} skipped: {type(e).__name__}: {e}")
                continue
            yield from walk(raw, _records(raw, 0))
        elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
            yield from walk(buf, [(op, off, b0, n)])
        elif op == OP_DATA_END:
            break


def rewrite_as_rosbag2(path, ros_distro: str = "jazzy", type_hashes: dict[str, str] | None = None) -> int:
    """Rewrite an MCAP file as Jazzy's rosbag2 writes it, with the ``mcap`` library: the embedded
    ``rosbag2`` metadata says ``ros_distro``, every channel carries ``topic_type_hash`` (RIHS01, from
    ``type_hashes`` {msgtype: hash}) beside its offered QoS, and the file has its chunk, data and
    summary CRCs. Same schemas, channels, messages (log and publish times), chunk compression.
    Written beside the file and renamed over it; returns the number of messages."""
    import os
    import tempfile

    import yaml
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    path = Path(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        chunks = summary.chunk_indexes if summary else []
        compression = (
            CompressionType.ZSTD
            if chunks and chunks[0].compression == "zstd"
            else CompressionType.LZ4
            if chunks and chunks[0].compression == "lz4"
            else CompressionType.NONE
        )
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp", dir=path.parent)
        n = 0
        try:
            with os.fdopen(fd, "wb") as out:
                w = Writer(out, compression=compression, enable_crcs=True, enable_data_crcs=True)
                w.start(profile="ros2", library="ros2_circlat (mcap-python)")
                schema_ids, channel_ids = {}, {}
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    if schema is None:  # a ros2 profile's channels always name a schema
                        raise CirclatError(f"{path}: channel {channel.topic} has no schema.")
                    if schema.id not in schema_ids:
                        schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                    if channel.id not in channel_ids:
                        meta = dict(channel.metadata)
                        meta["topic_type_hash"] = (type_hashes or {}).get(schema.name, meta.get("topic_type_hash", ""))
                        channel_ids[channel.id] = w.register_channel(
                            channel.topic, channel.message_encoding, schema_ids[schema.id], meta
                        )
                    w.add_message(
                        channel_ids[channel.id],
                        log_time=message.log_time,
                        data=message.data,
                        publish_time=message.publish_time,
                        sequence=message.sequence,
                    )
                    n += 1
                for name, data in metadata:
                    if name == "rosbag2" and "serialized_metadata" in data:
                        info = yaml.safe_load(data["serialized_metadata"]) or {}
                        info["ros_distro"] = ros_distro
                        data = {**data, "serialized_metadata": yaml.safe_dump(info, sort_keys=False)}
                    w.add_metadata(name, data)
                w.finish()
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return n
