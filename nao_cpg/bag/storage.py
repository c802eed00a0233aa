"""rosbags' storage writers made to flush: each write reaches the file whole (no Python-side buffer),
``flush()`` puts what is pending into it (an mcap chunk closed, a sqlite3 transaction committed), and
a failed write can be undone back to the last flush and the file finished with what it held. A
killed writer's bag keeps everything up to its last flush (``nao_cpg.bag.scan`` reads it)."""
from __future__ import annotations

import errno
import os
import sqlite3
from collections import defaultdict
from io import BytesIO
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer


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
        """After ``undo()``: the metadata row committed and the file closed; False (the file left
        with its last commit) when that cannot be written."""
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


class FlushingWriter(Writer):
    """rosbags' Writer with the storages above (``storage.flush()``, ``undo()``, ``finish()``)."""
    STORAGE_PLUGINS = {StoragePlugin.SQLITE3: _Sqlite3Storage, StoragePlugin.MCAP: _McapStorage}

