"""Goal regions: checkable structures saying where a placement counts as correct.

A region is a JSON-able dict (stored under ``ground_truth.goal_region`` in task.yaml)::

    {"support": "table", "support_z": 0.72, "z_tol": 0.02, "max_tilt_deg": 15,
     "support_rect": [xmin, xmax, ymin, ymax],          # the support's top, world xy, metres
     "shape": {"type": "polygon", "xy": [[x, y], ...]}   # convex, world xy, metres
           or {"type": "annulus", "center": [x, y], "r_min": r0, "r_max": r1},
     "description": "the left third of the table"}

A pose is in the region when the object's true centroid projects (world xy) inside ``shape`` and
``support_rect``, its lowest surface point is within ``z_tol`` of ``support_z`` and its up axis is
tilted at most ``max_tilt_deg``. Directions are the scene's (tasks.sim.scenes): left -x, right +x,
front -y (towards the viewer), behind +y.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rect_polygon", "tabletop_shape", "relative_shape", "make_region", "in_shape", "region_margin",
           "pose_in_region", "sample_in_shape", "TABLETOP_SPOTS", "RELATIONS"]

TABLETOP_SPOTS = ("centre", "left_third", "right_third", "front_half", "back_half",
                  "front_left", "front_right", "back_left", "back_right")
RELATIONS = ("left_of", "right_of", "in_front_of", "behind", "next_to", "between")


def rect_polygon(x0: float, x1: float, y0: float, y1: float) -> list[list[float]]:
    """Counter-clockwise corners of an axis-aligned rectangle, world xy."""
    return [[float(x0), float(y0)], [float(x1), float(y0)], [float(x1), float(y1)], [float(x0), float(y1)]]


def tabletop_shape(rect, spot: str, margin: float) -> dict:
    """Polygon of a named spot of a support rectangle, shrunk by ``margin`` (the object's radius)."""
    x0, x1, y0, y1 = rect[0] + margin, rect[1] - margin, rect[2] + margin, rect[3] - margin
    L, D = x1 - x0, y1 - y0
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
    boxes = {"centre": (xm - 0.2 * L, xm + 0.2 * L, ym - 0.25 * D, ym + 0.25 * D),
             "left_third": (x0, x0 + L / 3, y0, y1), "right_third": (x1 - L / 3, x1, y0, y1),
             "front_half": (x0, x1, y0, ym), "back_half": (x0, x1, ym, y1),
             "front_left": (x0, x0 + 0.35 * L, y0, y0 + 0.45 * D),
             "front_right": (x1 - 0.35 * L, x1, y0, y0 + 0.45 * D),
             "back_left": (x0, x0 + 0.35 * L, y1 - 0.45 * D, y1), "back_right": (x1 - 0.35 * L, x1, y1 - 0.45 * D, y1),
             "whole": (x0, x1, y0, y1)}
    if spot not in boxes:
        raise ValueError(f"unknown spot {spot!r}")
    return {"type": "polygon", "xy": rect_polygon(*boxes[spot])}


def relative_shape(relation: str, ref: dict, r_obj: float, ref2: dict | None = None) -> dict:
    """Region of the object's centroid for ``relation`` to reference ``ref`` (``{"xy", "radius"}``).

    The object's edge is between 1 and 15 cm from the reference's edge, within a lateral band of
    the reference's size; ``between`` is the middle 40 % of the segment joining two references.
    """
    c = np.asarray(ref["xy"], float)
    near, far = ref["radius"] + r_obj + 0.01, ref["radius"] + r_obj + 0.15
    lat = ref["radius"] + 0.04
    if relation == "next_to":
        return {"type": "annulus", "center": c.tolist(), "r_min": float(near), "r_max": float(far)}
    if relation == "between":
        c2 = np.asarray(ref2["xy"], float)
        d = c2 - c
        n = np.linalg.norm(d)
        u, v = d / n, np.array([-d[1], d[0]]) / n
        w = 0.06
        pts = [c + u * n * t + v * s for t, s in ((0.3, -w), (0.7, -w), (0.7, w), (0.3, w))]
        return {"type": "polygon", "xy": [[float(p[0]), float(p[1])] for p in pts]}
    dirs = {"left_of": (-1, 0), "right_of": (1, 0), "in_front_of": (0, -1), "behind": (0, 1)}
    if relation not in dirs:
        raise ValueError(f"unknown relation {relation!r}")
    u = np.array(dirs[relation], float)
    v = np.array([-u[1], u[0]])
    pts = [c + u * a + v * b for a, b in ((near, -lat), (far, -lat), (far, lat), (near, lat))]
    pts = [[float(p[0]), float(p[1])] for p in pts]
    return {"type": "polygon", "xy": pts if _signed_area(pts) > 0 else pts[::-1]}


def _signed_area(pts) -> float:
    p = np.asarray(pts)
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def make_region(support: str, support_info: dict, shape: dict, description: str,
                z_tol: float = 0.02, max_tilt_deg: float = 15.0) -> dict:
    """The goal-region dict (module docstring) for ``shape`` on ``support``."""
    return {"support": support, "support_z": float(support_info["z"]), "z_tol": z_tol, "max_tilt_deg": max_tilt_deg,
            "support_rect": [float(v) for v in support_info["rect"]], "shape": shape, "description": description}


def in_shape(xy, shape: dict) -> bool:
    """Whether world point ``xy`` (2,) lies in ``shape`` (convex CCW polygon or annulus)."""
    p = np.asarray(xy, float)
    if shape["type"] == "annulus":
        r = float(np.linalg.norm(p - np.asarray(shape["center"], float)))
        return shape["r_min"] <= r <= shape["r_max"]
    P = np.asarray(shape["xy"], float)
    e = np.roll(P, -1, axis=0) - P
    cross = e[:, 0] * (p[1] - P[:, 1]) - e[:, 1] * (p[0] - P[:, 0])
    return bool(np.all(cross >= -1e-9))


def region_margin(xy, region: dict) -> float:
    """How far world point ``xy`` (2,) lies inside ``region``'s shape and support rectangle, metres: the
    distance to the nearest of their edges, negative outside (for a polygon, outside by the largest
    violated edge's distance). ``in_shape`` and the rectangle test hold exactly where it is >= 0."""
    p, sh = np.asarray(xy, float), region["shape"]
    if sh["type"] == "annulus":
        r = float(np.linalg.norm(p - np.asarray(sh["center"], float)))
        m = [r - sh["r_min"], sh["r_max"] - r]
    else:
        P = np.asarray(sh["xy"], float)
        e = np.roll(P, -1, axis=0) - P
        m = list((e[:, 0] * (p[1] - P[:, 1]) - e[:, 1] * (p[0] - P[:, 0])) / np.linalg.norm(e, axis=1))
    x0, x1, y0, y1 = region["support_rect"]
    return float(min(m + [p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1]]))


def pose_in_region(T_world_obj: np.ndarray, region: dict, c_obj: np.ndarray, P_obj: np.ndarray) -> bool:
    """Whether an object pose (4, 4) rests in ``region``; ``c_obj`` (3,) its centroid, ``P_obj`` (N, 3)
    its surface points, both in the object frame."""
    T = np.asarray(T_world_obj, float)
    c = T[:3, :3] @ np.asarray(c_obj, float) + T[:3, 3]
    x0, x1, y0, y1 = region["support_rect"]
    if not (x0 <= c[0] <= x1 and y0 <= c[1] <= y1 and in_shape(c[:2], region["shape"])):
        return False
    bottom = float((np.asarray(P_obj) @ T[:3, :3].T + T[:3, 3])[:, 2].min())
    if abs(bottom - region["support_z"]) > region["z_tol"]:
        return False
    tilt = np.degrees(np.arccos(np.clip(T[2, 2], -1.0, 1.0)))
    return bool(tilt <= region["max_tilt_deg"])


def sample_in_shape(rng: np.random.Generator, shape: dict, n: int = 1) -> np.ndarray:
    """n points (n, 2) uniformly inside ``shape`` (rejection sampling in its bounding box)."""
    if shape["type"] == "annulus":
        a = rng.uniform(0, 2 * np.pi, n)
        r = np.sqrt(rng.uniform(shape["r_min"] ** 2, shape["r_max"] ** 2, n))
        return np.asarray(shape["center"])[None] + np.stack([r * np.cos(a), r * np.sin(a)], 1)
    P = np.asarray(shape["xy"], float)
    lo, hi = P.min(0), P.max(0)
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        if in_shape(q, shape):
            out.append(q)
    return np.asarray(out)
