"""Artifacts of planning: the seed path and the refined object flow (paper section III-C)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.store import register_artifact

__all__ = ["SeedPath", "ObjectFlow"]


@register_artifact
@dataclass(frozen=True)
class SeedPath:
    """``seed_path``: a collision-free path of the object pose, start (gripper) to goal."""

    SCHEMA = "1"

    Ts_world_obj: np.ndarray
    """(K, 4, 4) float64 object poses along the path, world frame."""
    planner: str
    """straight_line | RRTConnect | RRTstar | BITstar."""
    planning_time_s: float
    """Planner wall time, seconds."""
    straight_line_valid: bool
    """Whether the straight-line interpolation was already collision-free."""
    min_clearance_m: float
    """Smallest clearance along the path, metres."""


@register_artifact
@dataclass(frozen=True)
class ObjectFlow:
    """``refine_flow``: the object flow P[T, N, 3] and the end-effector trajectory realising it."""

    SCHEMA = "1"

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
