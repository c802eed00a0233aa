"""Writing rosbag2 bags: ``BagWriter`` takes (topic, msgtype, timestamp_ns, CDR bytes) records -- the
bytes of a ``raw=True`` rclpy subscription, of ``nao_cpg.cdr`` or of ``store.encode()`` -- and leaves
a rosbag2 folder (metadata.yaml version 9 + one ``.mcap`` or ``.db3`` file) that ``ros2 bag
info/play`` and rosbags read. Pure Python, no rclpy."""
from __future__ import annotations

import datetime as _dt
import os
import resource
import sqlite3
import time
from pathlib import Path
from typing import Iterable

import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from .recovery import metadata, write_metadata
from .scan import Scan
from .storage import FlushingWriter
from .store import COMPRESSIONS, STORAGES, BagError, typestore

_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, QosTime(0, 0),
               QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)


def new_bag_path(output_dir: str | Path, prefix: str = "rosbag2", now: _dt.datetime | None = None) -> Path:
    """A folder name under ``output_dir`` that does not exist yet: ``rosbag2_YYYY_MM_DD-HH_MM_SS``
    (``ros2 bag record``'s naming), with ``_2``, ``_3``... appended when taken."""
    stamp = (now or _dt.datetime.now()).strftime("%Y_%m_%d-%H_%M_%S")
    base = Path(output_dir) / f"{prefix}_{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}_{k}")
    return path



def _reason(exc: BaseException, path: Path | None = None) -> str:
    """What went wrong, in words; for sqlite (whose "disk I/O error" hides the errno) also what the
    file system says: a file size limit reached, a full disk."""
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    text = str(exc)
    if isinstance(exc, sqlite3.Error) and path is not None and path.is_dir():
        name = getattr(exc, "sqlite_errorname", "")
        text += f" ({name})" if name else ""
        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if soft != resource.RLIM_INFINITY and any(f.stat().st_size >= soft - 65536 for f in path.iterdir()):
            text += f": the file size limit (ulimit -f) of {soft} bytes is reached"
        else:
            st = os.statvfs(path)
            if st.f_bavail * st.f_frsize < 1 << 20:
                text += f": the disk has {st.f_bavail * st.f_frsize} bytes free"
    return text


class BagWriter:
    """A rosbag2 bag being written: ``open()``, ``write()`` records, ``close()`` (or use ``with``).

    ``path`` is the bag folder to create (it must not exist; its parents are created); ``storage`` is
    ``mcap`` (default) or ``sqlite3``; ``compression`` ``none`` (default) or ``zstd`` (rosbag2's file
    mode: the storage file is compressed when the bag is closed, as ``ros2 bag record
    --compression-mode file --compression-format zstd`` does; readers decompress it). A topic's
    connection is added on its first record. ``counts`` holds the messages written per topic.

    What a killed writer loses: messages reach the storage file at the latest ``flush_s`` (wall
    seconds) after the first one not yet in it -- on the next ``write()`` or ``flush(flush_s)`` (call
    it from a timer when messages may stop coming): an mcap chunk is closed and written, a sqlite3
    transaction committed. metadata.yaml is written at ``close()`` (as ``ros2 bag record`` does); a
    killed writer's bag is read from its storage files (``nao_cpg.bag`` warns) and
    ``recovery.reindex`` (``nao-cpg bag reindex``) writes its metadata.yaml.

    A write or close that fails (a full disk: ENOSPC, a file size limit: EFBIG) closes the bag with
    what was in its file before -- the last whole chunk, the last commit -- and writes its
    metadata.yaml if there is room; ``failure`` says why, ``counts`` what the bag holds, and the
    BagError raised says both. The writer is closed from then on."""

    def __init__(self, path: str | Path, storage: str = "mcap", compression: str = "none", flush_s: float = 0.5):
        if storage not in STORAGES:
            raise BagError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        if compression not in COMPRESSIONS:
            raise BagError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self.path = Path(path)
        self.storage, self.compression, self.flush_s = storage, compression, float(flush_s)
        self.counts: dict[str, int] = {}
        self.failure: str | None = None
        self._writer: FlushingWriter | None = None
        self._connections: dict[tuple[str, str], object] = {}
        self._unflushed_since: float | None = None

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def open(self) -> "BagWriter":
        if self.path.exists():
            raise BagError(f"cannot write bag {self.path}: it exists already")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
            writer = FlushingWriter(self.path, version=9, storage_plugin=plugin)
            if self.compression == "zstd":
                writer.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
            writer.open()
        except (OSError, sqlite3.Error) as exc:
            raise BagError(f"cannot write bag {self.path}: {_reason(exc)}") from None
        except Exception as exc:  # rosbags' WriterError
            raise BagError(f"cannot write bag {self.path}: {exc}") from None
        self._writer = writer
        return self

    def write(self, topic: str, msgtype: str, timestamp_ns: int, data, latched: bool = False) -> None:
        """Append one message: its topic (as it should appear in the bag), type, time and CDR bytes.
        ``latched`` (at a topic's first message): the topic was offered transient local, as
        ``/tf_static`` and ``/robot_description`` are, so that ``ros2 bag play`` latches it too."""
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open for writing"
                           + (f" (it was closed when writing failed: {self.failure})" if self.failure else ""))
        try:
            conn = self._connections.get((topic, msgtype))
            if conn is None:
                try:
                    conn = self._writer.add_connection(topic, msgtype, typestore=typestore(),
                                                       offered_qos_profiles=[_LATCHED] if latched else ())
                except KeyError:
                    raise BagError(f"bag {self.path}: unknown message type {msgtype!r} for topic {topic}") from None
                self._connections[(topic, msgtype)] = conn
                self.counts.setdefault(topic, 0)
            self._writer.write(conn, int(timestamp_ns), data)
            self.counts[topic] += 1
            now = time.monotonic()
            if self._unflushed_since is None:
                self._unflushed_since = now
            elif now - self._unflushed_since >= self.flush_s:
                self._writer.storage.flush()
                self._unflushed_since = None
        except (OSError, sqlite3.Error) as exc:
            self._fail(exc, "writing")

    def flush(self, max_age_s: float = 0.0) -> bool:
        """Put the messages not yet in the storage file into it, if the first of them is at least
        ``max_age_s`` wall seconds old; True if it did. A failure is handled as in ``write()``."""
        if self._writer is None or self._unflushed_since is None:
            return False
        if time.monotonic() - self._unflushed_since < max_age_s:
            return False
        try:
            self._writer.storage.flush()
        except (OSError, sqlite3.Error) as exc:
            self._fail(exc, "writing")
        self._unflushed_since = None
        return True

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def close(self) -> Path:
        """Finish the storage file and write metadata.yaml; the bag is readable from then on."""
        writer = self._writer
        if writer is not None:
            try:
                writer.close()
            except (OSError, sqlite3.Error) as exc:
                self._fail(exc, "closing")
            self._writer = None
        return self.path

    def _fail(self, exc: BaseException, doing: str) -> None:
        """Close the bag with what its file held before ``exc``, then raise the BagError that says so."""
        writer, self._writer = self._writer, None
        storage = writer.storage if writer.storage is not None else None
        self.failure = f"{doing} {self.path} failed: {_reason(exc, self.path)}"
        for tmp in self.path.glob("*.tmp"):  # a compression or metadata.yaml cut short by the failure
            tmp.unlink(missing_ok=True)
        notes = []
        open_storage = storage is not None and not storage.closed
        try:
            if open_storage:
                storage.undo()
            with Scan(self.path) as scan:
                meta = metadata(scan)
                self.counts = {t.name: t.count for t in scan.topics.values()}
            # metadata.yaml first: on a full disk it matters more than the mcap summary (without it no
            # other reader knows the folder for a bag; the chunks read without a summary)
            try:
                write_metadata(self.path, meta)
            except BagError as err:
                notes.append(f"{err}; `nao-cpg bag reindex {self.path}` writes it once there is room")
            if open_storage:
                info = yaml.safe_dump(meta["rosbag2_bagfile_information"], default_flow_style=False).strip()
                if not storage.finish(9, info):
                    notes.append("its storage file could not be finished (nao_cpg.bag reads what it holds)")
        except BagError as err:
            notes.append(str(err))
        finally:
            if open_storage and not storage.closed:
                storage.abort()
        writer.storage = None
        kept = f"the bag keeps the {self.message_count} messages written before"
        raise BagError("; ".join([self.failure, kept] + notes))

    def __enter__(self) -> "BagWriter":
        return self.open() if not self.is_open else self

    def __exit__(self, *exc) -> None:
        self.close()


def write_bag(path: str | Path, records: Iterable[tuple[str, str, int, bytes]], storage: str = "mcap",
              compression: str = "none") -> Path:
    """Write ``records`` (topic, msgtype, timestamp_ns, CDR bytes) to a new bag at ``path``."""
    with BagWriter(path, storage, compression) as writer:
        for topic, msgtype, stamp_ns, data in records:
            writer.write(topic, msgtype, stamp_ns, data)
    return Path(path)

