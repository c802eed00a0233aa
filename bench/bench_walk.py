"""How fast the reference walk goes forward, and where it starts to fall: a step length x period sweep.

    python bench/bench_walk.py [--distance-m 10] [--jobs 2]

For each (MaxStepX, step period) setting (NAOqi's ranges: MaxStepX <= 0.08 m, period 0.42-0.6 s)
the default NaoSim (200 Hz physics, 100 Hz control) walks ``moveTo(distance, 0, 0)`` from StandInit
with ``WalkEngine`` (no feedback), until the engine stands again or the robot falls. Printed per
setting: the distance the torso went, the time from the first lift-off to the last touch-down (or the
fall), the mean speed over it, the final heading, whether and when it fell, and the wall time. The
last line names the fastest setting that walked the whole way without a fall. No asserts: the numbers
are measurements of this sim (the tests hold the acceptance thresholds).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the source tree's nao_cpg

#: (MaxStepX m, step period s, extra WalkParameters)
SETTINGS = (
    (0.04, 0.60, {}),
    (0.04, 0.50, {}),
    (0.04, 0.42, {}),  # the defaults (NAOqi's MaxStepX, MaxStepFrequency 1)
    (0.05, 0.42, {}),
    (0.06, 0.50, {}),
    (0.06, 0.42, {}),
    (0.07, 0.42, {}),
    (0.08, 0.50, {}),
    (0.08, 0.42, {}),
    (0.08, 0.50, {"torso_height": 0.30}),
)


def walk_forward(step_x: float, period_s: float, extra: dict, distance_m: float) -> dict:
    """One moveTo(distance, 0, 0) in a fresh NaoSim; returns the measured numbers."""
    from nao_cpg.sim import NaoSim
    from nao_cpg.walk import WalkEngine, WalkParameters
    from nao_cpg.episode import torso_pose
    from nao_cpg.walk.runner import drive

    params = WalkParameters(max_step_x=step_x, step_period_s=period_s, **extra)
    limit_s = 3.0 + 3.0 * distance_m / (0.8 * step_x) * period_s  # three times the planned duration
    w0 = time.perf_counter()
    with NaoSim() as sim:
        engine = WalkEngine(params)
        start = torso_pose(sim)
        engine.move_to(distance_m, 0.0, 0.0)
        run = drive(sim, engine, limit_s, until_stopped=True)
        end = torso_pose(sim)
        sim_s = sim.time
    wall = time.perf_counter() - w0
    log = engine.footstep_log
    t0 = log[0].t_lift if log else math.nan
    t1 = run.times[-1] if run.fell else (log[-1].t_land if log else math.nan)
    c, s = math.cos(start[2]), math.sin(start[2])
    forward = c * (end[0] - start[0]) + s * (end[1] - start[1])
    return {"step_x": step_x, "period_s": period_s, "extra": extra, "forward_m": forward,
            "walk_s": t1 - t0, "speed": forward / (t1 - t0) if t1 > t0 else math.nan,
            "heading_deg": math.degrees(end[2] - start[2]), "fallen": run.fell,
            "fell_at_s": run.times[-1] if run.fell else None, "steps": len(log),
            "done": not engine.walking, "sim_s": sim_s, "wall_s": wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance-m", type=float, default=10.0)
    ap.add_argument("--jobs", type=int, default=2, help="settings run in parallel processes (2)")
    args, _ = ap.parse_known_args(argv)  # ./run bench passes the same arguments to every bench
    print(f"bench_walk: moveTo({args.distance_m:g}, 0, 0) from StandInit, default NaoSim, no feedback")
    header = (f"{'MaxStepX':>8} {'period':>6} {'extra':>16} {'forward m':>9} {'walk s':>7} {'speed m/s':>9} "
              f"{'heading':>7} {'fell':>5} {'fell at':>7} {'steps':>5} {'wall s':>6}")
    print(header)
    print("-" * len(header))
    results = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(walk_forward, x, t, extra, args.distance_m) for x, t, extra in SETTINGS]
        for fut in futures:
            r = fut.result()
            results.append(r)
            extra = ",".join(f"{k}={v}" for k, v in r["extra"].items()) or "-"
            fell_at = f"{r['fell_at_s']:.1f}" if r["fallen"] else "-"
            print(f"{r['step_x']:8.3f} {r['period_s']:6.2f} {extra:>16} {r['forward_m']:9.3f} {r['walk_s']:7.2f} "
                  f"{r['speed']:9.4f} {r['heading_deg']:7.1f} {str(r['fallen']):>5} {fell_at:>7} {r['steps']:5d} "
                  f"{r['wall_s']:6.1f}", flush=True)
    whole = [r for r in results if not r["fallen"] and r["done"] and r["forward_m"] >= 0.9 * args.distance_m]
    if whole:
        best = max(whole, key=lambda r: r["speed"])
        extra = ",".join(f"{k}={v}" for k, v in best["extra"].items())
        print(f"fastest without a fall over {args.distance_m:g} m: MaxStepX {best['step_x']} m, period "
              f"{best['period_s']} s{' (' + extra + ')' if extra else ''}: {best['speed']:.4f} m/s "
              f"({best['forward_m']:.2f} m in {best['walk_s']:.1f} s)")
    else:
        print(f"no setting walked {args.distance_m:g} m without a fall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
