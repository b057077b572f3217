"""``aeroplace sitl`` driven by plain pymavlink: identity, frames, modes, arming, setpoints, arm, gripper, faults.

Every vehicle runs at speed factor 4 on a benchmark task (the session's small benchmark); timings are
never asserted, only what the vehicle says and where the simulated AM goes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sitl_support import SPEED, Gcs, free_udp_port, start_offboard, start_yaw_ned, true_base_position

from tasks.vehicle import px4
from tasks.vehicle.link import LinkFaults, mavutil
from tasks.vehicle.ned import R_world_flu_from_q_ned_frd, ned_from_world, world_from_ned
from tasks.vehicle.sitl import Sitl, SitlConfig, command_id

M = mavutil.mavlink


@pytest.fixture(scope="module")
def task_dir(small_bench):
    out, index = small_bench
    return out / next(t for t in index["tasks"] if t["class"] == "relative")["id"]


@pytest.fixture
def vehicle(task_dir):
    """A factory: (sitl, gcs) of a started SITL with the given SitlConfig fields; both closed after."""
    made = []

    def make(**cfg):
        port = free_udp_port()
        sitl = Sitl(task_dir, f"udp:127.0.0.1:{port}", SitlConfig(speed_factor=SPEED, **cfg))
        sitl.start()
        gcs = Gcs(port)
        made.append((sitl, gcs))
        return sitl, gcs

    yield make
    for sitl, gcs in made:
        gcs.close()
        sitl.stop()


def _mode(hb) -> str:
    return px4.mode_name(hb.custom_mode)


def test_heartbeat_says_px4_quadrotor_and_position_round_trips(vehicle):
    sitl, gcs = vehicle()
    hb = gcs.wait("HEARTBEAT", after=0.0)
    assert hb is not None and hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & px4.BASE_MODE_CUSTOM and not hb.base_mode & px4.BASE_MODE_ARMED
    assert _mode(hb) == "LOITER" and hb.system_status == M.MAV_STATE_STANDBY
    fr = sitl.cfg.local_frame
    T0 = sitl.fc.T_base0
    lpn = gcs.wait("LOCAL_POSITION_NED", after=0.0)
    p_world = world_from_ned(np.array([lpn.x, lpn.y, lpn.z]), fr)
    assert np.linalg.norm(p_world - T0[:3, 3]) < 0.005  # 1 mm estimate noise
    assert np.allclose(world_from_ned(ned_from_world(T0[:3, 3], fr), fr), T0[:3, 3])
    assert lpn.z == pytest.approx(-T0[2, 3], abs=0.005)  # NED: down is minus world up
    aq = gcs.wait("ATTITUDE_QUATERNION", after=0.0)
    R = R_world_flu_from_q_ned_frd([aq.q1, aq.q2, aq.q3, aq.q4], fr)
    assert np.degrees(np.arccos(np.clip((np.trace(R.T @ T0[:3, :3]) - 1) / 2, -1, 1))) < 1.0
    ess = gcs.wait("EXTENDED_SYS_STATE", after=0.0)
    assert ess.landed_state == M.MAV_LANDED_STATE_ON_GROUND
    ss = gcs.wait("SYS_STATUS", after=0.0)
    assert 16.0 < ss.voltage_battery / 1000 <= 16.8 and ss.battery_remaining == 100
    # time_boot_ms is the sim clock.
    t1 = gcs.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms > lpn.time_boot_ms + 500)
    assert t1 is not None and sitl.sim_time >= t1.time_boot_ms / 1000


def test_ground_station_handshake(vehicle):
    _, gcs = vehicle()
    gcs.wait("HEARTBEAT", after=0.0)
    t0 = time.monotonic()
    gcs.c.mav.param_request_list_send(1, 1)
    names = set()
    for _ in range(7):
        pv = gcs.wait("PARAM_VALUE", lambda m: m.param_id not in names, after=t0)
        assert pv is not None
        names.add(pv.param_id)
    assert {"COM_OF_LOSS_T", "MPC_LAND_SPEED"} <= names and pv.param_count == len(names)
    gcs.c.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 0.5, M.MAV_PARAM_TYPE_REAL32)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T" and m.param_value == 0.5, after=t0)
    gcs.c.mav.mission_request_list_send(1, 1, 0)
    assert gcs.wait("MISSION_COUNT", after=t0).count == 0
    assert gcs.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == M.MAV_RESULT_ACCEPTED
    av = gcs.wait("AUTOPILOT_VERSION", after=0.0)
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 and av.flight_sw_version >> 24 == 1
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 245) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_UNSUPPORTED  # unknown to this vehicle


def test_offboard_needs_a_setpoint_stream(vehicle):
    sitl, gcs = vehicle()
    assert gcs.set_mode("OFFBOARD") == M.MAV_RESULT_TEMPORARILY_REJECTED
    lpn = gcs.wait("LOCAL_POSITION_NED", after=0.0)
    gcs.hold_here((lpn.x, lpn.y, lpn.z), 0.0)
    t0 = gcs.vehicle_time()
    gcs.wait_vehicle_time(t0 + 0.3)
    assert gcs.set_mode("OFFBOARD") == M.MAV_RESULT_TEMPORARILY_REJECTED  # streamed, but not 1 s yet
    gcs.wait_vehicle_time(t0 + 1.3)
    assert gcs.set_mode("OFFBOARD") == M.MAV_RESULT_ACCEPTED
    hb = gcs.wait("HEARTBEAT", lambda m: _mode(m) == "OFFBOARD")
    assert hb is not None and hb.custom_mode == px4.custom_mode(px4.MAIN["OFFBOARD"]) and sitl.mode == "OFFBOARD"
    assert any("OFFBOARD" in t for _, _, t in sitl.statustexts)


def test_setpoint_north_moves_base_then_offboard_loss_holds(vehicle):
    sitl, gcs = vehicle()
    start_offboard(gcs, sitl)
    fr = sitl.cfg.local_frame
    p0 = sitl.fc.T_base0[:3, 3]
    n0 = ned_from_world(p0, fr)
    yaw = start_yaw_ned(sitl)
    target = n0 + [0.3, 0.0, 0.0]
    gcs.hold_here(target, yaw)
    gcs.wait_vehicle_time(gcs.vehicle_time() + 4.0)
    p = true_base_position(sitl)
    assert np.linalg.norm(p - world_from_ned(target, fr)) < 0.03, p - world_from_ned(target, fr)
    lpn = gcs.last("LOCAL_POSITION_NED")
    assert lpn.x - n0[0] == pytest.approx(0.3, abs=0.03)
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR)
    # Setpoints stop: after COM_OF_LOSS_T (1 s) PX4 holds where it is.
    gcs.setpoint_fn = None
    hb = gcs.wait("HEARTBEAT", lambda m: _mode(m) == "LOITER", timeout=10)
    assert hb is not None and hb.base_mode & px4.BASE_MODE_ARMED
    st = gcs.wait("STATUSTEXT", lambda m: "offboard lost" in m.text, after=0.0)
    assert st is not None and st.text == "Failsafe: offboard lost, holding" and st.severity == M.MAV_SEVERITY_WARNING
    gcs.wait_vehicle_time(gcs.vehicle_time() + 1.5)
    assert np.linalg.norm(true_base_position(sitl) - world_from_ned(target, fr)) < 0.03


def test_disarm_denied_in_the_air_accepted_on_the_stand(vehicle):
    sitl, gcs = vehicle()
    arm = M.MAV_CMD_COMPONENT_ARM_DISARM
    assert gcs.command(arm, 1) == M.MAV_RESULT_ACCEPTED and sitl.armed
    assert gcs.wait("HEARTBEAT", lambda m: m.base_mode & px4.BASE_MODE_ARMED
                    and m.system_status == M.MAV_STATE_ACTIVE)
    gcs.wait_vehicle_time(gcs.vehicle_time() + 0.5)
    assert gcs.command(arm, 0) == M.MAV_RESULT_ACCEPTED and not sitl.armed  # still on the stand
    assert gcs.wait("HEARTBEAT", lambda m: not m.base_mode & px4.BASE_MODE_ARMED)
    start_offboard(gcs, sitl)
    fr = sitl.cfg.local_frame
    n0 = ned_from_world(sitl.fc.T_base0[:3, 3], fr)
    gcs.hold_here(n0 + [0.0, 0.0, -0.3], start_yaw_ned(sitl))  # 30 cm up: off the stand
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR, timeout=10)
    assert gcs.command(arm, 0) == M.MAV_RESULT_DENIED and sitl.armed
    assert gcs.wait("STATUSTEXT", lambda m: "not landed" in m.text, after=0.0)
    # Back over the stand: landed again, the disarm is accepted and the physics freezes.
    gcs.hold_here(n0, start_yaw_ned(sitl))
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND, timeout=10)
    assert gcs.command(arm, 0, retries=1) == M.MAV_RESULT_ACCEPTED and not sitl.armed
    gcs.wait_vehicle_time(gcs.vehicle_time() + 0.1)
    p = true_base_position(sitl)
    gcs.wait_vehicle_time(gcs.vehicle_time() + 0.5)
    assert np.allclose(true_base_position(sitl), p)


def test_forced_disarm_in_the_air_drops_the_vehicle(vehicle):
    sitl, gcs = vehicle()
    start_offboard(gcs, sitl)
    n0 = ned_from_world(sitl.fc.T_base0[:3, 3], sitl.cfg.local_frame)
    gcs.hold_here(n0 + [0.0, 0.0, -0.3], start_yaw_ned(sitl))
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR, timeout=10)
    z = true_base_position(sitl)[2]
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, px4.FORCE_DISARM_MAGIC) == M.MAV_RESULT_ACCEPTED
    gcs.wait_vehicle_time(gcs.vehicle_time() + 0.4)
    assert not sitl.armed and true_base_position(sitl)[2] < z - 0.3  # free fall: 0.78 m in 0.4 s


def test_reject_command_denies_it(vehicle):
    sitl, gcs = vehicle(reject_command=command_id("MAV_CMD_COMPONENT_ARM_DISARM"))
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_DENIED and not sitl.armed
    assert gcs.command(M.MAV_CMD_DO_GRIPPER, 1, px4.GRIPPER_GRAB) == M.MAV_RESULT_ACCEPTED
    assert command_id("400") == command_id("COMPONENT_ARM_DISARM") == 400
    with pytest.raises(ValueError, match="unknown MAV_CMD"):
        command_id("MAV_CMD_NO_SUCH_THING")


def test_set_actuator_moves_the_arm_joints(vehicle):
    from tasks.vehicle.arm_map import actuator_params_from_joints

    sitl, gcs = vehicle()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    q0 = np.asarray(sitl.fc.q0)
    q1 = q0 + [0.25, -0.2, 0.1]
    params = actuator_params_from_joints(q1, sitl.fc.robot)
    assert gcs.command(M.MAV_CMD_DO_SET_ACTUATOR, *params) == M.MAV_RESULT_ACCEPTED
    gcs.wait_vehicle_time(gcs.vehicle_time() + 1.5)
    tel = sitl.telemetry()
    assert np.abs(tel.joints[-1] - q1).max() < 0.01, tel.joints[-1] - q1  # the integrator took the sag out
    assert np.allclose(tel.joint_cmd[-1], q1, atol=1e-6)
    bad = params[:6] + [5.0]  # an actuator set the arm is not on
    assert gcs.command(M.MAV_CMD_DO_SET_ACTUATOR, *bad) == M.MAV_RESULT_DENIED


def test_gripper_release_opens_the_fingers_and_is_judged(vehicle, tmp_path):
    import json

    from tasks.execute import ExecuteConfig, report_from_telemetry
    from tasks.sim.verdict import Goal

    sitl, gcs = vehicle()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    gcs.wait_vehicle_time(gcs.vehicle_time() + 0.5)
    w0 = sitl.telemetry().gripper_opening[-1]
    t_cmd = sitl.sim_time
    assert gcs.command(M.MAV_CMD_DO_GRIPPER, 1, px4.GRIPPER_RELEASE) == M.MAV_RESULT_ACCEPTED
    gcs.wait_vehicle_time(gcs.vehicle_time() + 1.0)
    tel = sitl.telemetry()
    assert t_cmd <= tel.t_release <= sitl.sim_time
    assert tel.gripper_opening[-1] - w0 == pytest.approx(sitl.cfg.flight.release_open_m, abs=0.005)
    obj = np.asarray(tel.obj_pose)
    assert obj[-1, 2] < obj[0, 2] - 0.2  # released in mid-air: it falls
    # The truth is judged like a MuJoCo execution: a drop in mid-air.
    T_goal = np.eye(4)
    T_goal[:3, 3] = obj[0, :3]
    rep = report_from_telemetry(tel, Goal(T_goal, np.zeros(3)), ExecuteConfig(mcap=False))
    assert (rep.success, rep.reason) == (False, "dropped"), rep.reason
    out = sitl.write_truth(tmp_path / "truth.npz")
    data = np.load(out)
    info = json.loads(out.with_suffix(".json").read_text())
    assert data["obj_pose"].shape == (len(data["t"]), 7) and info["t_release"] == pytest.approx(tel.t_release)
    assert any(e["event"] == "release" for e in info["history"])


def test_lossy_link_still_gets_an_exchange_through(vehicle):
    sitl, gcs = vehicle(faults=LinkFaults(loss=0.2, seed=3))
    gcs.wait("HEARTBEAT", after=0.0, timeout=10)
    results = [gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 148, timeout=0.5, retries=8) for _ in range(20)]
    assert results == [M.MAV_RESULT_ACCEPTED] * 20
    assert sitl.link.n_dropped > 0


def test_cut_link_stops_all_traffic(vehicle):
    sitl, gcs = vehicle(faults=LinkFaults(cut_at_s=1.0))
    assert gcs.wait("LOCAL_POSITION_NED", after=0.0) is not None
    assert gcs.wait_vehicle_time(0.9)
    while sitl.sim_time < 1.5:
        time.sleep(0.05)
    t_cut = time.monotonic()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=0.5) is None and not sitl.armed
    time.sleep(0.5)  # 2 s of sim time
    with gcs.cv:
        late = [m for tr, m in gcs.msgs if tr > t_cut + 0.05]
    assert late == [] and gcs.last("LOCAL_POSITION_NED").time_boot_ms <= 1000


@pytest.fixture(scope="module")
def executed(task_dir):
    """(ground truth, t, Ts_world_ee, ExecuteConfig, report) of a hand-made flow flown by ``--execute sim``."""
    from sitl_support import hand_flow, object_flow

    from tasks.bench.scoring import load_ground_truth
    from tasks.execute import ExecuteConfig, execute
    from tasks.load_task import load_task

    gt = load_ground_truth(task_dir)
    t, Ts = hand_flow(gt)
    cfg = ExecuteConfig(mcap=False, flight=ExecuteConfig().flight.model_copy(update={"video": "none"}))
    return gt, t, Ts, cfg, execute(object_flow(gt, t, Ts), load_task(task_dir), task_dir, cfg=cfg)


@pytest.mark.parametrize("send_yaw_rate", [False, True], ids=["yaw-rate-derived", "yaw-rate-sent"])
def test_placement_over_mavlink_lands_where_execute_sim_does(task_dir, executed, send_yaw_rate):
    """fly_placement's sequence flown over MAVLink puts the object where ``--execute sim`` does (3 cm)."""
    from sitl_support import PlacementDriver

    from artifacts.geometry import matrix_from_quat_wxyz
    from tasks.execute import report_from_telemetry
    from tasks.sim.verdict import judge_placement

    gt, t, Ts, cfg, rep_sim = executed
    port = free_udp_port()
    sitl = Sitl(task_dir, f"udp:127.0.0.1:{port}", SitlConfig(speed_factor=SPEED))
    sitl.start()
    gcs = Gcs(port)
    try:
        PlacementDriver(gcs, sitl, t, Ts, cfg.flight, send_yaw_rate=send_yaw_rate).fly()
        tel = sitl.telemetry()
    finally:
        gcs.close()
        sitl.stop()
    rep = report_from_telemetry(tel, gt, cfg, target=f"mavlink://127.0.0.1:{port}")
    assert judge_placement(rep_sim, gt) == judge_placement(rep, gt) == (True, "ok"), rep.contact_pairs
    c = np.asarray(gt.true_centroid_obj)

    def centroid(pose7):
        return matrix_from_quat_wxyz(pose7[3:]) @ c + pose7[:3]

    d = np.linalg.norm(centroid(rep.obj_pose[-1]) - centroid(rep_sim.obj_pose[-1]))
    print(f"SITL vs execute sim: final object centroid {100 * d:.2f} cm apart; achieved speed factor "
          f"{sitl.speed_factor_achieved:.2f}")
    # The link runs on the wall clock, so a loaded machine shifts the setpoints' timing: a clean clone's CI
    # measured 2.02 cm here once (tasks.bench.mavlink_bench over 10 tasks: median 0.74, max 2.52 cm apart).
    assert d < 0.03


def test_land_descends_and_disarms_when_landed(vehicle):
    sitl, gcs = vehicle()
    start_offboard(gcs, sitl)
    # Away from the stand first (descending through it would land on it).
    gcs.hold_here(ned_from_world(sitl.fc.T_base0[:3, 3], sitl.cfg.local_frame) + [0.3, 0.0, 0.0], start_yaw_ned(sitl))
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR, timeout=10)
    z0 = true_base_position(sitl)[2]
    main, sub = px4.mode_of_name("LAND")
    gcs.c.mav.set_mode_send(1, px4.BASE_MODE_CUSTOM, px4.custom_mode(main, sub))  # the SET_MODE message
    assert gcs.wait("HEARTBEAT", lambda m: _mode(m) == "LAND") is not None
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING)
    gcs.setpoint_fn = None  # LAND ignores them
    assert gcs.wait("STATUSTEXT", lambda m: m.text.startswith("Landing detected"), after=0.0, timeout=30)
    assert not sitl.armed and true_base_position(sitl)[2] < z0 - 0.5
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND)


def test_cli_runs_for_a_duration_and_writes_the_truth(task_dir, tmp_path, capsys):
    import json

    from flows.sitl_cmd import main, sitl_config_from_args

    port = free_udp_port()
    out = tmp_path / "truth.npz"
    rc = main(["sitl", "--world", str(task_dir), "--listen", f"udp:127.0.0.1:{port}", "--speed-factor", "20",
               "--duration", "0.5", "--truth", str(out), "--reject-command", "MAV_CMD_DO_GRIPPER"])
    assert rc == 0 and "speed factor" in capsys.readouterr().out
    assert np.load(out)["t"][-1] == pytest.approx(0.5, abs=0.05) and json.loads(out.with_suffix(".json").read_text())
    assert main(["sitl", "--world", str(tmp_path)]) == 2
    assert main(["sitl", "--world", str(task_dir), "--loss", "1.5"]) == 2
    assert main(["sitl", "--world", str(task_dir), "--reject-command", "NO_SUCH"]) == 2
    assert "error: sitl:" in capsys.readouterr().err
    # A run folder: its task and the physics its execute stage ran with.
    run = tmp_path / "run"
    run.mkdir()
    (run / "result.json").write_text(json.dumps({"task_dir": str(task_dir)}))
    (run / "config.json").write_text(json.dumps({"execute": {"realism": {"enabled": False}}}))
    import argparse

    args = argparse.Namespace(world=run, config=None, speed_factor=3.0, loss=0.1, latency=None, cut_at=None,
                              reject_command="211")
    cfg = sitl_config_from_args(args)
    assert not cfg.realism.enabled and cfg.speed_factor == 3.0 and cfg.faults.loss == 0.1 and cfg.reject_command == 211
