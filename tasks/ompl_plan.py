"""The OMPL planner of ``seed_path``: a collision-free path between two free object poses, on position +
yaw (batched motion checks) or SE(3), with a budget counted in iterations so a busy machine plans the same."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from artifacts.geometry import make_T, matrix_from_quat_wxyz, quat_wxyz_from_matrix, rotations_about_z
from tasks.errors import PlanningFailed
from tasks.flow_world import FlowWorld, Rz, poses_free, yaw_between

if TYPE_CHECKING:
    from tasks.seed_path import SeedPathConfig

__all__ = ["ompl_plan", "batch_motion_validator", "planner_budget"]

_SEEDED: int | None = None  # the OMPL seed of this process, once set


def _motion_validator_class():
    from ompl import base as ob

    class BatchMotionValidator(ob.MotionValidator):
        """OMPL's discrete motion check (the end state and the ``validSegmentCount`` evenly spaced states between,
        each valid when ``pose_clearance >= 0``) on the xyz + scaled-yaw space, the states checked in batches of
        16 poses per scene query instead of one Python callback and query per state: the same answers.

        Only the two-state ``checkMotion`` (all that RRTConnect and the path simplifier call) is provided.
        With ``step_m``, a turning motion gets more states when a carried point (a rotor tip) would move
        further than that between OMPL's (whose metric weighs yaw by ``w``, not by the tips' reach)."""

        def __init__(self, si, space, world: FlowWorld, R0: np.ndarray, w: float, step_m: float | None = None):
            super().__init__(si)
            self._space, self._world, self._R0, self._w = space, world, R0, w
            self._step, self._reach = step_m, world.body.reach_m

        def checkMotion(self, s1, s2, *last_valid):
            if last_valid:
                raise NotImplementedError("checkMotion with lastValid (not used by RRTConnect)")
            a = np.array([s1[0], s1[1], s1[2], s1[3]])
            b = np.array([s2[0], s2[1], s2[2], s2[3]])
            nd = int(self._space.validSegmentCount(s1, s2))
            if self._step is not None:
                move = np.linalg.norm(b[:3] - a[:3]) + abs(b[3] - a[3]) / self._w * self._reach
                nd = max(nd, int(np.ceil(move / self._step)))
            t = np.arange(1, nd)[:, None] / nd
            X = np.vstack([b[None], a + t * (b - a)])  # the end state first, as OMPL checks it first
            Ts = np.zeros((len(X), 4, 4))
            Ts[:, :3, :3] = rotations_about_z(X[:, 3] / self._w) @ self._R0
            Ts[:, :3, 3], Ts[:, 3, 3] = X[:, :3], 1.0
            return poses_free(self._world, Ts)

    return BatchMotionValidator


def batch_motion_validator(si, space, world: FlowWorld, R0: np.ndarray, w: float, step_m: float | None = None):
    return _motion_validator_class()(si, space, world, R0, w, step_m)


def planner_budget(n_iter: int, cap_s: float):
    """OMPL termination after ``n_iter`` checks of the condition (one per planner iteration), or past
    ``cap_s`` seconds of wall clock."""
    from ompl import base as ob

    t0, n = time.perf_counter(), [0]

    def done() -> bool:
        n[0] += 1
        return n[0] > n_iter or time.perf_counter() - t0 > cap_s

    return ob.PlannerTerminationCondition(done)


def ompl_plan(world: FlowWorld, T_a: np.ndarray, T_b: np.ndarray, cfg: SeedPathConfig) -> list[np.ndarray]:
    """OMPL path (list of (4, 4) poses) between two free poses; PlanningFailed on timeout."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    global _SEEDED
    if _SEEDED is None:
        # OMPL honours RNG::setSeed only before its first RNG exists (later calls just log an error), so the
        # seed makes a fresh process reproducible; repeated plans inside one process draw later samples.
        ou.RNG.setSeed(int(cfg.seed) + 1)  # OMPL rejects seed 0
        _SEEDED = int(cfg.seed)
    R0, w = T_a[:3, :3], cfg.yaw_weight_m
    lo = np.minimum(T_a[:3, 3], T_b[:3, 3]) - cfg.bounds_margin_m
    hi = np.maximum(T_a[:3, 3], T_b[:3, 3]) + cfg.bounds_margin_m + np.array([0, 0, 0.5])
    if cfg.state_space == "se3":
        space = ob.SE3StateSpace()
        b = ob.RealVectorBounds(3)
        for i in range(3):
            b.setLow(i, float(lo[i]))
            b.setHigh(i, float(hi[i]))
        space.setBounds(b)

        def to_T(s):
            r = s.rotation()
            return make_T(matrix_from_quat_wxyz(np.array([r.w, r.x, r.y, r.z])), [s.getX(), s.getY(), s.getZ()])

        def set_state(s, T):
            s.setXYZ(*map(float, T[:3, 3]))
            q = quat_wxyz_from_matrix(T[:3, :3])
            r = s.rotation()
            r.w, r.x, r.y, r.z = map(float, q)
    else:
        ya, yb = 0.0, yaw_between(T_b[:3, :3], R0)
        space = ob.RealVectorStateSpace(4)
        b = ob.RealVectorBounds(4)
        for i in range(3):
            b.setLow(i, float(lo[i]))
            b.setHigh(i, float(hi[i]))
        # yaw is stored times yaw_weight_m so one metric step means metres either way.
        b.setLow(3, w * (min(ya, yb) - cfg.yaw_margin_rad))
        b.setHigh(3, w * (max(ya, yb) + cfg.yaw_margin_rad))
        space.setBounds(b)

        def to_T(s):
            return make_T(Rz(s[3] / w) @ R0, [s[0], s[1], s[2]])

        def set_state(s, T):
            for i in range(3):
                s[i] = float(T[i, 3])
            s[3] = w * yaw_between(T[:3, :3], R0)

    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: poses_free(world, to_T(s)[None]))  # pose_clearance(...) >= 0
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(cfg.check_resolution_m / space.getMaximumExtent())
    if cfg.state_space == "xyz_yaw" and cfg.planner == "RRTConnect":
        si.setMotionValidator(batch_motion_validator(si, space, world, R0, w, cfg.check_resolution_m))
    start, goal = space.allocState(), space.allocState()
    set_state(start, T_a)
    set_state(goal, T_b)
    ss.setStartAndGoalStates(start, goal)
    planner = {"RRTConnect": og.RRTConnect, "RRTstar": og.RRTstar, "BITstar": og.BITstar}[cfg.planner](si)
    if cfg.planner != "RRTConnect":
        ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(planner)
    status = ss.solve(planner_budget(cfg.max_iterations, cfg.time_limit_s))
    if not (bool(status) and ss.haveExactSolutionPath()):
        raise PlanningFailed(f"seed_path: {cfg.planner} found no collision-free path within "
                             f"{cfg.max_iterations} iterations (cap {cfg.time_limit_s:.0f} s; status {status})")
    if cfg.simplify_iterations > 0 and cfg.simplify_time_s > 0:
        ss.simplifySolution(planner_budget(cfg.simplify_iterations, cfg.simplify_time_s))
    path = ss.getSolutionPath()
    Ts = [to_T(path.getState(i)) for i in range(path.getStateCount())]
    Ts[0], Ts[-1] = T_a, T_b  # exact end poses (the state round trip may lose the last bits)
    return Ts
