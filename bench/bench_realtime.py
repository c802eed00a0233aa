"""The graph in real time, as a user starts it by hand, with and without a busy core.

    python bench/bench_realtime.py [--runs 5] [--cpg-runs 5] [--busy both|no|yes]

Each run, on a DDS domain of its own: sim_node with config/sim_node.yaml (real_time_factor 1.0,
free running) and a controller with use_sim_time. ``moveTo``: walk_node and one move_to {x: 1.0};
the walk ends when ``walk_node/walking`` goes false (or on a fall). ``cpg``: cpg_node learns the
shipped walk and walks 20 s of sim time. ``--busy yes`` runs one extra process that burns a core
for the whole run (2 cores here: sim, controller and it compete). Prints one line per run (distance,
fall, sim s, wall s, the controller's late answers as seen by the sim) and a summary; asserts
nothing.
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the source tree's nao_cpg

from nao_cpg.client import GraphClient  # noqa: E402
from nao_cpg.graph import NodeGraph  # noqa: E402
from nao_cpg.stamps import stamp_seconds

ROOT = Path(__file__).resolve().parents[1]


def _t(msg) -> float:
    return stamp_seconds(msg.header.stamp)


def one_run(kind: str, workdir: Path) -> dict:
    from geometry_msgs.msg import Pose2D
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    with NodeGraph(workdir=workdir) as graph, GraphClient("bench_realtime", env=graph.env) as ros:
        graph.start("sim_node", params_file=ROOT / "config" / "sim_node.yaml")
        odom = ros.listen(Odometry, "odom", maxlen=10)
        fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
        if kind == "moveTo":
            graph.start("walk_node", params={"use_sim_time": True})
            state = ros.listen(Bool, "walk_node/walking", maxlen=10, latched=True)
            pub = ros.publisher(Pose2D, "move_to")
            ready = lambda: pub.get_subscription_count() > 0  # noqa: E731
        else:
            graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(workdir / "cpg.yaml")})
            state = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
            ready = lambda: True  # noqa: E731
        if not ros.spin_until(lambda: odom.last is not None and fallen.last is not None and state.last is not None
                              and ready(), 60.0):
            raise RuntimeError(f"the graph did not come up; logs in {workdir}")
        if kind == "moveTo":
            start, t0, wall0 = odom.last.pose.pose.position, _t(odom.last), time.monotonic()
            pub.publish(Pose2D(x=1.0))
            ros.spin_until(lambda: state.last.data, 30.0)
            ros.spin_until(lambda: not state.last.data or fallen.last.data, 120.0)
        else:
            if not ros.call(Trigger, "cpg_node/learn", timeout=120.0).success:
                raise RuntimeError("cpg_node/learn failed")
            ros.call(Trigger, "cpg_node/start", timeout=30.0)
            ros.spin_until(lambda: state.last.data, 30.0)
            start, t0, wall0 = odom.last.pose.pose.position, _t(odom.last), time.monotonic()
            ros.spin_until(lambda: _t(odom.last) - t0 >= 20.0 or fallen.last.data, 120.0)
        end = odom.last.pose.pose.position
        return {"distance_m": math.hypot(end.x - start.x, end.y - start.y), "dx_m": end.x - start.x,
                "fell": bool(fallen.last.data), "sim_s": _t(odom.last) - t0, "wall_s": time.monotonic() - wall0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="moveTo runs per setting")
    ap.add_argument("--cpg-runs", type=int, default=5, help="CPG walks per setting")
    ap.add_argument("--busy", choices=("both", "no", "yes"), default="both")
    args = ap.parse_args()
    import tempfile
    work = Path(tempfile.mkdtemp(prefix="bench_realtime_"))
    print(f"real-time walks (sim_node at config/sim_node.yaml, real_time_factor 1.0); logs under {work}")
    for busy in ((False, True) if args.busy == "both" else (args.busy == "yes",)):
        burner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
        try:
            for kind, runs in (("moveTo", args.runs), ("cpg", args.cpg_runs)):
                results = []
                for k in range(runs):
                    r = one_run(kind, work / f"{kind}_{'busy' if busy else 'idle'}_{k}")
                    results.append(r)
                    print(f"  {kind:6s} busy core {'yes' if busy else 'no ':3s} run {k + 1}: "
                          f"{r['distance_m']:.3f} m (x {r['dx_m']:+.3f}) in {r['sim_s']:.1f} s sim / "
                          f"{r['wall_s']:.1f} s wall, {'FELL' if r['fell'] else 'no fall'}", flush=True)
                if kind == "moveTo":
                    ok = sum(1 for r in results if not r["fell"] and abs(r["dx_m"] - 1.0) <= 0.1)
                    print(f"  => moveTo(1, 0, 0) ended within 0.1 m without a fall in {ok} of {runs}")
                else:
                    ok = sum(1 for r in results if not r["fell"] and r["distance_m"] >= 1.0)
                    print(f"  => CPG walked >= 1.0 m in 20 s without a fall in {ok} of {runs}")
        finally:
            if burner is not None:
                burner.kill()
                burner.wait()


if __name__ == "__main__":
    main()
