"""rosbag2 bags <-> numpy arrays, with the ``rosbags`` library (pure Python, no rclpy).

Writing: ``BagWriter`` takes (topic, msgtype, timestamp_ns, CDR bytes) records -- the bytes of a
``raw=True`` rclpy subscription, or of ``encode()`` -- and leaves a rosbag2 folder (metadata.yaml
version 9 + one ``.mcap`` or ``.db3`` file) that ``ros2 bag info/play`` and rosbags read.

Reading: ``info()`` lists the topics; ``joint_states()``, ``odometry()``, ``imu()``, ``points()``
(cop, com), ``fsr()``, ``commands()`` (joint_trajectory) and ``read_topic()`` (any topic, fields
flattened to arrays) return numpy arrays. Times: ``t`` is the message's header stamp in seconds (the
sim time it was measured at), ``t_recv`` the bag's timestamp (when the recorder received it) in
seconds. A topic is named as recorded (``/joint_states``, ``/worker_3/joint_states``) or by its
relative name (``joint_states``) when exactly one recorded topic ends with it.

Every problem with a bag -- missing, not a bag, truncated to nothing, empty, without the topic asked
for -- is a ``BagError`` (a ``ValueError``) whose message names the bag and the problem. A bag that
was not closed (its recorder killed, its disk full: no metadata.yaml, or an mcap without its summary)
is read from what its storage files hold -- every whole mcap chunk, every committed sqlite3 row --
with a ``BagRecoveredWarning`` saying what was recovered (``recovery.reindex`` writes its metadata.yaml).
"""
from __future__ import annotations

import datetime as _dt
import errno
import os
import resource
import sqlite3
import time
import warnings
from collections import defaultdict
from io import BytesIO
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

STORAGES = ("mcap", "sqlite3")
COMPRESSIONS = ("none", "zstd")  # zstd: rosbag2 file mode (ros2 bag record --compression-mode file --compression-format zstd)

# The standard message types of the nao_cpg graph, by relative topic name (recorder_node's table).
MSGTYPES = {
    "joint_states": "sensor_msgs/msg/JointState",
    "joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "odom": "nav_msgs/msg/Odometry",
    "imu": "sensor_msgs/msg/Imu",
    "cop": "geometry_msgs/msg/PointStamped",
    "com": "geometry_msgs/msg/PointStamped",
    "fsr": "std_msgs/msg/Float32MultiArray",
    "fallen": "std_msgs/msg/Bool",
    "clock": "rosgraph_msgs/msg/Clock",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "move_to": "geometry_msgs/msg/Pose2D",
    "walk_node/walking": "std_msgs/msg/Bool",
    "cpg_node/output": "sensor_msgs/msg/JointState",
}
DEFAULT_TOPICS = ("joint_states", "joint_trajectory", "odom", "imu", "cop", "com", "fsr")

_TYPESTORE = None


class BagError(ValueError):
    """A bag that cannot be written or read as asked; the message names the bag and the problem."""


def typestore():
    """The rosbags type store of ROS 2 kilted (its type hashes are the ones rclpy kilted uses)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(getattr(Stores, "ROS2_KILTED", Stores.LATEST))
    return _TYPESTORE


def topic_type(topic: str) -> str:
    """The message type of ``topic`` (relative or absolute name, or ``name=pkg/msg/Type``).

    Raises BagError for a name that is not in MSGTYPES and gives no type."""
    if "=" in topic:
        name, msgtype = topic.split("=", 1)
        if msgtype not in typestore().types:
            raise BagError(f"topic {name}: unknown message type {msgtype!r}")
        return msgtype
    rel = topic.strip("/")
    for name, msgtype in MSGTYPES.items():
        if rel == name or rel.endswith("/" + name):
            return msgtype
    raise BagError(f"topic {topic!r} has no known type (known: {', '.join(MSGTYPES)}; "
                   f"or give it as name=pkg/msg/Type)")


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


# ------------------------------------------------------------------------------------------ writing
class _WholeWrites:
    """A storage file written without a Python-side buffer: each write() reaches the file whole (the
    OS's page cache, which outlives a killed process) or raises OSError."""

    def __init__(self, raw):
        self.raw = raw

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:
            n = self.raw.write(view)
            if not n:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            view = view[n:]
        return total

    def tell(self) -> int:
        return self.raw.tell()

    def cut(self, size: int) -> None:
        """Back to ``size`` bytes: what a failed write left after it is dropped."""
        self.raw.truncate(size)
        self.raw.seek(size)

    def close(self) -> None:
        self.raw.close()


class _McapStorage(McapWriter):
    """rosbags' mcap writer, unbuffered, with a ``flush()`` that closes the pending chunk (rosbags
    closes one only when it reaches 1 MiB) and remembers the whole file up to there, so that a write
    that fails can be undone and the file closed with the chunks before it."""

    def __init__(self, path: Path, compression: CompressionMode):
        super().__init__(path, compression)
        self.bio.flush()
        self.bio = _WholeWrites(self.bio.detach())
        self.closed = False
        self._mark()

    def _mark(self) -> None:
        self.good = (self.bio.tell(), len(self.chunks), dict(self.channel_stats), self.message_start_time,
                     self.message_end_time)

    def close_chunk(self) -> None:
        super().close_chunk()
        self._mark()

    @property
    def pending(self) -> bool:
        return bool(self.chunk.msgs)

    def flush(self) -> None:
        if self.chunk.msgs:
            self.close_chunk()

    def close(self, version: int, metadata: str) -> None:
        super().close(version, metadata)
        self.closed = True

    def undo(self) -> None:
        """Drop what was written after the last whole chunk (and the pending chunk)."""
        end, n, stats, t0, t1 = self.good
        try:
            self.bio.cut(end)
        except OSError:
            pass
        self.chunks = self.chunks[:n]
        self.channel_stats = {cid: stats.get(cid, 0) for cid in self.channel_stats}
        self.message_start_time, self.message_end_time = t0, t1
        self.chunk.bio, self.chunk.msgs = BytesIO(), defaultdict(list)
        self.chunk.message_start_time, self.chunk.message_end_time = 2**63 - 1, 0

    def finish(self, version: int, metadata: str) -> bool:
        """After ``undo()``: the summary and footer; False (the file left without them, its chunks
        still readable by nao_cpg.bag) when they cannot be written either."""
        try:
            self.close(version, metadata)
            return True
        except OSError:
            self.undo()
            self.bio.close()
            self.closed = True
            return False


class _Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 writer with a ``flush()`` that commits (rosbags commits once, at close)."""

    def __init__(self, path: Path, compression: CompressionMode):
        super().__init__(path, compression)
        self.closed = False

    @property
    def pending(self) -> bool:
        return self.conn.in_transaction

    def flush(self) -> None:
        self.conn.commit()

    def close(self, version: int, metadata: str) -> None:
        super().close(version, metadata)
        self.closed = True

    def undo(self) -> None:
        try:
            self.conn.rollback()
        except sqlite3.Error:
            pass

    def finish(self, version: int, metadata: str) -> bool:
        try:
            self.conn.execute("INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)", (version, metadata))
            self.conn.commit()
            return True
        except sqlite3.Error:
            self.undo()
            return False
        finally:
            self.conn.close()
            self.closed = True


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.SQLITE3: _Sqlite3Storage, StoragePlugin.MCAP: _McapStorage}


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
        self._writer: _Writer | None = None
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
            writer = _Writer(self.path, version=9, storage_plugin=plugin)
            if self.compression == "zstd":
                writer.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
            writer.open()
        except (OSError, sqlite3.Error) as exc:
            raise BagError(f"cannot write bag {self.path}: {_reason(exc)}") from None
        except Exception as exc:  # rosbags' WriterError
            raise BagError(f"cannot write bag {self.path}: {exc}") from None
        self._writer = writer
        return self

    def write(self, topic: str, msgtype: str, timestamp_ns: int, data) -> None:
        """Append one message: its topic (as it should appear in the bag), type, time and CDR bytes."""
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open for writing"
                           + (f" (it was closed when writing failed: {self.failure})" if self.failure else ""))
        try:
            conn = self._connections.get((topic, msgtype))
            if conn is None:
                try:
                    conn = self._writer.add_connection(topic, msgtype, typestore=typestore())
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
        from .recovery import Scan, metadata, write_metadata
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


# ------------------------------------------------------------------------- CDR bytes from arrays
def _time(t: float):
    ns = int(round(t * 1e9))
    return typestore().types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(t: float, frame_id: str = ""):
    return typestore().types["std_msgs/msg/Header"](stamp=_time(t), frame_id=frame_id)


def encode(msg, msgtype: str | None = None) -> bytes:
    """CDR bytes of a rosbags message object (what a raw subscription would have received)."""
    return bytes(typestore().serialize_cdr(msg, msgtype or msg.__msgtype__))


def encode_joint_state(t: float, names, position, velocity=(), effort=()) -> bytes:
    T = typestore().types
    return encode(T["sensor_msgs/msg/JointState"](
        header=_header(t), name=list(names), position=np.asarray(position, float),
        velocity=np.asarray(velocity, float), effort=np.asarray(effort, float)))


def encode_joint_trajectory(t: float, names, points) -> bytes:
    """``points``: [(time_from_start_s, positions), ...]."""
    T = typestore().types
    pts = []
    for tfs, pos in points:
        ns = int(round(tfs * 1e9))
        pts.append(T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.asarray(pos, float), velocities=np.zeros(0), accelerations=np.zeros(0),
            effort=np.zeros(0), time_from_start=T["builtin_interfaces/msg/Duration"](
                sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    return encode(T["trajectory_msgs/msg/JointTrajectory"](header=_header(t), joint_names=list(names), points=pts))


def encode_odometry(t: float, position, orientation_xyzw, linear=(0, 0, 0), angular=(0, 0, 0)) -> bytes:
    T = typestore().types
    g = lambda n: T[f"geometry_msgs/msg/{n}"]  # noqa: E731
    pose = g("PoseWithCovariance")(pose=g("Pose")(position=g("Point")(*map(float, position)),
                                                  orientation=g("Quaternion")(*map(float, orientation_xyzw))),
                                   covariance=np.zeros(36))
    twist = g("TwistWithCovariance")(twist=g("Twist")(linear=g("Vector3")(*map(float, linear)),
                                                      angular=g("Vector3")(*map(float, angular))),
                                     covariance=np.zeros(36))
    return encode(T["nav_msgs/msg/Odometry"](header=_header(t, "odom"), child_frame_id="base_link",
                                             pose=pose, twist=twist))


def encode_point_stamped(t: float, xyz, frame_id: str = "odom") -> bytes:
    T = typestore().types
    return encode(T["geometry_msgs/msg/PointStamped"](header=_header(t, frame_id),
                                                      point=T["geometry_msgs/msg/Point"](*map(float, xyz))))


def encode_float32_array(values, label: str = "") -> bytes:
    T = typestore().types
    dim = T["std_msgs/msg/MultiArrayDimension"](label=label, size=len(values), stride=len(values))
    return encode(T["std_msgs/msg/Float32MultiArray"](
        layout=T["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0), data=np.asarray(values, np.float32)))


# ------------------------------------------------------------------------------------------ reading
@dataclass
class TopicInfo:
    name: str
    msgtype: str
    count: int


@dataclass
class BagInfo:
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


class BagRecoveredWarning(UserWarning):
    """A bag read from what its storage files hold, not from a closed bag's index (its recorder was
    killed, or its disk was full): the warning says what was recovered and what was left out."""


def _check_folder(path: Path) -> str | None:
    """Raise BagError for a path that is no bag; else why the bag must be read from its storage
    files (not closed), or None for a closed bag."""
    from .recovery import MCAP_MAGIC, hot_journal, storage_files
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
    (``recovery.Scan``, with a BagRecoveredWarning). Every failure is a BagError that names the bag."""

    def __init__(self, path: str | Path):
        from .recovery import Scan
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
            meta = yaml.safe_load((self.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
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


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class JointStates:
    """Recorded joint_states: ``t`` (T,) header stamps [s], ``names`` (J,), ``position``,
    ``velocity``, ``effort`` (T, J) (NaN where a message lacked the field), ``t_recv`` (T,) [s]."""
    t: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    t_recv: np.ndarray

    def joint(self, name: str) -> np.ndarray:
        return self.position[:, self.names.index(name)]

    def select(self, names) -> np.ndarray:
        """Positions (T, len(names)) of the named joints."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise BagError(f"joint_states has no joint(s) {missing}")
        return self.position[:, [self.names.index(n) for n in names]]


def joint_states(path: str | Path, topic: str = "joint_states") -> JointStates:
    t_recv, msgs = read_messages(path, topic, "sensor_msgs/msg/JointState")
    names = tuple(msgs[0].name)
    J = len(names)

    def column(field_name):
        out = np.full((len(msgs), J), np.nan)
        for k, m in enumerate(msgs):
            v = getattr(m, field_name)
            if len(v) == J:
                out[k] = v
        return out
    if any(tuple(m.name) != names for m in msgs):
        raise BagError(f"bag {path}: the joint names of {topic} change during the recording")
    t = np.array([_stamp_s(m.header.stamp) for m in msgs])
    return JointStates(t, names, column("position"), column("velocity"), column("effort"), t_recv)


@dataclass
class Odometry:
    """Recorded odom: ``t`` (T,) [s], ``xyz`` (T, 3) [m], ``quaternion`` (T, 4) x y z w,
    ``linear`` and ``angular`` (T, 3) twist (in the child frame), ``t_recv`` (T,)."""
    t: np.ndarray
    xyz: np.ndarray
    quaternion: np.ndarray
    linear: np.ndarray
    angular: np.ndarray
    t_recv: np.ndarray


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def odometry(path: str | Path, topic: str = "odom") -> Odometry:
    t_recv, msgs = read_messages(path, topic, "nav_msgs/msg/Odometry")
    return Odometry(np.array([_stamp_s(m.header.stamp) for m in msgs]),
                    np.array([_xyz(m.pose.pose.position) for m in msgs]),
                    np.array([_xyz(m.pose.pose.orientation) + [m.pose.pose.orientation.w] for m in msgs]),
                    np.array([_xyz(m.twist.twist.linear) for m in msgs]),
                    np.array([_xyz(m.twist.twist.angular) for m in msgs]), t_recv)


@dataclass
class ImuData:
    t: np.ndarray
    orientation: np.ndarray  # (T, 4) x y z w
    angular_velocity: np.ndarray  # (T, 3) rad/s
    linear_acceleration: np.ndarray  # (T, 3) m/s^2
    t_recv: np.ndarray


def imu(path: str | Path, topic: str = "imu") -> ImuData:
    t_recv, msgs = read_messages(path, topic, "sensor_msgs/msg/Imu")
    return ImuData(np.array([_stamp_s(m.header.stamp) for m in msgs]),
                   np.array([_xyz(m.orientation) + [m.orientation.w] for m in msgs]),
                   np.array([_xyz(m.angular_velocity) for m in msgs]),
                   np.array([_xyz(m.linear_acceleration) for m in msgs]), t_recv)


def points(path: str | Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(t (T,) [s], xyz (T, 3)) of a PointStamped topic (cop, com)."""
    _, msgs = read_messages(path, topic, "geometry_msgs/msg/PointStamped")
    return np.array([_stamp_s(m.header.stamp) for m in msgs]), np.array([_xyz(m.point) for m in msgs])


def fsr(path: str | Path, topic: str = "fsr") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t_recv (T,) [s], forces (T, 8) [N], labels) -- the FSR message has no header: its time is
    when the recorder received it."""
    t_recv, msgs = read_messages(path, topic, "std_msgs/msg/Float32MultiArray")
    dims = msgs[0].layout.dim
    labels = dims[0].label.split(",") if dims and dims[0].label else []
    return t_recv, np.array([np.asarray(m.data, float) for m in msgs]), labels


@dataclass
class Command:
    """One recorded JointTrajectory: ``t`` the sim time it was given at (its header stamp when that
    is a sim time of the recording, else its receive time mapped to sim time through the
    joint_states received around it), ``names``, ``points`` [(time_from_start_s, positions,
    velocities, accelerations, effort)], ``stamp`` its header stamp [s], ``t_recv`` [s], ``frame_id``."""
    t: float
    names: tuple[str, ...]
    points: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    stamp: float
    t_recv: float
    frame_id: str = ""


def sim_time_of(t_recv: np.ndarray, states: JointStates | None) -> np.ndarray:
    """Map receive times [s] to sim time through the (receive time, stamp) pairs of joint_states."""
    t_recv = np.asarray(t_recv, float)
    if states is None or len(states.t) < 2:
        return t_recv
    order = np.argsort(states.t_recv, kind="stable")
    return np.interp(t_recv, states.t_recv[order], states.t[order])


def commands(path: str | Path, topic: str = "joint_trajectory", states: JointStates | None = None,
             required: bool = True) -> list[Command]:
    """The recorded JointTrajectory commands, in order of arrival, each with its sim time."""
    t_recv, msgs = read_messages(path, topic, "trajectory_msgs/msg/JointTrajectory", required=required)
    if states is None:
        try:
            states = joint_states(path)
        except BagError:
            states = None
    mapped = sim_time_of(t_recv, states)
    lo, hi = (states.t[0] - 1.0, states.t[-1] + 1.0) if states is not None else (np.inf, -np.inf)
    out = []
    for k, m in enumerate(msgs):
        stamp = _stamp_s(m.header.stamp)
        t = stamp if lo <= stamp <= hi and stamp > 0 else float(mapped[k])
        pts = [(_stamp_s(p.time_from_start), np.asarray(p.positions, float), np.asarray(p.velocities, float),
                np.asarray(p.accelerations, float), np.asarray(p.effort, float)) for p in m.points]
        out.append(Command(t, tuple(m.joint_names), pts, stamp, float(t_recv[k]), m.header.frame_id))
    return out


def _flatten(msg, prefix: str, out: dict) -> None:
    for name in msg.__dataclass_fields__:
        if name == "__msgtype__":
            continue
        v = getattr(msg, name)
        key = f"{prefix}{name}"
        if hasattr(v, "__dataclass_fields__"):
            if getattr(v, "__msgtype__", "") == "builtin_interfaces/msg/Time":
                out[key] = _stamp_s(v)
            else:
                _flatten(v, key + ".", out)
        else:
            out[key] = v


@dataclass
class TopicData:
    """Any topic: ``t`` (header stamps where the type has a header, else receive times) [s],
    ``t_recv``, and ``fields``: every field by dotted name (``linear_acceleration.z``), as an array
    (T,) or (T, N) where each message holds a number or an equally long numeric sequence, else a list."""
    topic: str
    msgtype: str
    t: np.ndarray
    t_recv: np.ndarray
    fields: dict


def read_topic(path: str | Path, topic: str) -> TopicData:
    t_recv, msgs = read_messages(path, topic)
    rows = []
    for m in msgs:
        flat: dict = {}
        _flatten(m, "", flat)
        rows.append(flat)
    fields = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        try:
            arr = np.array(values)
            fields[key] = arr if arr.dtype.kind in "biuf" else values
        except ValueError:
            fields[key] = values
    t = np.asarray(fields.get("header.stamp", t_recv), float)
    return TopicData(topic, msgs[0].__msgtype__, t, t_recv, fields)
