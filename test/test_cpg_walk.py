"""The CPG on the shipped reference walk, in-process: it learns all 18 walking joints, reproduces
them (F = 0) within the issue's error bounds at the gait's frequency, and then walks the simulated
robot from StandInit by itself."""
import math
from pathlib import Path

import numpy as np
import pytest

from nao_cpg import cpg, model
from nao_cpg.cpg.player import CpgPlayer
from nao_cpg.cpg.teach import teaching_signal
from nao_cpg.episode import StepController, run, torso_pose

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "reference_walk"


@pytest.fixture(scope="module")
def learned():
    signal = teaching_signal(SHIPPED)
    net, log = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints,
                         source=signal.bag)
    return signal, net, log


def test_reproduction_matches_the_teaching_signal_at_the_gait_frequency(learned):
    signal, net, log = learned
    assert log.stopped == "converged"
    rms = dict(zip(signal.joints, signal.reproduction_rms(net, cycles=10)))
    legs = {j: e for j, e in rms.items() if j in model.LEG_JOINTS}
    arms = {j: e for j, e in rms.items() if j not in model.LEG_JOINTS}
    print(f"learned in {log.learning_s:.0f} s ({log.wall_s:.1f} s wall); RMS over 10 cycles: legs max "
          f"{max(legs.values()):.4f} rad ({max(legs, key=legs.get)}), arms max {max(arms.values()):.4f} rad")
    assert max(legs.values()) <= 0.03 and max(arms.values()) <= 0.05
    fundamental = net.omega[:, 0] / (2 * math.pi)
    assert np.all(np.abs(fundamental / signal.fundamental_hz - 1) <= 0.02), fundamental


def test_the_cpg_alone_walks_a_metre_in_20_s_from_standinit(learned, sim):
    signal, net, _ = learned
    stand = model.posture("StandInit")
    start = torso_pose(sim)
    player = CpgPlayer(net.copy(), [stand[j] for j in signal.joints], 1.0 / sim.control_hz)
    walked = run(sim, StepController(signal.joints, player.dt, player.step), int(20.0 * sim.control_hz))
    end, z, fallen = walked.torso[-1], walked.torso_z[-1], walked.fell
    walked = math.hypot(end[0] - start[0], end[1] - start[1])
    print(f"CPG walk: {walked:.3f} m in 20 s, heading {math.degrees(end[2] - start[2]):+.1f} deg, fallen {fallen}")
    assert not fallen and z > 0.29
    assert walked >= 1.0  # the thesis' best: 0.71 m


@pytest.mark.parametrize("push", [dict(radius=0.3), dict(radius=3.0), dict(dx=1.0), dict(dy=1.0),
                                  dict(dx=-3.0, dy=3.0)])
def test_the_learned_walk_returns_to_its_limit_cycle_after_a_perturbation(learned, push):
    """All 18 joints pushed for 0.5 s: within 2 s every joint is back within 0.02 rad of the learned
    gait (advanced by the phase the push left; the thesis' Fig. 3.1.6 on the whole network)."""
    _, net, _ = learned
    r = cpg.perturbation_response(net, **push)
    off = np.abs(r.perturbed - r.unperturbed)[(r.t >= r.start_s) & (r.t < r.end_s)].max()
    print(f"{push}: up to {off:.3f} rad off during the push, phase left up to {np.abs(r.phase_shift).max():.3f} rad, "
          f"back within 0.02 rad {r.recovered_s():.2f} s after release")
    assert off > 0.03
    assert r.recovered_s(0.02) <= 2.0


def _learn_and_reproduce(signal, **params):
    net, log = cpg.learn(signal.t, signal.q, cpg.CpgParameters(**params), fundamental_hz=signal.fundamental_hz,
                         joints=signal.joints, stop=cpg.StopRule(max_time_s=300.0))
    return float(log.rms_error[-1].max()), float(signal.reproduction_rms(net).max())


def test_the_thesis_rate_contrast_on_the_recorded_walk(learned):
    """Thesis ch. 5.1: high rates (ε = 10.5, η = 10.9) adapt fast but fail to reproduce once the
    teaching signal is removed; low rates (ε = 0.08, η = 0.02) reproduce better. Same learning budget
    (the stop rule, at most 300 s). With the thesis' own form of the network the failure is there;
    with ours (the mean learned as its own term, phase-locked reproduction) the high rates reproduce
    better than the low ones: the contrast is refuted, the failure was the form, not the rates."""
    signal = learned[0]
    high_learning, high = _learn_and_reproduce(signal, epsilon=10.5, eta=10.9)
    low_learning, low = _learn_and_reproduce(signal, epsilon=0.08, eta=0.02)
    thesis_learning, thesis_high = _learn_and_reproduce(signal, epsilon=10.5, eta=10.9, **cpg.THESIS_FORM)
    print(f"worst-joint RMS while learning (last loop) / reproducing 10 cycles: high {high_learning:.4f} / {high:.4f}, "
          f"low {low_learning:.4f} / {low:.4f}; thesis form, high {thesis_learning:.4f} / {thesis_high:.4f} rad")
    assert thesis_learning <= 0.1 and thesis_high >= 10 * thesis_learning  # adapts, then fails to reproduce
    assert high <= 0.03 and high < low  # ours: the high rates reproduce, and better than the low ones


def _shifted_copy(src: Path, dst: Path, shift_ns: int) -> None:
    """``src``'s joint_states and joint_trajectory, header stamps and receive times ``shift_ns`` later."""
    from nao_cpg import bag
    Time = bag.typestore().types["builtin_interfaces/msg/Time"]
    records = []
    for topic, msgtype in (("joint_states", "sensor_msgs/msg/JointState"),
                           ("joint_trajectory", "trajectory_msgs/msg/JointTrajectory")):
        t_recv, msgs = bag.read_messages(src, topic, msgtype)
        for t, m in zip(t_recv, msgs):
            stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec + shift_ns
            m.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
            records.append((topic, msgtype, int(round(t * 1e9)) + shift_ns, bag.encode(m, msgtype)))
    bag.write_bag(dst, sorted(records, key=lambda r: r[2]))


@pytest.mark.parametrize("source", ["joint_trajectory", "joint_states"])
def test_the_same_walk_recorded_at_another_sim_time_teaches_the_same_signal_bit_for_bit(tmp_path, source):
    # the demo's record stage starts its walk at whatever sim time the graph reached: its GA must not
    # take another path for that
    later = tmp_path / "later"
    _shifted_copy(SHIPPED, later, shift_ns=7_315_000_123)
    a, b = teaching_signal(SHIPPED, source=source), teaching_signal(later, source=source)
    assert b.t0 - a.t0 == pytest.approx(7.315000123, abs=1e-9)
    assert a.period_s == b.period_s and a.cycles == b.cycles
    assert np.array_equal(a.t, b.t) and np.array_equal(a.q, b.q)
