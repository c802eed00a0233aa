"""cpg_node: the CPG of adaptive Hopf oscillators as a ROS 2 node (see docs/contract.md, "cpg_node").

``~/learn`` reads the teaching signal of ``joints`` from ``teach_bag`` (``nao_cpg.cpg.teach``),
learns it with the current parameters (eqs. 3.21-3.25) and writes ``model_file``; ``~/start``
walks: every ``joint_states`` from the sim is answered with the next angles of the ``Walker`` (from
the measured posture into the gait, then the network's reproduction, eqs. 3.26-3.28) as a one-point
JointTrajectory reached in one tick and stamped like the state (lockstep-friendly); ``~/output``
carries Q of the network. Only the newest state is kept: behind the sim, the node skips the states
it missed and the network advances by the sim time they spanned. Idle, it answers with an empty
JointTrajectory (commands nothing). ``~/stop`` holds the posture; ``~/reset`` returns the network to
its learned state. When ``fallen`` turns true the walk stops; ``~/start`` is refused until a reset
stands the robot up. Parameters changed with ``set_parameters`` take effect at the next learn or start.

``cmd_vel`` (geometry_msgs/Twist: linear.x, angular.z) steers the walker through the calibration
stored in the model (``nao-cpg calibrate``): it sets the walker's inputs (``nao_cpg.cpg.drive``),
ramped in over ``settle_cycles`` gait cycles; a command while idle starts the walk, 0, 0 fades the
swing out and the robot stands. ``body_tau`` > 0 gives the joints one rhythm (``HopfCpg.form_body``);
``heading_kp`` > 0 holds the heading from ``imu``, tracking cmd_vel's wz; ``phase_reset`` > 0 resets the rhythm at
each foot contact seen on ``fsr``; ``balance_pitch``, ``balance_roll`` > 0 move the ankles against what the
``imu`` gyro shows beyond the gait's own sway (``nao_cpg.cpg.feedback``).
"""
from __future__ import annotations

import struct
import time
from pathlib import Path

import numpy as np

from geometry_msgs.msg import Twist
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float32MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import cdr, cpg
from nao_cpg.cpg.calibration import STOP, Calibration
from nao_cpg.cpg.drive import RANGES, Drive
from nao_cpg.cpg.network import warm_up
from nao_cpg.cpg.walker import Feedback, Senses, Walker
from nao_cpg.cpg.teach import SOURCES, teaching_signal
from nao_cpg.files import package_file
from nao_cpg.geometry import yaw_of_quaternion
from nao_cpg.model import WALK_JOINTS
from nao_cpg.nodes.ahead import Ahead
from nao_cpg.stamps import seconds
from nao_cpg.nodes.common import (LATCHED, NEWEST, STREAM, ParameterError, ParameterTable, StatePublisher, declare,
                                  number, run_node, spin_until_shutdown)

#: the walker's feedback settings (``nao_cpg.cpg.walker.Feedback``) that are node parameters
#: a balance reflex on senses this old (s) walks differently from the in-process walker (docs/cpg.md)
LATE_REFLEX_S = 0.05
SENSES_MATCH_S = 1.0  # the longest a start waits for the sim's imu / fsr publisher to match a new subscription
FEEDBACK_FIELDS = ("body_tau", "heading_kp", "heading_ki", "phase_reset", "balance_pitch", "balance_roll")
#: CpgParameters fields that are node parameters (the thesis' symbols keep their names)
CPG_FIELDS = ("n_oscillators", "epsilon", "eta", "gamma", "mu", "tau", "coupling", "phase_reference", "init",
              "init_phase", "reproduction", "offset_rate", "integration_hz")


class CpgNode(Node):
    def __init__(self):
        super().__init__("cpg_node")
        rate, autostart = self._declare_parameters()
        self.dt = 1.0 / rate
        warm_up()  # before the first joint_states: a lockstep sim would step on while the kernel loads
        self.learned: cpg.HopfCpg | None = None  # the network as learned (or loaded)
        self._signal = None  # (key, TeachingSignal) of the last learn
        self._learned_from = None  # what the last learn learned from (bag, joints, parameters, budget, file)
        self.walker: Walker | None = None
        self.measured: dict[str, float] = {}
        self.fallen = False
        self.target: Drive | None = None  # the inputs cmd_vel asked for (None: neutral)
        self.wz = 0.0  # the commanded turn rate (rad/s), what the heading hold tracks
        self.imu: tuple[float, np.ndarray] | None = None  # yaw, gyro
        self.imu_t = 0.0  # the IMU reading's stamp (sim s)
        self.fsr: np.ndarray | None = None
        self.start_pending = False
        self._connect()
        self.set_running(None)
        if autostart:
            self._autostart()

    def _declare_parameters(self) -> tuple[int, bool]:
        """Every parameter, checked (ParameterError names a bad one): (rate_hz, autostart)."""
        defaults = cpg.CpgParameters()
        declare(self, "model_file", "", "learned CPG state (YAML): written by ~/learn, read by ~/start", False)
        declare(self, "teach_bag", "", "rosbag2 bag of the reference walk to learn from "
                                       "('' = the shipped data/reference_walk)", False)
        declare(self, "teach_source", "joint_trajectory", "joint_trajectory (the walk's commands) or "
                                                          "joint_states (the measured angles, as the thesis)", False)
        declare(self, "joints", list(WALK_JOINTS), "the joints the CPG learns and drives", False)
        rate = declare(self, "rate_hz", 100, "the sim's control rate: one command per joint_states")
        for name in CPG_FIELDS:
            declare(self, name, getattr(defaults, name), f"CpgParameters.{name} (see nao_cpg.cpg.parameters)", False)
        declare(self, "max_learning_s", 200.0, "learning time limit (s of teaching signal)", False)
        declare(self, "move_s", 1.0, "start: seconds from the measured posture to the learned means", False)
        declare(self, "ramp_cycles", 2.0, "start: gait cycles over which the swing fades in", False)
        self.params = ParameterTable(self)
        self.params.declare("lookahead_s", 0.3, "start: each command plans this far ahead (s), so a late "
                            "command does not stall the robot; the walker's feedback acts on senses this old "
                            "(for the balance reflexes: 0 in lockstep, a few ticks in real time)", False,
                            number(0.0, 2.0))
        self.params.declare("body_tau", 0.0, "start: the body rhythm's pull on every joint (1/s; 0 = each joint "
                            "on its own, as the thesis; 4 brings a pushed gait back together)", False,
                            number(0.0, 50.0))
        self.params.declare("settle_cycles", 1.0, "a cmd_vel change ramps in over this many gait cycles", False,
                            number(1.0, 20.0))
        self.params.declare("heading_kp", 0.0, "start: heading hold from the IMU yaw through the turn input, "
                            "per rad of error (0 = off, the open-loop CPG; 1 holds a straight walk)", False,
                            number(0.0, 20.0))
        self.params.declare("heading_ki", 0.2, "start: the heading hold's integral gain (per rad s)", False,
                            number(0.0, 20.0))
        self.params.declare("phase_reset", 0.0, "start: at each foot contact (fsr) the body rhythm moves by this "
                            "fraction of its error (0 = off; needs body_tau > 0)", False, number(0.0, 1.0))
        for axis in ("pitch", "roll"):
            self.params.declare(f"balance_{axis}", 0.0, f"start: ankle {axis} per rad/s of the torso's {axis} rate "
                                "beyond the gait's own at that phase (imu; 0 = off; 0.02-0.08 tried: a small "
                                "effect, docs/cpg.md)",
                                False, number(0.0, 1.0))
        for name, (low, high) in RANGES.items():
            self.params.declare(name, getattr(Drive(), name), f"the walker's input {name} (nao_cpg.cpg.drive; "
                                f"neutral {getattr(Drive(), name):g}): set at run time, it ramps in like a cmd_vel",
                                False, number(low, high))
        self.add_on_set_parameters_callback(self.params.refuse)
        self.add_post_set_parameters_callback(self._on_parameters)
        autostart = declare(self, "autostart", False, "walk at once: with model_file, or learned from teach_bag "
                            "(and saved to model_file) when model_file does not exist")
        if rate <= 0:
            raise ParameterError(f"rate_hz must be > 0, got {rate}")
        try:
            self.cpg_parameters()
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        if self.get_parameter("teach_source").value not in SOURCES:
            raise ParameterError(f"teach_source must be one of {', '.join(SOURCES)}, "
                                 f"got {self.get_parameter('teach_source').value!r}")
        return rate, autostart

    def _connect(self) -> None:
        self.pub_cmd = self.create_publisher(JointTrajectory, "joint_trajectory", STREAM)
        self.pub_output = self.create_publisher(JointState, "~/output", STREAM)
        self.running = StatePublisher(self, "~/running")
        self.create_subscription(JointState, "joint_states", self._on_state, NEWEST, raw=True)
        self.create_subscription(Bool, "fallen", self._on_fallen, LATCHED)
        self.create_subscription(Twist, "cmd_vel", self._on_cmd_vel, 10)
        self.sensed: dict[str, object] = {}  # imu, fsr: subscribed once a walk's feedback reads them
        for name, call in (("learn", self.learn), ("start", self.start), ("stop", self.stop), ("reset", self.reset)):
            self.create_service(Trigger, f"~/{name}", self._service(call))

    def _autostart(self) -> None:
        """autostart: load model_file (learned first from teach_bag when there is none) and walk at
        the first joint_states."""
        model_file = self.get_parameter("model_file").value
        if not model_file or not Path(model_file).exists():
            learned, message = self.learn()
            if not learned:
                raise ParameterError(f"autostart: {message}")
            self.get_logger().info(message)
        try:
            self.load()
        except ValueError as exc:
            raise ParameterError(f"autostart: {exc}") from None
        self.start_pending = True

    # ------------------------------------------------------------------ parameters and services
    def cpg_parameters(self) -> cpg.CpgParameters:
        return cpg.CpgParameters(**{n: self.get_parameter(n).value for n in CPG_FIELDS})

    def _service(self, action):
        def callback(request, response):
            response.success, response.message = action()
            self.report(response.success, response.message)
            return response
        return callback

    def report(self, ok: bool, message: str) -> None:
        if ok:
            self.get_logger().info(message)
        else:
            self.get_logger().error(message)

    def set_running(self, walker: Walker | None) -> None:
        self.walker = walker
        self.running.set(walker is not None)

    def _on_fallen(self, msg: Bool) -> None:
        was, self.fallen = self.fallen, msg.data
        if self.fallen and not was and (self.walker is not None or self.start_pending):
            self.get_logger().warning("the robot has fallen: the CPG stopped (~/start again after reset_simulation)")
        if self.fallen:
            self.start_pending = False
            self.set_running(None)

    def learn(self) -> tuple[bool, str]:
        p = {n: self.get_parameter(n).value for n in ("teach_bag", "teach_source", "joints", "model_file",
                                                      "max_learning_s")}
        wall = time.perf_counter()
        try:
            params = self.cpg_parameters()
            teach_bag = p["teach_bag"] or package_file("data/reference_walk")  # FileNotFoundError: none shipped
            signal = self.teaching_signal(teach_bag, tuple(p["joints"]), p["teach_source"])
            learned_from = (self._signal[0], params, p["max_learning_s"], p["model_file"])
            if self.learned is not None and learned_from == self._learned_from:
                # learning is deterministic: the same inputs give the network it has (a GA over the
                # walker's inputs learns once, not once per episode)
                self.stop()
                return True, f"learned {len(signal.joints)} joints from {signal.bag} already, with these parameters"
            net, log = cpg.learn(signal.t, signal.q, params, fundamental_hz=signal.fundamental_hz,
                                 stop=cpg.StopRule(max_time_s=p["max_learning_s"]), joints=signal.joints,
                                 source=signal.bag)
            if p["model_file"]:
                cpg.save(net, p["model_file"])
        except (ValueError, cpg.CpgDiverged, OSError) as exc:
            return False, f"learn failed: {exc}"
        self.stop()
        self.learned, self._learned_from = net, learned_from
        worst = float(log.rms_error[-1].max()) if len(log.rms_error) else float("nan")
        saved = f"; saved to {p['model_file']}" if p["model_file"] else ""
        return True, (f"learned {len(signal.joints)} joints x {params.n_oscillators} oscillators from "
                      f"{signal.bag} ({p['teach_source']}, {signal.cycles} cycles of {signal.period_s:.3f} s): "
                      f"{log.learning_s:.0f} s of learning ({log.stopped}) in {time.perf_counter() - wall:.1f} s "
                      f"wall, last-loop RMS error <= {worst:.4f} rad{saved}")

    def teaching_signal(self, path: str, joints: tuple, source: str):
        """The bag's teaching signal, read again only when the bag (its metadata file), the joints or
        the source change: a GA worker learns from the same bag hundreds of times."""
        meta = Path(path) / "metadata.yaml"
        key = (str(path), meta.stat().st_mtime_ns if meta.exists() else None, joints, source)
        if self._signal is None or self._signal[0] != key:
            self._signal = key, teaching_signal(path, joints, source, rate_hz=1.0 / self.dt)
        return self._signal[1]

    def load(self) -> cpg.HopfCpg:
        """The learned network; read from model_file if nothing was learned or loaded yet."""
        if self.learned is None:
            path = self.get_parameter("model_file").value
            if not path or not Path(path).exists():
                raise ValueError(f"nothing learned yet and no model_file {path!r} to load: call ~/learn first")
            self.learned = cpg.load(path)
        return self.learned

    def start(self) -> tuple[bool, str]:
        """Checked now, begun at the next joint_states from the posture it measures (so a start sent
        while the sim is paused after a reset begins at the reset posture: repeatable). Whether the
        robot lies fallen is decided then too: the sim's word that a reset stood it up may still be
        on its way when a start sent right after the reset comes in."""
        try:
            net = self.load()
        except (ValueError, OSError) as exc:
            return False, f"start failed: {exc}"
        missing = [j for j in net.joints if self.measured and j not in self.measured]
        if missing:
            return False, f"start failed: the joint_states have no {missing}"
        self.set_running(None)
        self.start_pending = True
        fallen = " if the robot stands (it had fallen: reset_simulation first)" if self.fallen else ""
        return True, f"walking with the CPG of {len(net.joints)} joints from the next joint_states{fallen}"

    def begin(self, t: float) -> tuple[bool, str]:
        if self.fallen:
            return False, "start failed: the robot has fallen; reset_simulation first"
        net = self.learned
        missing = [j for j in net.joints if j not in self.measured]
        if missing:
            return False, f"start failed: the joint_states have no {missing}"
        try:
            feedback = Feedback(**{name: self.get_parameter(name).value for name in FEEDBACK_FIELDS})
            walker = Walker(net, [self.measured[j] for j in net.joints], self.dt, feedback,
                            settle_cycles=self.get_parameter("settle_cycles").value,
                            move_s=self.get_parameter("move_s").value,
                            ramp_cycles=self.get_parameter("ramp_cycles").value,
                            start=self.target or self.drive_parameters(),
                            hip_yaw_pitch=self.measured.get("LHipYawPitch", 0.0))
            walker.wz = self.wz
            self.ahead = Ahead(lambda: walker.step(self.senses()), self.dt, self.get_parameter("lookahead_s").value,
                               walker.output)
        except ValueError as exc:
            return False, f"start failed: {exc}"
        self._subscribe_senses(feedback.senses)
        self.ahead.reset(t)
        self.set_running(walker)
        lookahead = self.ahead.lookahead_s
        if (feedback.balance_pitch or feedback.balance_roll) and lookahead >= LATE_REFLEX_S:
            self.get_logger().warning(f"the balance reflexes act on senses lookahead_s = {lookahead:g} s old (the "
                                      "walker plans that far ahead of the state it answers): set lookahead_s 0 "
                                      "(lockstep) or a few ticks (real time)")
        return True, f"walking with the CPG of {len(net.joints)} joints"

    def _subscribe_senses(self, names: tuple[str, ...]) -> None:
        """Subscribe ``imu`` / ``fsr`` the first time a walk's feedback reads them (the sim computes and
        sends only what somebody subscribes to: two of its five messages a tick for the open-loop CPG),
        and wait (at most ``SENSES_MATCH_S``, in the walk's first joint_states, which a lockstep sim
        waits for the answer to) until the sim's publisher is matched. The walker reads its senses only
        after ``move_s``, so a reading that comes a few ticks after the start changes nothing."""
        kinds = {"imu": (Imu, self._on_imu), "fsr": (Float32MultiArray, self._on_fsr)}
        new = [n for n in names if n not in self.sensed]
        for name in new:
            self.sensed[name] = self.create_subscription(kinds[name][0], name, kinds[name][1], NEWEST, raw=True)
        end = time.monotonic() + SENSES_MATCH_S
        while new and any(self.sensed[n].get_publisher_count() == 0 for n in new) and time.monotonic() < end:
            time.sleep(0.005)

    def drive_parameters(self) -> Drive:
        return Drive(**{name: self.get_parameter(name).value for name in RANGES})

    def _on_parameters(self, params) -> None:
        """A walker input set as a parameter becomes the target, as a cmd_vel would."""
        if any(p.name in RANGES for p in params):
            self.set_target(self.drive_parameters(), 0.0)

    def set_target(self, target: Drive, wz: float) -> None:
        self.target, self.wz = target, wz
        if self.walker is not None:
            self.walker.target, self.walker.wz = target, wz

    def senses(self) -> Senses | None:
        """The newest IMU and FSR readings, once both have come, with the IMU's age at the tick the
        walker plans (by its stamp: the walker runs ``lookahead_s`` ahead of the state it answers, and
        an IMU reading can come after the joint_states of its tick)."""
        needs_fsr = "fsr" in self.walker.feedback.senses
        if self.imu is None or (needs_fsr and self.fsr is None):
            return None
        ahead = self.ahead
        return Senses(*self.imu, self.fsr if needs_fsr else None,
                      age_s=max(0.0, ahead.time - ahead.controller_time(self.imu_t)))

    def _on_cmd_vel(self, msg: Twist) -> None:
        """vx = linear.x, wz = angular.z through the model's calibration onto the walker's inputs; a
        command while idle starts the walk, 0, 0 fades the swing out (the walker stands)."""
        vx, wz = float(msg.linear.x), float(msg.angular.z)
        try:
            net = self.load()
            if net.calibration is None:
                raise ValueError(f"{net.source or 'the model'} has no calibration: run nao-cpg calibrate")
            target = Calibration.from_dict(net.calibration).drive(vx, wz)
        except (ValueError, OSError) as exc:
            self.get_logger().error(f"cmd_vel rejected: {exc}", throttle_duration_sec=5.0)
            return
        self.set_target(target, wz)
        if self.walker is None and not self.start_pending and target != STOP:
            self.report(*self.start())

    def stop(self) -> tuple[bool, str]:
        was = self.walker is not None or self.start_pending
        self.start_pending = False
        self.set_running(None)
        return True, "stopped: holding the posture" if was else "was not running"

    def reset(self) -> tuple[bool, str]:
        self.start_pending = False
        self.set_running(None)
        self.target, self.wz = None, 0.0  # the walker's inputs back to neutral: the learned gait
        return True, "the network is back in its learned state" if self.learned is not None else "nothing learned"

    # imu and fsr come raw, as joint_states does (as message objects: 1.02 against 0.95 core-s a 20 s episode)
    def _on_imu(self, data: bytes) -> None:
        try:
            (sec, nanosec), q, w = cdr.read_imu(data)
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            self.get_logger().error(f"imu rejected: not a readable Imu ({exc})", throttle_duration_sec=5.0)
            return
        self.imu = yaw_of_quaternion(*q), np.array(w)
        self.imu_t = seconds(sec, nanosec)

    def _on_fsr(self, data: bytes) -> None:
        try:
            forces = cdr.read_float32_multi_array(data)
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            self.get_logger().error(f"fsr rejected: not a readable Float32MultiArray ({exc})",
                                    throttle_duration_sec=5.0)
            return
        if len(forces) == 8:
            self.fsr = forces

    # ------------------------------------------------------------------ one tick
    def _on_state(self, data: bytes) -> None:
        """One joint_states (raw CDR: taking it as a message object costs more than the CPG step)."""
        try:
            (sec, nanosec), names, position = cdr.read_joint_state(data)
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            self.get_logger().error(f"joint_states rejected: not a readable JointState ({exc})",
                                    throttle_duration_sec=5.0)
            return
        self.measured = dict(zip(names, position.tolist()))
        t = seconds(sec, nanosec)
        # begin once a sim takes the commands: until a lockstep sim has found this node it does not
        # wait for it, and a walk begun then has its first ticks run past it
        if self.start_pending and self.pub_cmd.get_subscription_count() > 0:
            self.start_pending = False
            self.report(*self.begin(t))
        names, times, q = (), (), ()
        if self.walker is not None:
            try:
                times, q, output = self.ahead.answer(t)
            except cpg.CpgDiverged as exc:
                self.get_logger().error(f"the CPG diverged ({exc}): stopped, holding the posture")
                self.set_running(None)
            else:
                names = self.walker.names
                if self.pub_output.get_subscription_count():
                    out = JointState(name=list(names), position=output.tolist())
                    out.header.stamp.sec, out.header.stamp.nanosec = sec, nanosec
                    self.pub_output.publish(out)
        self.pub_cmd.publish(cdr.joint_trajectory(sec, nanosec, names, times, q))


def main(args=None) -> int:
    return run_node(CpgNode, spin_until_shutdown, args)


if __name__ == "__main__":
    raise SystemExit(main())
