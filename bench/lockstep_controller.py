"""A trivial controller process for the lockstep benchmark: answers every joint_states with a
setAngles command (StandInit legs, a slow sine on the arms) stamped like the state it answers, and
exits after ``episode_s`` of sim time, printing the wall time it took as JSON."""
from __future__ import annotations

import json
import math
import sys
import time

import rclpy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import model
from nao_cpg.nodes import messages as m

ARM = ("LShoulderPitch", "RShoulderPitch")


def command_for(t: float) -> tuple[list[str], list[float]]:
    """What the benchmark's controller sends at sim time ``t`` (also used in-process)."""
    stand = model.posture("StandInit")
    names = list(model.LEG_JOINTS) + list(ARM)
    angles = [stand[n] for n in model.LEG_JOINTS] + [stand[a] + 0.3 * math.sin(2 * math.pi * 0.5 * t) for a in ARM]
    return names, angles


def main() -> int:
    episode_s = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    rclpy.init()
    node = rclpy.create_node("lockstep_controller")
    pub = node.create_publisher(JointTrajectory, "joint_trajectory", 10)
    state = {"t0": None, "wall0": None, "t": 0.0, "ticks": 0}

    def on_state(msg: JointState) -> None:
        t = m.seconds(msg.header.stamp)
        if state["t0"] is None:
            state["t0"], state["wall0"] = t, time.perf_counter()
        names, angles = command_for(t - state["t0"])
        cmd = m.set_angles_msg(t, names, angles)
        pub.publish(cmd)
        state["t"], state["ticks"] = t, state["ticks"] + 1

    node.create_subscription(JointState, "joint_states", on_state, 10)
    try:
        while rclpy.ok() and (state["t0"] is None or state["t"] - state["t0"] < episode_s):
            rclpy.spin_once(node, timeout_sec=0.5)
    except KeyboardInterrupt:
        return 1
    wall = time.perf_counter() - state["wall0"]
    print(json.dumps({"sim_s": state["t"] - state["t0"], "wall_s": wall, "ticks": state["ticks"]}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
