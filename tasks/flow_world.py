"""The world both planning stages check against: the scene index (without the goal's support patch), the
carried body (object, gripper, AM envelope) and the support plane, with pose interpolation and the
batched clearance queries built on them (``seed_path``, ``refine_flow``, the OMPL planner)."""

from __future__ import annotations

import numpy as np

from artifacts.geometry import rotation_about_axis, rotation_angle, slerp_batch
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import TaskInputs
from tasks.carried import CarriedBody, carried_body
from tasks.collision import SceneIndex, support_patch_mask, voxel_downsample
from tasks.envelope import ENVELOPE_SPACING_M
from tasks.robot import load_robot

__all__ = ["FlowWorld", "flow_world", "support_plane", "Rz", "yaw_between", "pose_clearance", "object_clearance",
           "interp_poses", "motion_steps", "poses_free", "segment_free", "dense_check"]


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
               envelope_spacing_m: float = ENVELOPE_SPACING_M, joint_angles=None) -> FlowWorld:
    """Scene index (without the goal's support patch) and carried body of a placement.

    ``region_poses`` (K, 4, 4): object poses the queries will be near; the scene index then holds the scene
    around the carried body at those poses (grown by ``region_grow_m``) and the rest only on demand
    (tasks.collision.SceneIndex, same answers). ``preview``: also the downsampled scene for the previews.
    ``joint_angles`` (J,): the arm posture the AM flies at (None: nominal)."""
    n, h = support_plane(placement)
    body = carried_body(placement.P_obj_grip, placement.T_world_obj_grip, placement.T_world_ee,
                        load_robot(task.robot), voxel_m, max_points, clearance_m, envelope, envelope_clearance_m,
                        envelope_spacing_m=envelope_spacing_m, object_model=object_model,
                        joint_angles=joint_angles)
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


def poses_free(world: FlowWorld, Ts: np.ndarray, object_margin: float | None = None, chunk: int = 16) -> bool:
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


def segment_free(world: FlowWorld, Ta: np.ndarray, Tb: np.ndarray, step_m: float,
                  object_margin: float | None = None) -> bool:
    """Whether the interpolated motion ``Ta`` -> ``Tb`` is free, sampled so that no carried point moves more
    than ``step_m`` between checked poses (a turn swings the rotor tips, 0.6 m out, six times as far as the
    0.1 m/rad yaw weight of the planner's metric says)."""
    return poses_free(world, interp_poses(Ta, Tb, motion_steps(Ta, Tb, world.body.reach_m, step_m)), object_margin)


def dense_check(world: FlowWorld, Ts: np.ndarray, checked: np.ndarray, marg_desc_from: int, cfg
                ) -> tuple[float, float]:
    """Worst margin violation (metres) and smallest object clearance over poses densely interpolated between
    waypoints ``Ts`` (T, 4, 4) (no carried point moving more than ``dense_step_m`` between two interpolated
    poses: a turn swings the rotor tips far more than the object); segment k is checked when
    ``checked[k + 1]``; object margin ``cfg.goal_clearance_m`` from waypoint ``marg_desc_from`` on (``cfg``: a
    ``RefineFlowConfig``, whose ``dense_step_m`` is the step).

    The clearance is exact; the violation is exact when positive (else an upper bound <= 0). Between two
    waypoints a carried point moves at most ``D = |dt| + angle * reach`` (linear position, slerp rotation;
    ``CarriedBody.reach``: its distance from the object origin for a rigid point, the level base's bound for
    the AM envelope), and the distance to the scene is 1-Lipschitz, so at fraction s it is at least
    ``max(d_a - s D, d_b - (1 - s) D)``: only points this bound cannot clear of their margin (or of the
    smallest object clearance found so far) are queried at the interpolated poses.
    """
    body, scene = world.body, world.scene
    P, obj, flag = body.P_obj, body.kind == 0, scene.flag_radius
    segs = np.array([k for k in range(len(Ts) - 1) if checked[k + 1]], np.int64)
    if not len(segs):
        return -np.inf, np.inf
    ends = np.unique(np.r_[segs, segs + 1])
    Pw = np.zeros((len(Ts), len(P), 3))
    Pw[ends] = body.points_at(Ts[ends])
    d_wp = np.full((len(Ts), len(P)), np.inf)
    d_wp[ends] = scene.distances(Pw[ends].reshape(-1, 3)).reshape(len(ends), -1)
    lb_wp = np.minimum(d_wp, flag)  # a distance read beyond the flag radius is only known to exceed it
    marg = np.tile(body.margins, (len(Ts), 1))
    marg[marg_desc_from:, body.kind <= 1] = cfg.goal_clearance_m  # set-down, as in seed_path
    worst = float((marg[segs + 1] - d_wp[segs + 1]).max())
    best = float(d_wp[segs + 1][:, obj].min())  # upper bound of the object clearance (reads are never low)
    rn = body.reach
    Qs, Ms, Os = [], [], []
    for k in segs:
        a, b = Ts[k], Ts[k + 1]
        ang = rotation_angle(a[:3, :3], b[:3, :3])
        dt = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
        n = motion_steps(a, b, body.reach_m, cfg.dense_step_m)
        if n <= 2:
            continue  # no interpolated pose between the two waypoints
        s = np.arange(1, n - 1) / (n - 1)
        D = dt + ang * rn
        lb = np.maximum(lb_wp[k] - s[:, None] * D, lb_wp[k + 1] - (1 - s[:, None]) * D)  # (n - 2, M)
        mk = marg[k + 1]
        need = (lb < mk) | (obj & (lb < best))
        if not need.any():
            worst = max(worst, float((mk - lb).max()))
            continue
        worst = max(worst, float(np.where(need, -np.inf, mk - lb).max()))
        i, j = np.nonzero(need)
        ui = np.unique(i)
        Tp = np.zeros((len(ui), 4, 4))
        Tp[:, :3, :3] = slerp_batch(a[:3, :3], b[:3, :3], s[ui])
        Tp[:, :3, 3] = (1 - s[ui, None]) * a[:3, 3] + s[ui, None] * b[:3, 3]
        Tp[:, 3, 3] = 1.0
        Qs.append(body.points_at(Tp)[np.searchsorted(ui, i), j])
        Ms.append(mk[j])
        Os.append(obj[j])
    if Qs:
        Q, marg_q, is_obj = np.concatenate(Qs), np.concatenate(Ms), np.concatenate(Os)
        d = scene.distances(Q)
        worst = max(worst, float((marg_q - d).max()))
        if is_obj.any():
            best = min(best, float(d[is_obj].min()))
    if best > flag:  # no object point read within the flag radius: the exact answer is a plain KNN
        Pd = [Pw[segs + 1][:, obj].reshape(-1, 3)]
        r_obj = float(rn[obj].max()) if obj.any() else 0.0
        for k in segs:
            a, b = Ts[k], Ts[k + 1]
            Tp = interp_poses(a, b, motion_steps(a, b, r_obj, cfg.dense_step_m))[1:-1]
            Pd.append((P[obj] @ np.swapaxes(Tp[:, :3, :3], 1, 2) + Tp[:, None, :3, 3]).reshape(-1, 3))
        best = scene.min_distance(np.concatenate(Pd))
    return worst, best
