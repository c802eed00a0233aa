"""The multibody ZMP correction of the walk (Kajita's two-stage preview control).

The cart-table model the preview controller plans with ignores the legs' own motion: the swing leg
moves the real ZMP by up to ~2 cm. Along the plan, the ZMP the whole multibody robot would produce
(swing-leg accelerations included) is predicted one step period at a time, one preview horizon ahead;
its difference to the cart-table ZMP of the same motion is the correction, subtracted from the
reference the cart-table tracks.
"""
from __future__ import annotations

import math

import numpy as np

from nao_cpg.walk.plan import FootstepPlan
from nao_cpg.walk.posture import PostureSolver
from nao_cpg.walk.preview import GRAVITY, PreviewController


def multibody_zmp(positions: np.ndarray, masses: np.ndarray, h: float) -> np.ndarray:
    """ZMP (x, y) of point masses ``masses`` (K,) at ``positions`` (S, K, 3) sampled every ``h`` s, at
    the S - 2 inner samples (accelerations by central differences)."""
    acc = (positions[2:] - 2 * positions[1:-1] + positions[:-2]) / (h * h)
    pos = positions[1:-1]
    load = masses * (acc[:, :, 2] + GRAVITY)
    den = load.sum(axis=1)
    return np.stack([(load * pos[:, :, 0] - masses * pos[:, :, 2] * acc[:, :, 0]).sum(axis=1) / den,
                     (load * pos[:, :, 1] - masses * pos[:, :, 2] * acc[:, :, 1]).sum(axis=1) / den],
                    axis=1)


class ZmpCorrection:
    """Predicted multibody-minus-cart-table ZMP (x, y) at sample times (``t``, ``v``), known up to
    ``until`` (engine time, s). ``values(times)`` interpolates it (0 outside the samples).

    ``preview``: the engine's preview controller (its prediction gives the CoM the plan will
    produce); ``solver``: the postures and body parts; ``com_height``: the cart-table's ``z_c`` (m)."""

    def __init__(self, dt: float, preview: PreviewController, solver: PostureSolver, com_height: float):
        self.params = solver.params
        self.dt = dt
        self.preview = preview
        self.solver = solver
        self.com_height = com_height
        self.reset()

    def reset(self) -> None:
        self.t = np.zeros(0)
        self.v = np.zeros((0, 2))
        self.until = 0.0

    def values(self, times: np.ndarray) -> np.ndarray:
        """The correction (len(times), 2) at ``times``."""
        if not len(self.t):
            return np.zeros((len(times), 2))
        return np.stack([np.interp(times, self.t, self.v[:, 0], 0.0, 0.0),
                         np.interp(times, self.t, self.v[:, 1], 0.0, 0.0)], axis=1)

    def cut(self, t: float) -> None:
        """Forget the prediction after ``t`` (the plan changed from there)."""
        keep = self.t <= t + 1e-9
        self.t, self.v = self.t[keep], self.v[keep]
        self.until = min(self.until, t)

    def extend(self, now: float, plan: FootstepPlan, offset: np.ndarray) -> None:
        """Predict the multibody ZMP one step period at a time until one preview horizon ahead of
        ``now``; ``offset``: the torso offset of the last posture (the first Newton guess)."""
        p = self.params
        if not p.multibody_correction:
            return
        h = 2 * self.dt  # sample spacing of the prediction
        # the first sample's neighbour (a - h) must be a predicted tick (>= now + dt)
        self.until = max(self.until, now + h + self.dt)
        horizon = now + p.preview_s
        while self.until < horizon - 1e-9:
            sample_t, com, cart = self._planned_com(now, self.until, self.until + p.step_period_s, h, plan)
            guess = offset.copy()
            pts = []
            for tj, cj in zip(sample_t, com):
                feet = plan.loaded_feet(plan.feet_at(tj), plan.zmp(np.array([tj]))[0])
                post = self.solver.solve(feet, cj, guess)
                guess = post.offset
                pts.append(self.solver.part_positions(post))
            delta = multibody_zmp(np.array(pts), self.solver.part_masses, h) - cart[1:-1]
            t_new = sample_t[1:-1]
            keep = self.t < t_new[0] - 1e-9
            self.t = np.concatenate([self.t[keep], t_new])
            self.v = np.vstack([self.v[keep], delta])
            self.until = float(t_new[-1])
        old = self.t < now - 1.0
        if old.any():
            self.t, self.v = self.t[~old], self.v[~old]

    def _planned_com(self, now: float, a: float, b: float, h: float,
                     plan: FootstepPlan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample times every ``h`` from ``a - h`` to ``b + h``, the CoM (S, 2) the preview controller
        will produce there (with the corrections known so far) and its cart-table ZMP (S, 2)."""
        n = int(math.ceil((b + h - now) / self.dt)) + 1
        ticks = now + self.dt * np.arange(n + self.preview.n_preview + 1)
        refs = plan.zmp(ticks) - self.values(ticks)
        states = self.preview.predict(refs, n)  # states at now + dt, ..., now + n dt
        sample_t = a + h * np.arange(-1, int(round((b - a) / h)) + 2)
        idx = np.clip(np.round((sample_t - now) / self.dt).astype(int) - 1, 0, n - 1)
        com = states[idx, 0]  # (S, 2)
        cart = com - (self.com_height / GRAVITY) * states[idx, 2]
        return sample_t, com, cart
