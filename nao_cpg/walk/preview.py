"""ZMP preview control of the cart-table model (Kajita et al., ICRA 2003), pure numpy/scipy.

Per horizontal axis the CoM is a cart of state ``x = (c, c_dot, c_ddot)`` driven by its jerk ``u``:

    x[k+1] = A x[k] + B u[k],   A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],  B = [T^3/6, T^2/2, T]
    p[k]   = C x[k],            C = [1, 0, -z_c/g]                       (the ZMP of the cart-table)

The servo is augmented with the integral of the ZMP error (Katayama et al. 1985): the discrete
Riccati equation (``scipy.linalg.solve_discrete_are``) of the incremental system
``X = (e, dx)``, ``A~ = [[1, C A], [0, A]]``, ``B~ = [C B, B]``, weights ``Q = diag(Qe, Qx I3)``, ``R``,
gives the gains of

    u[k] = -Gi * sum_{i<=k} (p[i] - p_ref[i]) - Gx x[k] - sum_{j=1..N} Gd[j] p_ref[k+j]

with ``Gd[j] = -(R + B~' P B~)^-1 B~' (A_c')^(j-1) P I~`` (``A_c = A~ - B~ K``, ``I~ = (1, 0, 0, 0)``).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

GRAVITY = 9.81


class PreviewController:
    """Two-axis (x, y) ZMP preview servo.

    Parameters
    ----------
    dt : float
        Control period (s), e.g. 0.01.
    com_height : float
        Height ``z_c`` of the CoM above the ground (m).
    preview_s : float
        Preview horizon (s); ``N = round(preview_s / dt)`` future ZMP samples are used (1.2 s).
    qe, qx, r : float
        Weights on the ZMP error, the state increment and the jerk increment (1, 0, 1e-6).
    gravity : float
        m/s^2 (9.81).

    Use: ``reset(c)`` puts the CoM at rest at ``c`` (2,), then every tick ``update(p_ref)`` with the
    reference ZMP at the next ``N`` ticks (array (N, 2), ``p_ref[0]`` for ``k+1``) advances one tick and
    returns the new CoM position. ``state`` is (3, 2): position, velocity, acceleration per axis;
    ``zmp`` the cart-table ZMP of the current state.
    """

    def __init__(self, dt: float, com_height: float, preview_s: float = 1.2, qe: float = 1.0,
                 qx: float = 0.0, r: float = 1e-6, gravity: float = GRAVITY):
        if dt <= 0 or com_height <= 0 or preview_s <= 0:
            raise ValueError("dt, com_height and preview_s must be positive")
        self.dt, self.com_height, self.gravity = float(dt), float(com_height), float(gravity)
        self.n_preview = int(round(preview_s / dt))
        t = self.dt
        self.A = np.array([[1.0, t, t * t / 2], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
        self.B = np.array([[t ** 3 / 6], [t * t / 2], [t]])
        self.C = np.array([[1.0, 0.0, -self.com_height / self.gravity]])
        a_t = np.block([[np.eye(1), self.C @ self.A], [np.zeros((3, 1)), self.A]])
        b_t = np.vstack([self.C @ self.B, self.B])
        q_t = np.diag([qe, qx, qx, qx])
        p = solve_discrete_are(a_t, b_t, q_t, np.array([[r]]))
        inv = 1.0 / (r + (b_t.T @ p @ b_t).item())
        k = inv * (b_t.T @ p @ a_t)
        self.Gi = float(k[0, 0])
        self.Gx = k[0, 1:].copy()
        a_c = a_t - b_t @ k
        x_vec = -a_c.T @ p @ np.array([[1.0], [0.0], [0.0], [0.0]])
        gd = np.empty(self.n_preview)
        gd[0] = -self.Gi
        for j in range(1, self.n_preview):
            gd[j] = inv * (b_t.T @ x_vec).item()
            x_vec = a_c.T @ x_vec
        self.Gd = gd
        self.reset(np.zeros(2))

    def reset(self, com_xy) -> None:
        """CoM at rest at ``com_xy`` (the ZMP there too); error integral cleared."""
        self.state = np.zeros((3, 2))
        self.state[0] = np.asarray(com_xy, float)
        self.error_sum = np.zeros(2)

    @property
    def zmp(self) -> np.ndarray:
        return (self.C @ self.state)[0]

    def update(self, p_ref: np.ndarray, p_ref_now: np.ndarray | None = None) -> np.ndarray:
        """One tick. ``p_ref`` (N, 2): reference ZMP at ticks k+1..k+N (shorter arrays are padded with
        their last row). ``p_ref_now``: reference at tick k (defaults to ``p_ref[0]``). Returns the CoM
        (2,) at tick k+1."""
        p_ref = np.asarray(p_ref, float)
        if len(p_ref) < self.n_preview:
            p_ref = np.vstack([p_ref, np.repeat(p_ref[-1:], self.n_preview - len(p_ref), axis=0)])
        now = p_ref[0] if p_ref_now is None else np.asarray(p_ref_now, float)
        self.error_sum += self.zmp - now
        u = -self.Gi * self.error_sum - self.Gx @ self.state - self.Gd @ p_ref[: self.n_preview]
        self.state = self.A @ self.state + self.B @ u[None, :]
        return self.state[0].copy()

    def predict(self, p_ref: np.ndarray, n: int) -> np.ndarray:
        """States (n, 3, 2) of the next ``n`` ticks, without changing the controller. ``p_ref`` (n + N + 1,
        2): the reference at ticks k, k+1, ..., k+n+N (k = now)."""
        p_ref = np.asarray(p_ref, float)
        need = n + self.n_preview + 1
        if len(p_ref) < need:
            p_ref = np.vstack([p_ref, np.repeat(p_ref[-1:], need - len(p_ref), axis=0)])
        windows = np.lib.stride_tricks.sliding_window_view(p_ref[1:need], self.n_preview, axis=0)
        future = np.einsum("iaj,j->ia", windows[:n], self.Gd)  # (n, 2): sum_j Gd[j] p_ref[i+1+j]
        x = self.state.copy()
        e = self.error_sum.copy()
        c_row, gx, gi = self.C[0], self.Gx, self.Gi
        out = np.empty((n, 3, 2))
        for i in range(n):
            e = e + (c_row @ x - p_ref[i])
            u = -gi * e - gx @ x - future[i]
            x = self.A @ x + self.B @ u[None, :]
            out[i] = x
        return out
