"""Scorer's check of an object flow against the task's TRUE MuJoCo geometry (DESIGN.md section 7).

The flow's rigid motions are applied to the object's true gripped pose (as for CPE): at step t the
true object pose is ``Ts_world_obj[t] @ inv(T_world_obj_grip) @ T_world_obj_grip_true``. The object
keeps its free joint (MuJoCo never collides two bodies welded to the world, so a jointless object
would touch nothing) and is placed by writing the joint's qpos (position, wxyz quaternion); ``mj_forward`` runs
collision detection; any contact of an object geom with a scene geom deeper than ``tol_m`` counts,
except contact with the goal support (contact points at the region's support height, where the object
must rest) at the final pose, and during the set-down above it (within ``setdown_xy_m`` of the final
position) no deeper than at the final pose: an object whose true base is a millimetre lower than planned
touches down a step early, which is the placement, not a collision.
Read only by scorers: it loads ground truth.
"""

from __future__ import annotations

import numpy as np

from artifacts.flow import ObjectFlow
from artifacts.geometry import inv_T, quat_wxyz_from_matrix
from artifacts.grounding import Placement
from tasks.bench.scoring import T_world_obj_grip_true, in_goal_region, load_ground_truth
from tasks.flow_world import interp_poses

__all__ = ["flow_success", "true_poses"]


def true_poses(flow: ObjectFlow, placement: Placement, gt, substeps: int = 4) -> np.ndarray:
    """(K, 4, 4) true object poses along the flow, ``substeps`` per segment (segment ends included)."""
    T_fix = inv_T(placement.T_world_obj_grip) @ T_world_obj_grip_true(gt)
    Ts = flow.Ts_world_obj
    out = [Ts[0]] + [T for a, b in zip(Ts[:-1], Ts[1:]) for T in interp_poses(a, b, substeps + 1)[1:]]
    return np.stack(out) @ T_fix


def flow_success(task_dir, flow: ObjectFlow, placement: Placement, tol_m: float = 0.002, substeps: int = 4,
                 setdown_xy_m: float = 0.01) -> tuple[bool, str, int]:
    """(ok, reason, colliding steps): the flow is free of contact with the true scene (the goal support only at
    the final pose) and its final pose rests in the goal region on the right support."""
    import mujoco

    from tasks.sim.world import OBJECT_BODY, build_world

    gt = load_ground_truth(task_dir)
    Ts = true_poses(flow, placement, gt, substeps)
    m = build_world(task_dir, Ts[0], free_object=True)
    d = mujoco.MjData(m)
    body = m.body(OBJECT_BODY).id
    qadr = m.jnt_qposadr[m.body_jntadr[body]]
    # Support surfaces are named by the region ("shelf_2", "stack_top"), not by geom, so the goal support's
    # contacts are recognised by where they are: at the support's height (within the region's z tolerance).
    z_sup = float(gt.goal_region["support_z"])
    z_tol = max(float(gt.goal_region.get("z_tol", 0.02)), 0.01)
    def contacts(T):
        """(geom name, depth, on the goal support) of the object's contacts at pose T."""
        d.qpos[qadr: qadr + 3] = T[:3, 3]
        d.qpos[qadr + 3: qadr + 7] = quat_wxyz_from_matrix(T[:3, :3])
        mujoco.mj_forward(m, d)
        out = []
        for c in d.contact[: d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 == body) == (b2 == body) or c.dist >= -tol_m:
                continue
            other = c.geom2 if b1 == body else c.geom1
            out.append((m.geom(other).name, -float(c.dist), abs(float(c.pos[2]) - z_sup) <= z_tol))
        return out

    final = contacts(Ts[-1])
    depth_final = max([dep for _, dep, sup in final if sup], default=0.0)
    n_bad, first = 0, None
    for i, T in enumerate(Ts):
        setdown = np.linalg.norm(T[:2, 3] - Ts[-1][:2, 3]) <= setdown_xy_m
        hit = None
        for name, dep, sup in (final if i == len(Ts) - 1 else contacts(T)):
            if sup and (i == len(Ts) - 1 or (setdown and dep <= depth_final + tol_m)):
                continue
            hit = name
            break
        if hit is not None:
            n_bad += 1
            first = first or (i, hit)
    if n_bad:
        return False, f"object collides with '{first[1]}' at step {first[0]} of {len(Ts)} ({n_bad} colliding)", n_bad
    if not in_goal_region(Ts[-1], gt):
        return False, "final pose is not in the goal region on the right support", 0
    return True, "collision-free and placed in the goal region", 0
