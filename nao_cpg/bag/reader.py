"""Reading rosbag2 bags: ``info()`` lists the topics, ``read_raw()`` gives a topic's CDR bytes and
``read_messages()`` its decoded rosbags messages (``arrays`` turns them into numpy arrays). A topic
is named as recorded (``/joint_states``, ``/worker_3/joint_states``) or by its relative name
(``joint_states``) when exactly one recorded topic ends with it.

Every problem with a bag -- missing, not a bag, truncated to nothing, empty, without the topic asked
for -- is a ``BagError`` (a ``ValueError``) whose message names the bag and the problem. A bag that
was not closed (its recorder killed, its disk full: no metadata.yaml, or an mcap without its summary)
is read from what its storage files hold -- every whole mcap chunk, every committed sqlite3 row,
``scan.Scan`` -- with a ``BagRecoveredWarning`` saying what was recovered (``recovery.reindex`` writes
its metadata.yaml). Pure Python, no rclpy.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from rosbags.rosbag2 import Reader

from nao_cpg.files import read_yaml
from .mcap_file import MCAP_MAGIC
from .scan import Scan, storage_files
from .sqlite_file import hot_journal
from .store import BagError, BagRecoveredWarning, typestore


@dataclass
class TopicInfo:
    """One recorded topic: its name, message type and message count."""
    name: str
    msgtype: str
    count: int


@dataclass
class BagInfo:
    """A bag: its storage (mcap, sqlite3), first message [ns since the epoch], duration [s], message
    count, and topics by recorded name."""
    path: Path
    storage: str
    start_ns: int
    duration_s: float
    message_count: int
    topics: dict[str, TopicInfo] = field(default_factory=dict)

    def find(self, topic: str) -> TopicInfo:
        """The recorded topic named ``topic`` (absolute), or ending with ``/topic`` (relative)."""
        if topic in self.topics:
            return self.topics[topic]
        rel = "/" + topic.strip("/")
        found = [t for name, t in self.topics.items() if name == rel or name.endswith(rel)]
        if len(found) == 1:
            return found[0]
        if not self.topics:
            raise BagError(f"bag {self.path} is empty: no messages at all (so no {topic})")
        listing = ", ".join(f"{t.name} [{t.msgtype}, {t.count}]" for t in self.topics.values())
        if not found:
            raise BagError(f"bag {self.path} has no topic {topic} (its topics: {listing})")
        raise BagError(f"bag {self.path}: topic {topic} is ambiguous ({', '.join(t.name for t in found)})")


def _check_folder(path: Path) -> str | None:
    """Raise BagError for a path that is no bag; else why the bag must be read from its storage
    files (not closed), or None for a closed bag."""
    if not path.exists():
        raise BagError(f"no bag at {path}: the path does not exist")
    if not path.is_dir():
        raise BagError(f"{path} is a file, not a rosbag2 bag folder (a folder with metadata.yaml)")
    stored = storage_files(path)
    if not (path / "metadata.yaml").exists():
        if stored:
            return "was not closed (no metadata.yaml: its recorder was killed, or its disk was full)"
        files = sorted(p.name for p in path.iterdir())
        raise BagError(f"{path} is not a rosbag2 bag: no metadata.yaml "
                       f"(it holds {', '.join(files[:5]) or 'nothing'}{' ...' if len(files) > 5 else ''})")
    for f in stored:
        if f.suffix == ".mcap" and f.stat().st_size >= 8:
            with f.open("rb") as fh:
                fh.seek(-8, 2)
                if fh.read(8) != MCAP_MAGIC:
                    return f"was not closed ({f.name} has no mcap summary and footer)"
        if f.suffix == ".db3" and hot_journal(f):
            return f"was not closed ({f.name} has an unfinished transaction)"
    return None


class _OpenBag:
    """rosbags' Reader for a closed bag; for one that was not closed, what its storage files hold
    (``scan.Scan``, with a BagRecoveredWarning). Every failure is a BagError that names the bag."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.reader = self.scan = None
        not_closed = _check_folder(self.path)
        if not_closed:
            self.scan = Scan(self.path)
            if not self.scan.message_count:
                self.scan.close()
                raise BagError(f"bag {self.path} {not_closed} and holds no whole message to recover "
                               f"(damaged, or killed before its first chunk or commit): {self.scan.summary()}")
            hint = "" if (self.path / "metadata.yaml").exists() else \
                f"; `nao-cpg bag reindex {self.path}` writes its metadata.yaml"
            warnings.warn(f"bag {self.path} {not_closed}: recovered {self.scan.summary()}{hint}",
                          BagRecoveredWarning, stacklevel=3)
            return
        try:
            self.reader = Reader(self.path)
            self.reader.open()
        except Exception as exc:
            raise BagError(f"bag {self.path} cannot be read (damaged or not a rosbag2 bag): {exc}") from None

    def info(self) -> BagInfo:
        if self.scan is not None:
            s = self.scan
            topics = {t.name: TopicInfo(t.name, t.msgtype, t.count) for t in s.topics.values()}
            return BagInfo(self.path, s.storage, s.start_ns, (s.end_ns - s.start_ns) * 1e-9, s.message_count, topics)
        r = self.reader
        topics = {c.topic: TopicInfo(c.topic, c.msgtype, c.msgcount) for c in r.connections}
        try:
            meta = read_yaml((self.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            storage = str(meta["storage_identifier"])
        except Exception:
            storage = "unknown"
        count = r.message_count
        return BagInfo(self.path, storage, r.start_time if count else 0, r.duration * 1e-9 if count else 0.0,
                       count, topics)

    def raw(self, topic: str) -> Iterator[tuple[int, bytes]]:
        try:
            if self.scan is not None:
                yield from self.scan.messages(topic)
                return
            conns = [c for c in self.reader.connections if c.topic == topic]
            for _, stamp_ns, data in self.reader.messages(conns):
                yield stamp_ns, data
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"bag {self.path} is damaged (truncated?) reading {topic}: {exc}") from None

    def close(self) -> None:
        try:
            if self.scan is not None:
                self.scan.close()
            if self.reader is not None:
                self.reader.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def info(path: str | Path) -> BagInfo:
    """Storage, start, duration and the topics (type, message count) of the bag at ``path``."""
    with _OpenBag(path) as bag:
        return bag.info()


def read_raw(path: str | Path, topic: str) -> tuple[str, str, list[tuple[int, bytes]]]:
    """(recorded topic name, msgtype, [(timestamp_ns, CDR bytes), ...]) of one topic."""
    with _OpenBag(path) as bag:
        ti = bag.info().find(topic)
        return ti.name, ti.msgtype, list(bag.raw(ti.name))


def read_messages(path: str | Path, topic: str, msgtype: str | None = None,
                  required: bool = True) -> tuple[np.ndarray, list]:
    """(bag timestamps in s, decoded rosbags messages) of ``topic``; a topic without messages (or,
    with ``required``, not in the bag) is a BagError."""
    with _OpenBag(path) as bag:
        try:
            ti = bag.info().find(topic)
        except BagError:
            if required:
                raise
            return np.zeros(0), []
        if msgtype is not None and ti.msgtype != msgtype:
            raise BagError(f"bag {path}: topic {ti.name} is {ti.msgtype}, not {msgtype}")
        store = typestore()
        stamps, msgs = [], []
        for stamp_ns, data in bag.raw(ti.name):
            try:
                msgs.append(store.deserialize_cdr(data, ti.msgtype))
            except Exception as exc:
                raise BagError(f"bag {path}: message {len(msgs)} of {ti.name} is not a valid "
                               f"{ti.msgtype}: {exc}") from None
            stamps.append(stamp_ns)
    if not msgs and required:
        raise BagError(f"bag {path} has no messages on {ti.name}")
    return np.array(stamps, np.int64) * 1e-9, msgs

