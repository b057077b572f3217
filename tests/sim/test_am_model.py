"""AM model: allocation rank, FK of the MJCF == tasks.robot FK, arm IK within limits."""

from __future__ import annotations

import numpy as np
import pytest
from am_support import am_world, level_base

from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.am_model import AM_EE, ARM_JOINTS, ROTORS, allocation_matrix
from tasks.sim.controllers import ControllerConfig, arm_ik


def test_allocation_rank_4_and_yaw_signs():
    robot = load_robot("tarot650")
    A = allocation_matrix(robot)
    assert A.shape == (4, 4) and np.linalg.matrix_rank(A) == 4
    # CCW rotors (spin +1) push the body clockwise: negative yaw torque.
    assert all(np.sign(A[3, i]) == -s for i, (_, s) in enumerate(ROTORS))
    assert np.allclose(A[0], 1.0) and abs(A[1:3].sum()) < 1e-12


@pytest.mark.parametrize("name", ["tarot650", "tarot650_reach"])
def test_mjcf_fk_matches_robot_fk(name):
    import mujoco

    robot = load_robot(name)
    Tb = level_base([0.3, -0.2, 1.5], 0.7)
    m = am_world(robot, Tb)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lims = np.array([j.limits_rad for j in robot.arm.joints])
    for _ in range(20):
        q = rng.uniform(lims[:, 0], lims[:, 1])
        for name, qi in zip(ARM_JOINTS, q):
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = qi
        mujoco.mj_kinematics(m, d)
        T = T_world_ee_from_joints(Tb, q, robot)
        assert np.allclose(d.xpos[m.body(AM_EE).id], T[:3, 3], atol=1e-6)  # MJCF numbers carry 6 significant digits
        assert np.allclose(d.xmat[m.body(AM_EE).id].reshape(3, 3), T[:3, :3],
                           atol=1e-6)  # MJCF numbers carry 6 significant digits
    # Joint limits and total mass match the robot config.
    for name, j in zip(ARM_JOINTS, robot.arm.joints):
        assert np.allclose(m.jnt_range[m.joint(name).id], j.limits_rad)
    assert abs(m.body_subtreemass[m.body("am_base").id] - robot.base.mass_kg) < 1e-9
    if robot.arm.link_masses_kg is not None:  # the config's link masses and servo limit reach the model
        for k, mk in enumerate(robot.arm.link_masses_kg):
            assert np.isclose(m.body_mass[m.body(f"am_link{k + 1}").id], mk)
        assert np.allclose(m.actuator_forcerange[m.actuator(ARM_JOINTS[0]).id], [-robot.arm.servo_torque_nm,
                                                                                    robot.arm.servo_torque_nm])


def test_reach_robot_works_in_front_of_its_rotors_at_body_height():
    """The reach arm's nominal EE is 0.38 m ahead of the rotor discs' front edge and within 0.2 m of the
    body's height, the gripper pointing down: it can set an object 0.3 m inside a shelf level while the
    rotors stay in front of the unit."""
    from tasks.robot import T_base_ee_nominal

    robot = load_robot("tarot650_reach")
    T = T_base_ee_nominal(robot)
    disc_front = robot.base.rotor_arm_m * np.cos(np.pi / 4) + robot.base.rotor_radius_m
    assert T[0, 3] - disc_front > 0.3 + 0.05
    assert -0.2 < T[2, 3] < 0.0
    assert np.allclose(T[:3, 0], [0, 0, -1], atol=1e-4)  # EE x (the approach) points down


def test_arm_ik_reaches_target_within_limits():
    robot = load_robot("tarot650")
    cfg = ControllerConfig()
    Tb = level_base([0, 0, 2.0], 0.2)
    lims = np.array([j.limits_rad for j in robot.arm.joints])
    q_true = np.array([0.7, 0.5, 0.37])
    T_target = T_world_ee_from_joints(Tb, q_true, robot)
    q = arm_ik(Tb, np.array(robot.arm.nominal_joint_angles), T_target, robot, cfg, iters=60)
    assert np.all(q >= lims[:, 0]) and np.all(q <= lims[:, 1])
    assert np.linalg.norm(T_world_ee_from_joints(Tb, q, robot)[:3, 3] - T_target[:3, 3]) < 1e-3
    # An unreachable target (far beyond the reach) leaves the joints inside their limits.
    T_far = T_target.copy()
    T_far[:3, 3] += [3.0, 0, -3.0]
    q = arm_ik(Tb, q, T_far, robot, cfg, iters=60)
    assert (np.all(q >= lims[:, 0] + cfg.ik_limit_margin_rad - 1e-12)
            and np.all(q <= lims[:, 1] - cfg.ik_limit_margin_rad + 1e-12))


def test_body_camera_looks_forward_and_down_like_a_zed():
    import mujoco

    robot = load_robot("tarot650")
    m = am_world(robot, level_base([0.0, 0.0, 1.5], 0.0))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_camlight(m, d)  # camera poses are computed here
    cam = m.camera("zed").id
    assert m.body_rootid[m.cam_bodyid[cam]] == m.body("am_base").id  # carried by the vehicle
    view = -d.cam_xmat[cam].reshape(3, 3)[:, 2]  # MuJoCo cameras look along their -z
    assert view[0] > 0.9 and -0.5 < view[2] < -0.2  # forward, pitched down by the configured 20 deg
