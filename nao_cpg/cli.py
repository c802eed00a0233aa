"""The ``nao-cpg`` command: runs the pipeline as a graph of node processes.

    nao-cpg demo      start the sim node, watch the robot stand, write a picture (the README's main job)
    nao-cpg picture   render the robot standing to a PNG (no display needed)
    nao-cpg urdf      regenerate urdf/nao.urdf from the facts (--check: fail if it is stale)
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def _demo(args) -> int:
    import rclpy
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Bool

    from nao_cpg.graph import NodeGraph
    from nao_cpg.sim.picture import write_picture

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with NodeGraph(domain_id=args.domain_id, workdir=out / "graph") as graph:
        print(f"[demo] starting sim_node on ROS_DOMAIN_ID={graph.domain_id} (discovery: localhost only)")
        sim = graph.start("sim_node", params={"real_time_factor": args.real_time_factor})
        os.environ.update({k: graph.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        rclpy.init()
        node = rclpy.create_node("nao_cpg_demo")
        state = {"odom": None, "fallen": False}
        node.create_subscription(Odometry, "odom", lambda m: state.__setitem__("odom", m), 10)
        node.create_subscription(Bool, "fallen", lambda m: state.__setitem__("fallen", m.data), 10)
        try:
            wall0, first, last_print, z0 = time.monotonic(), None, -1.0, None
            while True:
                rclpy.spin_once(node, timeout_sec=0.1)
                if sim.poll() is not None:
                    print(graph.log("sim_node"), file=sys.stderr)
                    print(f"[demo] sim_node exited with code {sim.returncode}", file=sys.stderr)
                    return 1
                msg = state["odom"]
                if msg is None:
                    if time.monotonic() - wall0 > 30:
                        print("[demo] no odometry from sim_node within 30 s", file=sys.stderr)
                        return 1
                    continue
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                z = msg.pose.pose.position.z
                first = t if first is None else first
                z0 = z if z0 is None and t - first >= 1.0 else z0
                if t - last_print >= 2.0:
                    print(f"[demo] t={t:6.2f} s  torso z={z:.4f} m  fallen={state['fallen']}")
                    last_print = t
                if t - first >= args.seconds:
                    break
            wall = time.monotonic() - wall0
            drift = (z - z0) * 1000 if z0 is not None else float("nan")
            print(f"[demo] stood {t - first:.1f} s of sim time in {wall:.1f} s wall; torso height {z:.4f} m, "
                  f"drift {drift:+.2f} mm; fallen: {state['fallen']}")
        finally:
            node.destroy_node()
            rclpy.shutdown()
    png = write_picture(out / "nao_standing.png")
    print(f"[demo] picture: {png}")
    return 1 if state["fallen"] else 0


def _picture(args) -> int:
    from nao_cpg.sim.picture import write_picture
    print(write_picture(Path(args.output), posture=args.posture))
    return 0


def _urdf(args) -> int:
    from nao_cpg.model import urdf
    return urdf.main(["--check"] if args.check else [])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="nao-cpg", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="start the sim, watch the robot stand, write a picture")
    demo.add_argument("--output", default="out", help="output folder (default: out)")
    demo.add_argument("--seconds", type=float, default=10.0, help="sim seconds to watch (default 10)")
    demo.add_argument("--real-time-factor", type=float, default=0.0, help="0 = as fast as possible")
    demo.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: one of its own)")
    demo.set_defaults(func=_demo)
    pic = sub.add_parser("picture", help="render the robot to a PNG")
    pic.add_argument("--output", default="docs/nao_standing.png")
    pic.add_argument("--posture", default="StandInit")
    pic.set_defaults(func=_picture)
    ur = sub.add_parser("urdf", help="regenerate urdf/nao.urdf from the facts")
    ur.add_argument("--check", action="store_true", help="exit 1 if the committed file is stale")
    ur.set_defaults(func=_urdf)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("[nao-cpg] interrupted; every process it started has been stopped", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
