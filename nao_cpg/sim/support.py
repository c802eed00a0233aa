"""The support polygon and the centre of pressure's margin to its edges (no ROS, no pybullet)."""
from __future__ import annotations

import numpy as np


def convex_hull(points_xy) -> np.ndarray:
    """(H, 2) the convex hull of ``points_xy`` (K, 2), counter-clockwise, collinear points dropped
    (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.asarray(points_xy, float).reshape(-1, 2).tolist())))
    if len(pts) <= 2:
        return np.array(pts, float).reshape(-1, 2)

    def half(seq):
        out: list = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out[:-1]

    return np.array(half(pts) + half(reversed(pts)), float)


def margin(point_xy, hull_xy) -> float:
    """Signed distance (m) from ``point_xy`` to the nearest edge line of the convex polygon
    ``hull_xy`` (H, 2, counter-clockwise): > 0 inside (exactly the distance to the boundary), < 0
    outside (minus the distance to the farthest-violated edge line, a lower bound of how far out).
    NaN for a polygon of fewer than 3 vertices or a NaN point."""
    hull = np.asarray(hull_xy, float)
    q = np.asarray(point_xy, float)[:2]
    if len(hull) < 3 or not np.isfinite(q).all():
        return float("nan")
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]  # inward
    return float(((q - hull) * normals).sum(axis=1).min())
