"""The CPG walker (issue "CPG walker"): what each input does and how far it goes without a fall, the
speed range of the calibration, the heading drift of a straight walk with the heading hold off and
on, the inter-joint phase spread after a push with the body rhythm off and on, and the fast gait a
robust search found (docs/cpg.md, "Faster walks") with the ankle reflex's gain off, as found and
as ``STEERED``'s; and cmd_vel commands through the calibration (``nao-cpg calibrate``'s line, made
here, or ``--model``'s) walked by the steered walker as cpg_node walks them: the speed and turn rate
reached against the command, and how soon a change of command is followed. In-process (no ROS), the
walks in parallel processes; prints tables.

    python bench/bench_walker.py              # ~4 min on 2 cores
    python bench/bench_walker.py --only cmd_vel --model cpg.yaml
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nao_cpg import cpg  # noqa: E402
from nao_cpg.cpg.calibration import Calibration  # noqa: E402
from nao_cpg.cpg.drive import Drive  # noqa: E402
from nao_cpg.cpg.walker import STEERED, Feedback  # noqa: E402
from nao_cpg.cpg.teach import teaching_signal  # noqa: E402
from nao_cpg.files import package_file  # noqa: E402
from nao_cpg.stages import calibrate  # noqa: E402
from nao_cpg.stages.calibrate import drive_walk  # noqa: E402
from nao_cpg.stages.learn import PUSH  # noqa: E402

#: the values each input is walked at (one input changed, the others neutral)
SWEEP = {"cadence": (0.7, 0.85, 1.15, 1.3, 1.45), "sagittal": (0.3, 0.6, 1.3, 1.5, 1.7),
         "lateral": (0.5, 0.75, 1.25, 1.5), "arms": (0.0, 0.5, 1.5, 2.0),
         "lean_rad": (-0.15, -0.1, -0.05, 0.05, 0.1), "width_rad": (-0.04, 0.04, 0.08, 0.12),
         "turn": (-0.4, -0.3, -0.15, 0.15, 0.3, 0.4)}
#: the fastest walk of a robust CMA-ES search over the inputs and the ankle reflex's gain (docs/cpg.md):
#: its inputs at balance 1, and its reflex gain as a balance_pitch
FAST = Drive(**{**calibrate.FAST, "balance": 1.0})
FAST_BALANCE_PITCH = calibrate.FAST["balance"] * STEERED.balance_pitch
FAST_ASKED_AT = (2.0, 3.5, 4.5, 5.0, 6.5, 7.0, 8.0, 9.5)  # s: the inputs asked for this long after the start
_NET = {}


def _learned() -> cpg.HopfCpg:
    signal = teaching_signal(package_file("data/reference_walk"))
    net, _ = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints,
                       source=signal.bag)
    return net


def _init(doc):
    _NET["net"] = cpg.from_dict(doc)


def _sweep_walk(spec):
    name, value, seconds = spec
    w = drive_walk(_NET["net"], Drive(**{name: value}), seconds)
    return name, value, w.fell, w.vx, w.wz


def _heading_walk(spec):
    body_tau, kp, seconds = spec
    w = drive_walk(_NET["net"], Drive(), seconds, Feedback(body_tau=body_tau, heading_kp=kp))
    p = w.path
    period = int(round(100 / _NET["net"].fundamental_hz))
    yaw = np.degrees(np.unwrap(p[:, 2]))
    cycles = np.convolve(yaw, np.ones(period) / period, mode="valid")  # over whole cycles: the torso sways
    metres = math.hypot(*(p[-1, :2] - p[0, :2]))
    return body_tau, kp, w.fell, metres, cycles[-1] - cycles[0], np.ptp(cycles[len(cycles) // 4:])


def _fast_walk(spec):
    balance_pitch, asked_at, seconds = spec
    feedback = Feedback(body_tau=STEERED.body_tau, heading_kp=STEERED.heading_kp, balance_pitch=balance_pitch)
    w = drive_walk(_NET["net"], Drive(), seconds, feedback, schedule=[(asked_at, FAST)])
    steady = w.path[int(10.0 * 100):]  # from 10 s on (the inputs ramped in)
    speed = math.hypot(*(steady[-1, :2] - steady[0, :2])) / (len(steady) / 100) if len(steady) > 100 else math.nan
    return balance_pitch, asked_at, w.fell, len(w.path) / 100, speed


CMD_VEL = ((0.04, 0.0), (0.08, 0.0), (0.12, 0.0), (0.15, 0.0), (0.08, 0.3), (0.08, -0.3))
CHANGE = ((0.06, 0.15), (0.15, 0.06))  # (from, to) m/s, asked at CHANGE_AT_S
CHANGE_AT_S = 30.0


def _command_walk(spec):
    """A cmd_vel (vx, wz) held from 2 s, or changed from one vx to another at CHANGE_AT_S, walked with
    STEERED's feedback as cpg_node does (the heading hold tracks wz)."""
    vx, wz, then, seconds = spec
    cal = Calibration.from_dict(_NET["net"].calibration)
    schedule = [(2.0, cal.drive(vx, wz))] + ([(CHANGE_AT_S, cal.drive(then, wz))] if then is not None else [])
    w = drive_walk(_NET["net"], Drive(), seconds, STEERED, schedule=schedule, wz=wz)
    p, period = w.path, 1.0 / _NET["net"].fundamental_hz
    if then is not None:  # the speed over each gait cycle after the change, and the cycles until within 15 %
        k0 = int(CHANGE_AT_S * 100)
        n = int(round(period * 100))
        speeds = [math.hypot(*(p[k + n, :2] - p[k, :2])) / period for k in range(k0, len(p) - n, n)]
        within = next((c for c, v in enumerate(speeds, 1) if abs(v - then) <= 0.15 * then), None)
        return vx, wz, then, w.fell, len(p) / 100, within, speeds[:4]
    steady = p[1000:]  # from 10 s on
    t = len(steady) / 100
    n = int(round(period * 100))  # the speed along the path: its chords over whole gait cycles (a turn circles)
    chords = np.linalg.norm(steady[n::n, :2] - steady[:-n:n, :2], axis=1) if len(steady) > 2 * n else []
    speed = float(np.sum(chords)) / (len(chords) * period) if len(chords) else math.nan
    rate = float(np.unwrap(steady[:, 2])[-1] - np.unwrap(steady[:, 2])[0]) / t if len(steady) > 100 else math.nan
    return vx, wz, then, w.fell, len(p) / 100, speed, rate


def _calibrated(net, model: str | None):
    if model is not None:
        return cpg.load(model)
    with tempfile.TemporaryDirectory() as out:
        cpg.save(net, Path(out) / "cpg.yaml")
        calibrate.run_calibration(out, log=lambda line: None)
        return cpg.load(Path(out) / "cpg.yaml")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="sim s per sweep walk")
    ap.add_argument("--straight-s", type=float, default=60.0, help="sim s of the straight walks")
    ap.add_argument("--heading-kp", type=float, nargs="+", default=[0.0, 0.3],
                    help="heading hold gains of the straight walks (0: off; cpg_node's default 0.3)")
    ap.add_argument("--fast-s", type=float, default=60.0, help="sim s of the fast walks")
    ap.add_argument("--cmd-vel-s", type=float, default=60.0, help="sim s of the cmd_vel walks")
    ap.add_argument("--model", default=None, help="a calibrated model for the cmd_vel walks (default: the network "
                                                  "learned from the shipped walk, calibrated here, ~1 min)")
    ap.add_argument("--only", choices=("rhythm", "inputs", "heading", "fast", "cmd_vel"), help="one table alone")
    args = ap.parse_args()
    net = _learned()
    doc = cpg.to_dict(net)

    if args.only in (None, "rhythm"):
        print("## Body rhythm: the joints' phase shifts after the learn stage's push (perturbation study)")
        print("| body_tau (1/s) | spread of the shifts (s) | back within 0.02 rad after (s) |\n|---:|---:|---:|")
        for tau in (0.0, 1.0, 4.0):
            pushed = net.copy()
            pushed.body_tau = tau
            r = cpg.perturbation_response(pushed, **PUSH)
            print(f"| {tau:g} | {np.ptp(r.phase_shift) / net.omega[:, 0].mean():.4f} | {r.recovered_s():.2f} |")

    with ProcessPoolExecutor(2, initializer=_init, initargs=(doc,)) as pool:
        if args.only in (None, "inputs"):
            print(f"\n## Each input alone: {args.seconds:g} s walks from StandInit (body_tau 4), speed and turn "
                  "rate over the last 8 s")
            print("| input | value | fell | vx (m/s) | wz (rad/s) |\n|---|---:|---|---:|---:|")
            specs = [("cadence", 1.0, args.seconds)] + [(n, v, args.seconds) for n, vs in SWEEP.items() for v in vs]
            for name, value, fell, vx, wz in pool.map(_sweep_walk, specs):
                print(f"| {name} | {value:g} | {'fell' if fell else 'no'} | {vx:.3f} | {wz:+.3f} |")
        if args.only in (None, "heading"):
            print(f"\n## Straight walks of {args.straight_s:g} s: heading change (whole cycles at both ends) and "
                  "its wander after the first quarter")
            print("| body_tau | heading_kp | fell | metres | heading change (deg) | deg per metre | wander (deg) |\n"
                  "|---:|---:|---|---:|---:|---:|---:|")
            specs = [(tau, kp, args.straight_s) for tau in (0.0, 4.0) for kp in args.heading_kp]
            for tau, kp, fell, metres, turned, wander in pool.map(_heading_walk, specs):
                print(f"| {tau:g} | {kp:g} | {'fell' if fell else 'no'} | {metres:.2f} | "
                      f"{turned:+.1f} | {turned / metres:+.2f} | {wander:.1f} |")
        if args.only in (None, "fast"):
            print(f"\n## The fast gait ({FAST}): {args.fast_s:g} s walks, its inputs asked at "
                  f"{', '.join(f'{t:g}' for t in FAST_ASKED_AT)} s; speed from 10 s on")
            print("| balance_pitch | asked at (s) | fell | walked (s) | speed (m/s) |\n|---:|---:|---|---:|---:|")
            specs = [(bp, t, args.fast_s) for bp in (0.0, FAST_BALANCE_PITCH, STEERED.balance_pitch)
                     for t in FAST_ASKED_AT]
            for bp, t, fell, walked, speed in pool.map(_fast_walk, specs):
                print(f"| {bp:g} | {t:g} | {'fell' if fell else 'no'} | {walked:.1f} | {speed:.3f} |")
    if args.only in (None, "cmd_vel"):
        calibrated = _calibrated(net, args.model)
        cal = Calibration.from_dict(calibrated.calibration)
        print(f"\n## cmd_vel through the calibration (vx {cal.vx_range[0]:.3f}-{cal.vx_range[1]:.3f} m/s, "
              f"{len(cal.keys)} keys): {args.cmd_vel_s:g} s walks with STEERED's feedback, the command from 2 s, "
              "speed along the path (whole gait cycles) and turn rate from 10 s on")
        print("| vx asked | wz asked | fell | walked (s) | vx (m/s) | vx error | wz (rad/s) | wz error |\n"
              "|---:|---:|---|---:|---:|---:|---:|---:|")
        with ProcessPoolExecutor(2, initializer=_init, initargs=(cpg.to_dict(calibrated),)) as pool:
            specs = [(vx, wz, None, args.cmd_vel_s) for vx, wz in CMD_VEL]
            for vx, wz, _, fell, walked, speed, rate in pool.map(_command_walk, specs):
                wz_err = f"{(rate - wz) / abs(wz):+.0%}" if wz else "-"
                print(f"| {vx:g} | {wz:+g} | {'fell' if fell else 'no'} | {walked:.1f} | {speed:.3f} | "
                      f"{(speed - vx) / vx:+.0%} | {rate:+.3f} | {wz_err} |")
            print(f"\n## A change of vx at {CHANGE_AT_S:g} s: cycles until a cycle's speed is within 15 % of the "
                  "new one")
            print("| from | to | fell | walked (s) | cycles | the first cycles' speeds (m/s) |\n"
                  "|---:|---:|---|---:|---:|---|")
            specs = [(a, 0.0, b, args.cmd_vel_s) for a, b in CHANGE]
            for vx, _, then, fell, walked, within, speeds in pool.map(_command_walk, specs):
                print(f"| {vx:g} | {then:g} | {'fell' if fell else 'no'} | {walked:.1f} | {within} | "
                      f"{', '.join(f'{v:.3f}' for v in speeds)} |")

if __name__ == "__main__":
    main()
