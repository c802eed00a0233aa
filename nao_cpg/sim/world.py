"""The NAO in a pybullet world: load, reset, step, command, and read its sensors (sim/sensors.py computes
what they sense); no ROS import."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pybullet as p

from nao_cpg import model
from nao_cpg.files import package_file
from nao_cpg.sim.body import load_body
from nao_cpg.sim.commands import JointCommander
from nao_cpg.sim.sensors import (GRAVITY, IMU_OFFSET, ImuReading, TorsoState, centre_of_pressure, cross, fsr_forces,
                                 imu_reading)
from nao_cpg.sim.terrain import Terrain


def default_urdf() -> Path:
    """The package's nao.urdf: the source tree's, else the installed share/nao_cpg/urdf one."""
    return package_file("urdf/nao.urdf")


def display_problem() -> str | None:
    """Why pybullet's GUI window cannot open here (no DISPLAY, or a local X display without its
    socket), or None. pybullet would end the process instead of raising."""
    display = os.environ.get("DISPLAY", "")
    if not display:
        return "no display (DISPLAY is not set)"
    host, _, number = display.rpartition(":")
    if host in ("", "unix") and not os.path.exists(f"/tmp/.X11-unix/X{number.split('.')[0]}"):
        return f"no X server for DISPLAY={display}"
    return None


class NaoSim:
    """A NAO H25 V4 in a pybullet world, stepped one control tick at a time.

    Joint commands follow ALMotion (see ``nao_cpg.sim.commands``); the motors are pybullet position
    motors that track the commanded reference with each joint's published effort as the force limit.

    ==================  =========================================================================
    parameter           meaning (default)
    ==================  =========================================================================
    urdf                robot file (the package's ``urdf/nao.urdf``)
    physics_hz          physics steps per second (200); an integer multiple of ``control_hz``
    control_hz          control ticks per second (100): sensors are read and commands applied per tick
    fraction_max_speed  speed fraction used by ``set_angles`` when none is given (0.3, as the thesis)
    initial_posture     posture at start and after ``reset`` (StandInit; also StandZero, Crouch)
    terrain             ``Terrain`` (flat)
    solver_iterations   pybullet constraint solver iterations (50; 20 or fewer let the robot sag)
    foot_friction       lateral friction of the soles (1.0)
    position_gain       pybullet position-motor gain in (0, 1] (0.35)
    fall_height_m       fallen when the torso origin is lower than this above the ground (0.20)
    fall_tilt_rad       fallen when the torso tilts more than this from vertical (0.8, ~46 deg)
    fixed_base          hold the torso in the air, soles ``fixed_base_lift_m`` (0.15) above the
                        ground, as on a stand (False)
    gui                 open pybullet's GUI window (False; needs a display)
    ==================  =========================================================================

    Termination: ``fallen`` becomes true at the first tick where the torso is too low or too tilted
    and stays true until ``reset``. Same parameters and the same command sequence give the same
    trajectory bit for bit.
    """

    def __init__(self, urdf: str | Path | None = None, physics_hz: int = 200, control_hz: int = 100,
                 fraction_max_speed: float = 0.3, initial_posture: str = "StandInit",
                 terrain: Terrain | None = None, solver_iterations: int = 50, foot_friction: float = 1.0,
                 position_gain: float = 0.35, fall_height_m: float = 0.20, fall_tilt_rad: float = 0.8,
                 fixed_base: bool = False, fixed_base_lift_m: float = 0.15, gui: bool = False):
        if int(control_hz) != control_hz or control_hz <= 0:
            raise ValueError(f"control_hz must be a positive integer, got {control_hz}")
        if int(physics_hz) != physics_hz or physics_hz <= 0 or physics_hz % control_hz:
            raise ValueError(f"physics_hz ({physics_hz}) must be a positive integer multiple of "
                             f"control_hz ({control_hz})")
        if not 0.0 < fraction_max_speed <= 1.0:
            raise ValueError(f"fraction_max_speed must be in (0, 1], got {fraction_max_speed}")
        if not 0.0 < position_gain <= 1.0:
            raise ValueError(f"position_gain must be in (0, 1], got {position_gain}")
        model.posture(initial_posture)  # raises KeyError naming the posture
        self.urdf = Path(urdf) if urdf else default_urdf()
        if not self.urdf.is_file():
            raise FileNotFoundError(f"urdf file not found: {self.urdf}")
        self.physics_hz = int(physics_hz)
        self.control_hz = int(control_hz)
        self.steps_per_tick = self.physics_hz // self.control_hz
        self.dt = 1.0 / self.physics_hz
        self.fraction_max_speed = float(fraction_max_speed)
        self.initial_posture = initial_posture
        self.terrain = terrain or Terrain()
        self.solver_iterations = int(solver_iterations)
        self.foot_friction = float(foot_friction)
        self.position_gain = float(position_gain)
        self.fall_height_m = float(fall_height_m)
        self.fall_tilt_rad = float(fall_tilt_rad)
        self.fixed_base = bool(fixed_base)
        self.fixed_base_lift_m = float(fixed_base_lift_m)

        self.joint_names = model.joint_names()
        lower, upper, self.max_velocity, self.max_effort = model.limits_arrays()
        mimic = {j.name: j.mimic for j in model.joints() if j.mimic}
        self.commander = JointCommander(self.joint_names, lower, upper, self.max_velocity,
                                        self._posture_array(initial_posture), mimic)

        if gui and (why := display_problem()):
            raise ValueError(f"gui: cannot open pybullet's window: {why}")
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        try:
            self._build_world()
        except p.error as exc:
            p.disconnect(self.client)
            raise ValueError(f"urdf {self.urdf}: pybullet cannot load it ({exc})") from None
        self.reset()

    # ---------------------------------------------------------------- world
    def _build_world(self) -> None:
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=self.solver_iterations,
                                    numSubSteps=0, deterministicOverlappingPairs=1, enableConeFriction=0,
                                    physicsClientId=c)
        self.ground = self.terrain.build(c)
        body = load_body(c, self.urdf, self.joint_names, self.fixed_base, self.foot_friction)
        self.robot, self.link_index, self.feet = body.robot, body.link_index, body.feet
        self.joint_index, self.joint_list = body.joint_index, body.joint_index.tolist()
        self.link_masses = body.link_masses
        self._base_inertial_pos, self._base_inertial_orn = body.base_inertial_pos, body.base_inertial_orn
        self._inertial_to_link, self._fsr_box = body.inertial_to_link, body.fsr_box

    def _posture_array(self, name: str) -> np.ndarray:
        table = model.posture(name)
        return np.array([table[n] for n in self.joint_names], float)

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def set_terrain(self, terrain: Terrain) -> None:
        """The ground rebuilt as ``terrain`` and the robot reset on it. The world is built afresh, ground
        first, as a sim made with ``terrain`` builds it, so what follows replays that sim bit for bit."""
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain must be a Terrain, got {terrain!r}")
        self.terrain = terrain
        self._build_world()
        self.reset()

    # ---------------------------------------------------------------- reset / step
    def reset(self, posture: str | None = None) -> None:
        """Robot back in ``posture`` (default: the initial one) at the origin, feet flat on the ground,
        at rest; clock back to 0; terrain kept."""
        c = self.client
        q = self._posture_array(posture or self.initial_posture)
        self.commander.reset(q)
        q = self.commander.reference
        p.resetBasePositionAndOrientation(self.robot, [0, 0, 0.5], [0, 0, 0, 1], physicsClientId=c)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for i, a in zip(self.joint_list, q):
            p.resetJointState(self.robot, i, float(a), 0.0, physicsClientId=c)
        # Forget the previous run's contacts: pybullet keeps contact points (whose impulses warm-start
        # the solver) while the bodies stay close, so a reset after standing would not replay a run bit
        # for bit. One collision pass with the robot far above the ground drops them.
        p.resetBasePositionAndOrientation(self.robot, [0, 0, 100], [0, 0, 0, 1], physicsClientId=c)
        p.performCollisionDetection(physicsClientId=c)
        # Level the feet: torso orientation = inverse of the (left) foot's orientation in the torso.
        _, torso_orn = self._link_pose(-1)
        _, foot_orn = self._link_pose(self.feet[0])
        inv = p.invertTransform([0, 0, 0], foot_orn)[1]
        rel = p.multiplyTransforms([0, 0, 0], inv, [0, 0, 0], torso_orn)[1]
        self._set_torso_pose([0, 0, 0.5], rel)
        sole_z = self.lowest_sole_z()
        ground = float(self.terrain.height(0.0, 0.0))
        lift = self.fixed_base_lift_m if self.fixed_base else 1e-4
        self._set_torso_pose([0, 0, 0.5 - sole_z + ground + lift], rel)
        self._drive()
        self._push_steps = 0  # a pending push does not outlive the reset
        self.step_count = 0
        self.fallen = False
        self._accel = np.zeros(3)
        self._sense()
        self._last_imu_velocity = self._imu_velocity

    def _link_pose(self, link: int):
        c = self.client
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)
            return p.multiplyTransforms(pos, orn, *self._inertial_to_link)
        s = p.getLinkState(self.robot, link, computeForwardKinematics=True, physicsClientId=c)
        return s[4], s[5]

    def _set_torso_pose(self, position, orientation) -> None:
        pos, orn = p.multiplyTransforms(position, orientation, self._base_inertial_pos.tolist(),
                                        self._base_inertial_orn.tolist())
        p.resetBasePositionAndOrientation(self.robot, pos, orn, physicsClientId=self.client)

    def set_posture(self, q, torso_position, torso_orientation) -> None:
        """Put the robot in a posture without a physics step (to render a recording): the joint angles
        ``q`` (``joint_names`` order) and the torso link's world pose (x, y, z; quaternion x, y, z, w)."""
        for i, a in zip(self.joint_list, np.asarray(q, float).tolist()):
            p.resetJointState(self.robot, i, a, 0.0, physicsClientId=self.client)
        self._set_torso_pose([float(v) for v in torso_position], [float(v) for v in torso_orientation])

    def lowest_sole_z(self) -> float:
        """Height (world, m) of the lowest sole corner in the current posture."""
        return float(min(self._sole_corners(f)[:, 2].min() for f in self.feet))

    def _sole_corners(self, foot: int) -> np.ndarray:
        side = "left" if foot == self.feet[0] else "right"
        s = model.sole(side)
        z = model.sole_z()
        pos, orn = self._link_pose(foot)
        return np.array([p.multiplyTransforms(pos, orn, [x, y, z], [0, 0, 0, 1])[0]
                         for x in (s["x_min"], s["x_max"]) for y in (s["y_min"], s["y_max"])])

    def _drive(self) -> None:
        ref = self.commander.reference
        p.setJointMotorControlArray(
            self.robot, self.joint_list, p.POSITION_CONTROL, targetPositions=ref.tolist(),
            targetVelocities=self.commander.velocity.tolist(), forces=self.max_effort.tolist(),
            positionGains=[self.position_gain] * len(ref), velocityGains=[1.0] * len(ref),
            physicsClientId=self.client)

    @property
    def time(self) -> float:
        """Sim time (s) since the last reset."""
        return self.step_count * self.dt

    def tick(self) -> None:
        """Advance one control tick (``physics_hz / control_hz`` physics steps), then read the sensors."""
        for _ in range(self.steps_per_tick):
            self.commander.advance(self.time + self.dt, self.dt)
            self._drive()
            if self._push_steps:
                self._apply_push()
            p.stepSimulation(physicsClientId=self.client)
            self.step_count += 1
        self._sense()
        self._accel = (self._imu_velocity - self._last_imu_velocity) * self.control_hz
        self._last_imu_velocity = self._imu_velocity

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds * self.control_hz))):
            self.tick()

    # ---------------------------------------------------------------- perturbations
    _push_steps = 0  # physics steps the pending push still acts in (0: none)

    def push(self, force_n, duration_s: float, point=None) -> float:
        """Push the torso: ``force_n`` (N, world frame, 3-vector) acts for ``duration_s`` of sim time from
        the next tick on, in every physics step of it, so the impulse is ``force_n`` x the duration
        returned.

        ``duration_s`` is rounded to the nearest whole number of physics steps (``1 / physics_hz``),
        at least one; the sim seconds it will act (that rounded duration) are returned. ``point`` is
        where the force acts, in the torso link frame (m), default the torso's centre of mass (no
        torque about it); it moves with the torso. The push may span several ticks; a new push
        replaces a pending one; ``reset`` drops it. ValueError (nothing applied) for a force that is not
        three finite numbers, a duration that is not finite and > 0, or a bad point."""
        force = np.asarray(force_n, dtype=float)
        if force.shape != (3,) or not np.isfinite(force).all():
            raise ValueError(f"force_n must be 3 finite numbers (N, world frame), got {force_n!r}")
        try:
            duration = float(duration_s)
        except (TypeError, ValueError):
            raise ValueError(f"duration_s must be a number > 0, got {duration_s!r}") from None
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
        if point is None:
            offset = None
        else:
            offset = np.asarray(point, dtype=float)
            if offset.shape != (3,) or not np.isfinite(offset).all():
                raise ValueError(f"point must be 3 finite numbers (m, torso frame) or None, got {point!r}")
            offset = offset.tolist()
        steps = max(1, int(round(duration * self.physics_hz)))
        self._push_force, self._push_point, self._push_steps = force.tolist(), offset, steps
        return steps * self.dt

    def _apply_push(self) -> None:
        """The pending push in the coming physics step (pybullet clears external forces after each step)."""
        c = self.client
        if self._push_point is None:
            at = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)[0]  # the base's CoM
        else:
            at = p.multiplyTransforms(*self._link_pose(-1), self._push_point, [0, 0, 0, 1])[0]
        p.applyExternalForce(self.robot, -1, self._push_force, at, p.WORLD_FRAME, physicsClientId=c)
        self._push_steps -= 1

    # ---------------------------------------------------------------- commands
    def set_angles(self, names, angles, fraction_max_speed: float | None = None) -> None:
        """ALMotion.setAngles (non-blocking). Raises ``CommandError`` (nothing applied) on bad input."""
        self.commander.set_angles(names, angles, self.fraction_max_speed if fraction_max_speed is None
                                  else fraction_max_speed)

    def follow_trajectory(self, names, times_from_now, positions, elapsed_s: float = 0.0) -> None:
        """Timed trajectory starting now, of which ``elapsed_s`` has already passed (see
        ``JointCommander.follow``). Raises ``CommandError`` (nothing applied) on bad input."""
        self.commander.follow(names, times_from_now, positions, self.time, elapsed_s)

    # ---------------------------------------------------------------- sensors
    def _sense(self) -> None:
        """Read joints and torso once per tick (everything the sensor getters return)."""
        c = self.client
        states = p.getJointStates(self.robot, self.joint_list, physicsClientId=c)
        self._q = np.array([s[0] for s in states])
        self._dq = np.array([s[1] for s in states])
        self._tau = np.array([s[3] for s in states])
        com_pos, com_orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        lin, ang = (np.array(v) for v in p.getBaseVelocity(self.robot, physicsClientId=c))
        pos, orn = p.multiplyTransforms(com_pos, com_orn, *self._inertial_to_link)
        pos, com_pos = np.array(pos), np.array(com_pos)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        self._torso = TorsoState(pos, np.array(orn), lin + cross(ang, pos - com_pos), ang)
        self._imu_velocity = lin + cross(ang, pos + rot @ IMU_OFFSET - com_pos)
        self._contacts = None
        if not self.fallen:
            ground = float(self.terrain.height(pos[0], pos[1]))
            self.fallen = bool(pos[2] - ground < self.fall_height_m or rot[2, 2] < math.cos(self.fall_tilt_rad))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured joint positions (rad), velocities (rad/s) and motor torques (N*m), in ``joint_names`` order."""
        return self._q.copy(), self._dq.copy(), self._tau.copy()

    def torso(self) -> TorsoState:
        return self._torso

    def imu(self) -> ImuReading:
        return imu_reading(self._torso, self._accel)

    def _foot_contacts(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per foot: (foot link, contact points on the sole (K, 3) world, normal forces (K,)); read
        once per tick."""
        if self._contacts is None:
            self._contacts = []
            for foot in self.feet:
                cps = p.getContactPoints(self.robot, self.ground, linkIndexA=foot, physicsClientId=self.client)
                self._contacts.append((foot, np.array([cp[5] for cp in cps]).reshape(-1, 3),
                                       np.array([cp[9] for cp in cps])))
        return self._contacts

    def fsr(self) -> np.ndarray:
        """The 8 FSR forces (N) in the order LFsrFL, LFsrFR, LFsrRL, LFsrRR, RFsrFL, RFsrFR, RFsrRL, RFsrRR
        (``sensors.fsr_forces``)."""
        return fsr_forces(self._foot_contacts(), self._link_pose, self._fsr_box)

    def cop(self) -> np.ndarray:
        """Centre of pressure of both feet (world, m); NaN when no foot touches the ground."""
        return centre_of_pressure(self._foot_contacts())

    def support_margin(self, min_force_n: float = 1.0) -> float:
        """Signed distance (m) of the CoP to the edge of the support polygon (the convex hull of the soles
        of the feet carrying more than ``min_force_n``), > 0 inside; NaN when no foot carries weight.
        0.0 means the CoP is on the edge: the foot is about to tip."""
        from nao_cpg.sim.support import convex_hull, margin
        corners = [self._sole_corners(foot)[:, :2] for foot, _, f in self._foot_contacts() if f.sum() > min_force_n]
        if not corners:
            return float("nan")
        return margin(self.cop()[:2], convex_hull(np.vstack(corners)))

    def com(self) -> np.ndarray:
        """Whole-body centre of mass (world, m)."""
        c = self.client
        n = len(self.link_masses) - 1
        pts = [p.getBasePositionAndOrientation(self.robot, physicsClientId=c)[0]]
        pts += [s[0] for s in p.getLinkStates(self.robot, list(range(n)), computeForwardKinematics=True,
                                               physicsClientId=c)]
        return (self.link_masses[:, None] * np.array(pts)).sum(0) / self.link_masses.sum()

    def render(self, width: int = 640, height: int = 480, distance: float = 0.9, yaw: float = 35.0,
               pitch: float = -15.0, target=None) -> np.ndarray:
        """An RGB picture (height x width x 3 uint8) from pybullet's TinyRenderer (no display needed)."""
        c = self.client
        tgt = list(target) if target is not None else [*self._torso.position[:2], 0.22]
        view = p.computeViewMatrixFromYawPitchRoll(tgt, distance, yaw, pitch, 0, 2, physicsClientId=c)
        proj = p.computeProjectionMatrixFOV(45, width / height, 0.05, 10.0, physicsClientId=c)
        img = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                               lightDirection=[1, 1, 2], shadow=1, physicsClientId=c)
        return np.asarray(img[2], dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

