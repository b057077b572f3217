"""Artifacts of planning: the seed path and the refined object flow (paper section III-C)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from artifacts.store import register_artifact

__all__ = ["SeedPath", "ObjectFlow", "path_views"]


@register_artifact
@dataclass(frozen=True)
class SeedPath:
    """``seed_path``: a collision-free path of the object pose, start (gripper) to goal."""

    SCHEMA = "4"

    Ts_world_obj: np.ndarray
    """(K, 4, 4) float64 object poses along the path, world frame: [start escape], transfer, final descent;
    ``Ts_world_obj[0]`` is T_world_obj_grip and ``Ts_world_obj[-1]`` T_world_obj_goal (turned by
    ``goal_turn_rad`` about the support normal when the AM needed that to clear the scene)."""
    planner: str
    """straight_line | RRTConnect | RRTstar | BITstar."""
    planning_time_s: float
    """Planner wall time, seconds."""
    straight_line_valid: bool
    """Whether the straight-line interpolation was already collision-free."""
    min_clearance_m: float
    """Smallest distance of the object's collision points to the scene at the path's poses (goal support patch
    and start escape excluded), metres."""
    n_escape: int
    """Leading poses of the vertical start escape (a start in contact moved up +z out of it; 0 if none)."""
    n_descent: int
    """Trailing poses of the final descent along the support normal (pre-goal and goal included)."""
    descent_normal: np.ndarray
    """(3,) float64 unit support normal (world, up) along which the object is set down."""
    P_world_preview: np.ndarray
    """(M, 3) float64 world metres: the scene cloud downsampled to 3 cm (at most 4000 points), for previews only."""
    goal_turn_rad: float = 0.0
    """Turn of the placement's goal about the support normal (through the object frame's origin), radians."""
    goal_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) float64 world metres: the slide of the goal over its support away from walls and neighbours
    (``goal_preferred_clearance_m``); zeros when none was needed or allowed."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"seed_path": path_views(self.P_world_preview, [(self.Ts_world_obj[:, :3, 3], (40, 90, 255))])}


@register_artifact
@dataclass(frozen=True)
class ObjectFlow:
    """``refine_flow``: the object flow P[T, N, 3] and the end-effector trajectory realising it."""

    SCHEMA = "3"

    P: np.ndarray
    """(T, N, 3) float64 world metres: object points at each time step."""
    Ts_world_obj: np.ndarray
    """(T, 4, 4) float64 object poses."""
    Ts_world_ee: np.ndarray
    """(T, 4, 4) float64 end-effector poses (object rigid in the gripper)."""
    t: np.ndarray
    """(T,) float64 seconds, from a time parameterisation within the AM's limits."""
    min_clearance_m: float
    """Smallest clearance to the scene along the flow (dense re-check), metres."""
    smoothness_cost: float
    """Sum of squared accelerations of the object origin, m^2/s^4 * s."""
    n_iterations: int
    """Sequential convex iterations."""
    solver: str
    """QP solver used."""
    converged: bool
    """Whether the optimisation converged with every constraint met."""
    flow_valid: bool
    """Dense clearance re-check between waypoints passed (no tunnelling)."""
    n_fixed_start: int
    """Leading waypoints of the start escape (kept from the seed, clearance not enforced; 0 if none)."""
    n_descent: int
    """Trailing waypoints constrained to the descent line along the support normal above the goal."""
    p_seed: np.ndarray
    """(K, 3) float64 world metres: the seed path's object origins (for the preview)."""
    P_world_preview: np.ndarray
    """(M, 3) float64 world metres: the scene cloud downsampled to 3 cm (at most 4000 points), for previews only."""
    envelope_unobserved_fraction: float = 0.0
    """Fraction of the AM envelope's samples, at the waypoints within ``unobserved_radius_m`` of the goal,
    outside the scene camera's field of view: there an obstacle is unseen and the clearance unchecked."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"flow": path_views(self.P_world_preview, [(self.p_seed, (40, 90, 255)),
                                                           (self.Ts_world_obj[:, :3, 3], (220, 40, 40))],
                                   [self.P[0], self.P[-1]])}


def path_views(P_world: np.ndarray, paths: list[tuple[np.ndarray, tuple[int, int, int]]],
               clouds: list[np.ndarray] = (), size: int = 320) -> np.ndarray:
    """Two orthographic views side by side, xz (front, z up) and xy (top, y up), of the scene (grey points),
    object ``clouds`` (orange) and ``paths`` of points (K, 3) drawn as coloured polylines; (size, 2 size, 3) uint8."""
    import cv2

    layers = [np.asarray(P, np.float64).reshape(-1, 3) for P in [P_world, *clouds, *[p for p, _ in paths]]]
    allp = np.concatenate([L for L in layers if len(L)] or [np.zeros((1, 3))])
    lo, hi = np.percentile(allp, 1, axis=0), np.percentile(allp, 99, axis=0)
    for p, _ in paths:  # always frame the paths whole
        if len(p):
            lo, hi = np.minimum(lo, p.min(0)), np.maximum(hi, p.max(0))
    views = []
    for a, b in ((0, 2), (0, 1)):
        img = np.full((size, size, 3), 255, np.uint8)
        f = 0.9 * size / max(hi[a] - lo[a], hi[b] - lo[b], 1e-6)
        mid = (lo + hi) / 2
        def px(P, a=a, b=b, f=f, mid=mid):
            return np.stack([size / 2 + f * (P[:, a] - mid[a]), size / 2 - f * (P[:, b] - mid[b])], 1)

        for P, col in [(P_world, (170, 170, 170))] + [(c, (255, 150, 0)) for c in clouds]:
            uv = np.round(px(np.asarray(P).reshape(-1, 3))).astype(int)
            ok = np.all((uv >= 0) & (uv < size), axis=1)
            img[uv[ok, 1], uv[ok, 0]] = col
        for p, col in paths:
            if len(p):
                uv = np.round(px(np.asarray(p))).astype(np.int32)
                cv2.polylines(img, [uv.reshape(-1, 1, 2)], False, col, 2, cv2.LINE_AA)
                cv2.circle(img, tuple(int(v) for v in uv[0]), 4, (0, 160, 0), -1)
                cv2.circle(img, tuple(int(v) for v in uv[-1]), 4, (0, 0, 0), -1)
        views.append(img)
    return np.concatenate(views, axis=1)
