"""A network of adaptive Hopf oscillators: J joints x N oscillators, their state, one control period
of learning (eqs. 3.21-3.25) or reproduction (eqs. 3.26-3.28) at a time, all joints in one network
integrated by the compiled kernel (``nao_cpg.cpg.kernel``). Learning a whole teaching signal is
``nao_cpg.cpg.learning``; the constants are ``CpgParameters``.

The equations, per joint, oscillators i = 0..N-1 (the thesis counts 1..N; oscillator 0 is the phase
reference), with the teaching signal Pteach(t) (the recorded joint angle):

    ẋᵢ = −ωᵢ yᵢ + γ(μ − rᵢ²) xᵢ + ε F + τ Cᵢ                         eq. 3.21
    ẏᵢ =  ωᵢ xᵢ + γ(μ − rᵢ²) yᵢ                                      eq. 3.22
    ω̇ᵢ = −ε F yᵢ / rᵢ                                                eq. 3.23
    α̇ᵢ =  η xᵢ F                                                     eq. 3.24
    φ̇ᵢ =  sin(ψᵢ − θᵢ − φᵢ),   ψᵢ = Rᵢθ₀,  Rᵢ = ωᵢ / ω₀               eq. 3.25
    ċ  =  offset_rate · F                  (our addition: the joint's mean, see ``CpgParameters``)
    Q  =  c + Σᵢ αᵢ xᵢ,   F = Pteach − Q,  rᵢ² = xᵢ² + yᵢ²

with the coupling term Cᵢ = sin(ψᵢ − θᵢ − φᵢ) (``coupling="phase"``, the argument of eq. 3.25, as in
Righetti & Ijspeert 2006) or Cᵢ = sin(θᵢ − φᵢ) (``coupling="printed"``, eq. 3.21 as printed).
Reproduction is the same system with F = 0 (so ω, α and c stay fixed): eqs. 3.26-3.28
(``reproduction="thesis"``), or by default with the learned φᵢ held and the coupling turning the
phases (``"locked"``, see ``CpgParameters.reproduction``).

Phases. θᵢ = atan2(xᵢ, −yᵢ), which is exactly Righetti & Ijspeert's θᵢ = sgn(xᵢ)·arccos(−yᵢ/rᵢ)
(write x = r sin θ, y = −r cos θ: then −y/r = cos θ and sgn(x) = sgn(sin θ)); it grows at θ̇ = ω on
the limit cycle. (The thesis' eqs. 3.13-3.14, x = √μ sin, y = √μ cos, flip y's sign with respect to
3.9-3.10.) θᵢ is wrapped to (−π, π]; θ₀ enters eq. 3.25 multiplied by a non-integer Rᵢ, so the
network keeps θ₀ *unwrapped* (``HopfCpg.theta0``, continued across the ±π cut at every sub-step);
otherwise Rᵢθ₀ would jump by 2π(Rᵢ − 1) whenever θ₀ wraps.

The reference phase ψᵢ (``CpgParameters.phase_reference``). Literally ψᵢ = Rᵢθ₀ (``"product"``). But
θ₀ grows without bound (2π·1.2 Hz·100 s ≈ 750 rad after 100 s of a 1.2 Hz gait), so while learning
every change of Rᵢ is multiplied by it: a 0.1 % wobble of ω₀ moves Rᵢθ₀ by radians, faster than φᵢ
(|φ̇| ≤ 1 rad/s) can follow, and the coupling τCᵢ then shakes the oscillators at their own frequency. ``"integral"``
(the default) integrates ψ̇ᵢ = Rᵢθ̇₀ instead, ψᵢ = ∫ Rᵢ dθ₀: the same as Rᵢθ₀ plus a constant
whenever Rᵢ is constant (so reproduction, where ω is fixed, is eq. 3.28 with that constant absorbed
by φ), without the Ṙᵢθ₀ kicks while learning. What each choice costs in reproduction error:
docs/cpg.md.

Integration. Every control period ``dt`` is split into m = ceil(dt·integration_hz) equal sub-steps
h = dt/m (``substeps``), each a splitting step of ``nao_cpg.cpg.kernel``. While learning one period,
the teaching signal is linearly interpolated between the previous and the current sample at the
sub-step start times; a zero-order hold would delay it by dt/2 (5 ms at 100 Hz, 0.19 rad of phase on
a 6 Hz harmonic).
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel
from ..fields import check, is_number
from .parameters import DIVERGED_OMEGA_DT, MAX_OMEGA_DT, TWO_PI, CpgParameters, substeps


class CpgDiverged(RuntimeError):
    """The network's state became NaN/inf or a frequency ran away; ``joint`` names the first joint
    affected, ``time_s`` is the network time at which it was detected."""

    def __init__(self, message: str, joint: str, time_s: float):
        super().__init__(message)
        self.joint = joint
        self.time_s = time_s


class _StateArray:
    """A state array of ``HopfCpg``, held in place: reading gives the array (``row`` of the attribute
    ``attr``, or all of it), assigning copies the values into it."""

    def __init__(self, attr: str, row: int | None = None):
        self.attr, self.row = attr, row

    def __get__(self, cpg, owner=None) -> np.ndarray:
        if cpg is None:
            return self
        a = getattr(cpg, self.attr)
        return a if self.row is None else a[self.row]

    def __set__(self, cpg, value) -> None:
        self.__get__(cpg)[...] = value


class HopfCpg:
    """J joints x N adaptive Hopf oscillators, one vectorised network.

    State (numpy arrays, one row per joint)
        x, y : (J, N)   oscillator states: properties returning read-only copies; change them by
                        assigning (``cpg.x = ...``, ``cpg.y = ...``) or with ``perturb``
        omega : (J, N)  ωᵢ, rad/s       } views into one array: modify in place or assign
        alpha : (J, N)  αᵢ               }
        phi : (J, N)    φᵢ, rad          } (φ₀ stays 0)
        offset : (J,)   c, rad
        theta0 : (J,)   θ₀, oscillator 0's phase, unwrapped (rad)
        psi : (J, N)    ψᵢ, the reference phase of eq. 3.25 (rad; ψ₀ = θ₀). With
                        ``phase_reference="product"`` it is recomputed as Rᵢθ₀ at every sub-step.
        time_s : float  seconds integrated so far (learning + reproduction)
    Output: ``output()`` = Q = c + Σᵢ αᵢ xᵢ (J,), the joint angles (rad).

    Other attributes: ``params`` (CpgParameters), ``joints`` (names), ``fundamental_hz`` (Ω/2π the
    network was initialised with, or None), ``source`` (where the teaching signal came from, e.g. a
    bag path, or None), ``calibration`` (the walker's cmd_vel map, ``nao_cpg.cpg.calibration``, or
    None). Reproduction inputs: ``cadence``, ``amplitude``, ``posture_offset`` (``nao_cpg.cpg.drive``)
    and ``body_tau``, the body rhythm's pull (``form_body``).

    Arrays given to the constructor are copied. Defaults: x = √μ, y = 0 (θ = π/2), α = φ = 0, c = 0,
    θ₀ = oscillator 0's phase, ψᵢ = Rᵢθ₀. ValueError if a shape is wrong, a value NaN/inf, or
    max |ωᵢ| / integration_hz > ``MAX_OMEGA_DT``.
    """

    def __init__(self, params: CpgParameters, omega, *, alpha=None, phi=None, x=None, y=None, offset=None,
                 theta0=None, psi=None, joints=None, fundamental_hz: float | None = None, source: str | None = None,
                 time_s: float = 0.0, calibration: dict | None = None):
        if not isinstance(params, CpgParameters):
            raise TypeError(f"params must be a CpgParameters, got {type(params).__name__}")
        self.params = params
        omega = np.array(omega, dtype=float, ndmin=2)
        check(omega.ndim == 2 and omega.shape[1] == params.n_oscillators and omega.shape[0] >= 1,
              f"omega must be (J, n_oscillators={params.n_oscillators}), got shape {omega.shape}")
        check(bool(np.isfinite(omega).all()), "omega holds NaN/inf")
        check(bool((omega[:, 0] != 0).all()), "omega[:, 0] (oscillator 0, the phase reference) must not be 0")
        J, N = omega.shape

        def arr(v, shape, default, name):
            a = np.full(shape, default, dtype=float) if v is None else np.array(v, dtype=float)
            check(a.shape == shape, f"{name} must have shape {shape}, got {a.shape}")
            check(bool(np.isfinite(a).all()), f"{name} holds NaN/inf")
            return a

        self._S = np.empty((3, J, N))  # ω, α, φ stacked (one kernel argument; the properties are views)
        self._S[0] = omega
        self._S[1] = arr(alpha, (J, N), 0.0, "alpha")
        self._S[2] = arr(phi, (J, N), 0.0, "phi")
        x = arr(x, (J, N), math.sqrt(params.mu), "x")
        y = arr(y, (J, N), 0.0, "y")
        self._c = arr(offset, (J,), 0.0, "offset")
        self._w = np.empty((J, N), complex)  # w = −y + i·x: θ = angle(w); the Hopf flow rotates w by e^{iωh}
        self._w.real = -y
        self._w.imag = x
        self._th0 = np.arctan2(x[:, 0], -y[:, 0]) if theta0 is None else arr(theta0, (J,), 0.0, "theta0")
        self._psi = (omega / omega[:, :1]) * self._th0[:, None] if psi is None else arr(psi, (J, N), 0.0, "psi")
        self.joints = tuple(joints) if joints is not None else tuple(f"joint{j}" for j in range(J))
        check(len(self.joints) == J and all(isinstance(n, str) and n for n in self.joints)
              and len(set(self.joints)) == J, f"joints must be {J} distinct non-empty names, got {joints!r}")
        self.fundamental_hz = None if fundamental_hz is None else float(fundamental_hz)
        self.source = None if source is None else str(source)
        self.calibration = calibration  # the walker's cmd_vel map, as nao_cpg.cpg.calibration stores it
        self.time_s = float(time_s)
        self._last_teach: np.ndarray | None = None
        self.cadence = 1.0                  # reproduction: every ω scaled by it
        self.body_tau = 0.0                 # reproduction: pull of the body rhythm on each θ₀ (1/s; 0: none)
        self.amplitude = np.ones(J)         # output: Q = c + posture_offset + amplitude·Σ αᵢ xᵢ
        self.posture_offset = np.zeros(J)
        self._body: tuple[float, float, np.ndarray] | None = None  # Θ, Ω, lag (J,): see form_body
        top = float(np.abs(omega).max()) / params.integration_hz
        check(top <= MAX_OMEGA_DT,
              f"integration_hz={params.integration_hz:g} is too low for omega up to {np.abs(omega).max():.4g} "
              f"rad/s: |omega|*dt = {top:.3g} must stay <= {MAX_OMEGA_DT} "
              f"(use integration_hz >= {math.ceil(np.abs(omega).max() / MAX_OMEGA_DT)})")

    # the arrays are fixed (the integration updates them in place): modify them in place or assign
    # to the attributes, which copy the values in. omega, alpha, phi are views into one array.
    omega = _StateArray("_S", 0)
    alpha = _StateArray("_S", 1)
    phi = _StateArray("_S", 2)
    offset = _StateArray("_c")
    theta0 = _StateArray("_th0")
    psi = _StateArray("_psi")

    @property
    def n_joints(self) -> int:
        return self._w.shape[0]

    @property
    def n_oscillators(self) -> int:
        return self._w.shape[1]

    @property
    def x(self) -> np.ndarray:
        v = self._w.imag.copy()
        v.flags.writeable = False
        return v

    @x.setter
    def x(self, value) -> None:
        self._set_state(np.broadcast_to(np.asarray(value, float), self._w.shape), -self._w.real)

    @property
    def y(self) -> np.ndarray:
        v = -self._w.real
        v.flags.writeable = False
        return v

    @y.setter
    def y(self, value) -> None:
        self._set_state(self._w.imag.copy(), np.broadcast_to(np.asarray(value, float), self._w.shape))

    def perturb(self, dx=0.0, dy=0.0) -> None:
        """Add ``dx`` to x and ``dy`` to y (scalars or arrays broadcasting to (J, N))."""
        shape = self._w.shape
        self._set_state(self._w.imag + np.broadcast_to(np.asarray(dx, float), shape),
                        -self._w.real + np.broadcast_to(np.asarray(dy, float), shape))

    def advanced(self, dtheta0) -> "HopfCpg":
        """A copy with every joint's phase advanced by ``dtheta0`` (scalar or (J,), rad of θ₀): each
        oscillator turned by Rᵢ·dθ₀, θ₀ and ψᵢ moved with it. On the limit cycle this is the network
        dθ₀/ω₀ seconds later (in reproduction: its output then)."""
        d = np.broadcast_to(np.asarray(dtheta0, float), (self.n_joints,))
        R = self.omega / self.omega[:, :1]
        c = self.copy()
        c._w *= np.exp(1j * R * d[:, None])
        c.theta0 = self.theta0 + d
        c.psi = self.psi + R * d[:, None]
        if c._body is not None:  # the rhythm goes with joint 0
            c._body = (c._body[0] + float(d[0]), c._body[1], c._body[2])
        return c

    def _set_state(self, x: np.ndarray, y: np.ndarray) -> None:
        """New x, y; θ₀ (and ψ) continue by the wrapped change of oscillator 0's phase (a jump of
        less than π is followed; set ``theta0``/``psi`` yourself after larger ones)."""
        before = np.arctan2(self._w.imag[:, 0], self._w.real[:, 0])
        xy = np.array(x, float), np.array(y, float)
        self._w.imag = xy[0]
        self._w.real = -xy[1]
        after = np.arctan2(self._w.imag[:, 0], self._w.real[:, 0])
        d = np.remainder(after - before + math.pi, TWO_PI) - math.pi
        self.theta0 += d
        self.psi += (self.omega / self.omega[:, :1]) * d[:, None]

    def phase(self) -> np.ndarray:
        """(J, N) θᵢ = atan2(xᵢ, −yᵢ) ∈ (−π, π] (Righetti's sgn(x)·arccos(−y/r))."""
        return np.arctan2(self._w.imag, self._w.real)

    def reference_phase(self) -> np.ndarray:
        """(J, N) ψᵢ of the current state: Rᵢθ₀ (``product``) or ∫ Rᵢ dθ₀ (``integral``)."""
        if self.params.phase_reference == "product":
            return (self.omega / self.omega[:, :1]) * self.theta0[:, None]
        return self.psi.copy()

    def output(self) -> np.ndarray:
        """Q (J,) = c + Σᵢ αᵢ xᵢ, rad; with the modulation inputs c + ``posture_offset`` +
        ``amplitude``·Σᵢ αᵢ xᵢ (``nao_cpg.cpg.drive`` sets them smoothly)."""
        swing = (self.alpha * self._w.imag).sum(axis=1)
        if not (self.amplitude == 1.0).all():
            swing = self.amplitude * swing
        if (self.posture_offset != 0.0).any():
            return self.offset + self.posture_offset + swing
        return self.offset + swing

    # ------------------------------------------------------------------ the body rhythm
    def form_body(self) -> None:
        """Take the joints' present phase relation as the body's: the rhythm Θ starts at joint 0's
        θ₀ and turns at Ω, the mean learned ω₀; joint j keeps lagⱼ = θ₀ⱼ − Θ. Reproduction forms it
        on its first step (straight after learning: the teacher's relation between the joints)."""
        theta = float(self.theta0[0])
        self._body = theta, float(self.omega[:, 0].mean()), self.theta0 - theta

    def whole_harmonics(self) -> None:
        """Every oscillator at a whole multiple of one frequency Ω, the mean learned ω₀: ωᵢ ←
        round(ωᵢ/ω₀)·Ω. Learning leaves each ωᵢ a little off its multiple (|ωᵢ/ω₀ − i| up to 0.002 for the
        shipped walk), so the reproduced waveform is not quite periodic: each harmonic slides against
        the fundamental at (ωᵢ/ω₀ − i)·ω₀, and over a minute the gait's shape drifts by a few
        hundredths of a radian (docs/cpg.md, "The walker's inputs", whole harmonics). Locked to the body rhythm
        (``body_tau``), the walker takes them whole, so its gait repeats exactly."""
        omega = self.omega
        self.omega = np.round(omega / omega[:, :1]) * float(omega[:, 0].mean())
        if self._body is not None:
            self._body = (self._body[0], float(self.omega[0, 0]), self._body[2])

    @property
    def body_phase(self) -> float | None:
        """Θ, the body rhythm's phase (rad, unwrapped), None before reproduction formed it."""
        return None if self._body is None else self._body[0]

    def shift_body(self, dtheta: float) -> None:
        """Move the body rhythm's phase Θ by ``dtheta`` (rad; the joints follow through ``body_tau``)."""
        check(self._body is not None, "the body rhythm is not formed yet (form_body or reproduce first)")
        theta, omega, lag = self._body
        self._body = (theta + float(dtheta), omega, lag)

    def phase_lags(self) -> np.ndarray:
        """(J,) θ₀ⱼ − Θ − lagⱼ wrapped to (−π, π]: how far each joint is from its place in the
        body's rhythm (0 on the learned coordination; the body must be formed)."""
        check(self._body is not None, "the body rhythm is not formed yet (form_body or reproduce first)")
        theta, _, lag = self._body
        return np.remainder(self.theta0 - theta - lag + math.pi, TWO_PI) - math.pi

    def copy(self) -> "HopfCpg":
        """An independent network in the same state."""
        c = HopfCpg(self.params, self.omega, alpha=self.alpha, phi=self.phi, x=self._w.imag, y=-self._w.real,
                    offset=self.offset, theta0=self.theta0, psi=self.psi, joints=self.joints,
                    fundamental_hz=self.fundamental_hz, source=self.source, time_s=self.time_s,
                    calibration=self.calibration)
        c._last_teach = None if self._last_teach is None else self._last_teach.copy()
        c.cadence, c.body_tau = self.cadence, self.body_tau
        c.amplitude, c.posture_offset = self.amplitude.copy(), self.posture_offset.copy()
        c._body = None if self._body is None else (self._body[0], self._body[1], self._body[2].copy())
        return c

    # ------------------------------------------------------------------ divergence
    def check_finite(self, h: float | None = None) -> None:
        """Raise ``CpgDiverged`` naming the first joint whose state is NaN/inf (or, given the sub-step
        ``h``, one of whose |ωᵢ|·h passed ``DIVERGED_OMEGA_DT``: the frequency ran away)."""
        parts = {"x": self._w.imag, "y": self._w.real, "omega": self.omega, "alpha": self.alpha,
                 "phi": self.phi, "psi": self.psi, "offset": self.offset[:, None], "theta0": self.theta0[:, None]}
        bad = np.zeros(self.n_joints, bool)
        for a in parts.values():
            bad |= ~np.isfinite(a).all(axis=1)
        if h is not None:
            with np.errstate(invalid="ignore"):
                bad |= (np.abs(self.omega) * h > DIVERGED_OMEGA_DT).any(axis=1)
        if not bad.any():
            return
        j = int(np.flatnonzero(bad)[0])
        what = [n for n, a in parts.items() if not np.isfinite(a[j]).all()]
        if what:
            detail = f"{', '.join(what)} became NaN/inf"
        else:
            i = int(np.argmax(np.abs(self.omega[j])))
            detail = (f"omega[{i}] ran away to {self.omega[j, i]:.4g} rad/s "
                      f"(|omega|*dt = {abs(self.omega[j, i]) * h:.3g} > {DIVERGED_OMEGA_DT})")
        others = f" (and {int(bad.sum()) - 1} more joints)" if bad.sum() > 1 else ""
        p = self.params
        raise CpgDiverged(f"CPG of joint {self.joints[j]!r} diverged at t={self.time_s:.3f} s: {detail}{others}; "
                          f"lower epsilon={p.epsilon:g} / eta={p.eta:g} (gamma={p.gamma:g}, mu={p.mu:g}, "
                          f"tau={p.tau:g}, integration_hz={p.integration_hz:g})", self.joints[j], self.time_s)

    # ------------------------------------------------------------------ integration
    def _run(self, teach: np.ndarray | None, h: float, record_every: int = 0, record=None) -> None:
        """Integrate len(teach) sub-steps of h (``teach`` (M, J): Pteach at the sub-step starts; None:
        reproduction, F = 0, with ``record_every`` giving the number of sub-steps). While learning,
        with ``record`` ((M // record_every, J) array), Q at every ``record_every``-th sub-step start
        is stored in it. No checks here: the callers check the state for divergence (NaN/inf
        propagate)."""
        p = self.params
        empty = np.empty((0, self.n_joints))  # for teach/record: one type signature, one compilation
        if teach is None:
            mode = kernel.REPRODUCE_LOCKED if p.reproduction == "locked" else kernel.REPRODUCE_THESIS
            teach, n = empty, record_every
            if self._body is None:
                self.form_body()
            cadence = float(self.cadence)
        else:
            mode, teach = kernel.LEARN, np.require(teach, np.float64, "CW")
            n, cadence = len(teach), 1.0
            self._body = None  # learning changes the relation: formed again when reproduction starts
        theta, omega, lag = self._body if self._body is not None else (0.0, 0.0, np.zeros(self.n_joints))
        rec = empty if record is None else np.require(record, np.float64, "CW")
        kernel.substeps_kernel(self._w, self._S, self._c, self._th0, self._psi, teach, n, h, p.gamma, p.mu,
                               p.epsilon, p.eta, p.tau, p.offset_rate, p.coupling == "printed",
                               p.phase_reference == "integral", mode, record_every, rec,
                               cadence, float(self.body_tau), theta, omega, lag)
        if self._body is not None:
            self._body = (theta + n * (h * cadence * omega), omega, lag)
        if record is not None and rec is not record:
            record[...] = rec

    def learn_step(self, teach, dt: float, previous=None) -> None:
        """Learn over one control period ``dt`` (s) ending at the teaching sample ``teach`` (J,):
        eqs. 3.21-3.25 (+ ċ) in sub-steps at ``params.integration_hz``, the teaching signal linearly
        interpolated from ``previous`` (J,) (default: the last ``learn_step``'s sample; on the first
        call, or after ``reproduce_step``, ``teach`` itself: held) to ``teach``. Raises
        ``CpgDiverged`` if the state blew up."""
        teach = np.array(teach, float).reshape(-1)
        check(teach.shape == (self.n_joints,), f"teach must have {self.n_joints} values, got {teach.shape}")
        check(bool(np.isfinite(teach).all()), "teach holds NaN/inf")
        m, h = substeps(dt, self.params.integration_hz)
        if previous is not None:
            prev = np.array(previous, float).reshape(-1)
            check(prev.shape == teach.shape and bool(np.isfinite(prev).all()),
                  f"previous must be {self.n_joints} finite values")
        else:
            prev = teach if self._last_teach is None else self._last_teach
        frac = np.arange(m)[:, None] / m
        self._run(prev + (teach - prev) * frac, h)
        self._last_teach = teach.copy()
        self.time_s += dt
        self.check_finite(h)

    def reproduce_step(self, dt: float) -> None:
        """Run the learned network for one control period ``dt`` (s) with F = 0 (eqs. 3.26-3.28; ω, α
        and c fixed); read the angles with ``output()``."""
        m, h = substeps(dt, self.params.integration_hz)
        self._run(None, h, record_every=m)
        self._last_teach = None
        self.time_s += dt
        self.check_finite()


def warm_up() -> None:
    """Load the compiled kernel now (numba loads it from its on-disk cache, or compiles it, at the first
    call: 1-2 s, longer on a loaded machine), so that a node's first walking tick is not the one
    that pays for it."""
    HopfCpg(CpgParameters(n_oscillators=1), [[1.0]]).reproduce_step(0.01)


def reproduce(cpg: HopfCpg, seconds: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t (T,), Q (T, J)): the network run with F = 0 (eqs. 3.26-3.28) for ``seconds``, its output every
    ``dt`` (T = round(seconds/dt) + 1 rows); t[0] = 0 is the network's current state (straight after
    ``learn``: the phase of ``teach[0]``). Advances ``cpg`` in place (``cpg.copy()`` keeps it)."""
    check(is_number(seconds) and math.isfinite(seconds) and seconds >= 0, f"seconds must be >= 0, got {seconds!r}")
    substeps(dt, cpg.params.integration_hz)  # validates dt
    n = int(round(seconds / dt)) + 1
    out = np.empty((n, cpg.n_joints))
    for k in range(n):
        out[k] = cpg.output()
        if k + 1 < n:
            cpg.reproduce_step(dt)
    return np.arange(n) * dt, out
