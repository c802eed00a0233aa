"""The robot's TF tree from a URDF (no ROS import): what robot_state_publisher and an odometry node
publish, for sim_node (on ``/tf`` where tf2_msgs can be imported) and the recorder (into every bag).

REP 105 and REP 120: ``odom`` -> ``base_footprint`` -> ``base_link`` -> every link. ``base_footprint``
is on the ground below the torso: the odometry's x, y and yaw, z = 0; ``base_link`` sits above it at
the torso's height, rolled and pitched as the torso is. The URDF's fixed joints give the static
transforms (``/tf_static``, once), its revolute joints one transform per joint from the joint angle
(``/tf``). A transform is ``(parent, child, (x, y, z), (qx, qy, qz, qw))``.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nao_cpg import cdr
from nao_cpg.stamps import seconds

ODOM, FOOTPRINT, BASE = "odom", "base_footprint", "base_link"

Transform = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the URDF's fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def quaternion_multiply(a, b) -> tuple[float, float, float, float]:
    """a ⊗ b, both (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def rotate(q, v) -> np.ndarray:
    """The vector ``v`` rotated by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # "revolute" (continuous, prismatic are not in the NAO) or "fixed"
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # of the origin's rpy
    axis: tuple[float, float, float]
    mimic: str | None


class TfTree:
    """The URDF's joints as TF: ``static()``, ``moving(positions)``, ``footprint(...)`` and, to check
    them, ``link_poses(...)`` (every link's pose in ``odom``, the transforms chained)."""

    def __init__(self, urdf_text: str):
        root = ET.fromstring(urdf_text)
        joints = []
        for j in root.findall("joint"):
            origin = j.find("origin")
            xyz = tuple(float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split())
            rpy = tuple(float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split())
            axis = j.find("axis")
            mimic = j.find("mimic")
            kind = j.get("type")
            if kind not in ("revolute", "fixed"):
                raise ValueError(f"joint {j.get('name')!r}: type {kind!r} is not one TfTree handles")
            joints.append(UrdfJoint(j.get("name"), kind, j.find("parent").get("link"), j.find("child").get("link"),
                                    xyz, quaternion_from_rpy(*rpy),
                                    tuple(float(v) for v in axis.get("xyz").split()) if axis is not None else (1, 0, 0),
                                    mimic.get("joint") if mimic is not None else None))
        children = {j.child for j in joints}
        roots = {link.get("name") for link in root.findall("link")} - children
        if roots != {BASE}:
            raise ValueError(f"the URDF's root must be {BASE!r} (REP 105), it is {sorted(roots)}")
        self.joints = joints
        self.revolute = [j for j in joints if j.kind == "revolute"]

    @classmethod
    def from_file(cls, path: str | Path) -> TfTree:
        return cls(Path(path).read_text(encoding="utf-8"))

    def static(self) -> list[Transform]:
        """The fixed joints' transforms (``/tf_static``)."""
        return [(j.parent, j.child, j.xyz, j.rotation) for j in self.joints if j.kind == "fixed"]

    def moving(self, positions: dict[str, float]) -> list[Transform]:
        """The revolute joints' transforms at ``positions`` (joint name -> rad; a mimic joint follows
        its joint when not given, a joint given neither way stays at 0)."""
        out = []
        for j in self.revolute:
            q = positions.get(j.name)
            if q is None:
                q = positions.get(j.mimic, 0.0) if j.mimic else 0.0
            s = math.sin(q / 2)
            turn = (j.axis[0] * s, j.axis[1] * s, j.axis[2] * s, math.cos(q / 2))
            rotation = turn if j.rotation == (0.0, 0.0, 0.0, 1.0) else quaternion_multiply(j.rotation, turn)
            out.append((j.parent, j.child, j.xyz, rotation))
        return out

    @staticmethod
    def footprint(position, orientation) -> list[Transform]:
        """odom -> base_footprint -> base_link for the torso at ``position`` (x, y, z), ``orientation``
        (x, y, z, w) in odom (the odometry's pose)."""
        x, y, z = (float(v) for v in position)
        qx, qy, qz, qw = (float(v) for v in orientation)
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        heading = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        tilt = quaternion_multiply((0.0, 0.0, -heading[2], heading[3]), (qx, qy, qz, qw))
        return [(ODOM, FOOTPRINT, (x, y, 0.0), heading), (FOOTPRINT, BASE, (0.0, 0.0, z), tilt)]

    def link_poses(self, position, orientation, positions: dict[str, float]) -> dict[str, tuple[np.ndarray, tuple]]:
        """Every frame's (position, orientation) in odom: the footprint, static and moving transforms
        chained from odom (the forward kinematics TF gives a viewer)."""
        poses = {ODOM: (np.zeros(3), (0.0, 0.0, 0.0, 1.0))}
        edges = {child: (parent, xyz, q) for parent, child, xyz, q in
                 self.footprint(position, orientation) + self.static() + self.moving(positions)}

        def pose(frame: str):
            if frame not in poses:
                parent, xyz, q = edges[frame]
                p_pos, p_q = pose(parent)
                poses[frame] = (p_pos + rotate(p_q, xyz), quaternion_multiply(p_q, q))
            return poses[frame]
        for frame in edges:
            pose(frame)
        return poses


def tf_of_joint_state(tree: TfTree, data: bytes) -> tuple[float, bytes]:
    """(stamp, TFMessage bytes) of the moving joints for a sensor_msgs/JointState's CDR bytes."""
    (sec, nanosec), names, positions = cdr.read_joint_state(data)
    t = seconds(sec, nanosec)
    return t, cdr.tf_message(t, tree.moving(dict(zip(names, positions.tolist()))))


def tf_of_odometry(data: bytes) -> tuple[float, bytes]:
    """(stamp, TFMessage bytes) of odom -> base_footprint -> base_link for a nav_msgs/Odometry's bytes."""
    t, pose = cdr.read_odometry(data)
    return t, cdr.tf_message(t, TfTree.footprint(pose[:3], pose[3:]))
