"""``seed_path``: straight line, OMPL out-and-in, start in contact, impossible goals."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.geometry import make_T
from tasks.bench.perf_flow import enclosed_case, gap_case, make_case, shelf_case, table_case
from tasks.errors import PlanningFailed
from tasks.flow_world import flow_world, pose_clearance
from tasks.seed_path import SeedPathConfig, seed_path

CFG = SeedPathConfig(envelope="gripper")


def _segment_ok(pl, cl, task, Ts, cfg=CFG, step=0.005):
    w = flow_world(pl, cl, task, cfg.clearance_m, cfg.envelope, cfg.envelope_clearance_m, cfg.collision_voxel_m,
                   cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m)
    from tasks.flow_world import interp_poses

    n_d = cfg.descent_poses
    for k, (a, b) in enumerate(zip(Ts[:-1], Ts[1:])):
        om = cfg.goal_clearance_m if k + 1 >= len(Ts) - n_d else None
        n = int(np.linalg.norm(b[:3, 3] - a[:3, 3]) / step) + 2
        assert all(pose_clearance(w, T, om) > -1e-3 for T in interp_poses(a, b, n)), f"segment {k}"


def test_straight_line_kept_when_free():
    pl, cl, task = table_case(512)
    sp = seed_path(pl, cl, task, CFG)
    assert sp.planner == "straight_line" and sp.straight_line_valid
    assert np.allclose(sp.Ts_world_obj[0], pl.T_world_obj_grip)
    assert np.allclose(sp.Ts_world_obj[-1], pl.T_world_obj_goal)
    # Final descent along the support normal from descent_height_m above the goal.
    d = sp.Ts_world_obj[-sp.n_descent:, :3, 3]
    assert np.allclose(d[:, :2], pl.T_world_obj_goal[:2, 3]) and np.isclose(d[0, 2] - d[-1, 2], 0.10)
    assert sp.previews()["seed_path"].dtype == np.uint8


@pytest.mark.parametrize("case", [shelf_case, gap_case])
def test_planner_goes_around(case):
    pl, cl, task = case(512)
    sp = seed_path(pl, cl, task, CFG)
    assert not sp.straight_line_valid and sp.planner == "RRTConnect"
    _segment_ok(pl, cl, task, sp.Ts_world_obj)
    assert sp.min_clearance_m >= CFG.goal_clearance_m - 1e-6


def test_enclosed_goal_fails_with_reason():
    pl, cl, task = enclosed_case(512)
    with pytest.raises(PlanningFailed, match="timeout|no collision-free path"):
        seed_path(pl, cl, task, SeedPathConfig(envelope="gripper", max_iterations=40))


def test_planner_budget_is_counted_not_timed():
    """The budget ends after its count of checks, however slow each iteration is (a busy machine plans the
    same path); the wall-clock cap still ends a run that never reaches the count."""
    import time

    from tasks.ompl_plan import planner_budget

    ptc = planner_budget(3, 100.0)
    assert [ptc() for _ in range(4)] == [False, False, False, True]
    ptc = planner_budget(10**9, 0.05)
    assert not ptc()
    time.sleep(0.06)
    assert ptc()


def test_goal_in_collision_named():
    pl, cl, task = table_case(512)
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.02, 0.05, 0.70), (0.02, 0.15, 0.9))]  # a post at the goal
    pl, cl, task = make_case(boxes, (-0.3, -0.5, 1.3), (0.0, 0.10, 0.70), 512)
    with pytest.raises(PlanningFailed, match="goal in collision \\(object"):
        seed_path(pl, cl, task, CFG)


def test_start_in_contact_recovered_or_refused():
    # The object starts resting on a stand (bottom touching it).
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.5, -0.5, 1.0), (-0.3, -0.3, 1.20))]
    pl, cl, task = make_case(boxes, (-0.4, -0.4, 1.25), (0.2, 0.2, 0.70), 512)
    with pytest.raises(PlanningFailed, match="start in collision"):
        seed_path(pl, cl, task, SeedPathConfig(envelope="gripper", start_recovery=False))
    sp = seed_path(pl, cl, task, CFG)
    assert sp.n_escape > 0
    esc = sp.Ts_world_obj[: sp.n_escape + 1, :3, 3]
    assert np.allclose(esc[:, :2], esc[0, :2]) and np.all(np.diff(esc[:, 2]) > 0)


def test_full_envelope_blocks_what_the_object_alone_clears():
    # A shelf board 0.3 m above the goal: the object and gripper fit, the AM's rotors (0.4 m above the EE) do not.
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.6, 0.0, 1.05), (0.6, 0.6, 1.07))]
    pl, cl, task = make_case(boxes, (0.0, -0.45, 1.3), (0.0, 0.30, 0.70), 512)
    seed_path(pl, cl, task, SeedPathConfig(envelope="gripper"))
    with pytest.raises(PlanningFailed, match="AM body/rotor envelope"):
        seed_path(pl, cl, task, SeedPathConfig(envelope="full"))


def test_se3_state_space():
    pl, cl, task = shelf_case(512)
    sp = seed_path(pl, cl, task, SeedPathConfig(envelope="gripper", state_space="se3"))
    assert sp.planner == "RRTConnect"
    _segment_ok(pl, cl, task, sp.Ts_world_obj)
    assert np.allclose(sp.Ts_world_obj[-1], pl.T_world_obj_goal) and make_T is not None


def test_batched_motion_validator_answers_as_ompl_discrete_one():
    from ompl import base as ob

    from tasks.flow_world import Rz, poses_free
    from tasks.ompl_plan import batch_motion_validator

    pl, cl, task = gap_case(512)
    w = flow_world(pl, cl, task, CFG.clearance_m, CFG.envelope, CFG.envelope_clearance_m, CFG.collision_voxel_m,
                   CFG.max_collision_points, CFG.support_grow_m, CFG.grid_res_m, extra_flag_m=0.005)
    R0, yw = pl.T_world_obj_grip[:3, :3], CFG.yaw_weight_m
    space = ob.RealVectorStateSpace(4)
    b = ob.RealVectorBounds(4)
    lo, hi = [-0.5, -0.6, 0.7, -0.1], [0.5, 0.6, 1.3, 0.1]
    for i in range(4):
        b.setLow(i, lo[i])
        b.setHigh(i, hi[i])
    space.setBounds(b)

    def to_T(s):
        return make_T(Rz(s[3] / yw) @ R0, [s[0], s[1], s[2]])

    def si_with(batched: bool, step_m=None):
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(lambda s: pose_clearance(w, to_T(s)) >= 0)
        si.setStateValidityCheckingResolution(CFG.check_resolution_m / space.getMaximumExtent())
        if batched:
            si.setMotionValidator(batch_motion_validator(si, space, w, R0, yw, step_m))
        si.setup()
        return si

    si_ref, si_new = si_with(False), si_with(True)
    si_fine = si_with(True, CFG.check_resolution_m)  # more states where a turn swings a point further
    rng = np.random.default_rng(0)
    s1, s2 = space.allocState(), space.allocState()
    answers = []
    for _ in range(60):
        a, c = rng.uniform(lo, hi), rng.uniform(lo, hi)
        c = a + (c - a) * rng.uniform(0.05, 0.6)  # short and long motions, some through the wall
        for i in range(4):
            s1[i], s2[i] = float(a[i]), float(c[i])
        ref = si_ref.checkMotion(s1, s2)
        assert si_new.checkMotion(s1, s2) == ref
        assert ref or not si_fine.checkMotion(s1, s2)  # it checks OMPL's states and more
        assert poses_free(w, to_T(s2)[None]) == (pose_clearance(w, to_T(s2)) >= 0)
        answers.append(ref)
    assert any(answers) and not all(answers)  # both outcomes exercised


def test_goal_turned_about_the_normal_when_the_am_would_hit_a_wall():
    """A wall 0.41 m behind the goal: at the placement's yaw the AM's rotors (behind the gripper) hit it;
    turning the object (and with it the AM) about the support normal clears them. The path ends at the
    turned goal, and refine_flow ends its flow there too."""
    from tasks.refine_flow import RefineFlowConfig, refine_flow

    # (At 0.5 m, 90 deg clears it since the rotor rims keep only clearance + their 1.4 cm cover.)
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.45, -0.6, 0.70), (-0.41, 0.6, 1.6))]
    pl, cl, task = make_case(boxes, (0.0, -0.3, 1.3), (0.0, 0.1, 0.70), 512)
    with pytest.raises(PlanningFailed, match="AM body/rotor envelope .* did not clear it"):
        seed_path(pl, cl, task, SeedPathConfig(goal_yaw_search_deg=(15.0, -15.0)))
    sp = seed_path(pl, cl, task, SeedPathConfig())
    # 135 deg is the first turn (search order) whose AM clears the wall; with the support patch of the
    # unturned footprint only, the bar's ends "hit" the table there and 180 deg was taken instead.
    assert abs(np.degrees(sp.goal_turn_rad)) == pytest.approx(135.0)
    T_end = sp.Ts_world_obj[-1]
    np.testing.assert_allclose(T_end[:3, 3], pl.T_world_obj_goal[:3, 3], atol=1e-9)  # turned in place
    assert abs(np.degrees(np.arccos(np.clip(T_end[:3, 2] @ pl.T_world_obj_goal[:3, 2], -1, 1)))) < 1e-6  # upright
    flow = refine_flow(sp, pl, cl, task, RefineFlowConfig())
    np.testing.assert_allclose(flow.Ts_world_obj[-1], T_end, atol=1e-9)
    assert flow.flow_valid


def test_turned_long_object_is_not_blocked_by_its_own_support():
    """The same wall, a long bar: turned about the normal, the bar's ends lie on table points outside the
    unturned footprint. Those are its own support, not obstacles, so the turn is still found."""
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((-0.45, -0.6, 0.70), (-0.41, 0.6, 1.6))]
    pl, cl, task = make_case(boxes, (0.0, -0.3, 1.3), (0.0, 0.1, 0.70), 512, size=(0.04, 0.26, 0.08))
    sp = seed_path(pl, cl, task, SeedPathConfig())
    # 135 deg is the first turn (in search order) whose AM clears the wall; with the support patch of the
    # unturned footprint only, the bar's ends "hit" the table there and 180 deg was taken instead.
    assert abs(np.degrees(sp.goal_turn_rad)) == pytest.approx(135.0)


def test_goal_beside_a_wall_slides_away_from_it():
    """A low wall 8 mm beside the goal (legal: more than goal_clearance_m): the goal slides away from it
    until the preferred clearance, not further than allowed; with no slide allowed it stays put."""
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((0.048, -0.1, 0.70), (0.07, 0.3, 0.74))]
    pl, cl, task = make_case(boxes, (0.0, -0.3, 1.3), (0.0, 0.1, 0.70), 512)
    sp = seed_path(pl, cl, task, SeedPathConfig(envelope="gripper"))
    assert sp.goal_shift[0] < -0.002 and abs(sp.goal_shift[2]) < 1e-9
    assert np.linalg.norm(sp.goal_shift) <= 0.015 + 1e-9
    np.testing.assert_allclose(sp.Ts_world_obj[-1][:3, 3], pl.T_world_obj_goal[:3, 3] + sp.goal_shift, atol=1e-9)
    still = seed_path(pl, cl, task, SeedPathConfig(envelope="gripper", goal_nudge_max_m=0.0))
    np.testing.assert_allclose(still.goal_shift, 0.0, atol=1e-12)


def test_support_plane_is_the_footprints_and_a_strip_of_contacts_does_not_tilt_it():
    """A strip of contact points (the support seen under a one-sided cloud's thin hull) leaves the tilt
    about the strip undetermined: a fit to it alone once tilted a tray's floor 21 deg, and the tray's wall
    then counted as support. The footprint's own plane is used; without it, a strip gives a level plane."""
    import dataclasses

    from tasks.flow_world import support_plane

    pl, _, _ = table_case(256)
    rng = np.random.default_rng(0)
    strip = np.c_[rng.uniform(-0.05, 0.05, 16), 0.07 + rng.uniform(-0.003, 0.003, 16), 0.62 + rng.normal(0, 0.002, 16)]
    bare = dataclasses.replace(pl, P_contact=strip, support_normal=None, support_height_m=None)
    n, h = support_plane(bare)
    np.testing.assert_allclose(n, [0, 0, 1.0])
    assert h == pytest.approx(0.62, abs=0.003)
    tilted = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
    n2, h2 = support_plane(dataclasses.replace(bare, support_normal=tilted, support_height_m=0.5))
    np.testing.assert_allclose(n2, tilted)
    assert h2 == 0.5


def test_a_turn_is_checked_finely_enough_for_the_rotor_tips(monkeypatch):
    """Turning the object turns the AM about it: the rotor tips, 0.6 m out, move six times as far as the
    yaw-weighted metric (0.1 m/rad) says. The segment check samples the turn so that no carried point moves
    more than the check resolution between two checked poses."""
    import tasks.flow_world as fw_mod
    from tasks.flow_world import Rz, segment_free

    cfg = SeedPathConfig()
    pl, cl, task = table_case(512)
    w = flow_world(pl, cl, task, cfg.clearance_m, cfg.envelope, cfg.envelope_clearance_m, cfg.collision_voxel_m,
                   cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m, extra_flag_m=0.005)
    assert w.body.reach_m > 0.5  # the rotor tips
    Ta = pl.T_world_obj_grip
    Tb = make_T(Rz(0.8) @ Ta[:3, :3], Ta[:3, 3] + [0.05, 0.0, 0.0])
    seen = []
    monkeypatch.setattr(fw_mod, "poses_free", lambda world, Ts, m=None: seen.append(Ts) or True)
    assert segment_free(w, Ta, Tb, cfg.check_resolution_m)
    Ts = seen[0]
    P = np.einsum("kab,nb->kna", Ts[:, :3, :3], w.body.P_obj) + Ts[:, None, :3, 3]
    assert np.linalg.norm(np.diff(P, axis=0), axis=2).max() <= cfg.check_resolution_m + 1e-9
    assert len(Ts) > 4 * (0.05 + 0.8 * cfg.yaw_weight_m) / cfg.check_resolution_m  # far more than the metric asks


def test_reach_robot_enters_an_inner_shelf_level_with_its_rotors_outside():
    """#28: a goal on the middle level of a 3-level shelf (boards 0.30 m apart) is planned by backing the
    pre-goal pose out along the arm and entering straight; the AM's body and rotors keep the configured
    margin from the scene at every state and between states of the seed and of the refined flow, and stay
    in front of the unit (y < 0) while the gripper works 0.18 m inside it, the pre-goal pose lowered under the
    board above."""
    from tasks.bench.perf_flow import inner_shelf_case
    from tasks.flow_world import flow_world, interp_poses, pose_clearance
    from tasks.refine_flow import RefineFlowConfig, refine_flow
    from tasks.robot import load_robot
    from tasks.sim.am_model import rotor_positions

    pl, cl, task = inner_shelf_case(512)
    robot = load_robot(task.robot)
    cfg = SeedPathConfig()
    sp = seed_path(pl, cl, task, cfg)
    assert "approach_line" in sp.planner
    # The full 10 cm descent does not fit under the board above with the gripper: the pre-goal pose is lowered.
    h_pre = sp.Ts_world_obj[-sp.n_descent][2, 3] - sp.Ts_world_obj[-1][2, 3]
    assert cfg.min_descent_height_m - 1e-9 <= h_pre < cfg.descent_height_m - 1e-3
    rcfg = RefineFlowConfig()
    rf = refine_flow(sp, pl, cl, task, rcfg)
    world = flow_world(pl, cl, task, cfg.clearance_m, "full", cfg.envelope_clearance_m, cfg.collision_voxel_m,
                       cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       envelope_spacing_m=cfg.envelope_spacing_m)
    am = world.body.kind == 2
    for Ts in (sp.Ts_world_obj, rf.Ts_world_obj):
        n_desc = sp.n_descent if Ts is sp.Ts_world_obj else rf.n_descent
        dense = np.concatenate([interp_poses(a, b, 6)[:-1] for a, b in zip(Ts[:-1], Ts[1:])] + [Ts[-1:]])
        P_am = world.body.points_at(dense)[:, am]
        d_am = np.stack([world.scene.nearest(P)[0] for P in P_am])
        assert d_am.min() >= cfg.envelope_clearance_m  # body, rotors and arm links: the margin at every state
        # The transfer keeps every carried point's margin; the descent the smaller goal clearance for the object.
        transfer = dense[: -(n_desc - 1) * 5 - 1]
        worst = min(pose_clearance(world, T) for T in transfer)
        assert worst >= (-1e-9 if Ts is sp.Ts_world_obj else -rcfg.dense_tol_m)  # the refinement's stated tolerance
        # The rotor discs and the body in front of the unit's face (y = 0); only the arm goes in.
        Rb, pb = world.body.level.poses(dense)
        rotors = pb[:, None] + np.einsum("kij,rj->kri", Rb, rotor_positions(robot))
        assert rotors[..., 1].max() + robot.base.rotor_radius_m < 0.0
        assert pb[:, 1].max() + robot.base.body_radius_m < 0.0
    assert np.linalg.norm(rf.Ts_world_obj[-1][:3, 3] - pl.T_world_obj_goal[:3, 3]) < 0.02
    # The refined flow sets the object down as the seed does, from the pre-goal pose straight down onto the goal
    # (smoothed, the descent went flat: the object slid in diagonally and under the goal, over its board).
    d = rf.Ts_world_obj[-rf.n_descent:, :3, 3]
    h = d[:, 2] - d[-1, 2]
    assert h[0] >= h_pre - 1e-6 and np.all(np.diff(h) < 0)
    assert np.allclose(d[:, :2], d[-1, :2], atol=1e-6)


def test_reach_robot_flies_a_raised_posture_over_a_counter_in_front_of_the_shelf():
    """#28 whole body: with a counter in front of the unit the nominal posture's body meets it, so the flow is
    planned at the robot's first other posture (upper arm down, forearm level, base 0.11 m higher). The
    ObjectFlow carries that base/arm split at every step: the FK of its base poses and joint angles is its EE
    path, and the AM at that posture keeps its margin from the scene, the counter included, at every state."""
    from tasks.bench.perf_flow import counter_case
    from tasks.flow_world import interp_poses
    from tasks.refine_flow import RefineFlowConfig, refine_flow
    from tasks.robot import T_base_ee_at, T_world_ee_from_joints, load_robot

    pl, cl, task = counter_case(512)
    robot = load_robot(task.robot)
    with pytest.raises(PlanningFailed, match="AM body/rotor envelope"):
        seed_path(pl, cl, task, SeedPathConfig(try_postures=False))
    cfg = SeedPathConfig()
    sp = seed_path(pl, cl, task, cfg)
    q = np.asarray(robot.arm.postures[0])
    assert np.allclose(sp.joint_angles, q)
    rf = refine_flow(sp, pl, cl, task, RefineFlowConfig())
    assert rf.flow_valid and np.allclose(rf.joint_angles, q)
    for Tb, qk, Te in zip(rf.Ts_world_base, rf.joint_angles, rf.Ts_world_ee):
        assert np.allclose(T_world_ee_from_joints(Tb, qk, robot)[:3, 3], Te[:3, 3], atol=1e-9)
    lift = T_base_ee_at(robot, None)[2, 3] - T_base_ee_at(robot, q)[2, 3]
    assert 0.10 < lift < 0.12
    world = flow_world(pl, cl, task, cfg.clearance_m, "full", cfg.envelope_clearance_m, cfg.collision_voxel_m,
                       cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       envelope_spacing_m=cfg.envelope_spacing_m, joint_angles=q)
    Ts = rf.Ts_world_obj
    dense = np.concatenate([interp_poses(a, b, 6)[:-1] for a, b in zip(Ts[:-1], Ts[1:])] + [Ts[-1:]])
    am = world.body.kind == 2
    d_am = np.stack([world.scene.nearest(P)[0] for P in world.body.points_at(dense)[:, am]])
    assert d_am.min() >= cfg.envelope_clearance_m
    # The envelope's base is the flow's: level at the posture's offset.
    _, pb = world.body.level.poses(Ts)
    assert np.allclose(pb, rf.Ts_world_base[:, :3, 3], atol=1e-9)
    assert np.linalg.norm(rf.Ts_world_obj[-1][:3, 3] - pl.T_world_obj_goal[:3, 3]) < 0.02


def test_nominal_posture_stays_the_flow_where_it_is_free():
    """The robot's other postures are only tried where the nominal one plans nothing: without the counter the
    same goal is flown at the nominal posture, and the flow's base/arm split says so."""
    from tasks.bench.perf_flow import inner_shelf_case
    from tasks.refine_flow import RefineFlowConfig, refine_flow
    from tasks.robot import T_world_ee_from_joints, load_robot

    pl, cl, task = inner_shelf_case(512)
    robot = load_robot(task.robot)
    sp = seed_path(pl, cl, task, SeedPathConfig())
    assert np.allclose(sp.joint_angles, robot.arm.nominal_joint_angles)
    rf = refine_flow(sp, pl, cl, task, RefineFlowConfig())
    assert np.allclose(rf.joint_angles, robot.arm.nominal_joint_angles)
    k = len(rf.t) // 2
    assert np.allclose(T_world_ee_from_joints(rf.Ts_world_base[k], rf.joint_angles[k], robot)[:3, 3],
                       rf.Ts_world_ee[k][:3, 3], atol=1e-9)


def test_the_refinement_keeps_the_heading_a_heavy_arm_far_ahead_cannot_swing():
    """refine_flow measures yaw by how far it moves the AM's base (0.8 m per radian for the reach robot), so
    it no longer buys clearance by swinging the base off the seed's constant heading and back: within 0.5
    degrees here, where at the old 0.1 m per radian it swung 3.8 degrees (8-15 degrees median on the
    benchmark's shelf flows)."""
    from tasks.bench.perf_flow import inner_shelf_case
    from tasks.refine_flow import RefineFlowConfig, refine_flow, yaw_weight
    from tasks.robot import load_robot

    pl, cl, task = inner_shelf_case(512)
    sp = seed_path(pl, cl, task, SeedPathConfig())
    assert yaw_weight(RefineFlowConfig(), load_robot(task.robot), sp.joint_angles) == pytest.approx(0.8, abs=1e-6)
    assert yaw_weight(RefineFlowConfig(), load_robot("tarot650"), None) == pytest.approx(0.363, abs=1e-3)
    swing = {}
    for w in (None, 0.1):
        fl = refine_flow(sp, pl, cl, task, RefineFlowConfig(yaw_weight_m=w))
        assert fl.flow_valid
        yaw = np.degrees(np.unwrap(np.arctan2(fl.Ts_world_base[:, 1, 0], fl.Ts_world_base[:, 0, 0])))
        swing[w] = float(np.ptp(yaw))
    print(f"heading swing: {swing[None]:.2f} deg (base lever), {swing[0.1]:.2f} deg (0.1 m/rad)")
    assert swing[None] < 0.5 < 2.0 < swing[0.1]


def test_a_goal_against_a_shelfs_back_panel_slides_out_until_the_pre_goal_clears_it():
    """The object stood 1.8 cm in front of the back panel of an inner level: the descent would do (the
    object needs 0.5 cm), but at the pre-goal pose the reach robot's carried envelope needs its transfer
    margins, which the panel cuts. The goal slides out along the level, at most goal_nudge_max_m; with
    no slide allowed there is no plan (the object alone at the goal was already clear of the panel)."""
    from tasks.bench.perf_flow import inner_shelf_case

    pl, cl, task = inner_shelf_case(512, goal_y=0.35 - 0.04 - 0.018)
    cfg = SeedPathConfig(try_postures=False, goal_yaw_search_deg=())
    sp = seed_path(pl, cl, task, cfg)
    assert sp.goal_shift[1] < -0.005 and np.linalg.norm(sp.goal_shift) <= 0.015 + 1e-9
    assert abs(sp.goal_shift[2]) < 1e-9
    with pytest.raises(PlanningFailed, match="goal in collision"):
        seed_path(pl, cl, task, cfg.model_copy(update={"goal_nudge_max_m": 0.0}))
