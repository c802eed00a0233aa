"""How much of what the sim publishes recorder_node gets into the bag, and at what cost.

    python bench/bench_recorder.py [--seconds 10] [--rtf 0 1] [--storage mcap] [--counter]

For each real_time_factor, on a DDS domain of its own: sim_node (100 Hz control, all its topics) and
recorder_node (the default 7 topics) as processes; this process calls ``~/start``, waits
``--seconds`` of wall time, calls ``~/stop`` and reads the bag back. It prints (no pass/fail):

- sim ticks: the ticks the sim published while the bag was open = the span of the bag's
  joint_states stamps / 10 ms + 1 (every topic but joint_trajectory is published once per tick);
  with ``--counter`` also what a parallel raw subscription in this process counted on ``clock``;
- per topic (``--topics sim``: all 8 the sim publishes every tick, and joint_trajectory, which
  nobody publishes here): messages in the bag, expected (= sim ticks), dropped = expected - in bag, and the
  largest gap between consecutive stamps (in ticks; 1 = none missing);
- written msgs/s (bag messages / wall s of the recording), sim speed (sim s / wall s), and the
  recorder's CPU use (user+system time from /proc over the recording / wall time).
Nothing else should run: on 2 cores, sim (1 core at rtf 0), recorder and this process compete.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the source tree's nao_cpg

from nao_cpg import bag  # noqa: E402
from nao_cpg.graph import NodeGraph  # noqa: E402

TICK_S = 0.01
STAMPED = ("joint_states", "odom", "imu", "cop", "com")
SIM_TOPICS = ["joint_states", "joint_trajectory", "odom", "imu", "cop", "com", "fsr", "fallen", "clock"]


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(rtf: float, seconds: float, storage: str, counter: bool, topics: list[str], workdir: Path) -> dict:
    with NodeGraph(workdir=workdir / f"rtf_{rtf:g}") as graph:
        os.environ.update({k: graph.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                     "ROS_LOG_DIR", "AMENT_PREFIX_PATH")})
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import Trigger

        graph.start("sim_node", params={"real_time_factor": float(rtf)})
        rec = graph.start("recorder_node", params={"output_dir": str(graph.workdir / "bags"), "storage": storage,
                                                 "topics": topics})
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=[])
        node = rclpy.create_node("bench_recorder", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        clock = {"n": 0, "on": False}

        def on_clock(_):
            if clock["on"]:
                clock["n"] += 1
        if counter:
            node.create_subscription(Clock, "clock", on_clock, 1000, raw=True)

        def call(srv: str) -> str:
            cli = node.create_client(Trigger, srv)
            deadline = time.monotonic() + 60
            while not cli.service_is_ready():
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{srv} not available:\n{graph.log('recorder_node')[-2000:]}")
                ex.spin_once(timeout_sec=0.1)
            fut = cli.call_async(Trigger.Request())
            while not fut.done():
                ex.spin_once(timeout_sec=0.1)
            node.destroy_client(cli)
            if not fut.result().success:
                raise RuntimeError(f"{srv}: {fut.result().message}")
            return fut.result().message

        # wait for the sim to run and the recorder to have matched its publishers
        deadline = time.monotonic() + 60
        while node.count_publishers("joint_states") == 0 or node.count_subscribers("joint_states") == 0:
            if time.monotonic() > deadline:
                raise RuntimeError("sim_node / recorder_node did not come up")
            ex.spin_once(timeout_sec=0.1)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)

        call("recorder_node/start")
        clock["on"] = True
        w0, c0 = time.monotonic(), cpu_s(rec.pid)
        while time.monotonic() - w0 < seconds:
            ex.spin_once(timeout_sec=0.05)
        wall, cpu = time.monotonic() - w0, cpu_s(rec.pid) - c0
        msg = call("recorder_node/stop")
        clock["on"] = False
        ex.shutdown()
        node.destroy_node()
        ctx.shutdown()
    path = msg.split()[1].rstrip(":")
    info = bag.info(path)
    js = bag.joint_states(path)
    span = js.t[-1] - js.t[0]
    ticks = int(round(span / TICK_S)) + 1
    topics = {}
    for name, ti in info.topics.items():
        short = name.rsplit("/", 1)[1]
        gap = None
        if short in STAMPED:
            t = bag.read_topic(path, short).t
            inside = t[(t >= js.t[0] - 1e-6) & (t <= js.t[-1] + 1e-6)]
            gap = int(round(max(np.diff(inside).max(), TICK_S) / TICK_S)) if len(inside) > 1 else None
        topics[short] = (ti.count, gap)
    return {"rtf": rtf, "storage": storage, "wall_s": wall, "sim_s": span, "ticks": ticks,
            "clock_counted": clock["n"] if counter else None, "topics": topics, "messages": info.message_count,
            "cpu": cpu / wall, "bag_mb": sum(f.stat().st_size for f in Path(path).iterdir()) / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="wall seconds recorded per configuration")
    ap.add_argument("--rtf", type=float, nargs="+", default=[0.0, 1.0], help="sim real_time_factor(s)")
    ap.add_argument("--storage", default="mcap", choices=bag.STORAGES)
    ap.add_argument("--counter", action="store_true", help="also count clock messages in this process")
    ap.add_argument("--topics", choices=("sim", "default"), default="sim",
                    help="record every topic of the sim (8 published at 100 Hz + joint_trajectory) or "
                         "recorder_node's default 7")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        topics = SIM_TOPICS if args.topics == "sim" else list(bag.DEFAULT_TOPICS)
        results = [run(rtf, args.seconds, args.storage, args.counter, topics, Path(tmp)) for rtf in args.rtf]
    print(f"\nrecorder_node, {args.storage}, {args.seconds:g} s wall per run, 100 Hz control, topics: "
          f"{', '.join(topics)}\n")
    print("| rtf | sim speed | sim ticks | clock counted here | bag msgs | written msgs/s | recorder CPU | bag MB |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        counted = r["clock_counted"] if r["clock_counted"] is not None else "-"
        print(f"| {r['rtf']:g} | {r['sim_s'] / r['wall_s']:.2f}x | {r['ticks']} | {counted} "
              f"| {r['messages']} | {r['messages'] / r['wall_s']:.0f} | {100 * r['cpu']:.0f} % | {r['bag_mb']:.1f} |")
    print("\n| rtf | topic | in bag | expected | dropped | drop rate | largest gap (ticks) |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        for topic, (count, gap) in sorted(r["topics"].items()):
            if topic == "joint_trajectory":
                continue
            exp = r["ticks"]
            print(f"| {r['rtf']:g} | {topic} | {count} | {exp} | {exp - count} | {100 * (exp - count) / exp:.2f} % "
                  f"| {gap if gap is not None else '-'} |")


if __name__ == "__main__":
    main()
