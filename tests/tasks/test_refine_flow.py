"""``refine_flow``: clearance at and between waypoints, exact ends, limits, descent, previews."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.geometry import inv_T
from tasks.bench.perf_flow import gap_case, make_case, shelf_case
from tasks.flow_world import flow_world, interp_poses, pose_clearance
from tasks.refine_flow import RefineFlowConfig, dense_check, refine_flow
from tasks.robot import load_robot
from tasks.seed_path import SeedPathConfig, seed_path
from tasks.time_param import time_stamps

SCFG, RCFG = SeedPathConfig(envelope="gripper"), RefineFlowConfig(envelope="gripper")


@pytest.fixture(scope="module", params=["shelf", "gap"])
def solved(request):
    pl, cl, task = {"shelf": shelf_case, "gap": gap_case}[request.param](1024)
    sp = seed_path(pl, cl, task, SCFG)
    return pl, cl, task, sp, refine_flow(sp, pl, cl, task, RCFG)


def test_flow_shapes_and_exact_ends(solved):
    pl, cl, task, sp, fl = solved
    T = RCFG.n_waypoints
    assert fl.P.shape == (T, len(pl.P_obj_grip), 3) and fl.Ts_world_obj.shape == fl.Ts_world_ee.shape == (T, 4, 4)
    assert np.array_equal(fl.P[0], pl.P_obj_grip) and np.array_equal(fl.P[-1], pl.P_obj_goal)
    assert np.allclose(fl.Ts_world_ee[0], pl.T_world_ee)
    # Object rigid in the gripper at every step.
    T_obj_ee = inv_T(pl.T_world_obj_grip) @ pl.T_world_ee
    assert np.allclose(fl.Ts_world_ee, fl.Ts_world_obj @ T_obj_ee)
    assert fl.flow_valid and fl.solver == RCFG.solver and fl.n_iterations >= 1
    img = fl.previews()["flow"]
    assert img.dtype == np.uint8 and img.ndim == 3


def test_clearance_at_and_between_waypoints(solved):
    pl, cl, task, sp, fl = solved
    w = flow_world(pl, cl, task, RCFG.clearance_m, RCFG.envelope, RCFG.envelope_clearance_m, RCFG.collision_voxel_m,
                   RCFG.max_collision_points, RCFG.support_grow_m, RCFG.grid_res_m)
    Ts, nd = fl.Ts_world_obj, fl.n_descent
    for k in range(len(Ts) - 1):
        om = RCFG.goal_clearance_m if k + 1 >= len(Ts) - nd else None
        for T in interp_poses(Ts[k], Ts[k + 1], 6):
            assert pose_clearance(w, T, om) > -RCFG.dense_tol_m, f"segment {k}"
    assert fl.min_clearance_m >= RCFG.goal_clearance_m - RCFG.dense_tol_m


def test_descent_on_the_normal_line(solved):
    pl, cl, task, sp, fl = solved
    d = fl.Ts_world_obj[-fl.n_descent:]
    assert np.allclose(d[:, :2, 3], pl.T_world_obj_goal[:2, 3], atol=1e-4)
    assert np.all(np.diff(d[:, 2, 3]) <= 1e-4)  # coming down, not up
    assert np.allclose(d[:, :3, :3], pl.T_world_obj_goal[:3, :3], atol=1e-4)


def test_time_stamps_respect_limits(solved):
    pl, cl, task, sp, fl = solved
    lim = load_robot(task.robot).limits
    t, P = fl.t, fl.Ts_world_ee[:, :3, 3]
    dt = np.diff(t)
    assert t[0] == 0 and np.all(dt > 0)
    V = np.diff(P, axis=0) / dt[:, None]
    assert np.linalg.norm(V, axis=1).max() <= lim.max_speed_mps * (1 + 1e-6)
    Vb = np.vstack([np.zeros(3), V, np.zeros(3)])
    tau = np.r_[dt[0] / 2, 0.5 * (dt[:-1] + dt[1:]), dt[-1] / 2]
    assert (np.linalg.norm(np.diff(Vb, axis=0), axis=1) / tau).max() <= lim.max_accel_mps2 * (1 + 1e-6)


def test_time_stamps_straight_trapezoid():
    P = np.c_[np.linspace(0, 2.0, 201), np.zeros(201), np.zeros(201)]
    t = time_stamps(P, np.zeros(201), 1.0, 1.5, 1.0)
    # Trapezoid: 2/3 s up to 1 m/s (1/3 m), cruise 4/3 m, 2/3 s down: 2.667 s (discretisation adds a little).
    assert 2.6 < t[-1] < 2.9


def test_start_in_contact_flow_keeps_escape():
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.5, -0.5, 1.0), (-0.3, -0.3, 1.20))]
    pl, cl, task = make_case(boxes, (-0.4, -0.4, 1.25), (0.2, 0.2, 0.70), 512)
    sp = seed_path(pl, cl, task, SCFG)
    fl = refine_flow(sp, pl, cl, task, RCFG)
    e = fl.n_fixed_start
    assert e >= 2 and fl.flow_valid
    assert np.allclose(fl.Ts_world_obj[:e, :2, 3], pl.T_world_obj_grip[:2, 3])
    assert np.all(np.diff(fl.Ts_world_obj[:e, 2, 3]) > 0)


def test_cached_qp_solver_gives_the_fresh_result():
    import tasks.refine_flow as rf

    pl, cl, task = gap_case(512)
    sp = seed_path(pl, cl, task, SCFG)
    rf._QP_SHAPES.clear()
    rf._SOLVERS.clear()
    fresh = refine_flow(sp, pl, cl, task, RCFG)
    n_solvers = len(rf._SOLVERS)
    assert len(rf._QP_SHAPES) == 1 and n_solvers >= 1
    cached = refine_flow(sp, pl, cl, task, RCFG)
    assert len(rf._QP_SHAPES) == 1 and len(rf._SOLVERS) == n_solvers  # reused, not rebuilt
    assert np.array_equal(fresh.Ts_world_obj, cached.Ts_world_obj) and fresh.n_iterations == cached.n_iterations


@pytest.mark.parametrize("solver", ["osqp", "piqp"])
def test_solvers_agree_on_the_gap(solver):
    pl, cl, task = gap_case(512)
    sp = seed_path(pl, cl, task, SCFG)
    fl = refine_flow(sp, pl, cl, task, RefineFlowConfig(envelope="gripper", solver=solver))
    assert fl.flow_valid and fl.solver == solver and fl.min_clearance_m >= RCFG.goal_clearance_m - RCFG.dense_tol_m


def _dense_reference(world, Ts, checked, desc_from, cfg):
    """Every interpolated pose queried in full (what dense_check's bounds must reproduce)."""
    obj, poses, desc = world.body.kind == 0, [], []
    for k in range(len(Ts) - 1):
        if checked[k + 1]:
            a, b = Ts[k], Ts[k + 1]
            ang = np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1))
            n = max(int(np.ceil((np.linalg.norm(b[:3, 3] - a[:3, 3]) + world.body.reach_m * ang) / cfg.dense_step_m))
                    + 1, 2)  # as densely as dense_check interpolates (no carried point moves more than a step)
            poses.append(interp_poses(a, b, n)[1:])
            desc += [k + 1 >= desc_from] * (n - 1)
    Tp = np.concatenate(poses)
    Pw = world.body.P_obj @ np.swapaxes(Tp[:, :3, :3], 1, 2) + Tp[:, None, :3, 3]
    d = world.scene.nearest(Pw.reshape(-1, 3))[0].reshape(len(Tp), -1)
    marg = np.tile(world.body.margins, (len(Tp), 1))
    marg[np.ix_(np.asarray(desc, bool), world.body.kind <= 1)] = cfg.goal_clearance_m
    return float((marg - d).max()), float(d[:, obj].min())


def test_dense_check_bounds_match_checking_every_pose(solved):
    pl, cl, task, sp, fl = solved
    c = RCFG
    world = flow_world(pl, cl, task, c.clearance_m, c.envelope, c.envelope_clearance_m, c.collision_voxel_m,
                       c.max_collision_points, c.support_grow_m, c.grid_res_m, extra_flag_m=c.activation_m + 0.01,
                       region_poses=fl.Ts_world_obj, region_grow_m=0.1)
    T = len(fl.Ts_world_obj)
    checked = np.ones(T, bool)
    checked[: max(fl.n_fixed_start, 1)] = False
    # The refined flow (clear) and the straight line from start to goal (through the shelf board / the wall).
    straight = interp_poses(pl.T_world_obj_grip, pl.T_world_obj_goal, T)
    for Ts in (fl.Ts_world_obj, straight):
        worst, clear = dense_check(world, Ts, checked, T - fl.n_descent, c)
        ref_worst, ref_clear = _dense_reference(world, Ts, checked, T - fl.n_descent, c)
        assert clear == pytest.approx(ref_clear, abs=1e-9)
        assert worst >= ref_worst - 1e-9 and (worst > c.dense_tol_m) == (ref_worst > c.dense_tol_m)
        if ref_worst > 0:
            assert worst == pytest.approx(ref_worst, abs=1e-9)  # a violation is reported exactly


def test_flow_near_the_goal_outside_the_scene_view_is_measured():
    """``envelope_unobserved_fraction``: the AM envelope near the goal against the scene camera's field of
    view; none of it is seen with the camera turned away, all of it from 4 m back."""
    import dataclasses

    from artifacts.geometry import look_at

    pl, cl, task = gap_case(512)
    sp = seed_path(pl, cl, task, SeedPathConfig())
    goal = pl.T_world_obj_goal[:3, 3]
    K = np.array([[460.0, 0, 320], [0, 460.0, 240], [0, 0, 1]])  # the case's own camera is a 4 x 4 px dummy
    fractions = []
    eye = goal + [0.0, -4.0, 0.8]
    for target in (goal + [0.0, 0.0, 0.3], goal - [0, 5.0, 0]):
        view = dataclasses.replace(task.scene_view, T_world_cam=look_at(eye, target), depth=np.zeros((480, 640)))
        fl = refine_flow(sp, pl, cl, dataclasses.replace(task, K=K, scene_view=view), RefineFlowConfig())
        fractions.append(fl.envelope_unobserved_fraction)
    assert fractions == [0.0, 1.0]
