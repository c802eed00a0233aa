"""How fast the pybullet NAO runs in-process, and what our layer costs over the bare physics step.

    python bench/bench_sim.py [--episode-s 10] [--repeats 3]

For each (physics_hz, control_hz) it measures, on one core, in one run (no pass/fail):

1. bare:       ``p.stepSimulation`` in a loop on the loaded NaoSim world, robot standing
               (the motors hold StandInit as ``reset`` left them; nothing is read or commanded);
2. in-process: NaoSim with a trivial controller that every control tick reads ``joint_state()``,
               ``torso()``, ``imu()``, ``fsr()``, ``cop()``, ``com()`` and sends ``set_angles`` for the
               10 leg joints (StandInit) and both ShoulderPitch (StandInit + a small sine);
3. the ratio of our wall time per physics step over the bare one;
4. where a control tick's time goes, from a second, instrumented episode (timers around NaoSim's
   per-step reference generation / motor command / sensing; physics = the rest of ``tick()``).

Numbers are measurements of this machine, printed as a table; the issue's target is >= 6x real time
in-process. Each episode is a function returning a dict, so other modes (e.g. a sim_node process driven
in lockstep by a controller process) can be added next to ``run_in_process`` and printed by ``main``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import pybullet as p

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the source tree's nao_cpg

from nao_cpg import model  # noqa: E402
from nao_cpg.sim.world import NaoSim  # noqa: E402

CONFIGS = ((240, 120), (200, 100))  # (physics_hz, control_hz): the issue's 240 Hz, the package default
ARM_JOINTS = ("LShoulderPitch", "RShoulderPitch")
ARM_AMPLITUDE_RAD = 0.2
ARM_FREQUENCY_HZ = 0.5
TARGET_RTF = 6.0


class TrivialController:
    """StandInit on the legs, a slow sine on the shoulders; reads every sensor each tick."""

    def __init__(self):
        stand = model.posture("StandInit")
        self.names = list(model.LEG_JOINTS) + list(ARM_JOINTS)
        self.legs = [stand[n] for n in model.LEG_JOINTS]
        self.arms = [stand[n] for n in ARM_JOINTS]

    def read(self, sim: NaoSim):
        q, dq, tau = sim.joint_state()
        return q, dq, tau, sim.torso(), sim.imu(), sim.fsr(), sim.cop(), sim.com()

    def targets(self, now_s: float) -> list[float]:
        wave = ARM_AMPLITUDE_RAD * math.sin(2 * math.pi * ARM_FREQUENCY_HZ * now_s)
        return self.legs + [a + wave for a in self.arms]

    def command(self, sim: NaoSim, now_s: float) -> None:
        sim.set_angles(self.names, self.targets(now_s))


def run_bare(physics_hz: int, control_hz: int, episode_s: float) -> dict:
    """``p.stepSimulation`` alone on the NaoSim world, robot standing."""
    with NaoSim(physics_hz=physics_hz, control_hz=control_hz) as sim:
        steps = int(round(episode_s * physics_hz))
        client = sim.client
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=client)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        torso_z = p.getBasePositionAndOrientation(sim.robot, physicsClientId=client)[0][2]
    return {"mode": "bare", "physics_hz": physics_hz, "control_hz": control_hz, "episode_s": episode_s,
            "steps": steps, "wall_s": wall, "cpu_s": cpu, "steps_per_s": steps / wall,
            "rtf": episode_s / wall, "torso_com_z_m": torso_z}


def run_in_process(physics_hz: int, control_hz: int, episode_s: float) -> dict:
    """One episode of NaoSim driven in-process by ``TrivialController``: wall time, steps/s, RTF."""
    ctl = TrivialController()
    with NaoSim(physics_hz=physics_hz, control_hz=control_hz) as sim:
        ticks = int(round(episode_s * control_hz))
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(ticks):
            ctl.read(sim)
            ctl.command(sim, sim.time)
            sim.tick()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        steps, fallen, torso_z = sim.step_count, sim.fallen, float(sim.torso().position[2])
    return {"mode": "in-process", "physics_hz": physics_hz, "control_hz": control_hz, "episode_s": episode_s,
            "ticks": ticks, "steps": steps, "wall_s": wall, "cpu_s": cpu, "steps_per_s": steps / wall,
            "ticks_per_s": ticks / wall, "rtf": episode_s / wall, "fallen": fallen, "torso_z_m": torso_z}


def run_over_ros(physics_hz: int, control_hz: int, episode_s: float) -> dict:
    """The same episode with sim_node as a process in lockstep (real_time_factor 0) and the same
    controller in another process (``lockstep_controller.py``), over DDS on a domain of its own."""
    import json
    import subprocess

    from nao_cpg.graph import NodeGraph

    with NodeGraph() as graph:
        sim = graph.start("sim_node", params={"physics_hz": physics_hz, "control_hz": control_hz,
                                              "lockstep": True, "real_time_factor": 0.0,
                                              "lockstep_timeout_s": 2.0})
        env = dict(graph.env, PYTHONPATH=str(Path(__file__).resolve().parent))
        ctl = subprocess.run([sys.executable, str(Path(__file__).with_name("lockstep_controller.py")),
                              str(episode_s)], env=env, capture_output=True, text=True, timeout=600)
        alive = sim.poll() is None
        log = graph.log("sim_node")
    if ctl.returncode != 0 or not alive:
        raise RuntimeError(f"ROS episode failed: controller rc={ctl.returncode} {ctl.stderr[-2000:]}\n{log[-2000:]}")
    result = json.loads(ctl.stdout.strip().splitlines()[-1])
    ticks = result["ticks"]
    return {"mode": "ros-lockstep", "physics_hz": physics_hz, "control_hz": control_hz, "episode_s": episode_s,
            "ticks": ticks, "wall_s": result["wall_s"], "ticks_per_s": ticks / result["wall_s"],
            "steps_per_s": ticks * (physics_hz // control_hz) / result["wall_s"],
            "rtf": result["sim_s"] / result["wall_s"], "timeouts": log.count("lockstep: no command")}


def _timed(fn, bucket: dict, key: str):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            bucket[key] += time.perf_counter() - t
    return wrapper


SENSORS = ("joint_state", "torso", "imu", "fsr", "cop", "com")


def run_split(physics_hz: int, control_hz: int, episode_s: float) -> dict:
    """The in-process episode with timers: seconds per control tick in each part.

    Inside ``tick()`` the instance's ``commander.advance``, ``_drive`` and ``_sense`` are wrapped with
    timers (the wrappers cost a few hundred ns per call, so this episode runs a little slower than
    ``run_in_process``); physics is what remains of ``tick()``.
    The controller's reads are timed one getter at a time.
    """
    ctl = TrivialController()
    acc = dict.fromkeys(("ctl_command", "tick", "advance", "drive", "sense", *SENSORS), 0.0)
    with NaoSim(physics_hz=physics_hz, control_hz=control_hz) as sim:
        sim.commander.advance = _timed(sim.commander.advance, acc, "advance")
        sim._drive = _timed(sim._drive, acc, "drive")
        sim._sense = _timed(sim._sense, acc, "sense")
        getters = [(name, _timed(getattr(sim, name), acc, name)) for name in SENSORS]
        ticks = int(round(episode_s * control_hz))
        clock = time.perf_counter
        t_start = clock()
        for _ in range(ticks):
            for _, getter in getters:  # what TrivialController.read does, one timer per getter
                getter()
            t1 = clock()
            ctl.command(sim, sim.time)
            t2 = clock()
            sim.tick()
            t3 = clock()
            acc["ctl_command"] += t2 - t1
            acc["tick"] += t3 - t2
        wall = clock() - t_start
        fallen = sim.fallen
    parts = {
        "physics: stepSimulation": acc["tick"] - acc["advance"] - acc["drive"] - acc["sense"],
        "commands: controller + set_angles": acc["ctl_command"],
        "commands: reference advance (each step)": acc["advance"],
        "commands: motor command _drive (each step)": acc["drive"],
        "sensors: tick-end _sense": acc["sense"],
        **{f"sensors: controller reads {name}()": acc[name] for name in SENSORS},
    }
    parts["loop and timers"] = wall - sum(parts.values())
    return {"mode": "split", "physics_hz": physics_hz, "control_hz": control_hz, "ticks": ticks,
            "wall_s": wall, "per_tick_s": {k: v / ticks for k, v in parts.items()}, "fallen": fallen}


def _groups(per_tick: dict) -> dict:
    out = {}
    for name, seconds in per_tick.items():
        group = name.split(":")[0] if ":" in name else "other"
        out[group] = out.get(group, 0.0) + seconds
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="In-process speed of the pybullet NAO (prints a table).")
    parser.add_argument("--episode-s", type=float, default=10.0, help="sim time per episode (%(default)s)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="episodes per mode and rates, interleaved; the best (least wall time) is "
                             "reported, all RTFs are listed (%(default)s)")
    args = parser.parse_args(argv)
    print(f"NaoSim in-process bench: {args.repeats} x {args.episode_s:g} s sim time per mode and rates, "
          f"pybullet DIRECT, one process, python {sys.version.split()[0]}")
    runs = {cfg: {"bare": [], "in-process": []} for cfg in CONFIGS}
    for _ in range(max(1, args.repeats)):  # interleaved, so a slow spell of the machine hits all modes
        for physics_hz, control_hz in CONFIGS:
            runs[(physics_hz, control_hz)]["bare"].append(run_bare(physics_hz, control_hz, args.episode_s))
            runs[(physics_hz, control_hz)]["in-process"].append(run_in_process(physics_hz, control_hz, args.episode_s))
    splits = {cfg: run_split(*cfg, args.episode_s) for cfg in CONFIGS}
    ros_cfg = CONFIGS[-1]  # the package default, 100 Hz control
    ros = []
    for _ in range(max(1, args.repeats)):
        ros.append(run_over_ros(*ros_cfg, args.episode_s))
        runs[ros_cfg]["in-process"].append(run_in_process(*ros_cfg, args.episode_s))

    print()
    print("steps/s and RTF of the best episode (least wall time); cost = our time per physics step over the bare")
    print("step's, from the best wall times and from CPU time (process_time, less sensitive to other load)")
    print(f"{'physics/control Hz':>18}  {'bare steps/s':>12}  {'bare RTF':>8}  {'ours steps/s':>12}  "
          f"{'ours RTF':>8}  {'RTF >= 6':>8}  {'cost wall':>9}  {'cost CPU':>8}  {'fallen':>6}  ours RTF, all episodes")
    for (physics_hz, control_hz), modes in runs.items():
        bare = min(modes["bare"], key=lambda r: r["wall_s"])
        ours = min(modes["in-process"], key=lambda r: r["wall_s"])
        cost_wall = bare["steps_per_s"] / ours["steps_per_s"]
        cost_cpu = (ours["cpu_s"] / ours["steps"]) / (bare["cpu_s"] / bare["steps"])
        fallen = any(r["fallen"] for r in modes["in-process"])
        all_rtf = " ".join(f"{r['rtf']:.2f}" for r in modes["in-process"])
        print(f"{physics_hz:>9}/{control_hz:<8}  {bare['steps_per_s']:>12.0f}  {bare['rtf']:>7.2f}x  "
              f"{ours['steps_per_s']:>12.0f}  {ours['rtf']:>7.2f}x  {'yes' if ours['rtf'] >= TARGET_RTF else 'no':>8}  "
              f"{cost_wall:>8.2f}x  {cost_cpu:>7.2f}x  {str(fallen):>6}  {all_rtf}")

    best_ros = min(ros, key=lambda r: r["wall_s"])
    best_in = min(runs[ros_cfg]["in-process"], key=lambda r: r["wall_s"])
    print()
    print(f"over ROS at {ros_cfg[0]}/{ros_cfg[1]} Hz: sim_node process in lockstep + controller process "
          f"(one-tick command delay, overlapping the DDS round trip with the physics)")
    print(f"  ROS lockstep: {best_ros['ticks_per_s']:.0f} ticks/s, RTF {best_ros['rtf']:.2f}x, "
          f"wall {best_ros['wall_s']:.2f} s for {args.episode_s:g} s; lockstep timeouts {best_ros['timeouts']} "
          f"(a timeout before the controller's first state is outside its timing)")
    print(f"  in-process:   {best_in['ticks_per_s']:.0f} ticks/s, RTF {best_in['rtf']:.2f}x, "
          f"wall {best_in['wall_s']:.2f} s")
    print(f"  ROS / in-process wall time: {best_ros['wall_s'] / best_in['wall_s']:.2f}x (target <= 1.3x); "
          "all ROS RTFs: " + " ".join(f"{r['rtf']:.2f}" for r in ros))

    for (physics_hz, control_hz), split in splits.items():
        per_tick = split["per_tick_s"]
        total = sum(per_tick.values())
        print()
        print(f"per control tick at {physics_hz}/{control_hz} Hz ({physics_hz // control_hz} physics steps/tick; "
              f"instrumented episode {total * 1e6:.0f} us/tick = {1 / (total * control_hz):.2f}x real time, "
              f"fallen {split['fallen']}):")
        for name, seconds in per_tick.items():
            print(f"  {name:<44} {seconds * 1e6:>8.1f} us  {100 * seconds / total:>5.1f} %")
        groups = "  ".join(f"{g} {100 * s / total:.0f} %" for g, s in _groups(per_tick).items())
        print(f"  {'total by kind:':<44} {groups}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
