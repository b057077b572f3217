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
``goal_preferred_clearance_m``, and until the pre-goal pose above it keeps every carried point's margin
(both reported in the SeedPath artifact).
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.flow import SeedPath
from artifacts.geometry import (
    make_T,
    rotation_about_axis,
    transform_points,
)
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import TaskInputs
from tasks.carried import carried_body
from tasks.config_io import Section
from tasks.envelope import ENVELOPE_SPACING_M
from tasks.errors import PlanningFailed
from tasks.flow_world import FlowWorld, Rz, flow_world, interp_poses, pose_clearance, segment_free, yaw_between
from tasks.ompl_plan import ompl_plan
from tasks.robot import arm_postures, load_robot

__all__ = ["SeedPathConfig", "seed_path", "descent_heights", "approach_pose", "turn_about_normal", "nudge_goal"]





class SeedPathConfig(Section):
    planner: Literal["RRTConnect", "RRTstar", "BITstar"] = "RRTConnect"
    """OMPL planner used when the straight line is blocked (RRTstar / BITstar use the whole iteration budget)."""
    state_space: Literal["xyz_yaw", "se3"] = "xyz_yaw"
    """Planned pose: position + yaw about world z, or full SE(3)."""
    try_postures: bool = True
    """Where the nominal arm posture plans no path, try the robot's other postures (``arm.postures``) in turn."""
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


def turn_about_normal(T: np.ndarray, n: np.ndarray, angle: float) -> np.ndarray:
    """(4, 4) ``T`` turned by ``angle`` (rad) about the axis along the unit normal ``n`` through its origin."""
    if angle == 0.0:
        return T.copy()
    out = T.copy()
    out[:3, :3] = rotation_about_axis(n, angle) @ T[:3, :3]
    return out


def nudge_goal(world: FlowWorld, T_goal: np.ndarray, preferred_m: float, max_m: float,
               T_pre: np.ndarray | None = None, iterations: int = 8) -> np.ndarray:
    """(3,) shift in the support plane (world metres, at most ``max_m``) that moves the object's points at
    ``T_goal`` to ``preferred_m`` from the scene (its support patch excluded) and, at the pre-goal pose
    ``T_pre`` (4, 4; None: not checked), every carried point to its own margin: each step follows the
    in-plane distance gradients of the points that are nearer, weighted by how much nearer.

    The pre-goal matters beside a wall: the descent along it needs only ``goal_clearance_m``, but the pose
    the transfer ends at needs the transfer's margins, and a goal 1-2 cm nearer the wall than those leave
    (an object stood against a shelf's back panel, fingers behind it) had no path at all."""
    n = world.normal
    obj = world.body.kind == 0
    poses = [(T_goal, obj, np.full(int(obj.sum()), preferred_m))]
    if T_pre is not None:
        poses.append((T_pre, np.ones(len(obj), bool), world.body.margins))
    shift = np.zeros(3)
    for _ in range(iterations if max_m > 0 else 0):
        g, step = np.zeros(3), 0.0
        for T0, sel, want in poses:
            T = T0.copy()
            T[:3, 3] += shift
            d, G = world.scene.distances_gradients(world.body.world(T)[sel], upto=float(want.max()))
            short = np.isfinite(d) & (d < want - 1e-4)
            G = G[short] - np.outer(G[short] @ n, n)  # in the support plane only
            lack = (want - d)[short]
            g += (G * lack[:, None]).sum(axis=0)
            if short.any():
                step = max(step, float((lack * np.linalg.norm(G, axis=1)).max()))
        if np.linalg.norm(g) < 1e-9 or step < 1e-5:
            break
        new = shift + g / np.linalg.norm(g) * step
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
        if segment_free(world, T_from, T, step_m):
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
        if T_app is not None and segment_free(world, T_app, T, cfg.check_resolution_m):
            return T_app, T
    return None


def _goal_blocked(world: FlowWorld, T_pre: np.ndarray, T_goal: np.ndarray, cfg: SeedPathConfig,
                  height_m: float) -> str | None:
    """Why the final descent ``T_pre`` -> ``T_goal`` is not free, or None when it is."""
    body, step = world.body, cfg.check_resolution_m
    if not segment_free(world, T_pre, T_goal, step / 2, cfg.goal_clearance_m):
        bad = next(T for T in interp_poses(T_pre, T_goal, 50) if pose_clearance(world, T, cfg.goal_clearance_m) < 0)
        parts = body.what_collides(world.scene, bad, cfg.goal_clearance_m)
        return f"{parts} too close to the scene on the final descent"
    if pose_clearance(world, T_pre) < 0:
        return (f"{body.what_collides(world.scene, T_pre)} too close to the scene {height_m:.2f} m above "
                f"the goal")
    return None


def seed_path(placement: Placement, clouds: Clouds, task: TaskInputs, cfg: SeedPathConfig) -> SeedPath:
    """Plan the object pose from ``T_world_obj_grip`` to ``T_world_obj_goal`` (see the module docstring): at the
    arm's nominal posture, else at the robot's other postures (``arm.postures``) in turn; the first that
    plans is the flow's. Raises the nominal posture's ``PlanningFailed`` when none does."""
    t0 = time.perf_counter()
    robot = load_robot(task.robot)
    postures = arm_postures(robot) if cfg.envelope == "full" and cfg.try_postures else arm_postures(robot)[:1]
    first, q_start = None, np.asarray(task.gripper.joint_angles, float)
    for k, q in enumerate(postures):
        try:
            if k > 0:
                _reconfiguration_check(placement, clouds, task, robot, cfg, q_start, q)
            return _plan_at(placement, clouds, task, cfg, q, t0)
        except PlanningFailed as e:
            first = first or e
    if len(postures) > 1:
        raise PlanningFailed(f"{first} (nor at the robot's {len(postures) - 1} other arm postures)")
    raise first


def _reconfiguration_check(placement: Placement, clouds: Clouds, task: TaskInputs, robot, cfg: SeedPathConfig,
                           q_from: np.ndarray, q_to: np.ndarray, n: int = 6) -> None:
    """Raise ``PlanningFailed`` unless the AM can change its arm from ``q_from`` (the start's joints) to ``q_to``
    (J,) at the start, the EE held still and the base level and moving (the executor's settle): its envelope
    at the joint blends is free."""
    T_start = np.asarray(placement.T_world_obj_grip, np.float64)
    world = flow_world(placement, clouds, task, cfg.clearance_m, "full", cfg.envelope_clearance_m,
                       cfg.collision_voxel_m, cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       extra_flag_m=0.005, region_poses=T_start[None], preview=False, object_model=cfg.object_model,
                       envelope_spacing_m=cfg.envelope_spacing_m, joint_angles=q_to)
    for s in np.linspace(0.0, 1.0, n)[1:]:
        body = carried_body(placement.P_obj_grip, T_start, placement.T_world_ee, robot, cfg.collision_voxel_m,
                            cfg.max_collision_points, cfg.clearance_m, "full", cfg.envelope_clearance_m,
                            cfg.envelope_spacing_m, cfg.object_model, joint_angles=(1 - s) * q_from + s * q_to)
        if (body.violations(world.scene, T_start)[body.kind == 2] > 0).any():
            raise PlanningFailed(f"seed_path: the AM meets the scene while its arm moves to the posture "
                                 f"{np.round(q_to, 2).tolist()} at the start")


def _plan_at(placement: Placement, clouds: Clouds, task: TaskInputs, cfg: SeedPathConfig, q_arm: np.ndarray,
             t0: float) -> SeedPath:
    """``seed_path`` with the AM's arm at ``q_arm`` (J,) throughout."""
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
                       region_poses=region, object_model=cfg.object_model, envelope_spacing_m=cfg.envelope_spacing_m,
                       joint_angles=q_arm)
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
        # The slid goal first; if the slide itself is what blocks it (the AM swung into a wall), as placed;
        # then slid until the full pre-goal pose clears (only then: a board above the level also pushes).
        # Under a board (a shelf level) the full descent may not fit: a lower pre-goal pose before a turn.
        shifts = [nudge, np.zeros(3)] if nudge.any() else [nudge]
        shifts.append(lambda T=T_turned, R=R_pre: nudge_goal(world, T, cfg.goal_preferred_clearance_m,
                                                             cfg.goal_nudge_max_m,
                                                             make_T(R, T[:3, 3] + cfg.descent_height_m * n)))
        for shift in shifts:
            shift = shift() if callable(shift) else shift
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
    straight_ok = cfg.try_straight_line and segment_free(world, T_a, T_pre, step)
    entry = None if straight_ok else _entry(world, T_a, T_pre, T_goal, h_pre, cfg)
    if straight_ok:
        middle, planner = [T_a, T_pre], "straight_line"
    elif entry is not None:
        # Into a shelf level: along the arm's axis from the open space in front of it, where the sampler
        # would have to find the narrow passage; OMPL (if needed) only has to reach that open space.
        T_app, T_pre = entry
        world.scene.drop_region()
        head = [T_a, T_app] if segment_free(world, T_a, T_app, step) else ompl_plan(world, T_a, T_app, cfg)
        middle = head + [T_pre]
        planner = "approach_line" if len(head) == 2 else f"{cfg.planner}+approach_line"
    else:
        world.scene.drop_region()  # the planner samples the whole planning box
        middle, planner = ompl_plan(world, T_a, T_pre, cfg), cfg.planner
    # A tilted support leaves a small non-yaw rotation: it is applied during the descent.
    descent = interp_poses(T_pre, T_goal, cfg.descent_poses)
    Ts = np.stack(escape[:-1] + middle[:-1] + list(descent))
    P_obj = body.P_obj[body.kind == 0]
    clear = world.scene.min_distance(np.concatenate([transform_points(T, P_obj) for T in Ts[len(escape) - 1:]]))
    return SeedPath(Ts_world_obj=Ts, planner=planner, planning_time_s=time.perf_counter() - t0, goal_turn_rad=float(
                    np.radians(turn_deg)), goal_shift=T_goal[:3, 3] - T_turned[:3, 3],
                    straight_line_valid=bool(straight_ok and len(escape) == 1), min_clearance_m=clear,
                    n_escape=len(escape) - 1, n_descent=len(descent), descent_normal=n,
                    P_world_preview=world.P_world_preview, joint_angles=np.asarray(q_arm, np.float64))
