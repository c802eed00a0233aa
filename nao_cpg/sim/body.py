"""The NAO's body in a pybullet world: load the URDF, index its joints and links, and set the
dynamics, self-collisions and motors NaoSim relies on; no ROS import."""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from nao_cpg import model
from nao_cpg.model.urdf import SELF_COLLISION_LINKS

SPAWN_POSITION = (0.0, 0.0, 0.5)


@contextlib.contextmanager
def _quiet_stdout():
    """pybullet's URDF loader prints every fixed-link merge to C stdout; keep our stdout clean."""
    try:
        fd = os.dup(1)
    except OSError:
        yield
        return
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(fd, 1)
            os.close(fd)


@dataclass(frozen=True)
class Body:
    """A loaded robot: its pybullet id, where each joint and link is, and what the sensors need."""
    robot: int
    link_index: dict[str, int]         # link name -> pybullet link index (the torso: -1)
    joint_index: np.ndarray            # pybullet joint index of each NAOqi joint, in model order
    feet: tuple[int, int]              # the left and right ankle links (the soles)
    link_masses: np.ndarray            # kg, the torso first, then every link by index
    base_inertial_pos: np.ndarray      # the torso's centre of mass in its link frame
    base_inertial_orn: np.ndarray
    inertial_to_link: tuple            # pybullet transform: torso CoM frame -> torso link frame
    fsr_box: dict[int, tuple]          # foot link -> ((rear x, front x), (right y, left y)) of its FSRs


def fsr_rectangle(side: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """((rear x, front x), (right y, left y)) of one foot's four FSRs in its ankle frame."""
    xyz = {n[4:]: s["xyz"] for n, s in model.fsr_sensors().items() if n.startswith(side)}
    return (xyz["RL"][0], xyz["FL"][0]), (xyz["FR"][1], xyz["FL"][1])


def _indices(robot: int, c: int) -> tuple[dict[str, int], dict[str, int]]:
    """(joint name -> index, link name -> index) of a loaded robot."""
    joints, links = {}, {p.getBodyInfo(robot, physicsClientId=c)[0].decode(): -1}
    for i in range(p.getNumJoints(robot, physicsClientId=c)):
        info = p.getJointInfo(robot, i, physicsClientId=c)
        joints[info[1].decode()] = i
        links[info[12].decode()] = i
    return joints, links


def _filter_self_collisions(robot: int, link_index: dict[str, int], c: int) -> None:
    """Only the legs may collide with each other (left shin/foot against right shin/foot)."""
    keep = {link_index[n] for n in SELF_COLLISION_LINKS}
    left = {link_index["LTibia"], link_index["l_ankle"]}
    ids = list(link_index.values())
    for a in ids:
        for b in ids:
            if a < b and not (a in keep and b in keep and ((a in left) != (b in left))):
                p.setCollisionFilterPair(robot, robot, a, b, 0, physicsClientId=c)


def load_body(c: int, urdf: Path, joint_names: list[str], fixed_base: bool, foot_friction: float) -> Body:
    """Load ``urdf`` into client ``c``; ValueError when it lacks one of ``joint_names``."""
    flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_MERGE_FIXED_LINKS | p.URDF_USE_SELF_COLLISION
    with _quiet_stdout():
        robot = p.loadURDF(str(urdf), list(SPAWN_POSITION), flags=flags, useFixedBase=fixed_base,
                           physicsClientId=c)
    by_name, link_index = _indices(robot, c)
    missing = [n for n in joint_names if n not in by_name]
    if missing:
        raise ValueError(f"{urdf} lacks joints {missing}")
    joint_index = np.array([by_name[n] for n in joint_names])
    feet = (link_index["l_ankle"], link_index["r_ankle"])
    n_links = p.getNumJoints(robot, physicsClientId=c)
    for i in range(-1, n_links):
        p.changeDynamics(robot, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
    for foot in feet:
        p.changeDynamics(robot, foot, lateralFriction=foot_friction, physicsClientId=c)
    _filter_self_collisions(robot, link_index, c)
    # velocity motors that pybullet enables by default would act as joint friction: switch them off
    p.setJointMotorControlArray(robot, joint_index.tolist(), p.VELOCITY_CONTROL,
                                forces=[0.0] * len(joint_index), physicsClientId=c)
    masses = np.array([p.getDynamicsInfo(robot, i, physicsClientId=c)[0] for i in range(-1, n_links)])
    base_info = p.getDynamicsInfo(robot, -1, physicsClientId=c)
    return Body(robot=robot, link_index=link_index, joint_index=joint_index, feet=feet, link_masses=masses,
                base_inertial_pos=np.array(base_info[3]), base_inertial_orn=np.array(base_info[4]),
                inertial_to_link=p.invertTransform(base_info[3], base_info[4]),
                fsr_box={foot: fsr_rectangle(side) for foot, side in zip(feet, "LR")})
