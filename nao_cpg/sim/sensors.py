"""What the simulated NAO senses, computed from the pybullet state NaoSim reads once per tick: the
torso, the IMU, the eight FSRs and the centre of pressure (no ROS import)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pybullet as p

from nao_cpg import model

GRAVITY = 9.81
IMU_OFFSET = np.array(model.facts()["frames"]["ImuTorsoAccelerometer_frame"]["xyz"])  # in the torso frame

#: per foot: (foot link, contact points on the sole (K, 3) world, normal forces (K,))
Contacts = list[tuple[int, np.ndarray, np.ndarray]]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~40x more for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class TorsoState:
    """Torso link frame in the world: position (m), orientation quaternion (x, y, z, w), linear
    velocity of the frame origin (m/s, world), angular velocity (rad/s, world)."""

    position: np.ndarray
    orientation: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray

    def rotation(self) -> np.ndarray:
        return np.array(p.getMatrixFromQuaternion(self.orientation.tolist())).reshape(3, 3)

    def tilt(self) -> float:
        """Angle (rad) between the torso's z axis and the world vertical."""
        return float(math.acos(np.clip(self.rotation()[2, 2], -1.0, 1.0)))


@dataclass(frozen=True)
class ImuReading:
    """Torso IMU: orientation (x, y, z, w, world), gyro (rad/s) and accelerometer (m/s^2, includes
    gravity: +9.81 on z at rest) in the torso frame."""

    orientation: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


def imu_reading(torso: TorsoState, accel: np.ndarray) -> ImuReading:
    """The IMU of ``torso``, whose accelerometer point accelerates at ``accel`` (world, m/s^2)."""
    rot = torso.rotation()
    gyro = rot.T @ torso.angular_velocity
    accel = rot.T @ (accel + np.array([0.0, 0.0, GRAVITY]))
    return ImuReading(torso.orientation.copy(), gyro, accel)


def fsr_forces(contacts: Contacts, link_pose: Callable, fsr_box: dict) -> np.ndarray:
    """The 8 FSR forces (N) in the order LFsrFL, LFsrFR, LFsrRL, LFsrRR, RFsrFL, RFsrFR, RFsrRL, RFsrRR.

    Each contact force is split onto the four sensors of its foot by bilinear weights of where it
    acts (points outside the sensors' rectangle go to its nearest edge), so a foot's four readings
    add up to the normal force it carries. ``link_pose(link)`` gives a link's (position, orientation);
    ``fsr_box[foot]`` the sensors' rectangle ((x0, x1), (y0, y1)) in the foot frame."""
    out = [0.0] * 8
    for k, (foot, points, forces) in enumerate(contacts):
        if not len(forces):
            continue
        (ox, oy, oz), orn = link_pose(foot)
        r = p.getMatrixFromQuaternion(orn)  # row-major R; local = R^T (point - origin)
        (x0, x1), (y0, y1) = fsr_box[foot]
        for (px, py, pz), f in zip(points.tolist(), forces.tolist()):
            dx, dy, dz = px - ox, py - oy, pz - oz
            u = min(max((r[0] * dx + r[3] * dy + r[6] * dz - x0) / (x1 - x0), 0.0), 1.0)
            v = min(max((r[1] * dx + r[4] * dy + r[7] * dz - y0) / (y1 - y0), 0.0), 1.0)
            out[4 * k] += f * u * v  # FL
            out[4 * k + 1] += f * u * (1 - v)  # FR
            out[4 * k + 2] += f * (1 - u) * v  # RL
            out[4 * k + 3] += f * (1 - u) * (1 - v)  # RR
    return np.array(out)


def centre_of_pressure(contacts: Contacts) -> np.ndarray:
    """Centre of pressure of all the contacts (world, m); NaN when no foot touches the ground."""
    points = np.vstack([pts for _, pts, _ in contacts])
    forces = np.concatenate([f for _, _, f in contacts])
    if forces.sum() <= 1e-9:
        return np.full(3, np.nan)
    return forces @ points / forces.sum()
