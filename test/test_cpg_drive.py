"""The CPG walker's inputs (nao_cpg.cpg.drive) and its body rhythm, on the network learned from the
shipped reference walk: neutral inputs are the learned gait bit for bit, a change of input moves the
joints without a jump, the body rhythm brings every joint back into the learned coordination after
a push, and in the sim each input does what its name says."""
import math
from pathlib import Path

import numpy as np
import pytest

from nao_cpg import cpg
from nao_cpg.cpg.drive import RANGES, Drive, DriveFilter, hip_yaw_pitch, joint_inputs
from nao_cpg.cpg.feedback import HeadingHold
from nao_cpg.cpg.player import CpgPlayer
from nao_cpg.cpg.teach import teaching_signal
from nao_cpg.cpg.walker import Feedback
from nao_cpg.geometry import displacement
from nao_cpg.stages.calibrate import drive_walk
from nao_cpg.stages.learn import PUSH

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "reference_walk"
DT = 0.01


@pytest.fixture(scope="module")
def net():
    signal = teaching_signal(SHIPPED)
    learned, _ = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints)
    return learned


def test_neutral_inputs_and_no_body_rhythm_reproduce_the_learned_gait_bit_for_bit(net):
    plain, driven = net.copy(), net.copy()
    filt = DriveFilter(1.0 / net.fundamental_hz)
    for _ in range(300):
        plain.reproduce_step(DT)
        filt.step(driven, DT)
        driven.reproduce_step(DT)
        assert np.array_equal(plain.output(), driven.output())


def _outputs(net, ticks: int, filt: DriveFilter, change_at: int | None = None, target: Drive | None = None):
    run_net, q = net.copy(), []
    for k in range(ticks):
        if k == change_at:
            filt.target = target
        filt.step(run_net, DT)
        run_net.reproduce_step(DT)
        q.append(run_net.output())
    return np.array(q)


def test_a_change_of_input_ramps_over_a_cycle_without_a_jump_in_angle_or_velocity(net):
    period = 1.0 / net.fundamental_hz
    target = Drive(cadence=1.2, sagittal=1.3, lean_rad=-0.05, width_rad=0.03, turn=0.2)
    ticks = int(4 * period / DT)
    filt = DriveFilter(period)
    q = _outputs(net, ticks, filt, change_at=int(period / DT), target=target)
    before = _outputs(net, ticks, DriveFilter(period))
    after = _outputs(net, ticks, DriveFilter(period, start=target))
    # per tick, the angles and their velocities change no more than in the steady gaits either side
    for order in (1, 2):
        most = np.maximum(*(np.abs(np.diff(g, order, axis=0)).max(axis=0) for g in (before, after)))
        assert (np.abs(np.diff(q, order, axis=0)).max(axis=0) <= 1.1 * most + 1e-9).all(), order
    d = filt.current  # settled within one cycle of the change
    assert d.cadence == pytest.approx(1.2, abs=0.01) and d.turn == pytest.approx(0.2, abs=0.005)


def test_a_change_of_turn_moves_the_hips_without_a_jump_in_angle_or_velocity(net):
    from nao_cpg.cpg.walker import Walker
    period = 1.0 / net.fundamental_hz
    ticks, change = int(4 * period / DT), int(period / DT)

    def hips(start: Drive, then: Drive | None = None) -> np.ndarray:
        walker = Walker(net, net.offset, DT, move_s=0.0, ramp_cycles=0.0, start=start)
        out = []
        for k in range(ticks):
            if k == change and then is not None:
                walker.target = then
            out.append(walker.step()[-1])
        return np.array(out)
    q = hips(Drive(), Drive(turn=0.3))
    steady = hips(Drive(turn=0.3))
    for order in (1, 2):
        assert np.abs(np.diff(q, order)).max() <= 1.1 * np.abs(np.diff(steady, order)).max(), order
    assert np.allclose(q[-change:], steady[-change:], atol=0.01)  # settled within a cycle or so


def test_inputs_are_checked_by_name():
    for name, (low, high) in RANGES.items():
        with pytest.raises(ValueError, match=name):
            Drive(**{name: high + 1.0})
        with pytest.raises(ValueError, match=name):
            Drive(**{name: math.nan})
    with pytest.raises(ValueError, match="settle_cycles"):
        DriveFilter(0.84, settle_cycles=0.5)


def test_each_input_acts_on_its_joints():
    joints = ("LHipRoll", "LHipPitch", "LKneePitch", "LAnkleRoll", "RHipRoll", "RHipPitch", "LShoulderPitch")
    amplitude, offset = joint_inputs(Drive(sagittal=1.5, turn=0.2, arms=0.5, lean_rad=-0.1, width_rad=0.05), joints)
    a, o = dict(zip(joints, amplitude)), dict(zip(joints, offset))
    assert a["LHipPitch"] == a["RHipPitch"] == a["LKneePitch"] == 1.5  # turning is the hips' yaw, not the stride
    assert a["LShoulderPitch"] == 0.5 and a["LHipRoll"] == 1.0
    assert o["LHipPitch"] == o["RHipPitch"] == -0.1
    assert o["LHipRoll"] == 0.05 and o["RHipRoll"] == -0.05 and o["LAnkleRoll"] == -0.05


def test_turning_opens_the_hips_in_the_swing_of_the_leg_on_the_inside_of_the_turn():
    phases = np.linspace(-math.pi, math.pi, 73)
    assert all(hip_yaw_pitch(0.0, p) == 0.0 for p in phases)
    left = np.array([hip_yaw_pitch(0.3, p) for p in phases])
    # open (negative) at most at the end of the left swing, closed at the end of the right one
    assert left.min() == pytest.approx(-0.3, abs=0.02) and left.max() == pytest.approx(0.0, abs=0.01)
    assert phases[left.argmin()] == pytest.approx(math.pi / 2, abs=0.1)
    right = np.array([hip_yaw_pitch(-0.3, p + math.pi) for p in phases])
    assert np.allclose(left, right)  # turning right: the same, half a cycle later
    # through turn 0 the hips' angle has no kink (|turn| would make a second difference of 5e-4 here)
    hips = np.array([hip_yaw_pitch(t, 0.3) for t in np.linspace(-0.05, 0.05, 201)])
    assert np.abs(np.diff(hips, 2)).max() < 5e-5


@pytest.mark.parametrize("body_tau, most_s", [(0.0, None), (4.0, 0.02)])
def test_after_a_push_the_body_rhythm_restores_the_coordination_between_the_joints(net, body_tau, most_s):
    pushed = net.copy()
    pushed.body_tau = body_tau
    response = cpg.perturbation_response(pushed, **PUSH)
    spread_s = np.ptp(response.phase_shift) / net.omega[:, 0].mean()
    print(f"body_tau {body_tau}: the joints' phase shifts spread over {spread_s:.4f} s after the push")
    if most_s is None:
        assert spread_s > 0.1, "without the body rhythm each joint keeps its own shift"
    else:
        assert spread_s <= most_s and response.recovered_s() < 2.0
        after = pushed.copy()
        for _ in range(2000):
            after.reproduce_step(DT)
        assert np.abs(after.phase_lags()).max() < 0.01


def _cycle_by_body_phase(walker, ticks: int, grid) -> list:
    """The walker's output as a function of the body phase Θ (mod 2π, on ``grid``) over the cycle that
    follows each tick in ``ticks``."""
    q, theta, cycles = [], [], []
    for k in range(max(ticks) + 200):
        q.append(walker.step())
        theta.append(np.nan if walker.cpg.body_phase is None else walker.cpg.body_phase)
    q, theta = np.array(q), np.array(theta)
    for k in ticks:
        phase = np.mod(theta[k:k + 100], 2 * math.pi)  # a little more than a cycle: each phase once
        order = np.argsort(phase)
        cycles.append(np.array([np.interp(grid, phase[order], q[k:k + 100, j][order]) for j in range(q.shape[1])]))
    return cycles


@pytest.mark.parametrize("body_tau, drift", [(0.0, (0.02, 1.0)), (4.0, (0.0, 1e-3))])
def test_the_body_rhythm_walks_one_gait_cycle_after_cycle_with_no_drift_of_its_shape(net, body_tau, drift):
    from nao_cpg.cpg.walker import Walker
    # learned, each harmonic is a little off its whole multiple of the fundamental: alone, the
    # joints' waveforms slide out of shape; on the body rhythm they are whole multiples of it
    walker = Walker(net, net.offset, DT, Feedback(body_tau=body_tau))
    grid = np.linspace(0.3, 5.9, 60)
    early, late = _cycle_by_body_phase(walker, [1000, 6000], grid)
    change = np.abs(late - early).max()
    print(f"body_tau {body_tau}: the gait cycle 50 s on differs from the one at 10 s by {change:.4f} rad at most")
    assert drift[0] <= change < drift[1]


def _walk(net, drive: Drive, seconds: float = 12.0):
    return drive_walk(net, drive, seconds, Feedback(body_tau=4.0))


def _forward(walked) -> float:
    return displacement(tuple(walked.path[0]), tuple(walked.path[-1])).forward_m


def _heading(walked) -> float:
    return displacement(tuple(walked.path[0]), tuple(walked.path[-1])).heading_change_rad


def test_in_the_sim_a_longer_swing_walks_faster_and_turn_turns_each_way(net):
    plain, longer = _walk(net, Drive()), _walk(net, Drive(sagittal=1.2))
    left, right = _walk(net, Drive(turn=0.2)), _walk(net, Drive(turn=-0.2))
    print(f"vx {plain.vx:.3f} -> {longer.vx:.3f} m/s; wz {plain.wz:+.3f}, {left.wz:+.3f}, {right.wz:+.3f} rad/s")
    assert not any(w.fell for w in (plain, longer, left, right))
    assert _forward(longer) > 1.1 * _forward(plain)
    assert left.wz > 0.2 > 0.02 > abs(plain.wz) and right.wz < -0.2  # docs/cpg.md: ~1.5 rad/s per rad


def test_the_walker_without_feedback_is_the_open_loop_player_bit_for_bit(net):
    from nao_cpg.cpg.walker import Senses, Walker
    start = net.offset + 0.05
    player, walker = CpgPlayer(net.copy(), start, DT), Walker(net, start, DT, hip_yaw_pitch=0.01)
    assert walker.names == (*net.joints, "LHipYawPitch")
    senses = Senses(0.3, np.array([0.2, -0.1, 0.05]), np.full(8, 10.0))
    for _ in range(400):
        q = walker.step(senses)
        assert np.array_equal(player.step(), q[:-1]) and q[-1] == 0.01  # the hips hold their posture


def test_feedback_is_checked_by_name():
    from nao_cpg.cpg.walker import Feedback
    for name in ("body_tau", "heading_kp", "phase_reset", "balance_pitch"):
        with pytest.raises(ValueError, match=name):
            Feedback(**{name: -1.0})
    with pytest.raises(ValueError, match="needs body_tau"):
        Feedback(phase_reset=0.3)


def test_a_late_touchdown_moves_the_body_rhythm_back_towards_the_learned_contact_phase(net):
    from nao_cpg.cpg.feedback import PhaseReset
    walker = net.copy()
    walker.body_tau = 4.0
    walker.reproduce_step(DT)
    reset = PhaseReset(0.5, learn_contacts=2)
    lifted, left_down = np.zeros(8), np.r_[np.full(4, 10.0), np.zeros(4)]
    for _ in range(2):  # two steady left touchdowns at the phase the rhythm has now
        reset.update(walker, np.r_[np.zeros(4), np.full(4, 10.0)])
        reset.update(walker, lifted)
        reset.update(walker, left_down)
    assert reset.reference[0] == pytest.approx(math.remainder(walker.body_phase, 2 * math.pi), abs=1e-9)
    reset.update(walker, lifted)
    before = walker.body_phase
    walker.shift_body(0.4)  # the rhythm ran 0.4 rad ahead of the foot: the foot lands "late"
    reset.update(walker, left_down)
    assert reset.resets == 1 and walker.body_phase == pytest.approx(before + 0.2, abs=1e-9)


def test_the_nominal_gyro_learns_the_gait_sway_and_sees_only_what_a_push_adds():
    from nao_cpg.cpg.feedback import NominalGyro
    ticks = 84
    nominal = NominalGyro(ticks)
    sway = lambda k: [0.3 * math.sin(2 * math.pi * k / ticks), 0.5 * math.cos(2 * math.pi * k / ticks), 0.0]  # noqa: E731
    seen = []
    for k in range(10 * ticks):
        push = 0.8 if k == 9 * ticks + 20 else 0.0
        gyro = sway(k)
        gyro[1] += push
        seen.append(nominal.deviation(2 * math.pi * k / ticks, gyro))
    assert seen[0] is None  # not before every phase has been seen
    steady = [d for d in seen[5 * ticks:9 * ticks] if d is not None]
    assert len(steady) == 4 * ticks and max(abs(v) for d in steady for v in d) < 0.1  # the sway is not a push
    assert seen[9 * ticks + 20][1] > 0.7  # the push is


def test_the_heading_hold_steers_back_and_a_new_command_counts_from_where_the_body_is():
    sway = [0.1 * math.sin(2 * math.pi * k / 84) for k in range(84)]  # ±6° per step, over a cycle of 84 ticks
    hold = HeadingHold(kp=1.0, ki=0.0, limit=0.1, window=84)
    # straight, the body 0.05 rad left of where it began: the hold turns right, whatever the sway
    corrections = [hold.update((0.05 if k else 0.0) + sway[k % 84], 0.0, DT) for k in range(3 * 84)]
    assert corrections[-1] == pytest.approx(-0.05, abs=1e-9)
    # asked to turn left at 0.3 rad/s while the body does not follow: the lead grows to the limit
    yaw = 0.05
    for k in range(2 * 84):
        correction = hold.update(yaw + sway[k % 84], 0.3, DT)
    assert correction == pytest.approx(0.1)
    # then straight: what lagged behind the turn is not made up; the body's heading now is held
    assert hold.update(yaw + sway[0], 0.0, DT) == pytest.approx(0.0, abs=0.01)
    corrections = [hold.update(yaw + sway[k % 84], 0.0, DT) for k in range(1, 2 * 84)]
    assert max(abs(c) for c in corrections) < 0.01
    # the same across ±pi
    hold = HeadingHold(kp=1.0, ki=0.0, limit=0.1, window=84)
    for k in range(2 * 84):
        hold.update(math.pi - 0.02 + 0.3 * k * DT + sway[k % 84], 0.3, DT)
    yaw = math.pi - 0.02 + 0.3 * 2 * 84 * DT
    corrections = [hold.update(yaw + sway[k % 84], 0.0, DT) for k in range(2 * 84)]
    assert max(abs(c) for c in corrections) < 0.01


def test_the_heading_hold_takes_old_senses_against_the_reference_of_their_time():
    """A controller 0.3 s ahead of the sim (cpg_node's look-ahead) senses a body 30 ticks in the past:
    one that turns exactly as asked needs no correction, however fast it turns."""
    lag, hold = 30, HeadingHold(kp=1.0, ki=0.0, limit=0.1, window=84)
    corrections = [hold.update(0.3 * max(k - lag, 0) * DT, 0.3, DT, age=lag) for k in range(4 * 84)]
    assert max(abs(c) for c in corrections) < 0.004  # one tick's turn: it holds the yaw against the tick's end
    unaware = HeadingHold(kp=1.0, ki=0.0, limit=0.1, window=84)
    corrections = [unaware.update(0.3 * max(k - lag, 0) * DT, 0.3, DT) for k in range(4 * 84)]
    assert corrections[-1] > 0.08  # it would take the lag for an error and turn faster


# ------------------------------------------------------------------ the cmd_vel map (nao_cpg.cpg.calibration)
def _line_calibration():
    from nao_cpg.cpg.calibration import fit
    from nao_cpg.stages.calibrate import line
    keys = line(sagittal=(0.5,), towards_fast=(0.0, 1.0, 1.2))  # 4 keys: slow, learned, fast, beyond
    return keys, fit(keys, [0.04, 0.09, 0.14, float("nan")], [0.3, 0.35, 0.2, 0.2], [-0.3, -0.3, -0.25, -0.2],
                     [0.25, 0.25, 0.125, 0.25], 30.0)


def test_the_map_walks_a_line_of_inputs_and_ends_it_at_the_first_fall():
    from nao_cpg.cpg.calibration import STOP, Calibration
    from nao_cpg.stages.calibrate import FAST
    keys, cal = _line_calibration()
    assert cal.keys == keys[:3] and cal.vx_range == (0.04, 0.14)  # the key that fell ends the line
    assert cal.drive(0.09, 0.0) == Drive()  # the learned gait at its own speed
    halfway = cal.drive(0.115, 0.0)  # every input halfway between the learned gait and the fast one
    for name, value in FAST.items():
        assert getattr(halfway, name) == pytest.approx(0.5 * (getattr(Drive(), name) + value)), name
    assert cal.drive(0.3, 0.0) == cal.drive(0.14, 0.0) == Drive(**FAST)  # clipped to what was measured
    assert cal.drive(0.04, 0.0) == Drive(sagittal=0.5) and cal.drive(0.0, 0.0) == STOP
    # the turn input per rad/s at each key, clipped to what was walked there
    assert cal.drive(0.09, 0.2).turn == pytest.approx(0.2 / (0.35 / 0.25))
    assert cal.drive(0.09, -0.2).turn == pytest.approx(-0.2 / (0.3 / 0.25))
    assert cal.drive(0.14, 1.0).turn == pytest.approx(0.125) and cal.wz_max(0.14) == pytest.approx(0.2)
    assert Calibration.from_dict(cal.as_dict()) == cal


def test_a_calibration_of_the_earlier_form_still_reads():
    from nao_cpg.cpg.calibration import Calibration
    old = {"sagittal": [0.4, 0.8], "vx": [0.05, 0.08], "turn_gain": [1.2, 1.3], "turn_gain_right": [1.1, 1.2],
           "turn": 0.25, "seconds": 16.0, "cadence": 1.0}
    cal = Calibration.from_dict(old)
    assert cal.keys == (Drive(sagittal=0.4), Drive(sagittal=0.8)) and cal.turn == (0.25, 0.25)
    assert cal.drive(0.065, 0.0).sagittal == pytest.approx(0.6) and cal.drive(0.065, 0.0).cadence == 1.0
    with pytest.raises(ValueError, match="calibration vx must increase"):
        Calibration.from_dict(dict(old, vx=[0.08, 0.05]))
    new = Calibration.from_dict(old).as_dict()
    with pytest.raises(ValueError, match="keys must be a list of mappings of cadence"):
        Calibration.from_dict(dict(new, keys=[{"speed": 1.0}, {"speed": 2.0}]))


def test_asked_for_0_15_m_s_through_the_calibration_it_walks_it_for_a_minute(net, tmp_path):
    """cmd_vel's vx = 0.15 m/s (the teacher walks 0.094): the calibration's line to the fast gait, its
    balance reflex softened on the way, walked by the steered walker as cpg_node walks it, holds the
    speed within 15 % for a minute, without a fall."""
    from nao_cpg.cpg.walker import STEERED
    from nao_cpg.stages.calibrate import line, run_calibration

    cpg.save(net, tmp_path / "cpg.yaml")
    cal = run_calibration(tmp_path, keys=line(sagittal=(), towards_fast=(0.5, 1.0)), turn=0.075, seconds=30.0,
                          workers=2, log=lambda line: None)
    asked = cal.drive(0.15, 0.0)
    assert asked.cadence > 1.3 and asked.balance < 0.5  # the fast end of the line, its reflex softer
    walked = drive_walk(net, Drive(), 60.0, STEERED, schedule=[(2.0, asked)])
    steady = walked.path[1000:]  # from 10 s on
    speed = math.hypot(*(steady[-1, :2] - steady[0, :2])) / (len(steady) / 100)
    print(f"asked 0.15 m/s: {speed:.3f} m/s from 10 s to 60 s (calibrated {cal.vx_range})")
    assert not walked.fell and abs(speed - 0.15) <= 0.15 * 0.15
