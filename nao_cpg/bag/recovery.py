"""Bags that were not closed: what their storage files hold, and metadata.yaml rebuilt from it.

A recorder killed with SIGKILL, or stopped by a full disk, leaves a bag folder without
metadata.yaml and an mcap file without its summary and footer (or a sqlite3 file with an unfinished
transaction). ``scan()`` reads the storage files of such a folder directly: every whole mcap chunk
(a chunk cut off at the end of the file, or one whose bytes do not check out, is left out) and every
committed sqlite3 row (opening the file read-write rolls an unfinished transaction back, as sqlite
does for any writer). ``reindex()`` writes metadata.yaml from them, as ``ros2 bag reindex`` does.
Pure Python, no rclpy.
"""
from __future__ import annotations

import heapq
import os
import shutil
import sqlite3
import struct
import sys
import tempfile
import zlib
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import yaml

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

from .io import BagError, typestore

MCAP_MAGIC = b"\x89MCAP0\r\n"
SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
# mcap opcodes (https://mcap.dev/spec)
_FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F


@dataclass
class ScannedTopic:
    """One topic as its storage file records it."""
    name: str
    msgtype: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ""
    count: int = 0


@dataclass
class FileScan:
    """What one storage file holds: topics (by the file's own id), message counts and times, and
    ``complete`` (an mcap with its footer, a sqlite3 file the writer committed its metadata to)."""
    name: str  # as in the bag folder (with .zstd when compressed)
    storage: str
    topics: dict[int, ScannedTopic] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0
    complete: bool = False
    chunks: int = 0
    bad_chunks: int = 0
    tail_bytes: int = 0  # mcap: bytes after the last whole record (a chunk cut off)


# --------------------------------------------------------------------------------------- mcap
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
    qos = yaml.safe_load(meta.get("offered_qos_profiles", "[]") or "[]") or []
    return cid, ScannedTopic(topic, schemas.get(sid, ""), encoding, qos if isinstance(qos, list) else [])


class _McapFile:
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


# ------------------------------------------------------------------------------------ sqlite3
_JOURNAL_MAGIC = bytes.fromhex("d9d505f920a163d7")


def hot_journal(db3: Path) -> bool:
    """Whether ``db3`` has a rollback journal a killed writer left to be rolled back. sqlite writes
    the journal's magic number (and syncs it) before it changes the database file, so a journal
    without it is left over from a transaction that never reached the file: the file is whole."""
    try:
        with open(f"{db3}-journal", "rb") as f:
            return f.read(8) == _JOURNAL_MAGIC
    except OSError:
        return False


def _connect(path: Path) -> sqlite3.Connection:
    """Read-write when possible: sqlite rolls an unfinished (hot-journal) transaction back on the
    first read, which a read-only connection cannot do."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=rw", uri=True)
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return conn
    except sqlite3.OperationalError:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return conn


class _SqliteFile:
    def __init__(self, path: Path, name: str):
        self.path = path
        self.info = FileScan(name, "sqlite3")
        try:
            conn = _connect(path)
        except sqlite3.Error as exc:
            raise BagError(f"{path}: cannot be opened as sqlite3 ({exc})") from None
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if not {"messages", "topics"} <= tables:
                raise BagError(f"{path}: not a rosbag2 sqlite3 file (no messages and topics tables)")
            cols = [r[1] for r in conn.execute("PRAGMA table_info(topics)")]
            wanted = ("id", "name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash")
            rows = conn.execute(f"SELECT {', '.join(c if c in cols else repr('') for c in wanted)} "
                                f"FROM topics ORDER BY id").fetchall()
            for tid, name, msgtype, fmt, qos, digest in rows:
                parsed = yaml.safe_load(qos or "[]") or []
                self.info.topics[tid] = ScannedTopic(name, msgtype, fmt or "cdr",
                                                     parsed if isinstance(parsed, list) else [], digest or "")
            lo, hi = 2**63 - 1, 0
            for tid, n, t0, t1 in conn.execute(
                    "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id"):
                if tid in self.info.topics:
                    self.info.topics[tid].count = n
                    lo, hi = min(lo, t0), max(hi, t1)
            if "metadata" in tables:
                self.info.complete = conn.execute("SELECT count(*) FROM metadata").fetchone()[0] > 0
        except sqlite3.Error as exc:
            raise BagError(f"{path}: damaged sqlite3 file ({exc})") from None
        finally:
            conn.close()
        self.info.message_count = sum(t.count for t in self.info.topics.values())
        self.info.start_ns, self.info.end_ns = (lo, hi) if self.info.message_count else (0, 0)

    def messages(self, ids: set[int]) -> Iterator[tuple[int, int, bytes]]:
        conn = _connect(self.path)
        try:
            marks = ",".join("?" * len(ids))
            for tid, stamp, data in conn.execute(
                    f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) "
                    f"ORDER BY timestamp, id", sorted(ids)):
                yield stamp, tid, bytes(data)
        except sqlite3.Error as exc:
            raise BagError(f"{self.path}: damaged sqlite3 file ({exc})") from None
        finally:
            conn.close()


# ------------------------------------------------------------------------------------ the bag
def storage_files(path: Path) -> list[Path]:
    """The storage files in a bag folder (``.mcap``, ``.db3``, either ``.zstd``-compressed)."""
    return sorted(p for p in path.iterdir() if p.is_file() and (
        p.suffix in SUFFIXES or (p.suffix == ".zstd" and Path(p.stem).suffix in SUFFIXES)))


class Scan:
    """A bag folder read from its storage files alone (metadata.yaml is not looked at).

    ``files`` the FileScan of each storage file; ``topics`` by name, counts summed over the files;
    ``messages(topic)`` (timestamp_ns, data) in time order. Use as a context manager (or ``close()``):
    a compressed file is decompressed into a temporary folder for as long as the scan is open."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise BagError(f"no bag at {self.path}: not a folder")
        found = storage_files(self.path)
        if not found:
            raise BagError(f"{self.path} is not a rosbag2 bag: no .mcap or .db3 file in it")
        kinds = {SUFFIXES[Path(p.name.removesuffix(".zstd")).suffix] for p in found}
        if len(kinds) > 1:
            raise BagError(f"bag {self.path} mixes storages ({', '.join(p.name for p in found)})")
        self.storage = kinds.pop()
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._files = []
        try:
            for p in found:
                self._files.append(self._open_file(p))
        except BaseException:
            self.close()
            raise
        self.files = [f.info for f in self._files]
        self.topics: dict[str, ScannedTopic] = {}
        for f in self.files:
            for t in f.topics.values():
                have = self.topics.setdefault(t.name, ScannedTopic(t.name, t.msgtype, t.serialization_format,
                                                                   t.offered_qos_profiles, t.type_description_hash))
                if have.msgtype != t.msgtype:
                    raise BagError(f"bag {self.path}: topic {t.name} is {have.msgtype} in one file, "
                                   f"{t.msgtype} in {f.name}")
                have.count += t.count
        self.message_count = sum(f.message_count for f in self.files)
        with_msgs = [f for f in self.files if f.message_count]
        self.start_ns = min((f.start_ns for f in with_msgs), default=0)
        self.end_ns = max((f.end_ns for f in with_msgs), default=0)
        self.complete = all(f.complete for f in self.files)

    def _open_file(self, p: Path):
        local = p
        if p.suffix == ".zstd":
            if self._tmp is None:
                self._tmp = tempfile.TemporaryDirectory(prefix="nao_cpg_bag_")
            local = Path(self._tmp.name) / p.stem
            try:
                with zstd.open(p, "rb") as src, local.open("wb") as dst:
                    shutil.copyfileobj(src, dst)
            except (zstd.ZstdError, EOFError) as exc:
                raise BagError(f"{p}: damaged zstd file ({exc})") from None
        cls = _McapFile if self.storage == "mcap" else _SqliteFile
        return cls(local, p.name)

    def messages(self, topic: str) -> Iterator[tuple[int, bytes]]:
        streams = []
        for k, f in enumerate(self._files):
            ids = {cid for cid, t in f.info.topics.items() if t.name == topic}
            if ids:
                streams.append(sorted(((stamp, k, n, data) for n, (stamp, _, data) in enumerate(f.messages(ids))),
                                      key=lambda m: (m[0], m[2])))
        for stamp, _, _, data in heapq.merge(*streams):
            yield stamp, data

    def summary(self) -> str:
        """What was recovered, in a sentence: messages, topics, chunks left out."""
        parts = []
        for f in self.files:
            s = f"{f.message_count} messages in {f.name}"
            if f.storage == "mcap":
                s += f" ({f.chunks} whole chunk{'s' if f.chunks != 1 else ''}"
                if f.bad_chunks:
                    s += f", {f.bad_chunks} damaged chunk(s) left out"
                if f.tail_bytes:
                    s += f", the last {f.tail_bytes} bytes (a chunk cut off) left out"
                s += ")"
            parts.append(s)
        return "; ".join(parts)

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "Scan":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _type_hash(topic: ScannedTopic) -> str:
    if topic.type_description_hash:
        return topic.type_description_hash
    try:
        return typestore().hash_rihs01(topic.msgtype)
    except Exception:  # a type the store does not know: rosbag2 leaves the hash empty too
        return ""


def metadata(scan: Scan) -> dict:
    """metadata.yaml (rosbag2 version 9, as rosbags writes it) for what ``scan`` found."""
    compressed = any(f.name.endswith(".zstd") for f in scan.files)
    duration = max(0, scan.end_ns - scan.start_ns)
    return {"rosbag2_bagfile_information": {
        "version": 9,
        "storage_identifier": scan.storage,
        "relative_file_paths": [f.name for f in scan.files],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": scan.start_ns},
        "message_count": scan.message_count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": t.serialization_format,
                                "offered_qos_profiles": t.offered_qos_profiles,
                                "type_description_hash": _type_hash(t)},
             "message_count": t.count}
            for t in scan.topics.values()],
        "compression_format": "zstd" if compressed else "",
        "compression_mode": "file" if compressed else "",
        "files": [{"path": f.name, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                   "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns)}, "message_count": f.message_count}
                  for f in scan.files],
        "custom_data": None,
        "ros_distro": "rosbags",
    }}


def write_metadata(path: Path, meta: dict) -> Path:
    """Write ``meta`` as ``path``/metadata.yaml, atomically (a temporary file renamed over it)."""
    target = path / "metadata.yaml"
    tmp = target.with_suffix(".yaml.tmp")
    try:
        tmp.write_text(yaml.safe_dump(meta, default_flow_style=False, sort_keys=True))
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f"cannot write {target}: {exc.strerror or exc}") from None
    return target


@dataclass
class Reindexed:
    """What ``reindex()`` wrote: the metadata.yaml path, the bag as scanned, and whether the
    storage files were closed properly (else the counts are what could be recovered)."""
    metadata_path: Path
    storage: str
    message_count: int
    topics: dict[str, int]
    complete: bool
    summary: str


def reindex(path: str | Path) -> Reindexed:
    """Rebuild ``path``/metadata.yaml from the bag's storage files (an existing one is replaced).

    Raises BagError for a path that is not a bag folder or whose files cannot be read at all."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"no bag at {path}: the path does not exist")
    if not path.is_dir():
        raise BagError(f"{path} is a file, not a rosbag2 bag folder")
    with Scan(path) as scan:
        target = write_metadata(path, metadata(scan))
        return Reindexed(target, scan.storage, scan.message_count, {t.name: t.count for t in scan.topics.values()},
                         scan.complete, scan.summary())
