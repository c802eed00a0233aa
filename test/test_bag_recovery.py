"""Bags that survive what users do to them (pure library, no rclpy): a writer killed with SIGKILL
loses at most its last second, an mcap that was not closed is read chunk by chunk (every whole chunk,
with a warning), ``nao-cpg bag reindex`` rebuilds metadata.yaml, and a write that fails on a full
disk / a file size limit closes the bag with what it holds. Each damaged bag here stays as a case of
the bad-input corpus."""
from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from nao_cpg import bag, cli

from test_bag import synthetic_records

RATE_HZ = 500


def _run_child(code: str, *args, preexec=None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, preexec_fn=preexec)


def _read_all(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of the bag as (topic, timestamp, bytes), in time order, through nao_cpg.bag."""
    out = []
    for topic in bag.info(path).topics:
        _, _, msgs = bag.read_raw(path, topic)
        out += [(topic, t, bytes(d)) for t, d in msgs]
    return sorted(out, key=lambda m: (m[1], m[0]))


def _recovered(path: Path, *words: str) -> list[tuple[str, int, bytes]]:
    """Read a bag that was not closed: a BagRecoveredWarning that says ``words``, and its messages."""
    with pytest.warns(bag.BagRecoveredWarning) as caught:
        msgs = _read_all(path)
    text = str(caught[0].message)
    print(text)
    for w in ("not closed", str(path), *words):
        assert w in text, f"{text!r} does not say {w!r}"
    return msgs


# ------------------------------------------------------------------------------ kill -9
KILLED_WRITER = """
    import os, signal, sys, time
    from nao_cpg import bag, cdr
    path, storage, compression = sys.argv[1:4]
    rate, seconds = float(sys.argv[4]), float(sys.argv[5])
    w = bag.BagWriter(path, storage, compression).open()
    t0 = time.monotonic()
    k = 0
    while (now := time.monotonic()) < t0 + seconds:
        w.write("/joint_states", "sensor_msgs/msg/JointState", 1_000_000_000 + k,
                cdr.joint_state(k * 0.002, ["HeadYaw", "HeadPitch"], [float(k), now - t0]))
        k += 1
        time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
    print(k, time.monotonic() - t0, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize("storage,compression", [("mcap", "none"), ("sqlite3", "none"), ("mcap", "zstd")])
def test_killed_writer_loses_at_most_the_last_second(tmp_path, storage, compression):
    path = tmp_path / "killed"
    run = _run_child(KILLED_WRITER, path, storage, compression, RATE_HZ, 3.0)
    assert run.returncode == -signal.SIGKILL, run.stderr
    written, elapsed = int(run.stdout.split()[0]), float(run.stdout.split()[1])
    assert not (path / "metadata.yaml").exists()
    msgs = _recovered(path, "recovered", "no metadata.yaml", "bag reindex")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bag.BagRecoveredWarning)
        js = bag.joint_states(path)
    got = len(msgs)
    assert got == len(js.t)
    # a prefix of what was written, each message whole
    np.testing.assert_array_equal(js.position[:, 0], np.arange(got))
    last_s = js.position[-1, 1] if got else 0.0
    print(f"{storage}/{compression}: wrote {written} messages in {elapsed:.2f} s, read back {got}; lost "
          f"{written - got} = the last {elapsed - last_s:.2f} s")
    assert got > 0.5 * written
    assert elapsed - last_s <= 1.0, f"lost the last {elapsed - last_s:.2f} s (more than 1 s)"

    # reindex: metadata.yaml from the file; readers then agree on what the bag holds
    r = bag.reindex(path)
    assert not r.complete and r.message_count == got and r.topics == {"/joint_states": got}
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage and meta["message_count"] == got
    assert meta["relative_file_paths"] == [f"killed.{'mcap' if storage == 'mcap' else 'db3'}"]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    assert meta["duration"]["nanoseconds"] == got - 1
    if storage == "sqlite3":  # the file is whole again: rosbags reads it as any closed bag, no warning
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert bag.info(path).message_count == got
        with Reader(path) as reader:
            assert reader.message_count == got and sum(1 for _ in reader.messages()) == got


# ------------------------------------------------------------------------------ unclosed mcap corpus
CHUNK_RECORDS = 150


def _chunked_bag(tmp_path: Path) -> tuple[Path, list[list[tuple[str, int, bytes]]]]:
    """A closed mcap bag of several chunks; the records of each chunk."""
    recs, *_ = synthetic_records(300)
    path = tmp_path / "chunked"
    chunks = []
    with bag.BagWriter(path, flush_s=3600.0) as w:
        for k in range(0, len(recs), CHUNK_RECORDS):
            for r in recs[k:k + CHUNK_RECORDS]:
                w.write(*r)
            w.flush()
            chunks.append([(t, s, bytes(d)) for t, _, s, d in recs[k:k + CHUNK_RECORDS]])
    return path, chunks


def _top_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of the top-level records of an mcap file."""
    pos, out = 8, []
    while pos + 9 <= len(data):
        op, n = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        out.append((op, pos, pos + 9 + n))
        if op == 0x02:
            break
        pos += 9 + n
    return out


def _edit_mcap(path: Path, edit) -> None:
    f = next(path.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    chunks = [(a, b) for op, a, b in _top_records(bytes(data)) if op == 0x06]
    data_end = next(a for op, a, b in _top_records(bytes(data)) if op == 0x0F)
    f.write_bytes(bytes(edit(data, chunks, data_end)))


def _damage_chunk(data: bytearray, a: int) -> bytearray:
    """Give the first record inside the chunk at ``a`` a length past the chunk's end."""
    n_compression = int.from_bytes(data[a + 9 + 28:a + 9 + 32], "little")
    first = a + 9 + 32 + n_compression + 8
    data[first + 1:first + 9] = (2**40).to_bytes(8, "little")
    return data


UNCLOSED = {
    # case: (edit(data, chunks, data_end) -> data, keep metadata.yaml, chunks kept, words of the warning)
    "closed, metadata.yaml lost": (lambda d, c, e: d, False, "all", ["no metadata.yaml", "bag reindex"]),
    "killed after a chunk (no summary, no footer)": (lambda d, c, e: d[:e], False, "all",
                                                     ["no metadata.yaml", "bag reindex"]),
    "killed inside the last chunk": (lambda d, c, e: d[:c[-1][0] + 100], False, "but last", ["cut off", "left out"]),
    "truncated closed bag": (lambda d, c, e: d[:(c[2][0] + c[2][1]) // 2], True, "first 2",
                             ["no mcap summary and footer", "cut off"]),
    "a damaged chunk in the middle": (lambda d, c, e: _damage_chunk(d, c[1][0])[:e], False, "but 1",
                                      ["1 damaged chunk(s) left out"]),
}


@pytest.mark.parametrize("case", list(UNCLOSED))
def test_unclosed_mcap_gives_back_every_whole_chunk(tmp_path, case):
    edit, keep_meta, kept, words = UNCLOSED[case]
    path, chunks = _chunked_bag(tmp_path)
    assert len(chunks) >= 5
    if not keep_meta:
        (path / "metadata.yaml").unlink()
    _edit_mcap(path, edit)
    kept = {"all": range(len(chunks)), "but last": range(len(chunks) - 1),
            "but 1": [k for k in range(len(chunks)) if k != 1], "first 2": [0, 1]}[kept]
    want = sorted((m for k in kept for m in chunks[k]), key=lambda m: (m[1], m[0]))
    got = _recovered(path, f"recovered {len(want)} messages", f"{len(kept)} whole chunks", *words)
    assert got == want, f"{case}: {len(got)} messages back, {len(want)} in the whole chunks"
    # the readers of arrays too (and a warning each time, not an error)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bag.BagRecoveredWarning)
        js = bag.joint_states(path)
        assert len(js.t) == sum(1 for m in want if m[0] == "/joint_states")
        assert bag.info(path).message_count == len(want)
    r = bag.reindex(path)
    assert r.message_count == len(want) and r.complete == (case == "closed, metadata.yaml lost")
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    by_topic = {x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]}
    assert by_topic == {t: sum(1 for m in want if m[0] == t) for t in {m[0] for m in want}}
    assert meta["starting_time"]["nanoseconds_since_epoch"] == want[0][1]
    assert meta["duration"]["nanoseconds"] == want[-1][1] - want[0][1]


@pytest.mark.parametrize("storage,compression", [("mcap", "none"), ("sqlite3", "none"), ("mcap", "zstd"),
                                                 ("sqlite3", "zstd")])
def test_reindex_of_a_closed_bag_gives_its_metadata_back(tmp_path, storage, compression):
    recs, *_ = synthetic_records(120)
    path = bag.write_bag(tmp_path / "b", recs, storage, compression)
    before = yaml.safe_load((path / "metadata.yaml").read_text())
    (path / "metadata.yaml").unlink()
    r = bag.reindex(path)
    assert r.complete and r.message_count == len(recs)
    assert yaml.safe_load((path / "metadata.yaml").read_text()) == before
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # closed again: no recovery warning
        assert bag.info(path).message_count == len(recs)


def test_reindex_command_exit_codes(tmp_path, capsys):
    path, _ = _chunked_bag(tmp_path)
    (path / "metadata.yaml").unlink()
    _edit_mcap(path, lambda d, c, e: d[:c[-1][0] + 50])
    assert cli.main(["bag", "reindex", str(path)]) == 0
    out = capsys.readouterr().out
    assert str(path / "metadata.yaml") in out and "not closed" in out, out
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "empty").mkdir()
    for bad, words in ((tmp_path / "nowhere", "does not exist"), (tmp_path / "file.txt", "is a file"),
                       (tmp_path / "empty", "no .mcap or .db3 file")):
        assert cli.main(["bag", "reindex", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(bad) in err and words in err, err


# ------------------------------------------------------------------------------ full disk
FILLING_WRITER = """
    import json, sys
    from nao_cpg import bag, cdr
    path, storage = sys.argv[1], sys.argv[2]
    w = bag.BagWriter(path, storage, flush_s=3600.0).open()
    names = [f"joint_{j}" for j in range(40)]
    k, error = 0, None
    try:
        while k < 100_000:
            w.write("/joint_states", "sensor_msgs/msg/JointState", 1_000 + k,
                    cdr.joint_state(k * 0.01, names, [float(k)] * 40))
            k += 1
            if k % 25 == 0:
                w.flush()
    except bag.BagError as exc:
        error = str(exc)
    try:
        w.write("/joint_states", "sensor_msgs/msg/JointState", 0, b"")
        again = "wrote"
    except bag.BagError as exc:
        again = str(exc)
    print(json.dumps({"written": k, "error": error, "failure": w.failure, "counts": w.counts, "again": again}))
"""
LIMIT = 200_000


def _file_size_limit():
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG, not death, at the limit


@pytest.mark.parametrize("storage", bag.STORAGES)
def test_file_size_limit_closes_the_bag_with_what_it_has(tmp_path, storage):
    path = tmp_path / "full"
    run = _run_child(FILLING_WRITER, path, storage, preexec=_file_size_limit)
    assert run.returncode == 0, run.stderr
    res = json.loads(run.stdout)
    print(f"{storage}: {res}")
    assert res["error"] and res["failure"] in res["error"]
    assert ("File too large" if storage == "mcap" else f"file size limit (ulimit -f) of {LIMIT} bytes") in res["error"]
    kept = res["counts"]["/joint_states"]
    assert f"keeps the {kept} messages" in res["error"]
    assert 0 < kept <= res["written"] and res["written"] - kept <= 25  # the unflushed ones at most
    assert "not open" in res["again"] and res["failure"] in res["again"]
    # closed: metadata.yaml written, the bag reads back whole, as many messages as the writer said
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == kept
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bag.BagRecoveredWarning)  # if even the mcap summary had no room
        js = bag.joint_states(path)
    np.testing.assert_array_equal(js.position[:, 0], np.arange(kept))
    assert sum(f.stat().st_size for f in path.iterdir()) <= LIMIT + 10_000
