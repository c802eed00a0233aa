"""NAO H25 V4 facts as Python data: joint table, limits, links, postures (no ROS import).

Everything here is read from ``nao_h25_v4.yaml`` beside this file, the project's single source of
robot numbers; ``urdf.py`` turns the same facts into ``urdf/nao.urdf``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from nao_cpg.files import read_yaml

FACTS_FILE = Path(__file__).with_name("nao_h25_v4.yaml")

#: The 18 joints the thesis' CPG drives while walking (arms and legs, no HipYawPitch).
WALK_JOINTS = (
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
    "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll",
    "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
)
#: The 10 leg joints driven during the thesis' GA episodes.
LEG_JOINTS = tuple(j for j in WALK_JOINTS if "Shoulder" not in j and "Elbow" not in j)


@dataclass(frozen=True)
class Joint:
    """One actuated joint: NAOqi name, kinematics in its parent link, and its limits."""

    name: str
    parent: str
    child: str
    origin_xyz: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    max_velocity: float  # rad/s
    max_effort: float  # N*m
    mimic: str | None = None  # joint this one copies (RHipYawPitch -> LHipYawPitch)


@dataclass(frozen=True)
class Link:
    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # ixx ixy ixz iyy iyz izz about the CoM


@lru_cache(maxsize=1)
def facts() -> dict:
    """The facts table as loaded from YAML (read once)."""
    with open(FACTS_FILE, encoding="utf-8") as f:
        return read_yaml(f)


@lru_cache(maxsize=1)
def joints() -> tuple[Joint, ...]:
    """All 26 joints in NAOqi's "Body" order."""
    table = facts()["joints"]
    out = []
    for name in facts()["body_joint_order"]:
        j = table[name]
        out.append(Joint(
            name=name, parent=j["parent"], child=j["child"],
            origin_xyz=tuple(j["origin_xyz"]), axis=tuple(j["axis"]),
            lower=float(j["lower"]), upper=float(j["upper"]),
            max_velocity=float(j["max_velocity"]), max_effort=float(j["max_effort"]),
            mimic=j.get("mimic", {}).get("joint"),
        ))
    return tuple(out)


def joint_names() -> tuple[str, ...]:
    return tuple(j.name for j in joints())


def joint(name: str) -> Joint:
    for j in joints():
        if j.name == name:
            return j
    raise KeyError(f"unknown joint {name!r}; NAO joints are {', '.join(joint_names())}")


@lru_cache(maxsize=1)
def links() -> tuple[Link, ...]:
    out = []
    for name, link in facts()["links"].items():
        i = link["inertia_com"]
        out.append(Link(name, float(link["mass"]), tuple(link["com"]),
                        (i["ixx"], i["ixy"], i["ixz"], i["iyy"], i["iyz"], i["izz"])))
    return tuple(out)


def total_mass() -> float:
    return sum(link.mass for link in links())


def postures() -> dict[str, dict[str, float]]:
    """StandInit, StandZero, Crouch: joint name -> angle (rad)."""
    return {k: dict(v) for k, v in facts()["postures"].items()}


def posture(name: str) -> dict[str, float]:
    table = postures()
    if name not in table:
        raise KeyError(f"unknown posture {name!r}; known postures: {', '.join(table)}")
    return table[name]


def limits_arrays(names: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, max_velocity, max_effort) as arrays in the order of ``names`` (default: all)."""
    js = [joint(n) for n in (names or joint_names())]
    return (np.array([j.lower for j in js]), np.array([j.upper for j in js]),
            np.array([j.max_velocity for j in js]), np.array([j.max_effort for j in js]))


def sole(side: str) -> dict:
    """Sole rectangle of foot ``side`` ('left'/'right') in its ankle frame: x_min, x_max, y_min, y_max."""
    return dict(facts()["sole"][side])


def sole_z() -> float:
    """Height of the sole plane in the ankle (AnkleRoll) frame (= -FootHeight)."""
    return float(facts()["frames"]["l_sole"]["xyz"][2])


def fsr_sensors() -> dict[str, dict]:
    """The 8 FSRs in NAOqi order LFsrFL..RFsrRR: parent link and position in it."""
    return dict(facts()["fsr"]["sensors"])
