"""Bags that were not closed get their metadata.yaml back.

A recorder killed with SIGKILL, or stopped by a full disk, leaves a bag folder without
metadata.yaml and an mcap file without its summary and footer (or a sqlite3 file with an unfinished
transaction). ``scan.Scan`` reads what its storage files hold; ``reindex()`` writes metadata.yaml
from it, as ``ros2 bag reindex`` does. Pure Python, no rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from nao_cpg.files import write_atomic

from .scan import Scan
from .scanned import ScannedTopic
from .store import BagError, typestore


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
    try:
        return write_atomic(target, yaml.safe_dump(meta, default_flow_style=False, sort_keys=True))
    except OSError as exc:
        raise BagError(f"cannot write {target}: {exc.strerror or exc}") from None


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
