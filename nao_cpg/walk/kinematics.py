"""NAO forward kinematics, whole-body centre of mass and closed-form leg inverse kinematics (numpy).

Everything is built from the facts table (``nao_cpg.model``): joint origins and axes, link masses and
CoMs, the sole frame. Frames follow the facts: X forward, Y left, Z up; at the zero posture every link
frame has the torso's orientation, so a link frame is its parent's, moved by the joint origin and
rotated about the joint axis by the joint angle (exactly what the URDF, hence pybullet, does).

Leg inverse kinematics (the B-Human / rUNSWift derivation, Graf et al. 2009):

* the hip-to-ankle distance gives the knee (law of cosines, thigh ``A`` = 0.100 m, tibia ``B`` =
  0.1029 m);
* the hip position seen from the ankle frame gives AnkleRoll and AnklePitch;
* what is left of the foot orientation is the thigh orientation ``R_a(q0) Rx(q1) Ry(q2)``. The
  HipYawPitch axis of the left leg is ``Rx(-pi/4) e_y`` (``(0, 1, -1)/sqrt 2``), so
  ``Rx(pi/4) R_thigh = Ry(q0) Rx(q1 + pi/4) Ry(q2)``: a Y-X-Y Euler decomposition gives HipYawPitch,
  HipRoll and HipPitch in closed form (mirrored for the right leg, axis ``(0, 1, 1)/sqrt 2``).

NAO has one HipYawPitch motor for both legs. ``legs_ik`` solves each leg alone for its HipYawPitch,
takes their mean, and then solves both legs' remaining five joints for that shared value: ankle
position and sole normal are met exactly, only the foot yaw about the sole normal can differ from the
request (by less than ~0.01 rad when the torso yaw is midway between the feet yaws, as the walk
keeps it; exactly nothing when the feet are placed symmetrically).

Domain of the closed form: each ankle below its hip, seen both from the hip (HipYawPitch frame) and
from the foot, with the knee bent forward (KneePitch >= 0) - every standing and walking posture.
Outside it, atan2 picks the other branch; unreachable distances are clamped to the straight leg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from nao_cpg import model
from nao_cpg.geometry import wrap_angle

LEG_JOINTS = {
    "L": ("LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll"),
    "R": ("RHipYawPitch", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll"),
}
_QUARTER = math.pi / 4


# ------------------------------------------------------------------ rotations
def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis, a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(a) * k + (1.0 - math.cos(a)) * (k @ k)


def transform(rotation: np.ndarray | None = None, position=None) -> np.ndarray:
    """4x4 homogeneous transform."""
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    if position is not None:
        t[:3, 3] = position
    return t


# ------------------------------------------------------------------ the leg geometry from the facts
@dataclass(frozen=True)
class LegGeometry:
    """Leg dimensions (m) read from the facts' joint origins and sole frame."""

    hip_y: float  # |y| of the HipYawPitch joints in the torso frame (0.050)
    hip_z: float  # z of the HipYawPitch joints in the torso frame (-0.085)
    thigh: float  # hip to knee (0.100)
    tibia: float  # knee to ankle (0.1029)
    foot_height: float  # ankle to sole (0.04519)


@lru_cache(maxsize=1)
def leg_geometry() -> LegGeometry:
    hyp = model.joint("LHipYawPitch").origin_xyz
    knee = model.joint("LKneePitch").origin_xyz
    ankle = model.joint("LAnklePitch").origin_xyz
    for name in ("LHipRoll", "LHipPitch", "LAnkleRoll"):  # the closed form assumes coincident axes
        if any(model.joint(name).origin_xyz):
            raise ValueError(f"{name} has a non-zero origin: the closed-form leg IK does not apply")
    return LegGeometry(hip_y=abs(hyp[1]), hip_z=hyp[2], thigh=-knee[2], tibia=-ankle[2],
                       foot_height=-model.sole_z())


# ------------------------------------------------------------------ forward kinematics (whole body)
class Kinematics:
    """Forward kinematics and centre of mass of the whole robot from the facts table.

    ``links(angles)`` returns each link's frame in the torso frame as a 4x4 transform; ``com(angles)``
    the whole-body centre of mass in the torso frame. ``angles`` maps NAOqi joint names to radians;
    missing joints are 0, RHipYawPitch follows LHipYawPitch (the one motor) unless given.
    """

    def __init__(self):
        self.joints = model.joints()
        self._by_child = {j.child: j for j in self.joints}
        self.masses = {link.name: link.mass for link in model.links()}
        self.coms = {link.name: np.array(link.com) for link in model.links()}
        self.total_mass = float(sum(self.masses.values()))
        self.frames = {n: (f["parent"], np.array(f["xyz"])) for n, f in model.facts()["frames"].items()}
        self._order = self._topological()
        self._origins = {j.name: np.array(j.origin_xyz) for j in self.joints}
        self._axes = {j.name: np.array(j.axis) / np.linalg.norm(j.axis) for j in self.joints}

    def _topological(self) -> list:
        done, order = {"torso"}, []
        pending = list(self.joints)
        while pending:
            rest = []
            for j in pending:
                if j.parent in done:
                    order.append(j)
                    done.add(j.child)
                else:
                    rest.append(j)
            if len(rest) == len(pending):
                raise ValueError(f"joints not connected to the torso: {[j.name for j in rest]}")
            pending = rest
        return order

    def links(self, angles: dict[str, float]) -> dict[str, np.ndarray]:
        q = dict(angles)
        if "RHipYawPitch" not in q and "LHipYawPitch" in q:
            q["RHipYawPitch"] = q["LHipYawPitch"]
        out = {"torso": np.eye(4)}
        for j in self._order:
            parent = out[j.parent]
            local = transform(rot_axis(self._axes[j.name], float(q.get(j.name, 0.0))), self._origins[j.name])
            out[j.child] = parent @ local
        for name, (parent, xyz) in self.frames.items():
            if name not in out and parent in out:
                out[name] = out[parent] @ transform(None, xyz)
        return out

    def com(self, angles: dict[str, float], links: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Whole-body CoM (m) in the torso frame."""
        frames = links if links is not None else self.links(angles)
        acc = np.zeros(3)
        for name, m in self.masses.items():
            t = frames[name]
            acc += m * (t[:3, :3] @ self.coms[name] + t[:3, 3])
        return acc / self.total_mass


@lru_cache(maxsize=1)
def kinematics() -> Kinematics:
    return Kinematics()


def forward_kinematics(angles: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link and frame of the facts (torso, LThigh, l_ankle, l_sole, ...) as a 4x4 in the torso frame."""
    return kinematics().links(angles)


def center_of_mass(angles: dict[str, float]) -> np.ndarray:
    """Whole-body centre of mass (m) in the torso frame."""
    return kinematics().com(angles)


# ------------------------------------------------------------------ fast leg chain (used every tick)
_RX = {"L": (rot_x(-_QUARTER), rot_x(_QUARTER)), "R": (rot_x(_QUARTER), rot_x(-_QUARTER))}
_HIPS = {"L": None, "R": None}


def _hip(side: str) -> np.ndarray:
    if _HIPS[side] is None:
        g = leg_geometry()
        _HIPS[side] = np.array([0.0, g.hip_y if side == "L" else -g.hip_y, g.hip_z])
    return _HIPS[side]


def _hyp_rotation(side: str, q0: float) -> np.ndarray:
    """Rotation of the HipYawPitch joint: about Rx(-pi/4) e_y (left) or Rx(pi/4) e_y (right)."""
    a, b = _RX[side]
    return a @ rot_y(q0) @ b


_LEG_LINKS = {"L": ("LPelvis", "LHip", "LThigh", "LTibia", "LAnklePitch", "l_ankle"),
              "R": ("RPelvis", "RHip", "RThigh", "RTibia", "RAnklePitch", "r_ankle")}


def leg_link_frames(side: str, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(link, rotation, position) of the six links of one leg in the torso frame, for its six joint
    angles ``q`` (HipYawPitch, HipRoll, HipPitch, KneePitch, AnklePitch, AnkleRoll)."""
    g = leg_geometry()
    names = _LEG_LINKS[side]
    hip = _hip(side)
    r0 = _hyp_rotation(side, q[0])
    r1 = r0 @ rot_x(q[1])
    r2 = r1 @ rot_y(q[2])
    knee = hip + r2 @ np.array([0.0, 0.0, -g.thigh])
    r3 = r2 @ rot_y(q[3])
    ankle = knee + r3 @ np.array([0.0, 0.0, -g.tibia])
    r4 = r3 @ rot_y(q[4])
    r5 = r4 @ rot_x(q[5])
    return [(names[0], r0, hip), (names[1], r1, hip), (names[2], r2, hip), (names[3], r3, knee),
            (names[4], r4, ankle), (names[5], r5, ankle)]


def leg_fk(side: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle (AnkleRoll / ``l_ankle``) frame of one leg in the torso frame: (rotation 3x3, position)."""
    _, r, p = leg_link_frames(side, q)[-1]
    return r, p


def _knee(dist: float, g: LegGeometry) -> float:
    c = (dist * dist - g.thigh ** 2 - g.tibia ** 2) / (2 * g.thigh * g.tibia)
    return math.acos(min(1.0, max(-1.0, c)))


def leg_ik_6dof(side: str, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Six joint angles of one leg that put its ankle frame at (rotation, position) in the torso frame
    (closed form; an unreachable distance is clamped to the straight / folded leg)."""
    g = leg_geometry()
    p = np.asarray(position, float) - _hip(side)
    q3 = _knee(math.sqrt(float(p @ p)), g)
    d = rotation.T @ p  # hip-to-ankle vector in the ankle frame = Rx(-q5) Ry(-q4) w
    q5 = math.atan2(-d[1], -d[2])
    ux, uz = d[0], -math.hypot(d[1], d[2])
    wx, wz = g.thigh * math.sin(q3), -g.thigh * math.cos(q3) - g.tibia
    q4 = wrap_angle(math.atan2(wx, wz) - math.atan2(ux, uz))
    thigh = rotation @ rot_x(-q5) @ rot_y(-(q3 + q4))
    s = 1.0 if side == "L" else -1.0
    m = rot_x(s * _QUARTER) @ thigh  # = Ry(q0) Rx(q1 + s pi/4) Ry(q2)
    sb = math.hypot(m[0, 1], m[2, 1])
    if side == "L":
        q0, q2, b = math.atan2(m[0, 1], m[2, 1]), math.atan2(m[1, 0], -m[1, 2]), math.atan2(sb, m[1, 1])
        q1 = b - _QUARTER
    else:
        q0, q2, b = math.atan2(-m[0, 1], -m[2, 1]), math.atan2(-m[1, 0], m[1, 2]), -math.atan2(sb, m[1, 1])
        q1 = b + _QUARTER
    return np.array([q0, q1, q2, q3, q4, q5])


def leg_ik_5dof(side: str, rotation: np.ndarray, position: np.ndarray, q0: float) -> np.ndarray:
    """Leg joints for a given HipYawPitch ``q0``: ankle position and sole normal exact, foot yaw as
    close as five joints allow."""
    g = leg_geometry()
    r0 = _hyp_rotation(side, q0)
    p = r0.T @ (np.asarray(position, float) - _hip(side))  # = Rx(q1) Ry(q2) v
    rr = r0.T @ rotation
    q3 = _knee(math.sqrt(float(p @ p)), g)
    q1 = math.atan2(p[1], -p[2])
    x, z = p[0], -math.hypot(p[1], p[2])
    vx, vz = -g.tibia * math.sin(q3), -g.thigh - g.tibia * math.cos(q3)
    q2 = wrap_angle(math.atan2(x, z) - math.atan2(vx, vz))
    n = rot_y(-(q2 + q3)) @ rot_x(-q1) @ rr  # ~ Ry(q4) Rx(q5)
    q5 = math.atan2(-n[1, 2], math.hypot(n[0, 2], n[2, 2]))
    q4 = math.atan2(n[0, 2], n[2, 2])
    return np.array([q0, q1, q2, q3, q4, q5])


def legs_ik(left: tuple[np.ndarray, np.ndarray], right: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    """Joint angles of both legs (12 NAOqi names) for the ankle frames ``left`` and ``right``, each
    (rotation 3x3, position) in the torso frame, with one shared HipYawPitch (the mean of the two
    legs' own solutions)."""
    q0 = 0.5 * (leg_ik_6dof("L", *left)[0] + leg_ik_6dof("R", *right)[0])
    out = {}
    for side, (rot, pos) in (("L", left), ("R", right)):
        out.update(zip(LEG_JOINTS[side], leg_ik_5dof(side, rot, pos, q0).tolist()))
    return out


def sole_to_ankle(rotation: np.ndarray, position) -> tuple[np.ndarray, np.ndarray]:
    """Ankle frame for a sole frame (the sole is the ankle frame moved down by the foot height)."""
    return rotation, np.asarray(position, float) + rotation @ np.array([0.0, 0.0, leg_geometry().foot_height])


# ------------------------------------------------------------------ CoM of the legs + a fixed rest
class BodyCom:
    """Whole-body CoM in the torso frame, fast: the legs from ``leg_link_frames``, the rest of the body
    (head, arms) from the full FK of a posture that changes only when ``set_upper_body`` is called."""

    def __init__(self, upper_body: dict[str, float]):
        k = kinematics()
        self.total_mass = k.total_mass
        self._masses = k.masses
        self._coms = k.coms
        self._leg_links = {n for side in "LR" for n, _, _ in leg_link_frames(side, np.zeros(6))}
        self.set_upper_body(upper_body)

    def set_upper_body(self, angles: dict[str, float]) -> None:
        frames = kinematics().links(angles)
        acc = np.zeros(3)
        for name, m in self._masses.items():
            if name not in self._leg_links:
                t = frames[name]
                acc += m * (t[:3, :3] @ self._coms[name] + t[:3, 3])
        self._rest = acc
        self._rest_mass = sum(m for n, m in self._masses.items() if n not in self._leg_links)

    def rest_com(self) -> np.ndarray:
        """CoM (torso frame) of everything but the legs: torso, head, arms."""
        return self._rest / self._rest_mass

    def com(self, q_left: np.ndarray, q_right: np.ndarray) -> np.ndarray:
        acc = self._rest.copy()
        for side, q in (("L", q_left), ("R", q_right)):
            for name, r, p in leg_link_frames(side, q):
                acc += self._masses[name] * (r @ self._coms[name] + p)
        return acc / self.total_mass
