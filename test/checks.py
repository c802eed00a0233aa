"""Checks shared by the tests of the walk stage and of the demo that runs it, and the calibrated
CPG walker the cmd_vel tests steer."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nao_cpg import bag
from nao_cpg.cpg.walker import walker_joints


def odom_at(ros, odom, t: float, timeout: float = 60.0):
    """The first odometry of sim time ``t`` or later that ``odom`` (a Listener) holds, once it has come
    (a loaded machine's client reads odom seconds behind a lockstep sim: its newest is no measure)."""
    from nao_cpg.stamps import stamp_seconds

    assert ros.spin_until(lambda: odom.last is not None and stamp_seconds(odom.last.header.stamp) >= t - 1e-6,
                          timeout), f"no odom of t={t:.3f} s"
    return next(m for m in odom.msgs if stamp_seconds(m.header.stamp) >= t - 1e-6)


def paused_odom(ros, odom, timeout: float = 60.0):
    """pause_physics, and the odometry of the tick the physics stopped after."""
    from std_srvs.srv import Trigger

    from nao_cpg.nodes.messages import paused_after
    return odom_at(ros, odom, paused_after(ros.call(Trigger, "pause_physics", timeout=30.0).message)[0], timeout)


def check_bag_tf(path, ticks: int = 5) -> None:
    """The bag's robot_description is the shipped URDF and its tf_static + tf, chained from odom at a
    few ticks, put base_link at the odometry's pose and a sole on the ground (the other at most a
    step's height above it)."""
    from nao_cpg.files import package_file
    from nao_cpg.model.tf import quaternion_multiply, rotate

    _, (description,) = bag.read_messages(path, "robot_description")
    assert description.data == package_file("urdf/nao.urdf").read_text()
    _, (static,) = bag.read_messages(path, "tf_static")
    _, tf = bag.read_messages(path, "tf")
    by_stamp: dict[float, list] = {}
    for msg in tf:
        t = msg.transforms[0].header.stamp
        by_stamp.setdefault(round(t.sec + t.nanosec * 1e-9, 6), []).extend(msg.transforms)
    o = bag.odometry(path)
    for k in np.linspace(0, len(o.t) - 1, ticks).astype(int):
        edges = {tr.child_frame_id: tr for tr in list(static.transforms) + by_stamp[round(float(o.t[k]), 6)]}
        poses = {"odom": (np.zeros(3), (0.0, 0.0, 0.0, 1.0))}

        def pose(frame):
            if frame not in poses:
                tr = edges[frame]
                parent_xyz, parent_q = pose(tr.header.frame_id)
                v, r = tr.transform.translation, tr.transform.rotation
                poses[frame] = (parent_xyz + rotate(parent_q, (v.x, v.y, v.z)),
                                quaternion_multiply(parent_q, (r.x, r.y, r.z, r.w)))
            return poses[frame]
        xyz, q = pose("base_link")
        assert np.allclose(xyz, o.xyz[k], atol=1e-9) and abs(abs(np.dot(q, o.quaternion[k])) - 1) < 1e-6
        soles = sorted(float(pose(s)[0][2]) for s in ("l_sole", "r_sole"))
        assert -0.01 < soles[0] < 0.01 and soles[1] < 0.06, (o.t[k], soles)


def check_walk_bag(walked, joints) -> None:
    """walk.yaml's numbers are the bag's odometry at its first tick and at t_end; its commands drive ``joints``."""
    o = bag.odometry(walked.bag)
    assert o.t[0] == pytest.approx(walked.t_start, abs=1e-6)  # the recording begins at the reset pose
    assert np.allclose(o.xyz[0, :2], walked.start[:2], atol=1e-9)
    assert np.allclose(np.diff(o.t), 0.01, atol=1e-6), "one odom per 10 ms tick, none lost"
    (k,) = np.flatnonzero(np.abs(o.t - walked.t_end) < 1e-6)
    assert np.allclose(o.xyz[k, :2], walked.end[:2], atol=1e-9)
    assert math.hypot(*(o.xyz[k, :2] - o.xyz[0, :2])) == pytest.approx(walked.distance_m, abs=1e-9)
    assert o.t[-1] == pytest.approx(walked.t_end, abs=1e-6), "the sim paused itself at t_end (pause_at_s)"
    counts = {t.name: t.count for t in bag.info(walked.bag).topics.values()}
    assert counts == walked.messages and set(counts) == {"/" + t for t in bag.DEFAULT_TOPICS + bag.TF_TOPICS}
    check_bag_tf(walked.bag)
    commands = bag.commands(walked.bag)
    moving = [c for c in commands if c.points]
    assert len(moving) >= walked.walk_s * 100, (len(moving), len(commands))  # the CPG answered every tick
    assert {c.names for c in moving} == {walker_joints(joints)}  # (LHipYawPitch to turn with)


def learned_folder(out: Path) -> Path:
    """``out`` holding cpg.yaml as `nao-cpg learn` saves it: the 18 walking joints learned from the
    shipped bag with the default parameters (~2 s; the stage's figures and measurements left out)."""
    from nao_cpg import cpg, model
    from nao_cpg.cpg.teach import teaching_signal
    from nao_cpg.files import package_file
    signal = teaching_signal(package_file("data/reference_walk"), model.WALK_JOINTS)
    net, _ = cpg.learn(signal.t, signal.q, cpg.CpgParameters(), fundamental_hz=signal.fundamental_hz,
                       joints=signal.joints, source=signal.bag)
    out.mkdir(parents=True, exist_ok=True)
    cpg.save(net, out / "cpg.yaml")
    return out


#: A folder that the test runs of one ``./run test`` share (it sets it; unset, nothing is shared).
SHARED_DIR_ENV = "NAO_CPG_TEST_SHARED_DIR"


def calibrated_model(out, sagittal=(0.4, 0.8), towards_fast=(0.0, 0.5), seconds: float = 20.0):
    """The network learned from the shipped walk, calibrated by `nao-cpg calibrate`'s function on the
    line of ``sagittal`` and ``towards_fast`` keys, saved as ``out``/cpg.yaml: (path, Calibration).
    Made once per ``./run test``: its runs (the real-time tests, then the graph tests) share it
    through SHARED_DIR_ENV's folder, the same code on the same bag (12 walks of 20 s, ~30 CPU-s)."""
    import fcntl
    import os
    import shutil

    import yaml

    from nao_cpg.cpg.calibration import Calibration
    from nao_cpg.stages.calibrate import line, run_calibration

    def make():
        return run_calibration(learned_folder(out), keys=line(sagittal, towards_fast), seconds=seconds, workers=2,
                               log=print)

    shared = os.environ.get(SHARED_DIR_ENV)
    if not shared:
        return out / "cpg.yaml", make()
    # the model file as run_calibration saved it, and apart from it the calibration it returned
    name = "_".join(f"{v:g}" for v in (*sagittal, *towards_fast))
    kept = Path(shared) / f"calibrated_{name}_{seconds:g}s"
    with open(Path(shared) / "calibrated.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one run makes it, the others wait for it
        if (kept / "returned.yaml").exists():
            shutil.copyfile(kept / "cpg.yaml", out / "cpg.yaml")
            return out / "cpg.yaml", Calibration.from_dict(yaml.safe_load((kept / "returned.yaml").read_text()))
        calibration = make()
        kept.mkdir()
        shutil.copyfile(out / "cpg.yaml", kept / "cpg.yaml")
        (kept / "returned.yaml").write_text(yaml.safe_dump(calibration.as_dict()))
    return out / "cpg.yaml", calibration


def turn_rate(poses, t0: float, period: float) -> float:
    """The turn rate (rad/s) of a leg of a cmd_vel sequence that began at ``t0``: ``poses`` (n, 4) of
    (t, x, y, yaw), yaw unwrapped. From 2 gait cycles after the command on (the issue's time for a
    change to take effect) to the end, the yaw averaged over whole cycles (the torso sways ±6° per step)."""
    first = poses[(poses[:, 0] >= t0 + 2 * period) & (poses[:, 0] < t0 + 3 * period)]
    last = poses[poses[:, 0] > poses[-1, 0] - period]
    return float((last[:, 3].mean() - first[:, 3].mean()) / (last[:, 0].mean() - first[:, 0].mean()))


def odom_pose(msg) -> tuple[float, float, float, float]:
    """(t, x, y, yaw) of an Odometry message."""
    from nao_cpg.geometry import yaw_of_quaternion
    from nao_cpg.stamps import stamp_seconds
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return stamp_seconds(msg.header.stamp), p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w)


NAO_CPG = Path(sys.executable).parent / "nao-cpg"
#: the e2e demo test's budget (test_cpg_walk compares the learning rates)
TINY = ["--population", "4", "--generations", "1", "--episode-s", "5", "--trials", "1", "--terrains", "flat",
        "--seconds", "12", "--no-rates"]


def node_processes_under(folder: Path) -> str:
    """The processes whose command line names ``folder`` (a stage's nodes), as pgrep lists them."""
    return subprocess.run(["pgrep", "-af", str(folder)], capture_output=True, text=True).stdout.strip()
