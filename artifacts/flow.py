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

    SCHEMA = "5"

    Ts_world_obj: np.ndarray
    """(K, 4, 4) float64 object poses along the path, world frame: [start escape], transfer, final descent;
    ``Ts_world_obj[0]`` is T_world_obj_grip and ``Ts_world_obj[-1]`` T_world_obj_goal (turned by
    ``goal_turn_rad`` about the support normal when the AM needed that to clear the scene)."""
    planner: str
    """straight_line | approach_line (to the pre-goal pose backed out along the arm, then straight in) |
    RRTConnect | RRTstar | BITstar, or ``<OMPL planner>+approach_line`` (OMPL to the backed-out pose)."""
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
    joint_angles: np.ndarray | None = None
    """(J,) float64 radians: the arm posture the path was planned at (the robot's nominal one unless it was
    blocked; ``arm.postures``); the AM's base is level at that posture's offset from the EE."""

    def previews(self) -> dict[str, np.ndarray]:
        """The seed path of the object origin over the scene, front and top."""
        from artifacts import previews as pv

        views = pv.path_views(self.P_world_preview, [(self.Ts_world_obj[:, :3, 3], pv.BLUE,
                                                      f"seed path ({self.planner})")], margin_m=0.4)
        return {"seed_path": pv.stack_v(views, pv.caption(views.shape[1], (
            f"{len(self.Ts_world_obj)} poses, {self.planning_time_s:.2f} s, min clearance "
            f"{100 * self.min_clearance_m:.1f} cm")))}


@register_artifact
@dataclass(frozen=True)
class ObjectFlow:
    """``refine_flow``: the object flow P[T, N, 3], the end-effector trajectory realising it and the AM's whole
    body along it (base poses, joint angles)."""

    SCHEMA = "4"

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
    Ts_world_base: np.ndarray | None = None
    """(T, 4, 4) float64 base poses at each time step, world: level, at the arm posture's offset from the EE
    (the executor's base reference)."""
    joint_angles: np.ndarray | None = None
    """(T, J) float64 radians: the arm's joint angles at each time step (the posture ``seed_path`` planned at;
    ``T_world_ee_from_joints(Ts_world_base[k], joint_angles[k]) == Ts_world_ee[k]`` up to the wrist's tilt a level
    base cannot follow)."""

    def previews(self) -> dict[str, np.ndarray]:
        """The object flow over the scene, front and top: the object at its start and end, the seed path, the
        refined path of its origin and the AM base's path."""
        from artifacts import previews as pv

        ok = "valid" if self.flow_valid else "NOT valid"
        paths = [(self.p_seed, pv.BLUE, "seed path"), (self.Ts_world_obj[:, :3, 3], pv.RED, "object flow")]
        if self.Ts_world_base is not None:
            paths.append((self.Ts_world_base[:, :3, 3], pv.GREEN, "AM base"))
        views = pv.path_views(self.P_world_preview, paths,
                              [(self.P[0], pv.PURPLE, "object at start"), (self.P[-1], pv.ORANGE, "object at end")],
                              margin_m=0.4)
        return {"flow": pv.stack_v(views, pv.caption(views.shape[1], (
            f"flow {ok}, {self.t[-1]:.1f} s, min clearance {100 * self.min_clearance_m:.1f} cm, "
            f"{self.solver} {self.n_iterations} it.")))}


def path_views(P_world: np.ndarray, paths: list[tuple[np.ndarray, tuple[int, int, int]]],
               clouds: list[np.ndarray] = (), size: int = 320) -> np.ndarray:
    """Front and top orthographic views of the scene, object ``clouds`` and ``paths`` (kept here for its
    importers; the renderer is ``artifacts.previews.path_views``)."""
    from artifacts.previews import path_views as views

    return views(P_world, paths, clouds, size)
