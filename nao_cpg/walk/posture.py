"""The walk's posture solve: joint angles for two feet on the plan and a CoM target.

The torso is upright at ``torso_height`` with its yaw midway between the feet; its x/y is the CoM
target plus an offset that Newton steps (``com_iterations``) correct until the whole-body CoM of the
posture (the facts' masses) is at the target; the legs come from the closed-form IK (``kinematics``).
Head, hands and arms hold StandInit unless ``set_upper_body`` moves them (the arm swing).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nao_cpg import model
from nao_cpg.geometry import wrap_angle
from nao_cpg.walk import kinematics as kin
from nao_cpg.walk.footsteps import SIDES
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.plan import Foot

LEG_NAMES = kin.LEG_JOINTS["L"] + kin.LEG_JOINTS["R"]


@dataclass
class Posture:
    """One solved posture: ``angles`` (26, the solver's ``names`` order), ``com`` the whole-body CoM
    (3,) of the last evaluation (None without one), ``torso`` (x, y, z, yaw), ``offset`` torso x/y minus
    the CoM target, ``q_legs`` the (left 6, right 6) leg angles."""

    angles: np.ndarray
    com: np.ndarray | None
    torso: tuple
    offset: np.ndarray
    q_legs: tuple


class PostureSolver:
    """Postures of the NAO for feet on the plan (``solve``) and the CoM positions of its body parts
    (``part_positions``, with ``part_masses``) for the multibody ZMP.

    ``names``: the joint order of the angles; ``stand_feet``, ``stand_point``: a standing posture's
    feet and CoM target, where the CoM's sensitivity to the torso position (the Newton gain) is
    measured."""

    def __init__(self, names: list[str], params: WalkParameters, stand_feet: dict[str, Foot],
                 stand_point: np.ndarray):
        self.params = params
        self.names = list(names)
        index = {n: i for i, n in enumerate(self.names)}
        self._leg_idx = np.array([index[n] for n in LEG_NAMES])
        self.upper_body = {n: v for n, v in model.posture("StandInit").items() if n not in LEG_NAMES}
        self._upper_q = np.array([self.upper_body.get(nm, 0.0) for nm in self.names])
        self._upper_idx = [(n, index[n]) for n in self.upper_body]
        self._body_com = kin.BodyCom(self.upper_body)
        self._kin = kin.kinematics()
        leg = [self._kin.masses[n] for side in SIDES for n, _, _ in kin.leg_link_frames(side, np.zeros(6))]
        self.part_masses = np.array(leg + [self._kin.total_mass - sum(leg)])  # legs' links, the rest
        self._foot_height = kin.leg_geometry().foot_height
        self._com_gain = 1.0
        self._com_gain = self._com_sensitivity(stand_feet, stand_point)

    def set_upper_body(self, angles: dict[str, float] | None = None) -> None:
        """The head and arms (joint name -> rad) the CoM is computed with; None: StandInit."""
        self._body_com.set_upper_body(self.upper_body if angles is None else angles)

    def follow_upper_body(self, q: np.ndarray) -> None:
        """``set_upper_body`` with the head and arm angles of ``q`` (``names`` order)."""
        self._body_com.set_upper_body({n: q[i] for n, i in self._upper_idx})

    def solve(self, feet: dict[str, Foot], com_xy, offset: np.ndarray, iterations: int | None = None) -> Posture:
        """Joint angles for the feet (plan frame) with the torso upright at ``torso_height``, its yaw
        midway between the feet, its x/y = ``com_xy + offset`` corrected by Newton steps so that the
        whole-body CoM is at ``com_xy``. ``iterations``: Newton steps (None: ``com_iterations``; given,
        the CoM is also evaluated after the last step)."""
        p = self.params
        yaw = feet["R"][3] + 0.5 * wrap_angle(feet["L"][3] - feet["R"][3])
        rz = kin.rot_z(yaw)
        rel = {s: kin.rot_z(wrap_angle(feet[s][3] - yaw)) for s in SIDES}
        com_xy = np.asarray(com_xy, float)
        torso_xy = com_xy + offset
        n = p.com_iterations if iterations is None else iterations
        com = None
        for k in range(n + 1):
            torso = np.array([torso_xy[0], torso_xy[1], p.torso_height])
            targets = {}
            for s in SIDES:
                ankle = np.array([feet[s][0], feet[s][1], feet[s][2] + self._foot_height])
                targets[s] = (rel[s], rz.T @ (ankle - torso))
            legs = kin.legs_ik(targets["L"], targets["R"])
            ql = np.array([legs[j] for j in kin.LEG_JOINTS["L"]])
            qr = np.array([legs[j] for j in kin.LEG_JOINTS["R"]])
            if k < n or iterations is not None:
                com = torso + rz @ self._body_com.com(ql, qr)
            if k < n:
                torso_xy = torso_xy + (com_xy - com[:2]) / self._com_gain
        q = self._upper_q.copy()
        q[self._leg_idx] = np.concatenate([ql, qr])
        return Posture(q, com, (float(torso_xy[0]), float(torso_xy[1]), p.torso_height, yaw),
                       torso_xy - com_xy, (ql, qr))

    def _com_sensitivity(self, feet: dict[str, Foot], point) -> float:
        """How far the whole-body CoM moves per metre of torso shift with the feet fixed (~0.76): the
        Newton gain of the torso correction."""
        c0 = self.solve(feet, point, np.zeros(2), iterations=0).com
        c1 = self.solve(feet, point, np.array([0.01, 0.0]), iterations=0).com
        return float((c1[0] - c0[0]) / 0.01)

    def part_positions(self, posture: Posture) -> np.ndarray:
        """CoM positions (plan frame, (K, 3)) of the body parts of ``part_masses``: the 12 leg links and
        the rest of the body lumped at its CoM (it moves rigidly with the upright torso)."""
        tx, ty, tz, yaw = posture.torso
        rz = kin.rot_z(yaw)
        origin = np.array([tx, ty, tz])
        pts = []
        for side, q in zip(SIDES, posture.q_legs):
            for name, r, pos in kin.leg_link_frames(side, q):
                pts.append(r @ self._kin.coms[name] + pos)
        pts.append(self._body_com.rest_com())
        return origin + np.array(pts) @ rz.T
