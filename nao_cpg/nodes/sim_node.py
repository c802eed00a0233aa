"""sim_node: the pybullet NAO as a ROS 2 node (topics, services and parameters: see docs/contract.md)."""
from __future__ import annotations

import math
import struct
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32, Float32MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import cdr, model
from nao_cpg.geometry import yaw_of_quaternion
from nao_cpg.model.tf import TfTree
from nao_cpg.nodes import messages as m
from nao_cpg.nodes.common import (LATCHED, STREAM, LogThrottle, ParameterError, ParameterTable, StatePublisher,
                                  make_executor, number, run_node)
from nao_cpg.sim import CommandError, NaoSim, Terrain
from nao_cpg.sim.terrain import KINDS as TERRAINS
from nao_cpg.sim.terrain import PARAMETERS as TERRAIN_PARAMETERS
from nao_cpg.stamps import seconds

FSR_LABEL = ",".join(model.fsr_sensors())  # one dimension of 8, named in NAOqi's order
DELIVERY_WAIT_S = 2.0  # a pause waits at most this long for its subscribers to have the states before it


class SimNode(Node):
    def __init__(self):
        super().__init__("sim_node")
        self.params = ParameterTable(self)
        self.sim = self._make_sim()
        self.add_on_set_parameters_callback(self.params.refuse)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.pub_joints = self.create_publisher(JointState, "joint_states", STREAM)
        self.pub_odom = self.create_publisher(Odometry, "odom", STREAM)
        self.pub_imu = self.create_publisher(Imu, "imu", STREAM)
        self.pub_fsr = self.create_publisher(Float32MultiArray, "fsr", STREAM)
        self.pub_cop = self.create_publisher(PointStamped, "cop", STREAM)
        self.pub_com = self.create_publisher(PointStamped, "com", STREAM)
        self.pub_margin = self.create_publisher(Float32, "support_margin", STREAM)
        self.fallen = StatePublisher(self, "fallen")
        self.fell_now = False  # fallen turned true in the last state published
        self.pub_clock = self.create_publisher(Clock, "clock", STREAM)
        self._publish_robot()
        self.create_subscription(JointTrajectory, "joint_trajectory", self._on_trajectory, 10, raw=True)
        self.create_subscription(WrenchStamped, "push", self._on_push, 10)
        self.pending_push = None  # (ROS time it begins at, the message) of a push on push
        self.terrain_next = None  # the terrain the parameters ask for, built at the next reset
        self.create_service(Trigger, "reset_simulation", self._on_reset)
        self.create_service(Trigger, "pause_physics", lambda rq, rs: self._on_pause(rs, True))
        self.create_service(Trigger, "unpause_physics", lambda rq, rs: self._on_pause(rs, False))
        self.state_stamp = 0.0
        self.paused = self.start_paused
        self.time_offset = 0.0  # ROS time keeps running across resets (no clock jump backwards)
        self.reset_stamp = 0.0  # ROS time of the last reset_simulation
        self.answered = False
        self.rejections = LogThrottle()
        self.get_logger().info(
            f"NAO in pybullet: {self.sim.physics_hz} Hz physics, {self.sim.control_hz} Hz control, terrain "
            f"{self.sim.terrain.kind}, lockstep {self.lockstep}, real_time_factor {self.real_time_factor}, "
            f"robot {self.sim.urdf}{', paused until unpause_physics' if self.paused else ''}")

    def _make_sim(self) -> NaoSim:
        """The parameters (each with its check), and the NaoSim they describe."""
        d = self.params.declare
        urdf = d("urdf", "", "robot URDF file ('' = the package's urdf/nao.urdf)")
        gui = d("gui", False, "open pybullet's GUI (needs a display)")
        physics_hz = d("physics_hz", 200, "physics steps per second (integer multiple of control_hz)",
                       check=number(1, 10000))
        control_hz = d("control_hz", 100, "control ticks per second: state published, commands applied",
                       check=number(1, 1000))
        self.real_time_factor = d("real_time_factor", 1.0, "1 = real time, 0 = as fast as possible", False,
                                  number(0.01, 100.0, zero=True))
        self.lockstep = d("lockstep", False, "wait for each tick's command before stepping on", False)
        self.lockstep_timeout_s = d("lockstep_timeout_s", 1.0, "longest wait for a command (wall s)", False,
                                    number(0.0, 60.0, lo_open=True))
        self.pause_at_s = d("pause_at_s", 0.0, "pause after the state of this sim time (s; 0 = never)", False,
                            number(0.0))
        self.start_paused = d("start_paused", False, "start with the physics paused, nothing published until "
                              "unpause_physics (as a world started paused in Gazebo)")
        self.pause_on_fall = d("pause_on_fall", False, "pause after the state in which fallen turns true", False)
        self.push_s = d("push_s", 0.1, "how long a push on push acts (s of sim time; impulse = force x push_s)",
                        False, check=number(0.005, 5.0))
        fraction = d("fraction_max_speed", 0.3, "setAngles speed fraction for one-point trajectories", False,
                     number(0.0, 1.0, lo_open=True))
        posture = d("initial_posture", "StandInit", "posture at start and reset: StandInit, StandZero, Crouch")
        later = " (set while running: from the next reset_simulation)"
        terrain = Terrain(
            kind=d("terrain", "flat", "flat, incline, step or rough" + later, False,
                   check=lambda v: None if v in TERRAINS else f"must be one of {', '.join(TERRAINS)}"),
            incline_deg=d("terrain_incline_deg", 4.0, "incline slope (deg, + = uphill)" + later, False,
                          check=lambda v: None if -30 < v < 30 else "must be a finite number in (-30, 30)"),
            step_height_m=d("terrain_step_height_m", -0.01, "step height (m, + = up)" + later, False,
                            check=number(-0.2, 0.2)),
            distance_m=d("terrain_distance_m", 0.3, "where the incline/step/rough ground begins (m ahead)" + later,
                         False, check=number(0.0, 100.0)),
            rough_amplitude_m=d("terrain_rough_amplitude_m", 0.01, "rough ground peak-to-peak height (m)" + later,
                                False, check=number(0.0, 0.1)),
            seed=d("seed", 0, "random seed (rough terrain)" + later, False, check=number(0, 2**32 - 1)))
        solver_iterations = d("solver_iterations", 50, "pybullet solver iterations", check=number(1, 1000))
        self.tf_joints = d("tf_joints", True, "on tf: the joints' transforms and tf_static too (false: "
                           "robot_state_publisher publishes them; odom -> base_footprint -> base_link stays here)")
        try:
            model.posture(posture)
        except KeyError as exc:
            raise ParameterError(f"initial_posture: {exc.args[0]}") from None
        return NaoSim(urdf=urdf or None, physics_hz=physics_hz, control_hz=control_hz, fraction_max_speed=fraction,
                      initial_posture=posture, terrain=terrain, solver_iterations=solver_iterations, gui=gui)

    def now_s(self) -> float:
        return self.time_offset + self.sim.time

    def _apply_parameters(self, params) -> None:
        if any(prm.name in TERRAIN_PARAMETERS for prm in params):
            self.terrain_next = Terrain(**{field: self.get_parameter(name).value
                                           for name, field in TERRAIN_PARAMETERS.items()})
        for prm in params:
            if prm.name == "fraction_max_speed":
                self.sim.fraction_max_speed = float(prm.value)
            elif prm.name in ("real_time_factor", "lockstep", "lockstep_timeout_s", "pause_at_s", "pause_on_fall",
                              "push_s"):
                setattr(self, prm.name, prm.value)

    def _on_trajectory(self, data: bytes) -> None:
        """One joint_trajectory (raw CDR: taking a 31-point plan as a message object cost a sim an eighth
        of its time)."""
        try:
            (sec, nanosec), names, points = cdr.read_joint_trajectory(data)
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            self._reject(f"not a readable JointTrajectory ({exc})")
            return
        stamp = seconds(sec, nanosec)
        if self.lockstep and 0.0 < stamp < self.reset_stamp - 1e-9:
            # A lockstep answer to a state from before the last reset_simulation that was still in
            # flight when the reset came (topics and services are not ordered with each other):
            # applied now, it would move the freshly reset robot and break "same commands => same run".
            self.get_logger().info(f"joint_trajectory for t={stamp:.3f} s, from before reset_simulation at "
                                   f"t={self.reset_stamp:.3f} s: dropped", throttle_duration_sec=5.0)
            return
        if names or points:  # an empty one is an idle controller's lockstep answer
            try:
                names, times, positions = m.parse_trajectory(names, points)
                if len(times) == 1 and times[0] == 0.0:
                    self.sim.set_angles(names, positions[0])
                else:
                    self.sim.follow_trajectory(names, times, positions, self.lateness(stamp))
            except (m.TrajectoryError, CommandError) as exc:
                self._reject(str(exc))
        if stamp == 0.0 or stamp >= self.state_stamp - 1e-9:
            self.answered = True

    def _on_push(self, msg: WrenchStamped) -> None:
        """A push (geometry_msgs/WrenchStamped: the force in N, in ``PUSH_FRAMES``) on the torso's centre
        of mass for ``push_s``, from the tick of its stamp (ROS time; 0 or past: the next tick); a
        newer push replaces one not yet begun. Stamped ahead, a push lands on the same tick however
        late it arrives before it: an episode with a push repeats bit for bit."""
        try:
            m.push_force(msg, 0.0)  # checked now, turned with the heading when it begins
        except ValueError as exc:
            self.get_logger().warning(f"push rejected: {exc}")
            return
        self.pending_push = (seconds(msg.header.stamp.sec, msg.header.stamp.nanosec), msg)

    def begin_push(self) -> None:
        """Before the physics of the tick whose state was just published: the pending push, if it is due."""
        if self.pending_push is None or self.pending_push[0] > self.state_stamp + 0.5 / self.sim.control_hz:
            return
        t, msg = self.pending_push
        self.pending_push = None
        if 0.0 < t < self.reset_stamp - 1e-9:
            return  # stamped before the last reset_simulation: of the episode before it
        force = m.push_force(msg, yaw_of_quaternion(*self.sim.torso().orientation))
        duration, size = self.sim.push(force, self.push_s), math.hypot(*force)
        self.get_logger().info(f"push of {size:.1f} N for {duration:g} s ({size * duration:.2f} N*s) "
                               f"at t={self.state_stamp:.3f} s")

    def _reject(self, why: str) -> None:
        reason = m.brief(why)
        if (skipped := self.rejections.allow(reason)) is not None:
            more = f" ({skipped} more rejected since the last warning)" if skipped else ""
            self.get_logger().warning(f"joint_trajectory rejected: {reason}{more}")

    def lateness(self, stamp: float) -> float:
        """How late (s of sim time) a trajectory stamped ``stamp`` is. A controller stamps its answer
        like the state it answers, and in lockstep the answer arrives one control tick after that
        state, which is when its time_from_start count from: an answer that arrives later skips what
        it missed, so the robot stays on the controller's plan. Stamps of 0, from the future or more
        than 5 s old (another clock) count from their arrival."""
        late = round((self.now_s() - (stamp + 1.0 / self.sim.control_hz)) * self.sim.physics_hz) / self.sim.physics_hz
        return late if stamp > 0 and 0 < late < 5.0 else 0.0  # whole physics steps: 0 in lockstep, bit for bit

    def _on_reset(self, request, response):
        self.time_offset += self.sim.time
        self.reset_stamp = self.time_offset
        if self.terrain_next is not None and self.terrain_next != self.sim.terrain:
            self.sim.set_terrain(self.terrain_next)
            self.get_logger().info(f"terrain {self.sim.terrain.kind} from this reset on")
        else:
            self.sim.reset()
        self.terrain_next = None
        self.fallen.set(self.sim.fallen)  # now, not at the next tick: the physics may be paused
        self.answered = True
        response.success, response.message = True, m.reset_message(self.sim.initial_posture, self.reset_stamp)
        return response

    def _on_pause(self, response, paused: bool):
        self.paused = paused
        if paused:
            self._wait_delivered()
        response.success, response.message = True, m.pause_message(paused, self.state_stamp, self.fallen.value)
        return response

    def _wait_delivered(self) -> bool:
        """Until every reliable subscriber holds all the sim has published (at most ``DELIVERY_WAIT_S``):
        a pause's answer then means the states before it are with them (a recorder started after it
        records none of them, one stopped after it has them all), however loaded the machine."""
        end = time.monotonic() + DELIVERY_WAIT_S
        streams = (self.pub_clock, self.pub_joints, self.pub_odom, self.pub_imu, self.pub_fsr, self.pub_cop,
                   self.pub_com, self.pub_margin, self.pub_tf)
        return all(pub.wait_for_all_acked(Duration(nanoseconds=max(0, int((end - time.monotonic()) * 1e9))))
                   for pub in streams if pub is not None)

    def _publish_robot(self) -> None:
        """robot_description (latched: the URDF this sim runs) and, where tf2_msgs can be imported (a
        system ROS install; it is not a wheel), the TF tree: tf_static once, tf every tick."""
        text = self.sim.urdf.read_text(encoding="utf-8")
        self.pub_description = self.create_publisher(String, "robot_description", LATCHED)
        self.pub_description.publish(cdr.string(text))
        self.tree = self.pub_tf = None
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().info("TF is off: tf2_msgs cannot be imported here (it comes with a system ROS "
                                   "install, not as a wheel); recorder_node still writes tf into its bags")
            return
        try:
            self.tree = TfTree(text)
        except ValueError as exc:
            self.get_logger().warning(f"TF is off: {exc}")
            return
        self.pub_tf = self.create_publisher(TFMessage, "tf", STREAM)
        if self.tf_joints:
            self.pub_tf_static = self.create_publisher(TFMessage, "tf_static", LATCHED)
            self.pub_tf_static.publish(cdr.tf_message(0.0, self.tree.static()))  # static: valid at any time

    def _publish_tf(self, t: float, torso) -> None:
        q, _, _ = self.sim.joint_state()
        transforms = self.tree.footprint(torso.position, torso.orientation)
        if self.tf_joints:
            transforms += self.tree.moving(dict(zip(self.sim.joint_names, q.tolist())))
        self.pub_tf.publish(cdr.tf_message(t, transforms))

    def publish_state(self) -> None:
        """Everything the sim senses, stamped with sim time (as CDR bytes: see nao_cpg/cdr.py), on every
        topic that has a subscriber (computing and sending the rest costs a GA worker a fifth of its
        time; a subscriber gets the next tick's state). joint_states last: a controller answers it,
        with the tick's IMU and foot forces already sent."""
        t, sim = self.now_s(), self.sim
        self.state_stamp = t
        wanted = lambda pub: pub.get_subscription_count() > 0  # noqa: E731
        if wanted(self.pub_clock):
            self.pub_clock.publish(cdr.clock(t))
        if wanted(self.pub_odom):
            torso = sim.torso()
            rot = torso.rotation()
            self.pub_odom.publish(cdr.odometry(t, torso.position, torso.orientation, rot.T @ torso.linear_velocity,
                                               rot.T @ torso.angular_velocity))
        if self.pub_tf is not None and wanted(self.pub_tf):
            self._publish_tf(t, sim.torso())
        if wanted(self.pub_imu):
            reading = sim.imu()
            self.pub_imu.publish(cdr.imu(t, reading.orientation, reading.angular_velocity,
                                         reading.linear_acceleration, "ImuTorsoAccelerometer_frame"))
        if wanted(self.pub_fsr):
            self.pub_fsr.publish(cdr.float32_multi_array(sim.fsr(), FSR_LABEL))
        if wanted(self.pub_cop):
            self.pub_cop.publish(cdr.point_stamped(t, sim.cop(), "odom"))
        if wanted(self.pub_com):
            self.pub_com.publish(cdr.point_stamped(t, sim.com(), "odom"))
        if wanted(self.pub_margin):
            self.pub_margin.publish(cdr.float32(sim.support_margin()))
        if wanted(self.pub_joints):
            self.pub_joints.publish(cdr.joint_state(t, sim.joint_names, *sim.joint_state()))
        self.fell_now = self.fallen.set(sim.fallen) and sim.fallen

    def close(self) -> None:
        self.sim.close()


def spin(node: SimNode) -> None:
    """Publish the state, step one control tick, then take commands: in lockstep until the command
    answering the published state arrives (the controller computes while the physics runs, so its
    command acts from the next tick on, as on the real robot), then until the tick's wall-clock
    deadline (real_time_factor > 0), else whatever is pending. Services and parameter sets are
    taken every tick, whatever the rate; a new rate counts from the tick it is set in."""
    executor = make_executor()
    executor.add_node(node)
    tick_s = 1.0 / node.sim.control_hz
    begin = time.perf_counter()  # when the current tick began, in real time
    while rclpy.ok():
        if node.paused:
            executor.spin_once(timeout_sec=0.05)
            begin = time.perf_counter()
            continue
        node.answered = False
        before = node.state_stamp
        node.publish_state()
        node.begin_push()
        node.sim.tick()
        executor.spin_once(timeout_sec=0)
        if node.lockstep and node.count_publishers("joint_trajectory") > 0:
            give_up = time.perf_counter() + node.lockstep_timeout_s
            while not node.answered and rclpy.ok() and not node.paused:
                left = give_up - time.perf_counter()
                if left <= 0:
                    node.get_logger().warning(f"lockstep: no command for t={node.state_stamp:.3f} s within "
                                              f"{node.lockstep_timeout_s} s; stepping on", throttle_duration_sec=5.0)
                    break
                executor.spin_once(timeout_sec=min(left, 0.05))

        def end() -> float:
            return begin + tick_s / node.real_time_factor if node.real_time_factor > 0 else 0.0
        while rclpy.ok() and not node.paused and (left := end() - time.perf_counter()) > 0:
            executor.spin_once(timeout_sec=min(left, 0.05))
        now = time.perf_counter()
        begin = now if node.real_time_factor == 0 or now - end() > 0.5 else end()  # far behind: don't catch up
        if (before < node.pause_at_s - 0.5 * tick_s <= node.state_stamp  # as pause_physics after this tick
                or (node.pause_on_fall and node.fell_now)):
            node.paused = True


def main(args=None) -> int:
    return run_node(SimNode, spin, args)


if __name__ == "__main__":
    raise SystemExit(main())
