"""An mcap file read record by record from its start (https://mcap.dev/spec): every whole chunk, no
summary needed -- a chunk cut off at the end of the file, or one whose bytes do not check out, is
left out. How a bag whose writer was killed is read."""
from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from pathlib import Path
from typing import Iterator


from nao_cpg.files import read_yaml
from .scanned import FileScan, ScannedTopic, zstd
from .store import BagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
# mcap opcodes (https://mcap.dev/spec)
_FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F


def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("string past the end of its record")
    return bytes(buf[pos + 4:end]).decode(), end


def _records(buf: memoryview) -> Iterator[tuple[int, memoryview]]:
    """The (opcode, body) records packed in ``buf`` (a chunk's records); ValueError when one overruns."""
    pos = 0
    while pos < len(buf):
        if pos + 9 > len(buf):
            raise ValueError("record header past the end")
        op = buf[pos]
        (n,) = _U64.unpack_from(buf, pos + 1)
        if pos + 9 + n > len(buf):
            raise ValueError(f"record 0x{op:02x} of {n} bytes past the end")
        yield op, buf[pos + 9:pos + 9 + n]
        pos += 9 + n


def _chunk_records(body: memoryview) -> memoryview:
    """The decompressed, checked records of a chunk record's body."""
    _, _, size = struct.unpack_from("<QQQ", body, 0)
    (crc,) = _U32.unpack_from(body, 24)
    compression, pos = _string(body, 28)
    (length,) = _U64.unpack_from(body, pos)
    data = body[pos + 8:pos + 8 + length]
    if len(data) != length:
        raise ValueError("chunk data past the end of its record")
    if compression == "zstd":
        data = memoryview(zstd.decompress(data))
    elif compression:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if len(data) != size:
        raise ValueError(f"chunk holds {len(data)} bytes, its header says {size}")
    if crc and zlib.crc32(data) != crc:
        raise ValueError("chunk CRC mismatch")
    return data


def _schema(body: memoryview) -> tuple[int, str]:
    (sid,) = _U16.unpack_from(body, 0)
    name, _ = _string(body, 2)
    return sid, name


def _channel(body: memoryview, schemas: dict[int, str]) -> tuple[int, ScannedTopic]:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    encoding, pos = _string(body, pos)
    (n,) = _U32.unpack_from(body, pos)
    pos += 4
    meta, end = {}, pos + n
    while pos < end:
        key, pos = _string(body, pos)
        meta[key], pos = _string(body, pos)
    qos = read_yaml(meta.get("offered_qos_profiles", "[]") or "[]") or []
    return cid, ScannedTopic(topic, schemas.get(sid, ""), encoding, qos if isinstance(qos, list) else [])


class McapFile:
    """An mcap file read record by record from its start: whole chunks only, no summary needed."""

    def __init__(self, path: Path, name: str):
        self.path = path
        self.info = FileScan(name, "mcap")
        self.parts: list[tuple[int, int, bool]] = []  # (body offset, length, is a chunk) of whole records
        self._schemas: dict[int, str] = {}
        self._scan()

    def _top_records(self, f, size: int) -> Iterator[tuple[int, int, int]]:
        """(opcode, body offset, body length) of the file's top-level records up to DataEnd; stops
        at a record cut off by the end of the file (its bytes count as ``tail_bytes``)."""
        pos = f.tell()
        while pos < size:
            header = f.read(9)
            if len(header) < 9 or pos + 9 + _U64.unpack_from(header, 1)[0] > size:
                self.info.tail_bytes = size - pos
                return
            (n,) = _U64.unpack_from(header, 1)
            if header[0] in (_DATA_END, _FOOTER):
                return
            yield header[0], pos + 9, n
            pos += 9 + n
            f.seek(pos)

    def _take(self, records, counts: dict, times: list) -> None:
        for op, rec in records:
            if op == _SCHEMA:
                sid, name = _schema(rec)
                self._schemas[sid] = name
            elif op == _CHANNEL:
                cid, topic = _channel(rec, self._schemas)
                self.info.topics.setdefault(cid, topic)
            elif op == _MESSAGE:
                cid, _, log_time = struct.unpack_from("<HIQ", rec, 0)
                counts[cid] += 1
                times.append(log_time)

    def _scan(self) -> None:
        size = self.path.stat().st_size
        info = self.info
        with self.path.open("rb") as f:
            if f.read(8) != MCAP_MAGIC:
                raise BagError(f"{self.path}: not an mcap file (wrong magic bytes)")
            header = f.read(9)
            if len(header) < 9 or header[0] != 0x01:
                raise BagError(f"{self.path}: not an mcap file (no header record)")
            f.seek(17 + _U64.unpack_from(header, 1)[0])
            counts: dict[int, int] = defaultdict(int)
            lo, hi = 2**63 - 1, 0
            for op, offset, length in self._top_records(f, size):
                if op not in (_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK):
                    continue
                body = memoryview(f.read(length))
                chunk_counts: dict[int, int] = defaultdict(int)
                times: list[int] = []
                try:
                    if op == _CHUNK:
                        records = list(_records(_chunk_records(body)))
                    else:
                        records = [(op, body)]
                    self._take(records, chunk_counts, times)
                except (ValueError, struct.error, zstd.ZstdError, UnicodeDecodeError):
                    if op == _CHUNK:
                        info.bad_chunks += 1
                    continue
                info.chunks += op == _CHUNK
                if op in (_CHUNK, _MESSAGE):
                    self.parts.append((offset, length, op == _CHUNK))
                for cid, n in chunk_counts.items():
                    counts[cid] += n
                if times:
                    lo, hi = min(lo, min(times)), max(hi, max(times))
            f.seek(max(size - 8, 0))
            info.complete = info.tail_bytes == 0 and f.read(8) == MCAP_MAGIC and size > 16
        for cid, n in counts.items():
            if cid in info.topics:
                info.topics[cid].count = n
        info.message_count = sum(t.count for t in info.topics.values())
        info.start_ns, info.end_ns = (lo, hi) if info.message_count else (0, 0)

    def messages(self, ids: set[int]) -> Iterator[tuple[int, int, bytes]]:
        """(timestamp_ns, topic id, data) of the given topics, in the order of the file."""
        with self.path.open("rb") as f:
            for offset, length, is_chunk in self.parts:
                f.seek(offset)
                body = memoryview(f.read(length))
                records = _records(_chunk_records(body)) if is_chunk else [(_MESSAGE, body)]
                for op, rec in records:
                    if op == _MESSAGE:
                        cid, _, log_time = struct.unpack_from("<HIQ", rec, 0)
                        if cid in ids:
                            yield log_time, cid, bytes(rec[22:])

