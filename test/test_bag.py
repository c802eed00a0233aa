"""The bag library (nao_cpg.bag): rosbag2 write/read round trips (mcap and sqlite3), resampling,
the thesis' lowpass interpolation, gait period, whole cycles, FFT peaks, replay schedules, and a
clear BagError for every bag it cannot read. Pure: no rclpy, no processes."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from nao_cpg import bag, cdr, model
from nao_cpg.stamps import to_sec_nanosec

NAMES = model.joint_names()
TICK = 0.01


def gait(t: np.ndarray, period: float = 0.83) -> np.ndarray:
    """A synthetic 26-joint 'gait': StandInit + a few harmonics of 1/period per joint."""
    w = 2 * math.pi / period
    stand = np.array([model.posture("StandInit")[n] for n in NAMES])
    j = np.arange(len(NAMES))
    return (stand[None, :] + 0.2 * np.sin(w * t[:, None] + 0.3 * j) + 0.07 * np.sin(2 * w * t[:, None] + 0.1 * j)
            + 0.03 * np.cos(3 * w * t[:, None]))


def _trajectory(t: float, names, points) -> bytes:
    """JointTrajectory bytes stamped ``t`` [s], ``points`` [(time_from_start_s, positions), ...]."""
    return cdr.joint_trajectory(*to_sec_nanosec(t), names, [p[0] for p in points], [p[1] for p in points])


def synthetic_records(n: int = 300, t0: float = 12.5, recv0_ns: int = 1_700_000_000_000_000_000):
    """joint_states/odom/imu/cop/com/fsr every tick from sim time t0, a set_angles command every
    50 ticks stamped 0 (like a test's), received 0.3 ms after each state."""
    t = t0 + np.arange(n) * TICK
    q = gait(t)
    recs, sent = [], []
    for k in range(n):
        recv = recv0_ns + int(k * 1e7) + 300_000
        recs.append(("/joint_states", "sensor_msgs/msg/JointState", recv,
                     cdr.joint_state(t[k], NAMES, q[k], q[k] * 0.1, q[k] * 0.01)))
        recs.append(("/odom", "nav_msgs/msg/Odometry", recv + 10,
                     cdr.odometry(t[k], (0.01 * k, 0.0, 0.32), (0, 0, math.sin(k * 1e-3), math.cos(k * 1e-3)))))
        recs.append(("/cop", "geometry_msgs/msg/PointStamped", recv + 20,
                     cdr.point_stamped(t[k], (0.01, -0.02, 0))))
        recs.append(("/com", "geometry_msgs/msg/PointStamped", recv + 30,
                     cdr.point_stamped(t[k], (0.0, 0.0, 0.25))))
        recs.append(("/fsr", "std_msgs/msg/Float32MultiArray", recv + 40,
                     cdr.float32_multi_array(np.full(8, 6.0 + k % 3), ",".join(model.fsr_sensors()))))
        if k % 50 == 25:
            # sent 4 ms after the state of tick k: belongs to tick k
            cmd = (["LShoulderPitch", "RKneePitch"], [(0.0, [0.1 * k / 50, 0.8])])
            sent.append((t[k], cmd))
            recs.append(("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", recv + 4_000_000,
                         _trajectory(0.0, *cmd)))
    return recs, t, q, sent


# ------------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("storage,compression", [(s, "none") for s in bag.STORAGES] + [("mcap", "zstd")])
def test_write_read_round_trip(tmp_path, storage, compression):
    recs, t, q, sent = synthetic_records()
    path = tmp_path / "run"
    w = bag.BagWriter(path, storage, compression).open()
    for r in recs[:500]:  # opened, appended to in two goes, closed
        w.write(*r)
    assert not (path / "metadata.yaml").exists(), "metadata.yaml appears only when the bag is closed"
    assert w.failure is None
    for r in recs[500:]:
        w.write(*r)
    assert w.close() == path
    counts = {}
    for topic, *_ in recs:
        counts[topic] = counts.get(topic, 0) + 1
    assert w.counts == counts

    inf = bag.info(path)
    assert inf.storage == storage
    assert inf.message_count == len(recs)
    assert {k: v.count for k, v in inf.topics.items()} == counts
    assert inf.topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
    assert abs(inf.duration_s - (recs[-1][2] - recs[0][2]) * 1e-9) < 1e-6

    # metadata.yaml as `ros2 bag info` reads it (rosbag2 version 9)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage
    assert meta["message_count"] == len(recs)
    files = meta["relative_file_paths"]
    assert len(files) == 1 and (path / files[0]).is_file()
    assert files[0].endswith((".mcap" if storage == "mcap" else ".db3") + (".zstd" if compression == "zstd" else ""))
    assert meta["compression_format"] == ("zstd" if compression == "zstd" else "")
    by_topic = {x["topic_metadata"]["name"]: x for x in meta["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in by_topic.items()} == counts
    for x in by_topic.values():
        tm = x["topic_metadata"]
        assert tm["serialization_format"] == "cdr" and tm["type_description_hash"].startswith("RIHS01_")

    # the bytes come back exactly (rosbags' own reader too)
    with Reader(path) as r:
        got = [(c.topic, c.msgtype, ts, bytes(d)) for c, ts, d in r.messages()]
    assert sorted(got, key=lambda x: x[2]) == sorted([(a, b, c, bytes(d)) for a, b, c, d in recs], key=lambda x: x[2])

    js = bag.joint_states(path)
    assert js.names == NAMES
    np.testing.assert_allclose(js.t, t, atol=1e-9)
    np.testing.assert_array_equal(js.position, q)
    np.testing.assert_array_equal(js.velocity, q * 0.1)
    np.testing.assert_array_equal(js.effort, q * 0.01)
    np.testing.assert_array_equal(js.joint("LKneePitch"), q[:, NAMES.index("LKneePitch")])
    assert js.select(["RHipRoll", "HeadYaw"]).shape == (len(t), 2)

    od = bag.odometry(path)
    np.testing.assert_allclose(od.t, t, atol=1e-9)
    np.testing.assert_allclose(od.xyz[:, 0], 0.01 * np.arange(len(t)))
    np.testing.assert_allclose(np.linalg.norm(od.quaternion, axis=1), 1.0)
    assert od.quaternion.shape == (len(t), 4) and od.linear.shape == (len(t), 3)

    tc, cop = bag.points(path, "cop")
    np.testing.assert_allclose(cop[:, :2], [[0.01, -0.02]] * len(t))
    t_fsr, forces, labels = bag.fsr(path)
    assert forces.shape == (len(t), 8) and labels[0] == "LFsrFL" and labels[-1] == "RFsrRR"
    np.testing.assert_allclose(forces[:3, 0], [6, 7, 8])

    generic = bag.read_topic(path, "odom")
    np.testing.assert_allclose(generic.fields["pose.pose.position.x"], od.xyz[:, 0])
    np.testing.assert_allclose(generic.t, t, atol=1e-9)
    assert generic.fields["child_frame_id"][0] == "base_link"

    cmds = bag.commands(path)
    assert len(cmds) == len(sent)
    for c, (t_sent, (names, pts)) in zip(cmds, sent):
        assert c.names == tuple(names) and c.stamp == 0.0
        assert c.points[0][0] == 0.0
        np.testing.assert_allclose(c.points[0][1], pts[0][1])
        # stamped 0: its sim time comes from the joint_states received around it (4 ms after tick k)
        assert t_sent <= c.t < t_sent + TICK, (c.t, t_sent)


def test_relative_names_ambiguity_and_namespaces(tmp_path):
    recs = [("/worker_3/joint_states", "sensor_msgs/msg/JointState", 10 + k,
             cdr.joint_state(k * TICK, ["HeadYaw"], [0.1 * k])) for k in range(5)]
    recs += [("/worker_4/joint_states", "sensor_msgs/msg/JointState", 20 + k,
              cdr.joint_state(k * TICK, ["HeadYaw"], [0.2 * k])) for k in range(5)]
    path = bag.write_bag(tmp_path / "ns", recs)
    with pytest.raises(bag.BagError, match="ambiguous"):
        bag.joint_states(path)
    js = bag.joint_states(path, "/worker_4/joint_states")
    np.testing.assert_allclose(js.position[:, 0], 0.2 * np.arange(5))
    js = bag.joint_states(path, "worker_3/joint_states")
    np.testing.assert_allclose(js.position[:, 0], 0.1 * np.arange(5))


def test_topic_types_and_bag_names(tmp_path):
    assert bag.topic_type("joint_states") == "sensor_msgs/msg/JointState"
    assert bag.topic_type("/worker_3/odom") == "nav_msgs/msg/Odometry"
    assert bag.topic_type("lidar=sensor_msgs/msg/LaserScan") == "sensor_msgs/msg/LaserScan"
    with pytest.raises(bag.BagError, match="camera"):
        bag.topic_type("camera")
    with pytest.raises(bag.BagError, match="Nope"):
        bag.topic_type("x=pkg/msg/Nope")
    a = bag.new_bag_path(tmp_path)
    assert a.parent == tmp_path and a.name.startswith("rosbag2_")
    a.mkdir()
    b = bag.new_bag_path(tmp_path)
    assert b != a and b.name.startswith(a.name)


def test_writer_refuses_existing_unwritable_and_bad_storage(tmp_path):
    path = bag.write_bag(tmp_path / "once", [("/x", "std_msgs/msg/Bool", 1, _bool())])
    with pytest.raises(bag.BagError, match="exists already"):
        bag.BagWriter(path).open()
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(bag.BagError, match="cannot write bag"):
        bag.BagWriter(blocker / "sub" / "bag").open()
    with pytest.raises(bag.BagError, match="storage"):
        bag.BagWriter(tmp_path / "b", storage="rosbag1")
    with pytest.raises(bag.BagError, match="compression must be one of none, zstd"):
        bag.BagWriter(tmp_path / "b", compression="lz4")
    with pytest.raises(bag.BagError, match="not open"):
        bag.BagWriter(tmp_path / "c").write("/x", "std_msgs/msg/Bool", 1, b"")


# ------------------------------------------------------------------------------ bad bags
def _good_bag(tmp_path, storage="mcap", n=200):
    recs, *_ = synthetic_records(n)
    return bag.write_bag(tmp_path / f"good_{storage}", recs, storage)


def _truncate(path: Path, suffix: str, fraction: float = 0.5) -> None:
    f = next(path.glob(f"*{suffix}"))
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * fraction)])


def _a_file(p):
    (p / "f.txt").write_text("hi")
    return p / "f.txt"


def _folder(p, name, files=None):
    (p / name).mkdir()
    for fname, data in (files or {}).items():
        (p / name / fname).write_bytes(data)
    return p / name


def _killed_before_first_chunk(p):
    """What a recorder killed before its first chunk leaves: an mcap holding its header record."""
    path = _good_bag(p)
    (path / "metadata.yaml").unlink()
    f = next(path.glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[:17 + int.from_bytes(data[9:17], "little")])
    return path


def _storage_missing(p):
    path = _good_bag(p)
    for f in path.glob("*.mcap"):
        f.unlink()
    return path


def _truncated(p, storage, suffix, fraction):
    path = _good_bag(p, storage)
    _truncate(path, suffix, fraction)
    return path


def _bool():
    return bag.encode(bag.typestore().types["std_msgs/msg/Bool"](data=True))


BAD_BAGS = {
    # case: (make(tmp_path) -> path, words the message must contain)
    "missing": (lambda p: p / "nowhere", ["does not exist"]),
    "a file": (_a_file, ["is a file"]),
    "empty folder": (lambda p: _folder(p, "e"), ["not a rosbag2 bag", "no metadata.yaml"]),
    "folder with a random file": (lambda p: _folder(p, "r", {"notes.bin": np.random.default_rng(0).bytes(1000)}),
                                  ["not a rosbag2 bag", "notes.bin"]),
    "garbage metadata.yaml": (lambda p: _folder(p, "g", {"metadata.yaml": b"just: [some, yaml"}), ["cannot be read"]),
    "foreign metadata.yaml": (lambda p: _folder(p, "y", {"metadata.yaml": b"hello: world\n"}), ["cannot be read"]),
    "killed before its first chunk": (_killed_before_first_chunk, ["not closed", "no whole message"]),
    "storage file missing": (_storage_missing, ["cannot be read", "missing"]),
    "truncated mcap": (lambda p: _truncated(p, "mcap", ".mcap", 0.5), ["damaged"]),
    "truncated sqlite3": (lambda p: _truncated(p, "sqlite3", ".db3", 0.3), ["good_sqlite3"]),
    "empty bag": (lambda p: bag.write_bag(p / "empty", []), ["empty"]),
    "no joint_states": (lambda p: bag.write_bag(p / "odom_only", [r for r in synthetic_records(20)[0]
                                                                  if r[0] == "/odom"]),
                        ["no topic joint_states", "/odom"]),
    "joint_states of another type": (lambda p: bag.write_bag(p / "wrongtype", [
        ("/joint_states", "std_msgs/msg/Bool", 1, _bool())]), ["std_msgs/msg/Bool", "not sensor_msgs/msg/JointState"]),
}


@pytest.mark.parametrize("case", list(BAD_BAGS))
def test_bad_bag_gives_bag_error_naming_the_problem(tmp_path, case):
    make, words = BAD_BAGS[case]
    path = make(tmp_path)
    with pytest.raises(bag.BagError) as err:
        bag.joint_states(path)
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    for w in words:
        assert w in msg, f"{case}: {msg!r} does not say {w!r}"
    assert str(path) in msg, f"{case}: the message does not name the bag: {msg}"
    print(f"{case}: {msg}")


def test_damaged_bags_also_fail_cleanly_for_every_reader(tmp_path):
    """Every reader function, on half a storage file: a BagError (never struct/sqlite errors)."""
    for storage, suffix in (("mcap", ".mcap"), ("sqlite3", ".db3")):
        path = _good_bag(tmp_path, storage)
        _truncate(path, suffix, 0.4)
        for fn in (bag.joint_states, bag.odometry, bag.imu, bag.commands, lambda p: bag.points(p, "cop"),
                   bag.fsr, lambda p: bag.read_topic(p, "com"), lambda p: bag.Replay(p)):
            with pytest.raises(bag.BagError):
                fn(path)


# ------------------------------------------------------------------------------ analysis
def test_resample_jittered_to_uniform():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.015, 0.020, 400))  # the thesis' irregular 15-20 (ms) sampling
    f = lambda tt: np.column_stack([np.sin(2 * np.pi * 0.9 * tt), np.cos(2 * np.pi * 0.4 * tt)])  # noqa: E731
    tu, xu = bag.resample(t, f(t), 100.0)
    assert np.allclose(np.diff(tu), 0.01) and tu[0] == t[0] and tu[-1] <= t[-1]
    assert np.abs(xu - f(tu)).max() < 2e-3
    tu, xc = bag.resample(t, f(t), 100.0, kind="cubic")
    assert np.nanmax(np.abs(xc - f(tu))) < 1e-5
    tu, x1 = bag.resample(t, f(t)[:, 0], 50.0, t_start=1.0, t_end=2.0)
    assert x1.ndim == 1 and len(tu) == 51 and tu[0] == 1.0
    with pytest.raises(ValueError):
        bag.resample([0.0], [1.0], 10.0)


def test_interp_lowpass_adds_four_points_keeps_samples_and_interpolates_band_limited():
    t = np.arange(0, 2.0, 0.02)  # 50 Hz samples of a 3 Hz + 7 Hz signal (below alpha x Nyquist = 12.5 Hz)
    f = lambda tt: 0.3 * np.sin(2 * np.pi * 3 * tt) + 0.1 * np.cos(2 * np.pi * 7 * tt + 0.4)  # noqa: E731
    ti, xi = bag.interp_lowpass(t, f(t))
    assert len(xi) == 5 * (len(t) - 1) + 1, "4 intermediate points between each pair of samples"
    np.testing.assert_allclose(ti[::5], t, atol=1e-12)
    np.testing.assert_allclose(xi[::5], f(t), atol=1e-12)
    inner = (ti > 0.2) & (ti < 1.8)
    err_lowpass = np.abs(xi - f(ti))[inner].max()
    err_linear = np.abs(np.interp(ti, t, f(t)) - f(ti))[inner].max()
    print(f"interp_lowpass max error {err_lowpass:.2e} vs linear interpolation {err_linear:.2e}")
    assert err_lowpass < 0.01 * err_linear
    assert np.abs(xi - f(ti)).max() < 0.02  # ends (point reflection) are still close
    t2, x2 = bag.interp_lowpass(t, np.column_stack([f(t), -f(t)]), intermediate=1)
    assert x2.shape == (2 * (len(t) - 1) + 1, 2)
    np.testing.assert_allclose(x2[:, 0], -x2[:, 1])
    with pytest.raises(ValueError, match="uniform"):
        bag.interp_lowpass(np.array([0, 0.1, 0.15, 0.4]), np.zeros(4))


@pytest.mark.parametrize("method", ["autocorr", "fft"])
def test_gait_period_of_a_known_signal(method):
    rng = np.random.default_rng(2)
    for period in (0.83, 1.37):
        t = np.arange(0, 12.0, TICK)
        x = gait(t, period)[:, [NAMES.index(n) for n in bag.LEG_JOINTS]] + rng.normal(0, 0.01, (len(t), 10))
        got = bag.gait_period(t, x, method=method)
        print(f"{method}: period {period} s -> {got:.4f} s")
        assert abs(got - period) < 0.01 * period
    with pytest.raises(ValueError, match="constant"):
        bag.gait_period(t, np.ones((len(t), 3)))


def test_cut_whole_cycles_with_min_max():
    period = 0.83
    t = np.arange(0, 6.0, TICK) + 3.0
    legs = [NAMES.index(n) for n in bag.LEG_JOINTS]
    x = gait(t, period)[:, legs]
    cyc = bag.cut_cycles(t, x)  # period found by gait_period
    assert abs(cyc.period_s - period) < 0.005
    assert cyc.count == int((t[-1] - cyc.start_s[0]) // cyc.period_s) >= 6
    assert t[0] <= cyc.start_s[0] < t[0] + period
    # every cycle equals the first (the signal is periodic)
    assert np.abs(cyc.samples - cyc.samples[0]).max() < 0.02
    np.testing.assert_allclose(cyc.minimum, x[int(period / TICK):].min(axis=0), atol=0.01)
    np.testing.assert_allclose(cyc.maximum, x[int(period / TICK):].max(axis=0), atol=0.01)
    ts, xs = cyc.series()
    assert xs.shape == (cyc.count * cyc.samples.shape[1], 10)
    fixed = bag.cut_cycles(t, x, period, samples_per_cycle=50, max_cycles=3)
    assert fixed.samples.shape == (3, 50, 10)
    with pytest.raises(ValueError, match="no whole cycle"):
        bag.cut_cycles(t[:50], x[:50], period)


def test_fft_finds_the_known_frequencies_and_amplitudes():
    t = np.arange(0, 20.0, 0.005)
    comps = [(1.6, 0.30), (3.2, 0.10), (4.8, 0.05), (11.0, 0.02)]
    x = 0.2 + sum(a * np.sin(2 * np.pi * f * t + 0.3 * k) for k, (f, a) in enumerate(comps))
    freqs, amps = bag.dominant_frequencies(t, np.column_stack([x, 2 * x]), n=6)
    assert freqs.shape == (2, 6)
    for j, scale in ((0, 1), (1, 2)):
        for k, (f, a) in enumerate(comps):
            assert abs(freqs[j, k] - f) < 0.01, (freqs[j], f)
            assert abs(amps[j, k] - scale * a) < 0.02 * scale * a, (amps[j], a)
    print("FFT peaks:", np.round(freqs[0, :4], 4).tolist(), np.round(amps[0, :4], 4).tolist())
    f_band, _ = bag.dominant_frequencies(t, x, n=3, fmin=2.0, fmax=6.0)
    np.testing.assert_allclose(f_band[0, :2], [3.2, 4.8], atol=0.01)
    assert np.isnan(f_band[0, 2])
    fr, amp = bag.spectrum(t, x)
    assert fr[0] == 0 and amp.shape == (len(fr), 1)


# ------------------------------------------------------------------------------ replay schedule
def test_replay_joint_states_schedule(tmp_path):
    recs, t, q, _ = synthetic_records(200)
    path = bag.write_bag(tmp_path / "r", recs)
    rp = bag.Replay(path, "joint_states")
    assert rp.tick_s == pytest.approx(TICK) and rp.t_rec0 == pytest.approx(t[0])
    assert rp.duration_s == pytest.approx(t[-1] - t[0])
    T0 = 1000.0
    steps = [rp.step(T0 + k * TICK) for k in range(200)]
    for k in (0, 7, 150):
        (cmd,) = steps[k].commands
        assert cmd.names == NAMES and cmd.t == pytest.approx(T0 + k * TICK)
        tfs, pos = cmd.points[0][:2]
        assert tfs == pytest.approx(TICK)
        np.testing.assert_allclose(pos, q[min(k + 2, 199)], atol=1e-9)  # two ticks ahead
    assert not steps[198].finished and steps[199].finished
    assert rp.step(T0 + 200 * TICK).finished and not rp.step(T0 + 201 * TICK).commands
    rp.start()
    np.testing.assert_allclose(rp.step(5.0).commands[0].points[0][1], q[2])

    loop = bag.Replay(path, "joint_states", loop=True)
    first = [loop.step(T0 + k * TICK).commands[0].points[0][1] for k in range(400)]
    assert not any(loop.step(T0 + k * TICK).finished for k in range(400, 420))
    np.testing.assert_allclose(first[200 + 5], first[5], atol=1e-9)  # period = 200 ticks


def test_replay_joint_trajectory_schedule(tmp_path):
    recs, t, q, sent = synthetic_records(200)
    path = bag.write_bag(tmp_path / "r", recs)
    rp = bag.Replay(path, "joint_trajectory")
    T0 = 50.0
    got = []
    for k in range(200):
        st = rp.step(T0 + k * TICK)
        got += [(k, c) for c in st.commands]
    assert st.finished
    assert len(got) == len(sent)
    for (k, c), (t_sent, (names, pts)) in zip(got, sent):
        assert k == round((t_sent - t[0]) / TICK), "a recorded command is sent at the tick it was given at"
        assert c.names == tuple(names)
        np.testing.assert_allclose(c.points[0][1], pts[0][1])
    # stamped commands (a lockstep controller's) are scheduled by their stamps
    stamped = [r for r in recs if r[0] != "/joint_trajectory"]
    stamped.append(("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", recs[0][2] + 5,
                    _trajectory(t[37], ["HeadYaw"], [(0.0, [0.5])])))
    p2 = bag.write_bag(tmp_path / "s", stamped)
    rp2 = bag.Replay(p2, "joint_trajectory")
    ks = [k for k in range(100) if rp2.step(T0 + k * TICK).commands]
    assert ks == [37] and rp2.send_offset(0) == pytest.approx(0.37)
    # a command from before the first joint_states (the recording began between a state and its
    # answer) is sent at the first tick
    early = stamped + [("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", recs[0][2] - 5,
                        _trajectory(t[0] - TICK, ["HeadYaw"], [(0.0, [0.2])]))]
    rp3 = bag.Replay(bag.write_bag(tmp_path / "e", early), "joint_trajectory")
    assert rp3.send_offset(0) == 0.0 and [len(rp3.step(T0 + k * TICK).commands) for k in range(2)] == [1, 0]
    with pytest.raises(bag.BagError, match="source"):
        bag.Replay(path, "odom")
    with pytest.raises(bag.BagError, match="joint_trajectory"):
        bag.Replay(bag.write_bag(tmp_path / "no_cmd", [r for r in recs if r[0] != "/joint_trajectory"]),
                   "joint_trajectory")


def test_steady_cycles_of_a_walk_from_standing():
    t = np.arange(0.0, 16.0, 0.01)
    period = 0.84
    moving = (t > 2.0) & (t < 14.0)
    q = np.where(moving, 0.2 * np.sin(2 * np.pi * t / period) + 0.05 * np.sin(4 * np.pi * t / period), 0.0)
    walk = bag.steady_cycles(t, np.column_stack([q, 0.5 * q]))
    assert abs(walk.period_s - period) < 0.01 * period
    # the moving-std window (1 s) widens the detected span by up to half its length
    assert 2.0 - 0.5 < walk.walking[0] < 2.5 < walk.t_start and walk.t_end < 13.5 < walk.walking[1] < 14.0 + 0.5
    assert walk.cycles.count >= 10 and abs(walk.t_end - walk.t_start - walk.cycles.count * walk.period_s) < 1e-6
    with pytest.raises(ValueError, match="too little walking"):
        bag.steady_cycles(t, np.where((t > 2.0) & (t < 3.2), q, 0.0))
