"""What a bag's storage files hold, as read from the files alone: the storage files of a folder, and
per file its topics, counts and times (``FileScan``). ``mcap_file`` and ``sqlite_file`` fill them in;
``scan.Scan`` puts the files of a bag together."""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

if sys.version_info >= (3, 14):
    from compression import zstd  # rosbag2's file compression and mcap's chunk compression
else:
    from backports import zstd

__all__ = ["SUFFIXES", "FileScan", "ScannedTopic", "storage_files", "zstd"]
SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}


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


def storage_files(path: Path) -> list[Path]:
    """The storage files in a bag folder (``.mcap``, ``.db3``, either ``.zstd``-compressed)."""
    return sorted(p for p in path.iterdir() if p.is_file() and (
        p.suffix in SUFFIXES or (p.suffix == ".zstd" and Path(p.stem).suffix in SUFFIXES)))
