"""The benchmark's trivial controller as a ROS process: answers every joint_states with the
setAngles command of ``bench_sim.TrivialController`` (stamped like the state it answers, as lockstep
wants), and after ``episode_s`` of sim time prints the wall time it took as JSON and exits.

    python bench/lockstep_controller.py EPISODE_S
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from bench_sim import TrivialController
from nao_cpg.nodes import messages as m
from nao_cpg.nodes.common import make_executor
from nao_cpg.stamps import stamp_seconds


def main() -> int:
    episode_s = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    ctl = TrivialController()
    rclpy.init()
    node = rclpy.create_node("lockstep_controller")
    pub = node.create_publisher(JointTrajectory, "joint_trajectory", 10)
    run = {"t0": None, "wall0": 0.0, "t": 0.0, "ticks": 0}

    def on_state(msg: JointState) -> None:
        t = stamp_seconds(msg.header.stamp)
        if run["t0"] is None:
            run["t0"], run["wall0"] = t, time.perf_counter()
        pub.publish(m.set_angles_msg(t, ctl.names, ctl.targets(t - run["t0"])))
        run["t"], run["ticks"] = t, run["ticks"] + 1

    node.create_subscription(JointState, "joint_states", on_state, 10)
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and (run["t0"] is None or run["t"] - run["t0"] < episode_s):
            executor.spin_once(timeout_sec=0.5)
    except KeyboardInterrupt:
        return 1
    wall = time.perf_counter() - run["wall0"]
    print(json.dumps({"sim_s": run["t"] - run["t0"], "wall_s": wall, "ticks": run["ticks"]}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
