"""The vehicle's placement sequence and the safety gate's checks before take-off."""

from __future__ import annotations

import numpy as np

from artifacts.geometry import make_T
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.flight import FlightConfig
from tasks.vehicle.client import VehicleState
from tasks.vehicle.config import SafetyConfig
from tasks.vehicle.plan import AFTER, HOLD, RELEASE, RETREAT, TRACK, VehiclePlan
from tasks.vehicle.safety import first_failure, flow_checks, vehicle_checks

ROBOT = load_robot("tarot650")
Q0 = np.array(ROBOT.arm.nominal_joint_angles)
TB0 = make_T(np.eye(3), np.array([0.0, 0.0, 1.5]))


def _plan(dx=0.6, duration=4.0):
    T0 = T_world_ee_from_joints(TB0, Q0, ROBOT)
    s = np.linspace(0, 1, 40)
    Ts = np.repeat(T0[None], len(s), axis=0).copy()
    Ts[:, 0, 3] += dx * s ** 3 * (10 - 15 * s + 6 * s ** 2)
    return VehiclePlan(s * duration, Ts, TB0, T0, ROBOT, FlightConfig()), Ts


def test_plan_phases_follow_the_flow_then_hold_release_and_retreat():
    plan, Ts = _plan()
    fc = plan.fc
    assert np.allclose(plan.settle(0.0).p_world, TB0[:3, 3])  # streaming starts where the vehicle is
    sp = plan.sample(0.0)
    assert sp.phase == TRACK and np.allclose(sp.T_world_ee[:3, 3], Ts[0, :3, 3], atol=1e-9)
    # The base keeps the arm's nominal offset from the EE all along the flow.
    off0 = plan.sample(0.0).p_world - Ts[0, :3, 3]
    mid = plan.sample(2.0)
    assert np.allclose(mid.p_world - mid.T_world_ee[:3, 3], off0, atol=1e-6) and mid.v_world[0] > 0.1
    assert plan.sample(4.0 + 0.1).phase == HOLD and plan.sample(plan.t_release + 0.01).phase == RELEASE
    end_hold = plan.sample(plan.t_release)
    assert np.isclose(end_hold.T_world_ee[2, 3], Ts[-1, 2, 3] + fc.release_clearance_m)
    r = plan.sample(plan.t_retreat + plan.back.t1 / 2)
    assert r.phase == RETREAT and Ts[-1, 2, 3] < r.T_world_ee[2, 3] < Ts[-1, 2, 3] + fc.retreat_m + 0.01
    assert plan.sample(plan.t_end - 0.01).phase == AFTER
    assert np.isclose(plan.t_end - plan.t_release, max(fc.after_release_s, fc.open_s + plan.back.t1))


def test_flow_checks_pass_a_gentle_flow_and_name_each_violation():
    plan, _ = _plan()
    t, p, yaw = plan.base_path()
    checks = flow_checks(t, p, yaw, True, 0.02, SafetyConfig())
    assert first_failure(checks) is None, [c.detail for c in checks]
    low = flow_checks(t, p, yaw, True, 0.02, SafetyConfig(geofence_min_m=(-20, -20, 1.6)))
    bad = first_failure(low)
    assert bad.name == "geofence" and "z=" in bad.detail and "1.60 m" in bad.detail
    narrow = first_failure(flow_checks(t, p, yaw, True, 0.02, SafetyConfig(geofence_max_m=(0.3, 20, 6))))
    assert narrow.name == "geofence" and "x=" in narrow.detail
    fast_plan, _ = _plan(dx=3.0, duration=2.0)
    fast = first_failure(flow_checks(*fast_plan.base_path(), True, 0.02, SafetyConfig()))
    assert fast.name == "speed" and "m/s" in fast.detail
    assert first_failure(flow_checks(t, p, yaw, False, 0.02, SafetyConfig())).name == "flow_valid"
    assert first_failure(flow_checks(t, p, yaw, True, 0.01, SafetyConfig(min_clearance_m=0.02))).name == "clearance"


def test_vehicle_checks_refuse_a_vehicle_elsewhere_landing_low_on_battery_or_on_another_clock():
    good = VehicleState(autopilot=12, mode="LOITER", p_world=TB0[:3, 3] + 0.02, battery_frac=0.9)
    assert first_failure(vehicle_checks(good, TB0[:3, 3], SafetyConfig(), 1.0, 1.02)) is None
    cases = {
        "autopilot": VehicleState(**{**vars(good), "autopilot": 3}),
        "position": VehicleState(**{**vars(good), "p_world": None}),
        "start_offset": VehicleState(**{**vars(good), "p_world": TB0[:3, 3] + [0.5, 0, 0]}),
        "mode": VehicleState(**{**vars(good), "mode": "LAND"}),
        "battery": VehicleState(**{**vars(good), "battery_frac": 0.1}),
    }
    for name, st in cases.items():
        assert first_failure(vehicle_checks(st, TB0[:3, 3], SafetyConfig(), 1.0, 1.0)).name == name
    # A client told the vehicle runs 4x while it runs at real time would stream its flow 4x too fast.
    assert first_failure(vehicle_checks(good, TB0[:3, 3], SafetyConfig(), 4.0, 1.0)).name == "clock"


def test_a_flow_planned_at_another_arm_posture_is_flown_at_it():
    """The base keeps the offset of the flow's posture (the reach robot's upper arm down: the base 0.11 m
    higher over the EE), and the settle leads the IK along the joint blend to it from the start's joints."""
    from tasks.robot import T_base_ee_at

    reach = load_robot("tarot650_reach")
    q0 = np.array(reach.arm.nominal_joint_angles)
    q = np.array(reach.arm.postures[0])
    T0 = T_world_ee_from_joints(TB0, q0, reach)
    s = np.linspace(0, 1, 40)
    Ts = np.repeat(T0[None], len(s), axis=0).copy()
    Ts[:, 0, 3] += 0.5 * s
    fc = FlightConfig()
    plan = VehiclePlan(s * 4.0, Ts, TB0, T0, reach, fc, joint_angles=np.tile(q, (len(s), 1)), q0=q0)
    off = -T_base_ee_at(reach, q)[:3, 3]  # base minus EE, heading +x
    assert np.allclose(plan.settle(0.0).p_world, TB0[:3, 3]) and np.allclose(plan.settle(0.0).q_warm, q0)
    end = plan.settle(fc.settle_min_s)
    assert np.allclose(end.q_warm, q) and np.allclose(end.p_world - T0[:3, 3], off, atol=1e-9)
    for tau in (0.0, 2.0, plan.t_retreat + plan.back.t1 / 2):
        sp = plan.sample(tau)
        assert sp.q_warm is None and np.allclose(sp.p_world - sp.T_world_ee[:3, 3], off, atol=1e-6)
    assert off[2] - (-T_base_ee_at(reach, None)[2, 3]) > 0.1
    nominal = VehiclePlan(s * 4.0, Ts, TB0, T0, reach, fc, joint_angles=np.tile(q0, (len(s), 1)), q0=q0)
    assert nominal.settle(1.0).q_warm is None  # the nominal posture: the IK from its last command, as before


def test_a_posture_changing_along_the_flow_is_refused_with_the_reason():
    """The planner keeps one posture per flow and the executor flies one: a flow whose joint angles change is
    refused in one line, not flown at its first row."""
    import pytest

    from tasks.robot import posture_offsets

    reach = load_robot("tarot650_reach")
    Q = np.tile(np.array(reach.arm.postures[0]), (5, 1))
    assert np.allclose(posture_offsets(reach, Q)[0], reach.arm.postures[0])
    assert posture_offsets(reach, np.tile(reach.arm.nominal_joint_angles, (5, 1)))[0] is None
    Q[3, 1] += 0.1
    with pytest.raises(ValueError, match="the arm posture changes along the flow"):
        posture_offsets(reach, Q)
