"""The reach robot's own control tuning: loop separation for an object held 0.8 m ahead (issue #28)."""

from __future__ import annotations

import numpy as np
import pytest
from am_support import hold, level_base

from artifacts.geometry import matrix_from_quat_wxyz, rotation_about_axis
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.controllers import AttitudeLowPass, ControllerConfig, tuned_for
from tasks.sim.flight import AMSim, FlightConfig, RealismConfig, fly_placement

FC = FlightConfig(video=False, settle_min_s=0.5, settle_max_s=0.5, after_release_s=0.05,
                  open_s=0.05, hold_s=0.05)


def test_robot_tuning_replaces_only_the_fields_it_sets():
    cfg = ControllerConfig(kx=(30.0, 30.0, 30.0))
    assert tuned_for(load_robot("tarot650"), cfg) is cfg  # no control section: the generic gains
    reach = load_robot("tarot650_reach")
    tuned = tuned_for(reach, cfg)
    assert tuned.kR == reach.control.kR and tuned.kW == reach.control.kW
    assert tuned.ik_base_tau_s == reach.control.ik_base_tau_s > 0
    assert tuned.kx == (30.0, 30.0, 30.0) and tuned.kiR == cfg.kiR  # the rest is the caller's


def test_attitude_low_pass_passes_through_at_zero_and_lags_a_step_by_its_time_constant():
    R1 = rotation_about_axis(np.array([0.0, 1.0, 0.0]), 0.2)
    assert AttitudeLowPass(0.0).update(R1, 0.02) is R1
    lp = AttitudeLowPass(0.5)
    lp.update(np.eye(3), 0.02)
    for _ in range(25):  # 0.5 s of a 0.2 rad step
        R = lp.update(R1, 0.02)
    ang = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    assert 0.2 * (1 - np.exp(-1)) - 0.01 < ang < 0.2 * (1 - np.exp(-1)) + 0.01
    for _ in range(500):
        R = lp.update(R1, 0.02)
    assert np.allclose(R, R1, atol=1e-6)


def _hover(robot, box_mass, duration=3.0, ctrl=ControllerConfig()):
    """Hover at the nominal posture holding a box: (telemetry, tilt max deg, EE error (N, 3) m over time)."""
    Q0 = np.array(robot.arm.nominal_joint_angles)
    Tb = level_base([0, 0, 2.0], 0.0)
    T_ee = T_world_ee_from_joints(Tb, Q0, robot)
    T_box = np.eye(4)
    T_box[:3, 3] = T_ee[:3, 3] - [0, 0, 0.05]
    import mujoco

    from tasks.sim.am_model import AMModelConfig, compose_world, tiny_world_xml

    xml = tiny_world_xml(table_top_z=None, box_pose=T_box, box_mass=box_mass)
    model = mujoco.MjModel.from_xml_string(compose_world(xml, robot, AMModelConfig(), Tb))
    tel = fly_placement(AMSim(model, robot, ctrl, RealismConfig()), *hold(T_ee, duration), Tb, Q0, FC)
    A = tel.arrays()
    sel = A["phase"] == 1
    tilt = np.degrees([np.arccos(np.clip(matrix_from_quat_wxyz(q)[2, 2], -1, 1)) for q in A["base_pose"][sel, 3:]])
    return tel, float(tilt.max()), A["ee_pose"][sel, :3] - T_ee[:3, 3]


@pytest.mark.parametrize("mass", [0.15, 0.35])
def test_reach_robot_holds_an_object_far_ahead_level(mass):
    """With tarot650's gains this hover tilted 44-56 degrees and dropped the object (or diverged)."""
    tel, tilt, _ = _hover(load_robot("tarot650_reach"), mass)
    print(f"reach hover {mass} kg: tilt max {tilt:.1f} deg, slip {1e3 * tel.max_slip_m:.1f} mm")
    assert not tel.diverged and tilt < 5.0 and tel.max_slip_m < 0.01


def test_reach_robot_with_the_generic_gains_is_not_steady():
    """The check above can fail: the same hover with the generic gains and no IK filter tilts far."""
    robot = load_robot("tarot650_reach").model_copy(update={"control": None})
    tel, tilt, _ = _hover(robot, 0.35)
    assert tel.diverged or tilt > 20.0


def test_reach_robot_heading_holds_in_gusts():
    """Yaw is a PID loop, J s^3 + kW s^2 + kR s + kiR: stable only while kW kR > J kiR. Loaded, the reach
    robot's yaw inertia is 0.41 kg m^2 (0.25 kg held); with the generic yaw gains (2, 0.8) and kiR 10
    the heading swung ever wider in the gusts (3.8 degrees after 6 s), 5.8 cm sideways at the gripper."""
    tel, _, ee = _hover(load_robot("tarot650_reach"), 0.25, duration=6.0)
    late = ee[len(ee) // 2:]
    print(f"reach hover 6 s: lateral EE error max {1e2 * np.abs(late[:, 1]).max():.2f} cm in the last 3 s")
    assert not tel.diverged and np.abs(late[:, 1]).max() < 0.02


def test_retreat_backs_out_along_the_way_in():
    """A shelf entry: in level at 0.2 m height, 0.3 m straight in along +x, then 5 cm down onto the board.
    The retreat retraces it (up the 5 cm, then back out), and past the path's start it goes straight up."""
    from tasks.sim.controllers import ReferenceTrajectory

    P = np.array([[0.0, 0.0, 0.25], [0.3, 0.0, 0.25], [0.3, 0.0, 0.20]])
    Ts = np.repeat(np.eye(4)[None], 3, axis=0)
    Ts[:, :3, 3] = P
    ref = ReferenceTrajectory(np.array([0.0, 3.0, 4.0]), Ts, np.eye(4))
    assert np.allclose(ref.back_out(0.0)[:3, 3], P[-1], atol=1e-9)
    assert np.allclose(ref.back_out(0.03)[:3, 3], [0.3, 0.0, 0.23], atol=1e-6)
    assert np.allclose(ref.back_out(0.15)[:3, 3], [0.2, 0.0, 0.25], atol=1e-6)  # out of the level, not up
    assert np.allclose(ref.back_out(0.45)[:3, 3], [0.0, 0.0, 0.35], atol=1e-6)  # past the start: up


def test_the_retreat_is_timed_within_the_robots_limits_and_slows_at_the_corner():
    """The retreat of that shelf entry: timed like a flow (rest to rest, within the speed and acceleration
    limits), nearly stopped where the way up turns back out of the level (a single min-jerk over the path's
    length took that corner at full speed, and the base overshot it upwards into the board above), with the
    base's velocity feed-forward along it."""
    from tasks.sim.controllers import ReferenceTrajectory
    from tasks.sim.flight import retreat_reference

    P = np.array([[0.0, 0.0, 0.25], [0.3, 0.0, 0.25], [0.3, 0.0, 0.20]])
    Ts = np.repeat(np.eye(4)[None], 3, axis=0)
    Ts[:, :3, 3] = P
    ref = ReferenceTrajectory(np.array([0.0, 3.0, 4.0]), Ts, np.eye(4))
    fc, lim = FlightConfig(), load_robot("tarot650_reach").limits
    back = retreat_reference(ref, fc, lim)
    up = np.array([0.0, 0.0, fc.release_clearance_m])
    assert np.allclose(back.sample(0.0)[0][:3, 3], P[-1] + up, atol=1e-9)
    assert np.allclose(back.sample(back.t1)[0][:3, 3], ref.back_out(fc.retreat_m)[:3, 3] + up, atol=1e-9)
    v = np.linalg.norm(np.diff(back.p_ee, axis=0), axis=1) / np.diff(back.grid)
    assert v.max() <= lim.max_speed_mps * 1.01 and v.max() > 0.1
    corner = np.argmin(np.linalg.norm(back.p_ee[:-1] - (P[1] + up), axis=1))
    assert v[corner] < 0.35 * v.max()  # sqrt(a / curvature): 27 %; the min-jerk blend crossed it at 90 %
    assert np.linalg.norm(back.v_base, axis=1).max() > 0.1  # the base is told how fast to go, not only where


def test_the_reach_arms_ik_leaves_an_along_axis_error_to_the_base_and_takes_out_a_vertical_one():
    """The reach robot's nominal arm is stretched, singular along its axis: a target 2 cm nearer the base asks
    for a fold whose elbow rises centimetres (into the board above a shelf level). Pulled towards the posture
    (``ik_rest_weight``) the arm stays near it there, yet still follows a target 2 cm lower."""
    from tasks.sim.controllers import arm_chain, arm_ik

    robot = load_robot("tarot650_reach")
    cfg = tuned_for(robot, ControllerConfig())
    assert cfg.ik_rest_weight > 0
    q0 = np.array(robot.arm.nominal_joint_angles)
    Tb = level_base([0.0, 0.0, 1.0], 0.0)
    T0 = T_world_ee_from_joints(Tb, q0, robot)

    def elbow_z(q):
        return arm_chain(Tb, q, robot)[2][1][2]  # the elbow hinge's height

    nearer = T0.copy()
    nearer[0, 3] -= 0.02  # along the arm's axis, towards the base
    q_free = q0
    for _ in range(25):  # 0.5 s of arm updates, each warm-started on the last
        q_free = arm_ik(Tb, q_free, nearer, robot, cfg.model_copy(update={"ik_rest_weight": 0.0}))
    q_rest = q0
    for _ in range(25):
        q_rest = arm_ik(Tb, q_rest, nearer, robot, cfg, q_rest=q0)
    assert abs(elbow_z(q_free) - elbow_z(q0)) > 0.03  # the fold
    assert abs(elbow_z(q_rest) - elbow_z(q0)) < 0.01
    lower = T0.copy()
    lower[2, 3] -= 0.02
    q = q0
    for _ in range(25):
        q = arm_ik(Tb, q, lower, robot, cfg, q_rest=q0)
    assert np.linalg.norm(T_world_ee_from_joints(Tb, q, robot)[:3, 3] - lower[:3, 3]) < 0.005


def test_tilt_for_leans_the_thrust_axis_into_the_acceleration():
    from tasks.sim.flight import tilt_for

    R = tilt_for(np.zeros(3), 0.7)
    assert np.allclose(R, rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.7), atol=1e-12)
    R = tilt_for(np.array([9.81 * np.tan(0.1), 0.0, 0.0]), 0.0)
    assert np.isclose(np.arctan2(R[0, 2], R[2, 2]), 0.1) and np.isclose(R[1, 2], 0.0)


@pytest.mark.parametrize("posture", [0, None])
def test_the_flight_tracks_the_flows_arm_posture(posture):
    """#28 whole body: a flow planned at another arm posture (upper arm down, forearm level) is flown at it.
    The settle takes the straight nominal arm there with the EE held still, on the planned elbow branch
    (from a straight arm the IK alone bent the elbow the other way), and the base flies the posture's
    0.11 m higher while the EE follows a line. Without the flow's joint angles (None) the same flight stays at
    the nominal posture, so the check can fail."""
    from am_support import line

    from tasks.robot import T_base_ee_at

    robot = load_robot("tarot650_reach")
    Q0 = np.array(robot.arm.nominal_joint_angles)
    q_post = np.asarray(robot.arm.postures[0])
    Tb = level_base([0, 0, 2.0], 0.0)
    T_ee = T_world_ee_from_joints(Tb, Q0, robot)
    T_box = np.eye(4)
    T_box[:3, 3] = T_ee[:3, 3] - [0, 0, 0.05]
    import mujoco

    from tasks.sim.am_model import AMModelConfig, compose_world, tiny_world_xml

    xml = tiny_world_xml(table_top_z=None, box_pose=T_box, box_mass=0.15)
    model = mujoco.MjModel.from_xml_string(compose_world(xml, robot, AMModelConfig(), Tb))
    T1 = T_ee.copy()
    T1[:3, 3] += [0.3, 0.0, -0.1]
    t, Ts = line(T_ee, T1, 3.0)
    fc = FC.model_copy(update={"settle_min_s": 2.0, "settle_max_s": 3.0})
    Q = None if posture is None else np.tile(q_post, (len(t), 1))
    tel = fly_placement(AMSim(model, robot, ControllerConfig(), RealismConfig()), t, Ts, Tb, Q0, fc,
                        joint_angles_ref=Q)
    A = tel.arrays()
    track = A["phase"] == 1
    q_err = np.median(np.abs(A["joints"][track] - q_post), axis=0)  # the arm also takes the base's lag
    dz = A["base_pose"][track, 2] - A["ee_pose"][track, 2]  # the base above the EE
    dz_nom = -T_base_ee_at(robot, None)[2, 3]
    lift = T_base_ee_at(robot, None)[2, 3] - T_base_ee_at(robot, q_post)[2, 3]
    ee_err = np.linalg.norm(A["ee_pose"][track, :3] - A["ee_target"][track, :3], axis=1)
    print(f"posture {posture}: joint error median {np.round(q_err, 3)} rad, base over EE {dz.mean():.3f} m "
          f"(nominal {dz_nom:.3f}), EE error max {100 * ee_err.max():.2f} cm, slip {1e3 * tel.max_slip_m:.1f} mm")
    assert not tel.diverged and tel.max_slip_m < 0.01 and ee_err.max() < 0.03
    if posture is None:
        assert q_err.max() > 0.3 and abs(dz.mean() - dz_nom) < 0.03
    else:
        assert q_err.max() < 0.1 and abs(dz.mean() - dz_nom - lift) < 0.03
        assert A["joints"][track, 1].max() < 0.0  # the planned elbow branch throughout
