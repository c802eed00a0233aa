"""NaoSim.push (a force on the torso for a while) and the push study on a learned CPG walk (pure
library, no ROS)."""
import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml

from nao_cpg import cpg
from nao_cpg.cpg.teach import teaching_signal
from nao_cpg.stages import StageError, default_cpg_file, trial_seed
from nao_cpg.stages.push import run_push_study

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "reference_walk"


def _com_velocity(sim) -> np.ndarray:
    a = sim.com()
    sim.tick()
    return (sim.com() - a) * sim.control_hz


def test_a_push_in_free_flight_changes_the_com_velocity_by_impulse_over_mass(sim):
    """In the air no contact takes momentum: the whole-body CoM's horizontal velocity changes by
    exactly force x (rounded) duration / mass, in the push's direction."""
    mass = sim.link_masses.sum()
    pos, orn = p.getBasePositionAndOrientation(sim.robot, physicsClientId=sim.client)
    p.resetBasePositionAndOrientation(sim.robot, [pos[0], pos[1], pos[2] + 2.0], orn, physicsClientId=sim.client)
    sim.tick()
    before = _com_velocity(sim)
    applied = sim.push([6.0, -15.0, 0.0], 0.0612)  # 12.24 physics steps at 200 Hz -> 12 = 0.06 s
    assert applied == pytest.approx(12 / sim.physics_hz)
    for _ in range(8):  # 16 steps: the push (12) is over
        sim.tick()
    after = _com_velocity(sim)
    dv = after - before
    expected = np.array([6.0, -15.0]) * applied / mass
    print(f"dv {dv[:2]} m/s, expected {expected}")
    assert np.allclose(dv[:2], expected, rtol=0.01, atol=1e-3)
    assert abs(expected[1]) > 0.1  # a change the check can see


def test_a_small_lateral_push_leaves_the_standing_robot_up_a_big_one_topples_it(sim):
    sim.run(0.5)
    sim.push([0.0, 5.0, 0.0], 0.1)  # 0.5 N*s
    sim.run(3.0)
    small_fallen = sim.fallen
    sim.reset()
    sim.run(0.5)
    sim.push([0.0, 60.0, 0.0], 0.1)  # 6 N*s
    sim.run(3.0)
    assert not small_fallen and sim.fallen
    assert sim.torso().position[1] > 0.05  # it fell to its left (+y), where it was pushed


def test_reset_drops_a_pending_push(sim):
    sim.push([0.0, 300.0, 0.0], 0.5)
    sim.reset()
    sim.run(2.0)
    assert not sim.fallen
    assert abs(sim.torso().position[1]) < 0.01


@pytest.mark.parametrize("force, duration, point", [
    ([1.0, 0.0], 0.1, None), ([[1.0, 0.0, 0.0]], 0.1, None), ([math.nan, 0.0, 0.0], 0.1, None),
    ([math.inf, 0.0, 0.0], 0.1, None), ("abc", 0.1, None), ([1.0, 0.0, 0.0], 0.0, None),
    ([1.0, 0.0, 0.0], -0.1, None), ([1.0, 0.0, 0.0], math.nan, None), ([1.0, 0.0, 0.0], math.inf, None),
    ([1.0, 0.0, 0.0], "x", None), ([1.0, 0.0, 0.0], 0.1, [0.0, 0.0]), ([1.0, 0.0, 0.0], 0.1, [0.0, math.nan, 0.0]),
])
def test_bad_push_arguments_raise_value_error(sim, force, duration, point):
    with pytest.raises(ValueError):
        sim.push(force, duration, point)


def test_a_push_off_the_centre_of_mass_turns_the_robot_in_the_air(sim):
    """A sideways force on a point ahead of the torso yaws it to the left, behind it to the right."""
    def yaw_rate(point):
        sim.reset()
        pos, orn = p.getBasePositionAndOrientation(sim.robot, physicsClientId=sim.client)
        p.resetBasePositionAndOrientation(sim.robot, [pos[0], pos[1], pos[2] + 2.0], orn, physicsClientId=sim.client)
        sim.tick()
        sim.push([0.0, 20.0, 0.0], 0.05, point)
        for _ in range(4):
            sim.tick()
        return sim.torso().angular_velocity[2]
    on_com, ahead, behind = yaw_rate(None), yaw_rate([0.1, 0.0, 0.0]), yaw_rate([-0.1, 0.0, 0.0])
    print(f"torso yaw rate: pushed on its CoM {on_com:.3f}, 0.1 m ahead {ahead:.3f}, 0.1 m behind {behind:.3f} rad/s")
    # (on its CoM the torso turns a little too: the limbs hanging on it are not pushed)
    assert ahead - on_com > 1.0 and behind - on_com < -1.0


# ------------------------------------------------------------------ the study
@pytest.fixture(scope="module")
def learned_dir(tmp_path_factory):
    signal = teaching_signal(SHIPPED)
    net, _ = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints,
                       source=signal.bag, stop=cpg.StopRule(max_time_s=60.0))
    out = tmp_path_factory.mktemp("push")
    cpg.save(net, out / "cpg.yaml")
    return out


STUDY = dict(impulses_ns=(8.0, 0.5), directions=("forward", "lateral"), trials=3, seed=7, settle_s=3.0,
             observe_s=3.0, log=print)


def test_the_push_study_survives_a_tiny_push_not_a_huge_one_and_writes_what_it_returns(learned_dir):
    study = run_push_study(learned_dir, workers=2, **STUDY)
    print(study.table_markdown())
    assert study.cpg_file == learned_dir / "cpg.yaml"
    assert study.impulses_ns == [0.5, 8.0]
    for d in ("forward", "lateral"):
        assert study.rate(d, 0.5) == 1.0 and study.rate(d, 8.0) == 0.0
        for lv in study.levels[d]:
            assert lv.force_n == pytest.approx(lv.impulse_ns / 0.1)
            for r in lv.runs:
                assert 0.0 <= r.phase < 1.0 and 0.0 <= r.delay_s < study.period_s
                assert r.push_time_s == pytest.approx(3.0 + r.delay_s)
                assert not r.fell_before_push
                assert (r.fall_after_s is None) == r.survived
                if not r.survived:
                    assert 0.0 < r.fall_after_s <= 3.0
        phases = [r.phase for lv in study.levels[d] for r in lv.runs]
        assert len(set(phases)) == len(phases)  # every trial at a phase of its own
    # the half-survival impulse lies between the two levels
    assert 0.5 < study.half_survival_ns("forward") < 8.0

    doc = yaml.safe_load((learned_dir / "push.yaml").read_text())
    assert doc["trials"] == 3 and doc["seed"] == 7 and doc["push_s"] == pytest.approx(0.1)
    for d in study.directions:
        for got, lv in zip(doc["results"][d], study.levels[d]):
            assert (got["impulse_ns"], got["trials"], got["survived"], got["rate"]) == \
                   (lv.impulse_ns, lv.trials, lv.survived, lv.rate)
            assert [r["seed"] for r in got["runs"]] == [r.seed for r in lv.runs]
            assert [r["survived"] for r in got["runs"]] == [r.survived for r in lv.runs]
            assert got["runs"][0]["phase"] == pytest.approx(lv.runs[0].phase, abs=1e-6)
            assert [r["fall_after_s"] is None for r in got["runs"]] == [r.fall_after_s is None for r in lv.runs]
    assert (learned_dir / "figures" / "push_survival.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = study.table_markdown().splitlines()
    assert len(table) == 2 + 2 and "forward" in table[0] and "100% (3/3)" in table[2] and "0% (0/3)" in table[3]

    # same arguments, one worker: the same trials bit for bit; another seed: other phases
    again = run_push_study(learned_dir, workers=1, **{**STUDY, "impulses_ns": (8.0,)})
    for d in study.directions:
        assert [r.as_dict() for r in again.level(d, 8.0).runs] == [r.as_dict() for r in study.level(d, 8.0).runs]
    assert trial_seed(8, "forward", 8.0, 0) != trial_seed(7, "forward", 8.0, 0)
    assert trial_seed(7, "forward", 8.0, 0) != trial_seed(7, "lateral", 8.0, 0) != trial_seed(7, "lateral", 8.0, 1)


def test_the_study_names_both_cpg_files_when_neither_exists_and_prefers_the_tuned_one(tmp_path):
    with pytest.raises(StageError, match=r"cpg_tuned\.yaml.*cpg\.yaml"):
        run_push_study(tmp_path, trials=1)
    (tmp_path / "cpg.yaml").write_text("x")
    assert default_cpg_file(tmp_path) == tmp_path / "cpg.yaml"
    (tmp_path / "cpg_tuned.yaml").write_text("x")
    assert default_cpg_file(tmp_path) == tmp_path / "cpg_tuned.yaml"


@pytest.mark.parametrize("bad", [dict(impulses_ns=()), dict(impulses_ns=(-1.0,)), dict(impulses_ns=(1.0, 1.0)),
                                 dict(directions=("up",)), dict(trials=0), dict(trials=1.5), dict(push_s=0.0)])
def test_bad_study_arguments_are_stage_errors(tmp_path, bad):
    with pytest.raises(StageError):
        run_push_study(tmp_path, **bad)


def test_nao_cpg_push_ends_at_once_on_sigterm_and_leaves_no_worker(learned_dir):
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    cmd = [str(Path(sys.executable).parent / "nao-cpg"), "push", "--output", str(learned_dir), "--trials", "20"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        while "walks of" not in (line := proc.stdout.readline()):  # the workers are starting
            assert proc.poll() is None, "nao-cpg push ended before it started its walks"
        n = int(line.rsplit(" on ", 1)[1].split()[0])
        deadline = time.monotonic() + 60.0
        while len(workers := _children(proc.pid)) < n or min(map(_cpu_s, workers)) < 1.5:  # into their walks
            assert time.monotonic() < deadline, f"no worker busy within 60 s: {workers}"
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        rest, _ = proc.communicate(timeout=30)
        waited = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, rest
    assert waited < 10.0, f"took {waited:.1f} s: it waited for the walks in flight"  # a walk is ~1 s of CPU
    deadline = time.monotonic() + 5.0  # reaped by the pool's end, which the parent does not wait for
    while (left := [w for w in workers if Path(f"/proc/{w}").exists()]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not left, "worker processes left running"


def _children(pid: int) -> list[int]:
    from pathlib import Path
    return [int(d.name) for d in Path("/proc").iterdir() if d.name.isdigit() and _parent(d) == pid]


def _cpu_s(pid: int) -> float:
    """The CPU seconds (user + system) process ``pid`` has used; 0 once it is gone."""
    import os
    from pathlib import Path
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _parent(proc_dir) -> int:
    try:
        status = (proc_dir / "status").read_text().splitlines()
        return int(next(ln for ln in status if ln.startswith("PPid:")).split()[1])
    except (OSError, StopIteration, ValueError):
        return -1


@pytest.mark.parametrize("rates, half", [((1.0, 0.5, 0.0), 2.5), ((1.0, 1.0, 0.0), 2.5 + 0.75),
                                         ((0.0, 0.5, 0.0), 1.0), ((1.0, 1.0, 0.5), None)])
def test_half_survival_is_where_survival_first_falls_below_half(rates, half):
    from nao_cpg.stages.push import PushLevel, PushStudy, PushTrial

    def level(impulse, rate):
        runs = [PushTrial(k, k, 0.0, 0.0, 0.0, 0.0, k < rate * 2, None if k < rate * 2 else 0.5) for k in range(2)]
        return PushLevel("forward", impulse, impulse / 0.1, runs)
    study = PushStudy(Path("x"), [1.0, 2.5, 4.0], ["forward"], 2, 0, 0.1, 4.0, 5.0, 0.84, 5.2, 0.0, 1,
                      {"forward": [level(i, r) for i, r in zip((1.0, 2.5, 4.0), rates)]})
    assert study.half_survival_ns("forward") == (pytest.approx(half) if half is not None else None)


def test_the_walker_gait_is_pushed_as_the_open_loop_cpg_is(learned_dir, tmp_path):
    out = tmp_path / "walker"
    out.mkdir()
    (out / "cpg.yaml").write_bytes((learned_dir / "cpg.yaml").read_bytes())
    study = run_push_study(out, workers=2, gait="walker", **dict(STUDY, impulses_ns=(0.5,), trials=2))
    assert study.rate("forward", 0.5) == study.rate("lateral", 0.5) == 1.0
    assert yaml.safe_load((out / "push.yaml").read_text())["gait"] == "walker"
    with pytest.raises(StageError, match="gait must be one of cpg, walker, walker_tuned"):
        run_push_study(out, gait="legs", log=print)
    with pytest.raises(StageError, match="give --walker-params"):
        run_push_study(out, gait="walker_tuned", log=print)
