"""A bag folder read from its storage files alone (metadata.yaml is not looked at): how a bag that
was not closed is read, and what ``recovery.reindex`` writes metadata.yaml from."""
from __future__ import annotations

import heapq
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from .mcap_file import McapFile
from .scanned import SUFFIXES, ScannedTopic, storage_files, zstd
from .sqlite_file import SqliteFile
from .store import BagError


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
        cls = McapFile if self.storage == "mcap" else SqliteFile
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
