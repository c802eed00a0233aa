"""Graph tests of recorder_node against what users do to it: kill -9 while recording (at most the
last second of messages lost, mcap and sqlite3), and a disk that fills up (a 200 kB tmpfs, or a file
size limit: the bag is closed with what it has, ~/status and ~/stop say why, the node lives on and
records again elsewhere). The test publishes joint_states itself at a known rate, numbered in
``position[0]``, so what the bag holds can be checked message by message. Every wait is bounded."""
from __future__ import annotations

import re
import resource
import subprocess
import time
import warnings

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from nao_cpg import bag

pytestmark = pytest.mark.graph

NS = "/rf"
START_TIMEOUT = 60.0
RATE_HZ = 500
KILL_AFTER_S = 4.0


def _state(k: int, joints: int = 2) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // RATE_HZ, (k % RATE_HZ) * (1_000_000_000 // RATE_HZ)
    msg.name = [f"joint_{j}" for j in range(joints)]
    msg.position = [float(k)] + [0.5] * (joints - 1)
    msg.velocity = [0.0] * joints
    msg.effort = [0.0] * joints
    return msg


def _status(ros, n: str) -> Trigger.Response:
    return ros.call(Trigger, f"{NS}/{n}/status", timeout=START_TIMEOUT)


def _ready(graph, ros, n: str, proc):
    """The recorder ``n`` is up and matched with our joint_states publisher (so it gets message 0)."""
    pub = ros.publisher(JointState, f"{NS}/joint_states", depth=1000)
    assert ros.wait_for_subscriber(pub, START_TIMEOUT), graph.log(n)[-3000:]
    assert ros.spin_until(lambda: proc.poll() is not None
                          or "joint_states: 1 publisher(s)" in _status(ros, n).message, START_TIMEOUT), \
        graph.log(n)[-3000:]
    assert proc.poll() is None, graph.log(n)[-3000:]
    return pub


def _numbers(path) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bag.BagRecoveredWarning)
        return bag.joint_states(path).position[:, 0].astype(int)


# ------------------------------------------------------------------------------------ kill -9
@pytest.mark.parametrize("storage", bag.STORAGES)
def test_sigkill_loses_at_most_the_last_second(graph, ros, storage):
    n = f"rec_kill_{storage}"
    out = graph.workdir / n
    proc = graph.start("recorder_node", name=n, namespace=NS, log=n, params={
        "output_dir": str(out), "storage": storage, "topics": ["joint_states"], "autostart": True})
    pub = _ready(graph, ros, n, proc)
    sent = []  # wall time of each publish
    t0 = time.monotonic()
    while (now := time.monotonic()) < t0 + KILL_AFTER_S:
        pub.publish(_state(len(sent)))
        sent.append(now)
        time.sleep(max(0.0, t0 + len(sent) / RATE_HZ - time.monotonic()))
    killed_at = time.monotonic()
    proc.kill()
    assert proc.wait(10.0) == -9
    (path,) = list(out.iterdir())
    with pytest.warns(bag.BagRecoveredWarning, match="not closed"):
        info = bag.info(path)
    got = _numbers(path)
    published, lost = len(sent), len(sent) - len(got)
    last_second = sum(1 for t in sent if t > killed_at - 1.0)
    print(f"kill -9, {storage}: published {published} joint_states in {KILL_AFTER_S:.0f} s "
          f"({published / KILL_AFTER_S:.0f} Hz), read back {len(got)}: lost {lost} "
          f"(the last second held {last_second}); files {sorted(p.name for p in path.iterdir())}")
    assert info.storage == storage and info.message_count == len(got)
    np.testing.assert_array_equal(got, np.arange(len(got)), "the bag holds a prefix of what was published")
    assert lost <= last_second, f"lost {lost} messages, more than the last second's {last_second}"
    # reindexed, it is an ordinary bag folder with metadata.yaml
    r = bag.reindex(path)
    assert r.message_count == len(got) and (path / "metadata.yaml").exists()


# ------------------------------------------------------------------------------------ full disk
DISK = 200_000
ULIMIT = 4_000_000  # the node's own files (DDS shared memory, logs) must fit under it


@pytest.fixture
def small_disk(tmp_path):
    mnt = tmp_path / "small_disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK}", "tmpfs", str(mnt)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}); the file-size-limit case covers a full disk")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _set_output_dir(ros, n: str, value: str) -> None:
    resp = ros.call(SetParameters, f"{NS}/{n}/set_parameters", SetParameters.Request(parameters=[Parameter(
        name="output_dir", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value))]),
        timeout=START_TIMEOUT)
    assert resp.results[0].successful, resp.results[0].reason


@pytest.mark.parametrize("disk, storage, reason", [
    ("tmpfs", "mcap", "No space left on device"),
    ("tmpfs", "sqlite3", "database or disk is full"),
    ("ulimit", "mcap", "File too large"),
])
def test_full_disk_closes_the_bag_and_the_node_lives_on(graph, ros, tmp_path, request, disk, storage, reason):
    n = f"rec_full_{disk}_{storage}"
    if disk == "tmpfs":
        out = request.getfixturevalue("small_disk") / "bags"
        proc = graph.start("recorder_node", name=n, namespace=NS, log=n, params={
            "output_dir": str(out), "storage": storage, "topics": ["joint_states"]})
    else:  # RLIMIT_FSIZE is inherited: set for the moment the node's process is started
        out = tmp_path / "bags"
        limits = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (ULIMIT, limits[1]))
        try:
            proc = graph.start("recorder_node", name=n, namespace=NS, log=n, params={
                "output_dir": str(out), "storage": storage, "topics": ["joint_states"]})
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, limits)
    pub = _ready(graph, ros, n, proc)
    resp = ros.call(Trigger, f"{NS}/{n}/start", timeout=START_TIMEOUT)
    assert resp.success, resp.message
    # ~130 kB/s onto the tmpfs (its 0.5 s chunks fit a few times), ~1.5 MB/s against the larger limit
    burst, joints = (10, 40) if disk == "tmpfs" else (50, 100)
    sent, deadline = 0, time.monotonic() + 60.0
    while time.monotonic() < deadline:
        for _ in range(burst):
            pub.publish(_state(sent, joints))
            sent += 1
        ros.spin_for(0.1)
        status = _status(ros, n)
        if not status.success:
            break
    print(f"{disk} {storage}: after {sent} joint_states of {joints} joints, "
          f"~/status: {status.success}, {status.message}")
    log = graph.log(n)
    assert proc.poll() is None, f"recorder_node died:\n{log[-3000:]}"
    assert not status.success and "recording stopped" in status.message and reason in status.message, status.message
    stop = ros.call(Trigger, f"{NS}/{n}/stop", timeout=START_TIMEOUT)
    print(f"~/stop: {stop.success}, {stop.message}")
    assert not stop.success and "not recording" in stop.message and reason in stop.message
    assert "Traceback" not in log
    errors = [ln for ln in log.splitlines() if "ERROR" in ln and "recording stopped" in ln]
    assert errors and reason in errors[0], log[-3000:]

    # the bag: closed with the messages it had, each whole, as many as the reason says
    (path,) = list(out.iterdir())
    kept = int(re.search(r"keeps the (\d+) messages", status.message).group(1))
    got = _numbers(path)
    print(f"bag {path.name}: {len(got)} messages read back, {sorted(p.name for p in path.iterdir())}")
    assert kept > 0 and len(got) == kept
    np.testing.assert_array_equal(got, np.arange(kept))

    # the node lives on: it records again into another folder. What was sent before is all in the
    # recorder's queues first (a loaded recorder took 12 late ones into the new bag): ~/start drops it
    assert ros.delivered(pub, START_TIMEOUT)
    _set_output_dir(ros, n, str(tmp_path / "roomy"))
    assert ros.call(Trigger, f"{NS}/{n}/start", timeout=START_TIMEOUT).success
    first = sent
    for _ in range(100):
        pub.publish(_state(sent))
        sent += 1
        time.sleep(0.002)
    assert ros.spin_until(lambda: "joint_states: 1 publisher(s), 100 messages" in _status(ros, n).message, 20.0), \
        _status(ros, n).message
    stop = ros.call(Trigger, f"{NS}/{n}/stop", timeout=START_TIMEOUT)
    assert stop.success, stop.message
    again = stop.message.split()[1].rstrip(":")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an ordinary closed bag
        np.testing.assert_array_equal(bag.joint_states(again).position[:, 0].astype(int), np.arange(first, sent))
