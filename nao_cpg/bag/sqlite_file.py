"""A rosbag2 sqlite3 file read for what it committed: opening it read-write rolls an unfinished
transaction back, as sqlite does for any writer. How a bag whose writer was killed is read."""
from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Iterator


from nao_cpg.files import read_yaml
from .scanned import FileScan, ScannedTopic
from .store import BagError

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


class SqliteFile:
    """One .db3 file: ``info`` what it committed, ``messages()`` its rows."""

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
                parsed = read_yaml(qos or "[]") or []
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

