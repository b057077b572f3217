"""``seed_path``: a collision-free path of the object pose from the gripper to the placement (OMPL).

Poses are parametrised as position + yaw about world z applied to the gripped orientation
(``R = Rz(yaw) @ R_grip``), or as full SE(3) (``state_space: se3``). The path has three parts:

1. an optional start escape: if the object starts in contact (e.g. still touching the stand) and
   moving straight up (+z) by at most ``start_escape_m`` frees it, that vertical segment comes first
   (its clearance is not enforced: it starts in contact by definition); otherwise ``PlanningFailed``;
2. the transfer to the pre-goal pose ``descent_height_m`` above the goal along the support normal: the
   paper's straight line if it is free, else an OMPL plan (RRTConnect / RRTstar / BITstar, seeded,
   simplified);
3. the final descent along the support normal onto the goal, so the object is set down, not slid in;
   it is checked with the smaller ``goal_clearance_m`` for the object points, and the support under
   the goal footprint is not an obstacle (tasks.collision.support_patch_mask).

The goal itself may move a little: when the AM envelope would hit the scene there, it is turned about
the support normal (``goal_yaw_search_deg``; the AM's heading follows the object's); and the object is
slid over its support, at most ``goal_nudge_max_m``, away from a wall or a neighbour nearer than
``goal_preferred_clearance_m`` (both reported in the SeedPath artifact).
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.flow import SeedPath
from artifacts.geometry import (
    make_T,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    rotation_about_axis,
    rotation_angle,
    rotations_about_z,
    slerp_batch,
    transform_points,
)
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import TaskInputs
from tasks.carried import CarriedBody, carried_body
from tasks.collision import SceneIndex, support_patch_mask, voxel_downsample
from tasks.config_io import Section
from tasks.envelope import ENVELOPE_SPACING_M
from tasks.errors import PlanningFailed
from tasks.robot import load_robot

__all__ = ["SeedPathConfig", "seed_path", "FlowWorld", "flow_world", "Rz", "yaw_between", "support_plane",
           "pose_clearance", "object_clearance", "interp_poses", "motion_steps"]


_SEEDED: int | None = None  # the OMPL seed of this process, once set



class SeedPathConfig(Section):
    planner: Literal["RRTConnect", "RRTstar", "BITstar"] = "RRTConnect"
    """OMPL planner used when the straight line is blocked (RRTstar / BITstar use the whole iteration budget)."""
    state_space: Literal["xyz_yaw", "se3"] = "xyz_yaw"
    """Planned pose: position + yaw about world z, or full SE(3)."""
    try_straight_line: bool = True
    """Keep the paper's straight-line interpolation (plus the descent) when it is collision-free."""
    max_iterations: int = Field(400, ge=1)
    """Planner budget: iterations (checks of its termination condition); no path by then: PlanningFailed.
    Counted, not timed, so a busy machine plans the same: a 2 s limit failed 2 of 23 shelf entries on a
    loaded machine that plan in 71 and 175 iterations."""
    time_limit_s: float = Field(30.0, gt=0)
    """Wall-clock cap of the planner, seconds: only a machine far slower than this one meets it first."""
    simplify_iterations: int = Field(20, ge=0)
    """Path simplification budget, iterations as above (0 disables it)."""
    simplify_time_s: float = Field(2.0, ge=0)
    """Wall-clock cap of the simplification, seconds."""
    seed: int = 0
    """OMPL RNG seed, so a rerun (a fresh process) gives the same path; OMPL takes it once per process."""
    clearance_m: float = Field(0.02, ge=0)
    """Smallest distance of the object points to the scene along the transfer, metres."""
    goal_clearance_m: float = Field(0.005, ge=0)
    """Smallest distance of the object points to the scene in the final descent, metres."""
    envelope: Literal["full", "gripper", "none"] = "full"
    """Carried collision model besides the object: gripper + AM body/rotors/arm at the nominal joints, the
    gripper only, or nothing."""
    envelope_clearance_m: float = Field(0.03, ge=0)
    """Smallest distance of the gripper and AM envelope to the scene, metres (each sample's cover added on top)."""
    envelope_spacing_m: float = Field(ENVELOPE_SPACING_M, gt=0, le=0.1)
    """Spacing of the envelope's sample points, metres. Each sample's margin adds the solid it stands for
    (tasks.envelope), so coarser samples are faster but keep the AM further away: a wall beside a rotor
    needs clearance + 1.4 cm at 0.035, + 1.7 cm at 0.05."""
    object_model: Literal["box", "cloud"] = "box"
    """The object's collision points: its cloud plus the surface of its bounding box (``box``: the object
    view saw one side, and a hidden side against a tray wall is still the object), or the cloud alone."""
    collision_voxel_m: float = Field(0.015, gt=0)
    """Voxel size of the object points used for collision checks, metres."""
    max_collision_points: int = Field(256, ge=4)
    """At most this many object points are used for collision checks."""
    descent_height_m: float = Field(0.10, ge=0)
    """Height of the pre-goal pose above the goal along the support normal, metres."""
    min_descent_height_m: float = Field(0.03, ge=0)
    """Where the full descent does not fit (the board above a shelf level), the pre-goal pose is lowered down
    to this height, metres (``descent_heights``)."""
    descent_poses: int = Field(6, ge=2)
    """Poses of the final descent segment (pre-goal and goal included)."""
    support_grow_m: float = Field(0.03, ge=0)
    """The goal's support is ignored under the goal footprint grown by this, metres."""
    check_resolution_m: float = Field(0.01, gt=0)
    """Motion validity checks step at most this far (yaw weighted by ``yaw_weight_m``), metres."""
    yaw_weight_m: float = Field(0.1, gt=0)
    """Metres per radian of yaw in the planner's metric."""
    yaw_margin_rad: float = Field(0.8, ge=0)
    """Yaw may leave the range between start and goal yaw by this much, radians."""
    bounds_margin_m: float = Field(0.6, gt=0)
    """Planning box: start and pre-goal positions grown by this, metres (+0.5 m more upwards)."""
    start_recovery: bool = True
    """A start in contact is recovered by moving up (+z) when that frees it; False: PlanningFailed."""
    start_escape_m: float = Field(0.15, gt=0)
    """Largest upward escape from a start in contact, metres."""
    grid_res_m: float = Field(0.02, gt=0)
    """Cell of the near-scene prefilter grid, metres."""
    goal_preferred_clearance_m: float = Field(0.012, ge=0)
    """At the goal the object is slid over the support, away from walls and neighbours, until its points
    keep this distance from them, if ``goal_nudge_max_m`` allows: the object's model (a one-sided cloud,
    its box) and the scene cloud are each off by a few millimetres, so a placement planned to touch a
    tray wall within ``goal_clearance_m`` may press the real object into it. Metres."""
    goal_nudge_max_m: float = Field(0.015, ge=0)
    """Largest such slide, metres (0: none)."""
    approach_max_m: float = Field(0.6, ge=0)
    """When the straight line to the pre-goal pose is blocked, the pre-goal pose is backed out level along the
    arm's axis until the AM is free of the scene, at most this far (metres; 0: never), and the path goes
    there first and then straight in: how an arm enters a shelf level. OMPL plans only to that pose."""
    goal_yaw_search_deg: tuple[float, ...] = (15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 90.0, -90.0,
                                              135.0, -135.0, 180.0)
    """When the goal (or the descent onto it) is in collision, these turns of the object about the support
    normal are tried in order, degrees; the AM turns with it (empty: keep the placement's orientation)."""


class FlowWorld:
    """What both planning stages check against: the scene index, the carried body, the support plane."""

    def __init__(self, scene: SceneIndex, body: CarriedBody, normal: np.ndarray, height_m: float,
                 P_world_preview: np.ndarray):
        self.scene, self.body, self.normal, self.height_m = scene, body, normal, height_m
        self.P_world_preview = P_world_preview


def support_plane(placement: Placement) -> tuple[np.ndarray, float]:
    """Unit normal (3,) (pointing up) and offset of the goal's support plane: the footprint's when the
    placement carries it, else a fit to its contact points (level when they are too few or lie along a
    line: a strip of contact points leaves the tilt about it undetermined)."""
    if placement.support_normal is not None and placement.support_height_m is not None:
        n = np.asarray(placement.support_normal, np.float64)
        return n / np.linalg.norm(n), float(placement.support_height_m)
    P = np.asarray(placement.P_contact, np.float64)
    if len(P) < 3:
        return np.array([0.0, 0.0, 1.0]), float(placement.T_world_obj_goal[2, 3])
    c = P.mean(axis=0)
    _, sv, Vt = np.linalg.svd(P - c, full_matrices=False)
    n = Vt[-1] if Vt[-1][2] >= 0 else -Vt[-1]
    if sv[1] < 0.2 * sv[0] or n[2] < np.cos(np.radians(25.0)):
        n = np.array([0.0, 0.0, 1.0])
    return n, float(n @ c)


def flow_world(placement: Placement, clouds: Clouds, task: TaskInputs, clearance_m: float, envelope: str,
               envelope_clearance_m: float, voxel_m: float, max_points: int, support_grow_m: float,
               grid_res_m: float, extra_flag_m: float = 0.06, region_poses: np.ndarray | None = None,
               region_grow_m: float = 0.05, preview: bool = True, object_model: str = "box",
               envelope_spacing_m: float = ENVELOPE_SPACING_M) -> FlowWorld:
    """Scene index (without the goal's support patch) and carried body of a placement.

    ``region_poses`` (K, 4, 4): object poses the queries will be near; the scene index then holds the scene
    around the carried body at those poses (grown by ``region_grow_m``) and the rest only on demand
    (tasks.collision.SceneIndex, same answers). ``preview``: also the downsampled scene for the previews."""
    n, h = support_plane(placement)
    body = carried_body(placement.P_obj_grip, placement.T_world_obj_grip, placement.T_world_ee,
                        load_robot(task.robot), voxel_m, max_points, clearance_m, envelope, envelope_clearance_m,
                        envelope_spacing_m=envelope_spacing_m, object_model=object_model)
    # The goal may be turned about the support normal (goal_yaw_search_deg): the support under every turned
    # footprint is the object's own, so the patch is that of the footprint swept through a full turn.
    P_goal = np.asarray(placement.P_obj_goal, np.float64)
    c = P_goal.mean(axis=0)
    swept = np.concatenate([(P_goal - c) @ rotation_about_axis(n, a).T + c for a in np.radians(np.arange(0, 360, 30))])
    patch = support_patch_mask(clouds.P_world, swept, n, h, support_grow_m, N_world=clouds.N_world)
    keep = ~patch
    region = None
    if region_poses is not None:
        Pr = body.points_at(region_poses)
        region = (Pr.min(axis=(0, 1)) - region_grow_m, Pr.max(axis=(0, 1)) + region_grow_m)
    scene = SceneIndex(clouds.P_world[keep], clouds.N_world[keep], float(body.margins.max()) + extra_flag_m,
                       grid_res_m, region)
    return FlowWorld(scene, body, n, h, voxel_downsample(clouds.P_world, 0.03, 4000) if preview else None)


def Rz(yaw: float) -> np.ndarray:
    """(3, 3) rotation about world z by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_between(R: np.ndarray, R0: np.ndarray) -> float:
    """Yaw (rad) of the world-z rotation closest to ``R @ R0.T`` (exact when they differ by a yaw)."""
    M = R @ R0.T
    return float(np.arctan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1]))


def pose_clearance(world: FlowWorld, T: np.ndarray, object_margin: float | None = None) -> float:
    """Smallest (distance - margin) of the carried points at pose ``T`` (4, 4); >= 0 is free, metres."""
    return float(-world.body.violations(world.scene, T, object_margin).max())


def object_clearance(world: FlowWorld, T: np.ndarray) -> float:
    """Exact smallest distance of the object's collision points at pose ``T`` (4, 4) to the scene, metres."""
    return float(world.scene.nearest(world.body.world(T)[world.body.kind == 0])[0].min())


def interp_poses(Ta: np.ndarray, Tb: np.ndarray, n: int) -> np.ndarray:
    """(n, 4, 4) poses from ``Ta`` to ``Tb``: positions linear, rotations by slerp."""
    s = np.linspace(0.0, 1.0, n)
    out = np.zeros((n, 4, 4))
    out[:, :3, :3] = slerp_batch(Ta[:3, :3], Tb[:3, :3], s)
    out[:, :3, 3] = (1 - s)[:, None] * Ta[:3, 3] + s[:, None] * Tb[:3, 3]
    out[:, 3, 3] = 1.0
    return out


def motion_steps(Ta: np.ndarray, Tb: np.ndarray, reach_m: float, step_m: float) -> int:
    """Poses (ends included) that sample the interpolated motion ``Ta`` -> ``Tb`` so that no carried point
    moves more than ``step_m`` between two of them, for points that move at most the translation plus the
    rotation angle times ``reach_m`` (``CarriedBody.reach_m``)."""
    ang = rotation_angle(Ta[:3, :3], Tb[:3, :3])
    return max(int(np.ceil((np.linalg.norm(Tb[:3, 3] - Ta[:3, 3]) + ang * reach_m) / step_m)) + 1, 2)


def _poses_free(world: FlowWorld, Ts: np.ndarray, object_margin: float | None = None, chunk: int = 16) -> bool:
    """Whether every pose of ``Ts`` (K, 4, 4) is free (``pose_clearance >= 0``), checked ``chunk`` poses per
    scene query (one batched query is far cheaper than one per pose) and stopping at the first chunk in contact."""
    body = world.body
    marg = body.margins.copy()
    if object_margin is not None:
        marg[body.kind <= 1] = np.minimum(marg[body.kind <= 1], object_margin)
    for i in range(0, len(Ts), chunk):
        C = Ts[i: i + chunk]
        Pw = body.points_at(C)
        # Exact distances are needed only up to each point's margin.
        if (marg - world.scene.distances(Pw, marg)).max() > 0:
            return False
    return True


def _segment_free(world: FlowWorld, Ta: np.ndarray, Tb: np.ndarray, step_m: float,
                  object_margin: float | None = None) -> bool:
    """Whether the interpolated motion ``Ta`` -> ``Tb`` is free, sampled so that no carried point moves more
    than ``step_m`` between checked poses (a turn swings the rotor tips, 0.6 m out, six times as far as the
    0.1 m/rad yaw weight of the planner's metric says)."""
    return _poses_free(world, interp_poses(Ta, Tb, motion_steps(Ta, Tb, world.body.reach_m, step_m)), object_margin)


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
            return _poses_free(self._world, Ts)

    return BatchMotionValidator


def _BatchMotionValidator(si, space, world: FlowWorld, R0: np.ndarray, w: float, step_m: float | None = None):
    return _motion_validator_class()(si, space, world, R0, w, step_m)


def _budget(ob, n_iter: int, cap_s: float):
    """OMPL termination after ``n_iter`` checks of the condition (one per planner iteration), or past
    ``cap_s`` seconds of wall clock."""
    t0, n = time.perf_counter(), [0]

    def done() -> bool:
        n[0] += 1
        return n[0] > n_iter or time.perf_counter() - t0 > cap_s

    return ob.PlannerTerminationCondition(done)


def _ompl_plan(world: FlowWorld, T_a: np.ndarray, T_b: np.ndarray, cfg: SeedPathConfig) -> list[np.ndarray]:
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
    ss.setStateValidityChecker(lambda s: _poses_free(world, to_T(s)[None]))  # pose_clearance(...) >= 0
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(cfg.check_resolution_m / space.getMaximumExtent())
    if cfg.state_space == "xyz_yaw" and cfg.planner == "RRTConnect":
        si.setMotionValidator(_BatchMotionValidator(si, space, world, R0, w, cfg.check_resolution_m))
    start, goal = space.allocState(), space.allocState()
    set_state(start, T_a)
    set_state(goal, T_b)
    ss.setStartAndGoalStates(start, goal)
    planner = {"RRTConnect": og.RRTConnect, "RRTstar": og.RRTstar, "BITstar": og.BITstar}[cfg.planner](si)
    if cfg.planner != "RRTConnect":
        ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(planner)
    status = ss.solve(_budget(ob, cfg.max_iterations, cfg.time_limit_s))
    if not (bool(status) and ss.haveExactSolutionPath()):
        raise PlanningFailed(f"seed_path: {cfg.planner} found no collision-free path within "
                             f"{cfg.max_iterations} iterations (cap {cfg.time_limit_s:.0f} s; status {status})")
    if cfg.simplify_iterations > 0 and cfg.simplify_time_s > 0:
        ss.simplifySolution(_budget(ob, cfg.simplify_iterations, cfg.simplify_time_s))
    path = ss.getSolutionPath()
    Ts = [to_T(path.getState(i)) for i in range(path.getStateCount())]
    Ts[0], Ts[-1] = T_a, T_b  # exact end poses (the state round trip may lose the last bits)
    return Ts


def turn_about_normal(T: np.ndarray, n: np.ndarray, angle: float) -> np.ndarray:
    """(4, 4) ``T`` turned by ``angle`` (rad) about the axis along the unit normal ``n`` through its origin."""
    if angle == 0.0:
        return T.copy()
    out = T.copy()
    out[:3, :3] = rotation_about_axis(n, angle) @ T[:3, :3]
    return out


def nudge_goal(world: FlowWorld, T_goal: np.ndarray, preferred_m: float, max_m: float, iterations: int = 8
               ) -> np.ndarray:
    """(3,) shift in the support plane (world metres, at most ``max_m``) that moves the object's points at
    ``T_goal`` to ``preferred_m`` from the scene (its support patch excluded): each step follows the
    distance gradients of the points that are nearer, weighted by how much nearer."""
    n = world.normal
    obj = world.body.kind == 0
    shift = np.zeros(3)
    for _ in range(iterations if max_m > 0 else 0):
        T = T_goal.copy()
        T[:3, 3] += shift
        d, G = world.scene.distances_gradients(world.body.world(T)[obj], upto=preferred_m)
        short = np.isfinite(d) & (d < preferred_m - 1e-4)
        if not short.any():
            break
        g = (G[short] * (preferred_m - d[short])[:, None]).sum(axis=0)
        g -= (g @ n) * n
        if np.linalg.norm(g) < 1e-9:
            break
        new = shift + g / np.linalg.norm(g) * float((preferred_m - d[short]).max())
        if np.linalg.norm(new) > max_m:
            new *= max_m / np.linalg.norm(new)
        if np.allclose(new, shift, atol=1e-5):
            break
        shift = new
    return shift


def descent_heights(cfg: SeedPathConfig) -> np.ndarray:
    """The pre-goal heights tried above the goal, metres: ``descent_height_m`` first, then down to
    ``min_descent_height_m`` in three steps."""
    lo = min(cfg.min_descent_height_m, cfg.descent_height_m)
    return np.linspace(cfg.descent_height_m, lo, 4) if lo < cfg.descent_height_m else np.array([cfg.descent_height_m])


def approach_pose(world: FlowWorld, T_pre: np.ndarray, T_from: np.ndarray, step_m: float,
                  max_m: float) -> np.ndarray | None:
    """The pre-goal pose ``T_pre`` (4, 4) backed out level along the arm's horizontal axis (from the EE back
    towards the base), at most ``max_m``, as long as the carried body stays free of the scene: the first such
    pose with a free straight line from ``T_from``, else the farthest. None when the first step back is not
    free, or the body carries no AM (no arm axis)."""
    level = world.body.level
    if level is None:
        return None
    _, pb = level.poses(T_pre[None])
    d = (T_pre @ level.T_obj_ee)[:3, 3] - pb[0]
    d[2] = 0.0
    if np.linalg.norm(d) < 1e-3:  # the EE right under the base: no axis to back out along
        return None
    d /= np.linalg.norm(d)
    last = None
    for s in np.arange(4 * step_m, max_m + 1e-9, 4 * step_m):
        T = T_pre.copy()
        T[:3, 3] -= s * d
        if pose_clearance(world, T) < 0:
            break
        last = T
        if _segment_free(world, T_from, T, step_m):
            break
    return last


def _entry(world: FlowWorld, T_from: np.ndarray, T_pre: np.ndarray, T_goal: np.ndarray, h_pre: float,
           cfg: SeedPathConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """(approach pose, pre-goal pose) with the straight entry between them free (``approach_pose`` from
    ``T_from``): at the pre-goal pose ``T_pre`` (``h_pre`` above ``T_goal``), else at a lower one
    (``descent_heights``) whose descent is free too; None when no height has such an entry."""
    if cfg.approach_max_m <= 0:
        return None
    for h in descent_heights(cfg):
        if h > h_pre + 1e-9:
            continue
        T = T_pre.copy()
        T[:3, 3] = T_goal[:3, 3] + h * world.normal
        if h < h_pre - 1e-9 and _goal_blocked(world, T, T_goal, cfg, h) is not None:
            continue
        T_app = approach_pose(world, T, T_from, cfg.check_resolution_m, cfg.approach_max_m)
        if T_app is not None and _segment_free(world, T_app, T, cfg.check_resolution_m):
            return T_app, T
    return None


def _goal_blocked(world: FlowWorld, T_pre: np.ndarray, T_goal: np.ndarray, cfg: SeedPathConfig,
                  height_m: float) -> str | None:
    """Why the final descent ``T_pre`` -> ``T_goal`` is not free, or None when it is."""
    body, step = world.body, cfg.check_resolution_m
    if not _segment_free(world, T_pre, T_goal, step / 2, cfg.goal_clearance_m):
        bad = next(T for T in interp_poses(T_pre, T_goal, 50) if pose_clearance(world, T, cfg.goal_clearance_m) < 0)
        parts = body.what_collides(world.scene, bad, cfg.goal_clearance_m)
        return f"{parts} too close to the scene on the final descent"
    if pose_clearance(world, T_pre) < 0:
        return (f"{body.what_collides(world.scene, T_pre)} too close to the scene {height_m:.2f} m above "
                f"the goal")
    return None


def seed_path(placement: Placement, clouds: Clouds, task: TaskInputs, cfg: SeedPathConfig) -> SeedPath:
    """Plan the object pose from ``T_world_obj_grip`` to ``T_world_obj_goal`` (see the module docstring)."""
    t0 = time.perf_counter()
    T_start = np.asarray(placement.T_world_obj_grip, np.float64)
    T_goal = np.asarray(placement.T_world_obj_goal, np.float64)
    # Index the scene around the straight line (start escape and descent heights included); an OMPL plan
    # leaving it is still answered exactly, by the whole scene's index built when first needed.
    T_up = T_start.copy()
    T_up[2, 3] += cfg.start_escape_m
    T_pre_z = T_goal.copy()
    T_pre_z[2, 3] += cfg.descent_height_m
    region = np.concatenate([interp_poses(T_start, T_up, 2), interp_poses(T_up, T_pre_z, 9),
                             interp_poses(T_pre_z, T_goal, 2)])
    world = flow_world(placement, clouds, task, cfg.clearance_m, cfg.envelope, cfg.envelope_clearance_m,
                       cfg.collision_voxel_m, cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       extra_flag_m=0.005,  # validity needs exact distances only up to the largest margin
                       region_poses=region, object_model=cfg.object_model, envelope_spacing_m=cfg.envelope_spacing_m)
    n = world.normal
    body, step = world.body, cfg.check_resolution_m
    reasons = []
    for turn_deg in (0.0, *cfg.goal_yaw_search_deg):
        # The AM's heading at the goal follows the object's yaw (the grasp is rigid): turning the object about
        # the support normal may swing the rotors clear of a wall or a tall neighbour.
        T_turned = turn_about_normal(T_goal, n, np.radians(turn_deg))
        R_pre = (Rz(yaw_between(T_turned[:3, :3], T_start[:3, :3])) @ T_start[:3, :3]
                 if cfg.state_space == "xyz_yaw" else T_turned[:3, :3])
        nudge = nudge_goal(world, T_turned, cfg.goal_preferred_clearance_m, cfg.goal_nudge_max_m)
        # The slid goal first; if the slide itself is what blocks it (the AM swung into a wall), as placed.
        # Under a board (a shelf level) the full descent may not fit: a lower pre-goal pose before a turn.
        for shift in ((nudge, np.zeros(3)) if nudge.any() else (nudge,)):
            T_goal_k = T_turned.copy()
            T_goal_k[:3, 3] += shift
            full = None  # the reason given is the full descent's
            for h_pre in descent_heights(cfg):
                T_pre = make_T(R_pre, T_goal_k[:3, 3] + h_pre * n)
                why = _goal_blocked(world, T_pre, T_goal_k, cfg, h_pre)
                if why is None:
                    break
                full = full or why
            why = why and full
            if why is None:
                break
        if why is None:
            break
        reasons.append(why)
    else:
        turns = cfg.goal_yaw_search_deg
        tried = (f"; turning the object about the support normal by up to {max(map(abs, turns)):.0f} deg "
                 f"({len(turns)} turns) did not clear it") if turns else ""
        raise PlanningFailed(f"seed_path: goal in collision ({reasons[0]}){tried}")
    T_goal = T_goal_k
    escape = [T_start]
    if pose_clearance(world, T_start) < 0:
        why = body.what_collides(world.scene, T_start)
        if not cfg.start_recovery:
            raise PlanningFailed(f"seed_path: start in collision ({why} too close to the scene)")
        for dz in np.arange(step, cfg.start_escape_m + 1e-9, step):
            T_up = T_start.copy()
            T_up[2, 3] += dz
            if pose_clearance(world, T_up) >= 0:
                escape = list(interp_poses(T_start, T_up, max(2, int(np.ceil(dz / 0.02)) + 1)))
                break
        else:
            raise PlanningFailed(f"seed_path: start in collision ({why} too close to the scene) and moving up "
                                 f"{cfg.start_escape_m:.2f} m does not free it")
    T_a = escape[-1]
    straight_ok = cfg.try_straight_line and _segment_free(world, T_a, T_pre, step)
    entry = None if straight_ok else _entry(world, T_a, T_pre, T_goal, h_pre, cfg)
    if straight_ok:
        middle, planner = [T_a, T_pre], "straight_line"
    elif entry is not None:
        # Into a shelf level: along the arm's axis from the open space in front of it, where the sampler
        # would have to find the narrow passage; OMPL (if needed) only has to reach that open space.
        T_app, T_pre = entry
        world.scene.drop_region()
        head = [T_a, T_app] if _segment_free(world, T_a, T_app, step) else _ompl_plan(world, T_a, T_app, cfg)
        middle = head + [T_pre]
        planner = "approach_line" if len(head) == 2 else f"{cfg.planner}+approach_line"
    else:
        world.scene.drop_region()  # the planner samples the whole planning box
        middle, planner = _ompl_plan(world, T_a, T_pre, cfg), cfg.planner
    # A tilted support leaves a small non-yaw rotation: it is applied during the descent.
    descent = interp_poses(T_pre, T_goal, cfg.descent_poses)
    Ts = np.stack(escape[:-1] + middle[:-1] + list(descent))
    P_obj = body.P_obj[body.kind == 0]
    clear = world.scene.min_distance(np.concatenate([transform_points(T, P_obj) for T in Ts[len(escape) - 1:]]))
    return SeedPath(Ts_world_obj=Ts, planner=planner, planning_time_s=time.perf_counter() - t0, goal_turn_rad=float(
                    np.radians(turn_deg)), goal_shift=T_goal[:3, 3] - T_turned[:3, 3],
                    straight_line_valid=bool(straight_ok and len(escape) == 1), min_clearance_m=clear,
                    n_escape=len(escape) - 1, n_descent=len(descent), descent_normal=n,
                    P_world_preview=world.P_world_preview)
