"""What the CPG costs: learning the shipped reference walk (18 joints x 9 oscillators) to the stop
rule, one reproduction tick, and both against one sim tick.

    python bench/bench_cpg.py [--repeat 3]

Prints wall and CPU time of ``learn`` (the issue's target: <= 10 s on one core), the cost of one
``reproduce_step`` (a 10 ms control tick = 10 sub-steps at 1 kHz) and of one ``NaoSim.tick`` (the
same 10 ms of physics), best of ``--repeat``. No asserts: measurements of this machine.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the source tree's nao_cpg


def main() -> None:
    from nao_cpg import cpg
    from nao_cpg.cpg.teach import teaching_signal
    from nao_cpg.sim.world import NaoSim

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bag", default=str(ROOT / "data" / "reference_walk"))
    args = ap.parse_args()
    signal = teaching_signal(args.bag)
    learn_wall, learn_cpu = [], []
    for _ in range(args.repeat):
        w, c = time.perf_counter(), time.process_time()
        net, log = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints)
        learn_wall.append(time.perf_counter() - w)
        learn_cpu.append(time.process_time() - c)
    n = 500
    rep = []
    for _ in range(args.repeat):
        copy = net.copy()
        w = time.perf_counter()
        for _ in range(n):
            copy.reproduce_step(0.01)
        rep.append((time.perf_counter() - w) / n)
    sim = NaoSim()
    ticks = []
    for _ in range(args.repeat):
        w = time.perf_counter()
        for _ in range(n):
            sim.tick()
        ticks.append((time.perf_counter() - w) / n)
    sim.close()
    J, N = net.omega.shape
    print(f"bench_cpg: {J} joints x {N} oscillators, teaching signal {signal.cycles} cycles of "
          f"{signal.period_s:.3f} s from {args.bag} ({signal.source})")
    print(f"learn to the stop rule ({log.stopped} after {log.learning_s:.1f} s of learning): "
          f"{min(learn_wall):.2f} s wall, {min(learn_cpu):.2f} s CPU (best of {args.repeat}; target <= 10 s)")
    print(f"one 10 ms CPG tick (reproduce_step, {cpg.substeps(0.01, net.params.integration_hz)[0]} sub-steps): "
          f"{min(rep) * 1e6:.0f} us; one 10 ms sim tick (NaoSim.tick, 2 physics steps): {min(ticks) * 1e6:.0f} us; "
          f"CPG / sim = {min(rep) / min(ticks):.2f}")


if __name__ == "__main__":
    main()
