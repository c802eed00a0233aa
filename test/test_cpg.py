"""The CPG library (nao_cpg.cpg): learning and reproducing periodic signals with adaptive Hopf
oscillators (thesis eqs. 3.21-3.28), the coupling variants, vectorisation over joints, save/load,
recovery after a perturbation, parameter validation, divergence, timing. Pure: no rclpy, no
processes. Run with -s to see the measured numbers."""
from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from nao_cpg import cpg
from nao_cpg.model import WALK_JOINTS

F_HZ = 1.6
OMEGA = 2 * math.pi * F_HZ
PERIOD = 1 / F_HZ
DT = 0.01
REFERENCE_WALK = Path(__file__).resolve().parents[1] / "data" / "reference_walk"


def test_signal(t):
    """The synthetic test signal of the CPG measurements in docs/cpg.md (rad)."""
    return 0.2 + 0.3 * np.sin(OMEGA * t) + 0.1 * np.sin(2 * OMEGA * t + 0.5) + 0.05 * np.sin(3 * OMEGA * t + 1)


test_signal.__test__ = False  # not a test


def teaching(periods: int = 4):
    t = np.arange(int(round(periods * PERIOD / DT))) * DT
    return t, test_signal(t)


def rms(a, b, axis=0):
    return np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2, axis=axis))


@pytest.fixture(scope="module")
def learned():
    """The test signal learned with the defaults to the stop rule."""
    t, q = teaching()
    net, log = cpg.learn(t, q)
    return net, log


# ------------------------------------------------------------------------------ (1) one joint
def test_one_joint_learns_and_reproduces_in_phase(learned):
    net, log = learned
    assert log.stopped == "converged", f"no convergence in {log.learning_s} s"
    assert net.joints == ("joint0",) and net.n_oscillators == 9
    rep = net.copy()
    theta0 = rep.theta0.copy()
    tt, Q = cpg.reproduce(rep, 10 * PERIOD, DT)  # F = 0, from the learned state
    # θ₀ is unwrapped: it advanced by ω₀ x the time, not by something in (−π, π]
    assert abs((rep.theta0[0] - theta0[0]) - net.omega[0, 0] * 10 * PERIOD) < 0.05
    direct = rms(Q[:, 0], test_signal(tt))  # learning ended at the phase of teach[0] (t = 0)
    shifts = np.arange(-30, 31) * DT / 2
    errs = [rms(Q[:, 0], test_signal(tt + s)) for s in shifts]
    best = float(shifts[int(np.argmin(errs))])
    f_learned = net.omega[0, 0] / (2 * math.pi)
    print(f"\n[1] learned in {log.learning_s:.1f} s ({log.wall_s:.2f} s wall); reproduction over 10 periods: "
          f"RMS {direct:.5f} rad as it continues, best time shift {best * 1e3:+.0f} ms ({min(errs):.5f}); "
          f"fundamental {f_learned:.5f} Hz (FFT start {log.fundamental_hz:.5f} Hz)")
    assert direct <= 0.01
    assert abs(best) <= DT  # no re-alignment needed
    assert abs(f_learned / F_HZ - 1) <= 0.02
    assert abs(log.fundamental_hz / F_HZ - 1) <= 0.02
    # the log: one row per loop, error going down, snapshots of Pteach vs Q
    K = len(log.loop_end_s)
    assert log.rms_error.shape == (K, 1) and log.omega.shape == (K, 1, 9) and log.alpha.shape == (K, 1, 9)
    assert log.rms_error[-1, 0] < 0.05 * log.rms_error[0, 0]
    assert [s.loop for s in log.snapshots][:3] == [1, 2, 4] and log.snapshots[-1].loop == K
    assert log.snapshots[0].output.shape == log.snapshots[0].teach.shape == (250, 1)
    np.testing.assert_allclose(log.loop_end_s, (np.arange(K) + 1) * 2.5)
    # per period (63 samples: 3 windows of 63 and one of 61 per loop of 250)
    assert log.period_rms_error.shape == (4 * K, 1) and log.period_omega.shape == (4 * K, 1, 9)
    np.testing.assert_allclose(log.period_end_s[:4], [0.63, 1.26, 1.89, 2.5])


# ------------------------------------------------------------------------------ (2) couplings
def test_phase_coupling_reproduces_better_than_printed():
    t, q = teaching()
    stop = cpg.StopRule(error_tol=0.0, max_time_s=60.0)  # same learning time for both
    out = {}
    for coupling in cpg.COUPLINGS:
        net, log = cpg.learn(t, q, cpg.CpgParameters(coupling=coupling), stop=stop)
        tt, Q = cpg.reproduce(net, 10 * PERIOD, DT)
        out[coupling] = rms(Q[:, 0], test_signal(tt))
    print(f"\n[2] reproduction RMS after 60 s of learning: phase coupling {out['phase']:.4f} rad, "
          f"printed (eq. 3.21 as printed) {out['printed']:.4f} rad")
    assert out["phase"] <= 0.01
    assert out["phase"] * 5 < out["printed"]


def test_thesis_settings_stay_reachable():
    """Uniform initial ω over the FFT's band, printed coupling, Rᵢθ₀, all oscillators at x = √μ, y = 0,
    no offset term (Q = Σ αᵢxᵢ), ε = 0.08, η = 0.02: it runs (and learns slowly)."""
    t, q = teaching()
    p = cpg.CpgParameters(epsilon=0.08, eta=0.02, **cpg.THESIS_FORM)
    omega0, f0 = cpg.initial_omega(t, q, p)
    # the band of the 3 components
    np.testing.assert_allclose(omega0[0, [0, -1]] / (2 * math.pi), [F_HZ, 3 * F_HZ], rtol=0.01)
    start = cpg.initial_network(t, q, p)
    assert (start.x == 1.0).all() and (start.y == 0.0).all() and (start.alpha == 0).all()
    net, log = cpg.learn(t, q, p, stop=cpg.StopRule(max_time_s=10.0))
    assert (net.offset == 0).all()
    assert log.rms_error[-1, 0] < log.rms_error[0, 0]


# ------------------------------------------------------------------------------ (3) vectorisation
def test_joints_learn_together_as_each_alone():
    t, _ = teaching()
    q = np.column_stack([test_signal(t), -0.4 + 0.2 * np.cos(OMEGA * t) + 0.08 * np.sin(3 * OMEGA * t),
                         0.05 * np.sin(2 * OMEGA * t + 1.0) + 0.15 * np.sin(OMEGA * t - 2.0)])
    stop = cpg.StopRule(error_tol=0.0, max_time_s=20.0)
    together, log = cpg.learn(t, q, fundamental_hz=F_HZ, stop=stop, joints=["a", "b", "c"])
    _, Qt = cpg.reproduce(together, 5.0, DT)
    for j in range(3):
        alone, log1 = cpg.learn(t, q[:, j], fundamental_hz=F_HZ, stop=stop)
        _, Qa = cpg.reproduce(alone, 5.0, DT)
        np.testing.assert_allclose(Qt[:, j], Qa[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(log.rms_error[:, j], log1.rms_error[:, 0], rtol=1e-9, atol=1e-12)
    print(f"\n[3] 3 joints together = each alone (|dQ| <= 1e-9); final RMS per joint {np.round(log.rms_error[-1], 5)}")


def test_learn_step_is_what_learn_does():
    """learn() is learn_step over the looped samples: same state bit for bit."""
    t, q = teaching()
    q = np.column_stack([q, 0.5 * q[::-1]])
    T = len(t)
    net, log = cpg.learn(t, q, stop=cpg.StopRule(error_tol=0.0, max_time_s=2 * T * DT))
    step = cpg.initial_network(t, q)
    dt = log.sample_dt  # the median sampling interval of t (0.01 up to rounding)
    for n in range(1, 2 * T + 1):
        step.learn_step(q[n % T], dt, previous=q[(n - 1) % T])
    for name in ("x", "y", "omega", "alpha", "phi", "psi", "offset", "theta0"):
        np.testing.assert_array_equal(getattr(step, name), getattr(net, name), err_msg=name)
    # without `previous`, the last sample is remembered
    a, b = net.copy(), net.copy()
    a.learn_step(q[1], dt)
    b.learn_step(q[1], dt, previous=q[0])
    np.testing.assert_array_equal(a.x, b.x)


# ------------------------------------------------------------------------------ (4) save / load
def test_save_load_reproduces_bit_identical(learned, tmp_path):
    net, _ = learned
    net = net.copy()
    net.source = "data/reference_walk"
    path = cpg.save(net, tmp_path / "sub" / "cpg.yaml")
    text = path.read_text()
    assert text.startswith("# nao_cpg learned CPG network")
    doc = yaml.safe_load(text)
    assert doc["format"] == cpg.FORMAT and doc["version"] == cpg.VERSION
    assert doc["parameters"]["n_oscillators"] == 9 and doc["parameters"]["epsilon"] == 0.9
    assert set(doc["joints"]["joint0"]) == {"offset", "theta0", "x", "y", "omega", "alpha", "phi", "psi"}
    assert doc["source"] == "data/reference_walk" and doc["fundamental_hz"] == net.fundamental_hz
    back = cpg.load(path)
    assert back.params == net.params and back.joints == net.joints and back.time_s == net.time_s
    _, Qa = cpg.reproduce(net, 3.0, DT)
    _, Qb = cpg.reproduce(back, 3.0, DT)
    np.testing.assert_array_equal(Qa, Qb)
    # the product reference is recomputed from theta0: also identical
    prod = cpg.HopfCpg(cpg.CpgParameters(phase_reference="product"), net.omega, alpha=net.alpha, phi=net.phi,
                       x=net.x, y=net.y, offset=net.offset, theta0=net.theta0)
    cpg.reproduce(prod, 0.5, DT)
    back = cpg.load(cpg.save(prod, tmp_path / "prod.yaml"))
    np.testing.assert_array_equal(cpg.reproduce(prod, 1.0, DT)[1], cpg.reproduce(back, 1.0, DT)[1])


def _corrupt(doc: dict, how: str) -> dict:
    d = yaml.safe_load(yaml.safe_dump(doc))
    j = d["joints"]["joint0"]
    if how == "format":
        d["format"] = "something.else"
    elif how == "version":
        d["version"] = 99
    elif how == "length":
        j["omega"] = j["omega"][:-1]
    elif how == "nan":
        j["alpha"][2] = float("nan")
    elif how == "text":
        j["x"][0] = "one"
    elif how == "param":
        d["parameters"]["epsilon"] = -1.0
    elif how == "unknown_param":
        d["parameters"]["zeta"] = 1.0
    elif how == "no_joints":
        d["joints"] = {}
    elif how == "missing":
        del j["theta0"]
    return d


@pytest.mark.parametrize("how,needle", [
    ("format", "not a CPG state file"), ("version", "unsupported version 99"), ("length", "omega must be a list"),
    ("nan", "NaN"), ("text", "must be a number"), ("param", "epsilon must be > 0"), ("unknown_param", "zeta"),
    ("no_joints", "'joints' must be a non-empty mapping"), ("missing", "missing 'theta0'"),
])
def test_malformed_file_is_a_clear_error(learned, tmp_path, how, needle):
    net, _ = learned
    path = tmp_path / f"{how}.yaml"
    path.write_text(yaml.safe_dump(_corrupt(cpg.to_dict(net), how)))
    with pytest.raises(cpg.CpgFileError, match=needle) as exc:
        cpg.load(path)
    assert str(path) in str(exc.value) and isinstance(exc.value, ValueError)


def test_unreadable_files_are_clear_errors(tmp_path):
    with pytest.raises(cpg.CpgFileError, match="no such file"):
        cpg.load(tmp_path / "absent.yaml")
    (tmp_path / "bad.yaml").write_text("joints: [unclosed\n")
    with pytest.raises(cpg.CpgFileError, match="not valid YAML"):
        cpg.load(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(cpg.CpgFileError, match="not a CPG state file"):
        cpg.load(tmp_path / "list.yaml")
    (tmp_path / "walk.yaml").write_text(yaml.safe_dump({"walk_node": {"ros__parameters": {"step": 0.04}}}))
    with pytest.raises(cpg.CpgFileError, match="format is None"):
        cpg.load(tmp_path / "walk.yaml")


# ------------------------------------------------------------------------------ (5) perturbation
@pytest.mark.parametrize("push", [dict(radius=0.3), dict(radius=3.0), dict(dx=1.0), dict(dy=-1.0),
                                  dict(dx=-3.0, dy=3.0)])
def test_returns_to_the_learned_limit_cycle_after_a_perturbation(learned, push):
    """Thesis Fig. 3.1.6/3.1.7: pushed for 0.5 s (t = 2 .. 2.5 s), then released: within 2 s the output
    is back within 0.02 rad of the learned limit cycle (the unperturbed network advanced by the phase
    the push left; a radial push leaves none, so there it is the unperturbed output itself)."""
    net, _ = learned
    r = cpg.perturbation_response(net, **push)
    t = r.t
    during = np.abs(r.perturbed - r.unperturbed)[(t >= 2.0) & (t < 2.5)].max()
    print(f"\n[5] {push}: |Q - Q_unperturbed| up to {during:.3f} rad during the push; phase left "
          f"{r.phase_shift[0]:+.3f} rad; back within 0.02 rad of the limit cycle {r.recovered_s():.2f} s after release")
    assert during > 0.03  # it was a perturbation
    assert r.recovered_s(0.02) <= 2.0
    if "radius" in push:
        assert abs(r.phase_shift[0]) < 1e-6
        assert np.abs(r.perturbed - r.unperturbed)[t >= 4.5].max() <= 0.02


def test_the_thesis_reproduction_keeps_a_phase_perturbation(learned):
    """Eqs. 3.26-3.28 as printed (``reproduction="thesis"``): the coupling τCᵢ acts on ẋ and averages out
    over a cycle, and φ (eq. 3.28) follows whatever phases the push left: the harmonics stay shifted
    against each other and the output's shape stays changed; the default ("locked") restores it."""
    net, _ = learned
    thesis = net.copy()
    thesis.params = dataclasses.replace(net.params, reproduction="thesis")
    locked = cpg.perturbation_response(net, dx=1.0)
    kept = cpg.perturbation_response(thesis, dx=1.0)
    print(f"\n[5] x pushed (1/s for 0.5 s): 2.5 s after release off the limit cycle by {locked.error()[-1]:.4f} rad "
          f"(locked), {kept.error()[-1]:.4f} rad (thesis)")
    assert locked.error()[-1] <= 0.002
    assert kept.error()[-1] > 0.01
    # a radial push: both come back
    assert cpg.perturbation_response(thesis, radius=3.0).recovered_s() <= 2.0


def test_advanced_is_the_network_later(learned):
    """On the limit cycle, turning every oscillator by Rᵢ·ω₀s is running the network s seconds."""
    net, _ = learned
    later = net.copy()
    for _ in range(25):
        later.reproduce_step(DT)
    ahead = net.advanced(net.omega[:, 0] * 0.25)
    np.testing.assert_allclose(ahead.output(), later.output(), atol=2e-3)
    np.testing.assert_allclose(ahead.theta0, later.theta0, atol=2e-3)
    assert net.advanced(0.0).output() == pytest.approx(net.output())

# ------------------------------------------------------------------------------ (6) validation
@pytest.mark.parametrize("kw,needle", [
    (dict(n_oscillators=0), "n_oscillators"), (dict(n_oscillators=2.5), "n_oscillators"),
    (dict(n_oscillators=True), "n_oscillators"), (dict(epsilon=0.0), "epsilon must be > 0"),
    (dict(eta=-1), "eta must be > 0"), (dict(gamma=float("nan")), "gamma must be a finite number"),
    (dict(mu=0), "mu must be > 0"), (dict(tau=-0.1), "tau must be >= 0"), (dict(epsilon="big"), "epsilon"),
    (dict(coupling="kuramoto"), "coupling must be one of"), (dict(init="random"), "init must be one of"),
    (dict(phase_reference="x"), "phase_reference must be one of"), (dict(init_phase="yes"), "init_phase"),
    (dict(offset_rate=-0.5), "offset_rate must be >= 0"), (dict(integration_hz=5), "integration_hz must be >= 10"),
    (dict(integration_hz=float("inf")), "integration_hz must be a finite number"),
])
def test_parameter_validation(kw, needle):
    with pytest.raises(ValueError, match=needle):
        cpg.CpgParameters(**kw)


def test_integration_rate_too_low_for_the_frequencies_names_integration_hz():
    t, q = teaching()
    with pytest.raises(ValueError, match=r"integration_hz=100 is too low .*\(use integration_hz >= 302\)"):
        cpg.learn(t, q, cpg.CpgParameters(integration_hz=100))  # 9 x 1.6 Hz = 90 rad/s: ω·dt = 0.9
    cpg.HopfCpg(cpg.CpgParameters(integration_hz=302), [np.arange(1, 10) * OMEGA])  # just fits


def test_input_validation():
    p = cpg.CpgParameters()
    with pytest.raises(ValueError, match="omega must be"):
        cpg.HopfCpg(p, np.ones((2, 8)))
    with pytest.raises(ValueError, match="alpha must have shape"):
        cpg.HopfCpg(p, np.ones((2, 9)), alpha=np.zeros(9))
    with pytest.raises(ValueError, match="x holds NaN"):
        cpg.HopfCpg(p, np.ones((1, 9)), x=np.full((1, 9), np.nan))
    with pytest.raises(ValueError, match="joints must be 2 distinct"):
        cpg.HopfCpg(p, np.ones((2, 9)), joints=["a", "a"])
    with pytest.raises(TypeError, match="CpgParameters"):
        cpg.HopfCpg({"epsilon": 1}, np.ones((1, 9)))
    t, q = teaching()
    with pytest.raises(ValueError, match="uniformly sampled"):
        cpg.learn(np.sort(t + np.random.default_rng(0).uniform(0, 0.004, t.size)), q)
    with pytest.raises(ValueError, match="one time per row"):
        cpg.learn(t[:-1], q)
    with pytest.raises(ValueError, match="NaN"):
        cpg.learn(t, np.where(t > 1, np.nan, q))
    with pytest.raises(ValueError, match="StopRule.window_s"):
        cpg.StopRule(window_s=-1)
    net = cpg.HopfCpg(p, [np.arange(1, 10) * OMEGA])
    with pytest.raises(ValueError, match="dt must be"):
        net.reproduce_step(0.0)
    with pytest.raises(ValueError, match="teach must have 1 values"):
        net.learn_step([0.1, 0.2], DT)
    x = net.x
    with pytest.raises(ValueError, match="read-only"):
        x[0, 0] = 3.0  # a copy: writing to it would silently do nothing, so it refuses


# ------------------------------------------------------------------------------ (7) divergence
def test_divergence_raises_naming_the_joint():
    t, q = teaching()
    q = np.column_stack([np.zeros_like(q), q])  # joint "Calm" has nothing to learn
    with pytest.raises(cpg.CpgDiverged, match="joint 'Wild' diverged") as exc:
        cpg.learn(t, q, cpg.CpgParameters(epsilon=1e3, eta=1e3), joints=["Calm", "Wild"])
    assert exc.value.joint == "Wild" and exc.value.time_s <= 1.0
    print(f"\n[7] {exc.value}")
    net = cpg.HopfCpg(cpg.CpgParameters(), np.tile(np.arange(1, 10) * OMEGA, (3, 1)), joints=["a", "b", "c"])
    net.alpha[2, 4] = np.inf
    with pytest.raises(cpg.CpgDiverged, match="joint 'c' diverged .*: alpha became NaN/inf"):
        net.reproduce_step(DT)


# ------------------------------------------------------------------------------ (8) no ROS
def test_the_learn_stage_finds_its_bag_without_rclpy(tmp_path):
    """`nao-cpg learn` finds the shipped bag (or the record stage's) without loading ROS."""
    code = ("import sys; from pathlib import Path; from nao_cpg.stages.learn import default_teach_bag; "
            f"bag = default_teach_bag(Path({str(tmp_path)!r})); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'; print(bag)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert Path(out.strip()) == REFERENCE_WALK
    own = tmp_path / "reference_walk"
    own.mkdir()
    (own / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    from nao_cpg.stages.learn import default_teach_bag
    assert default_teach_bag(tmp_path) == own


def test_the_learn_stage_says_when_there_is_no_bag(tmp_path, monkeypatch):
    from nao_cpg.stages import StageError, learn as stage

    def nowhere(relative):
        raise FileNotFoundError(f"{relative} not found")
    monkeypatch.setattr(stage, "package_file", nowhere)
    with pytest.raises(StageError, match="no bag to learn from: neither .*reference_walk .*nor a shipped"):
        stage.default_teach_bag(tmp_path)


def test_the_stop_rule_needs_the_time_and_both_bands():
    rule = cpg.StopRule(window_s=2.0, error_tol=1e-3, omega_tol=0.02, min_time_s=20.0)
    assert rule.loops(1.5) == (200, 2)
    flat_err, flat_om = np.full((3, 2), 0.01), np.full((3, 2, 4), 5.0)
    assert rule.converged(flat_err, flat_om, 20.0)
    assert not rule.converged(flat_err, flat_om, 19.0)  # not learned long enough
    moving_om = flat_om.copy()
    moving_om[1, 1, 3] += 0.03
    assert not rule.converged(flat_err, moving_om, 30.0)  # one ω's band (0.03 rad/s) is wider than omega_tol
    moving_err = flat_err.copy()
    moving_err[0, 0] -= 0.002
    assert not rule.converged(moving_err, flat_om, 30.0)


# ------------------------------------------------------------------------------ (9) the integrator
def _substep(st: dict, p: cpg.CpgParameters, h: float, pteach=None) -> dict:
    """One sub-step of the module docstring's equations, written out in numpy (the oracle for the
    compiled kernel): Euler step of the forcing and learning terms, then the exact Hopf flow."""
    x, y, om, al, ph, c, th0, psi = (st[k] for k in ("x", "y", "omega", "alpha", "phi", "offset", "theta0", "psi"))
    th = np.arctan2(x, -y)
    if p.phase_reference == "product":
        psi = om / om[:, :1] * th0[:, None]
    s = np.sin(psi - th - ph)
    C = np.sin(th - ph) if p.coupling == "printed" else s
    Q = c + (al * x).sum(axis=1)
    turn = om * h
    if pteach is not None:
        F = (pteach - Q)[:, None]
        om = om - p.epsilon * F * y / np.hypot(x, y) * h                 # eq. 3.23
        al, ph, c = al + p.eta * x * F * h, ph + s * h, c + p.offset_rate * F[:, 0] * h
        x = x + (p.epsilon * F + p.tau * C) * h                          # eq. 3.21
        turn = om * h
    elif p.reproduction == "thesis":
        ph, x = ph + s * h, x + p.tau * C * h                            # eqs. 3.28, 3.26
    else:
        turn = turn + p.tau * s * h
    E = math.exp(-2 * p.gamma * p.mu * h)
    w = (-y + 1j * x) / np.sqrt((x * x + y * y) * (1 - E) / p.mu + E) * np.exp(1j * turn)
    d = np.angle(w[:, 0]) - th[:, 0]
    d = (d + math.pi) % (2 * math.pi) - math.pi
    if p.phase_reference == "integral":
        psi = psi + om / om[:, :1] * d[:, None]
    return dict(x=w.imag, y=-w.real, omega=om, alpha=al, phi=ph, offset=c, theta0=th0 + d, psi=psi, Q=Q)


@pytest.mark.parametrize("coupling", cpg.COUPLINGS)
@pytest.mark.parametrize("reference", cpg.PHASE_REFERENCES)
@pytest.mark.parametrize("mode", ["learn", "thesis", "locked"])
def test_the_integrator_is_the_equations(coupling, reference, mode):
    """Every branch of the compiled kernel against the equations written out in numpy: 6 sub-steps from
    an arbitrary state (2 joints x 4 oscillators, every constant distinct), Q recorded every 2nd while
    learning."""
    rng = np.random.default_rng(3)
    p = cpg.CpgParameters(n_oscillators=4, epsilon=0.7, eta=0.4, gamma=6.0, mu=1.3, tau=2.5, offset_rate=0.3,
                          coupling=coupling, phase_reference=reference,
                          reproduction="locked" if mode == "learn" else mode)
    st = dict(x=rng.normal(0, 1, (2, 4)), y=rng.normal(0, 1, (2, 4)), omega=rng.uniform(5, 60, (2, 4)),
              alpha=rng.normal(0, 0.2, (2, 4)), phi=rng.uniform(-3, 3, (2, 4)), offset=rng.normal(0, 0.5, 2),
              theta0=rng.uniform(-40, 40, 2), psi=rng.uniform(-100, 100, (2, 4)))
    net = cpg.HopfCpg(p, **st)
    h, teach, rec = 1e-3, rng.normal(0, 0.5, (6, 2)), np.full((3, 2), np.nan)
    if mode == "learn":
        net._run(teach, h, record_every=2, record=rec)
    else:
        net._run(None, h, record_every=6)
    Q = []
    for k in range(6):
        st = _substep(st, p, h, teach[k] if mode == "learn" else None)
        Q.append(st["Q"])
    for name in ("x", "y", "omega", "alpha", "phi", "offset", "theta0", "psi"):
        np.testing.assert_allclose(getattr(net, name), st[name], rtol=1e-12, atol=1e-12, err_msg=name)
    if mode == "learn":
        np.testing.assert_allclose(rec, Q[::2], rtol=1e-12, atol=1e-12, err_msg="recorded Q")


# ------------------------------------------------------------------------------ timing
def realistic_walk(seed: int = 0):
    """18 joints x 11 cycles of a 1.19 Hz 'gait' at 100 Hz: 1-5 harmonics with the recorded walk's
    amplitude profile (knee: 0.13, 0.097, 0.078, 0.054, 0.025 rad), joint-wise scale, phases and mean,
    and 3 % cycle-to-cycle variation (which the CPG cannot learn: it sets the error floor)."""
    rng = np.random.default_rng(seed)
    f0 = 1.19
    S, K, J = 84, 11, 18
    t = np.arange(S * K) * (1 / f0 / S)
    profile = np.array([0.13, 0.097, 0.078, 0.054, 0.025])
    q = np.empty((t.size, J))
    for j in range(J):
        scale, phases, mean = rng.uniform(0.2, 1.1), rng.uniform(0, 2 * np.pi, 5), rng.uniform(-1.0, 1.0)
        amp = scale * profile * rng.uniform(0.5, 1.0, 5)
        var = 1 + 0.03 * rng.standard_normal((K, 5)).repeat(S, axis=0)
        q[:, j] = mean + (amp * var * np.sin(2 * np.pi * f0 * np.arange(1, 6) * t[:, None] + phases)).sum(axis=1)
    return t, q, f0


def test_learns_a_realistic_18_joint_walk_to_the_stop_rule():
    t, q, f0 = realistic_walk()
    cpu0 = time.process_time()
    net, log = cpg.learn(t, q, joints=WALK_JOINTS)
    cpu = time.process_time() - cpu0
    substeps = log.learning_s * cpg.CpgParameters().integration_hz
    per = log.wall_s / substeps * 1e6
    S = 84
    mean_cycle = q.reshape(11, S, 18).mean(axis=0)
    tt, Q = cpg.reproduce(net.copy(), 10 / f0, t[1] - t[0])
    err = rms(Q, mean_cycle[np.arange(len(tt)) % S]).max()
    n = 200
    t0 = time.perf_counter()
    for _ in range(n):
        net.reproduce_step(0.01)
    rep_us = (time.perf_counter() - t0) / n * 1e6
    print(f"\n[timing] 18 joints x 9 oscillators, realistic 5-harmonic walk: {log.stopped} after "
          f"{log.learning_s:.1f} s of learning in {log.wall_s:.2f} s wall, {cpu:.2f} s CPU ({per:.1f} us per 1 kHz "
          f"sub-step); reproduction vs mean cycle worst joint {err:.4f} rad; reproduce_step(0.01) = 10 sub-steps: "
          f"{rep_us:.0f} us")
    assert log.stopped == "converged"
    assert err <= 0.01  # (the wall time against the 10 s target: bench/bench_cpg.py)


@pytest.mark.skipif(not REFERENCE_WALK.exists(), reason="data/reference_walk not present")
def test_learns_the_recorded_reference_walk():
    from nao_cpg import bag
    js = bag.joint_states(REFERENCE_WALK)
    t, q = bag.resample(js.t, js.select(WALK_JOINTS), 100.0)
    sel = (t >= 11.0) & (t <= 20.4)  # the steady cycles (data/README.md)
    legs = [WALK_JOINTS.index(n) for n in bag.LEG_JOINTS]
    period = bag.gait_period(t[sel], q[sel][:, legs])
    cycles = bag.cut_cycles(t[sel], q[sel], period, reference=WALK_JOINTS.index("LHipPitch"))
    ts, qs = cycles.series()
    net, log = cpg.learn(ts, qs, fundamental_hz=1 / period, joints=WALK_JOINTS, source=str(REFERENCE_WALK))
    S = cycles.samples.shape[1]
    tt, Q = cpg.reproduce(net, 10 * period, ts[1] - ts[0])
    err = rms(Q, cycles.mean_cycle[np.arange(len(tt)) % S])
    floor = rms(qs, np.tile(cycles.mean_cycle, (cycles.count, 1)))
    print(f"\n[walk] {cycles.count} cycles of {period:.3f} s: {log.stopped} after {log.learning_s:.1f} s in "
          f"{log.wall_s:.2f} s wall; reproduction vs mean cycle worst {err.max():.4f} rad "
          f"({WALK_JOINTS[int(err.argmax())]}), "
          f"mean {err.mean():.4f}; cycle-to-cycle spread (error floor) up to {floor.max():.4f}")
    assert log.stopped == "converged"
    assert err.max() <= 0.01
