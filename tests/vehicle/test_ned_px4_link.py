"""World <-> NED conversions, PX4 modes, connection URLs, the actuator mapping, and the link's faults."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.geometry import rotation_about_axis
from tasks.robot import load_robot
from tasks.vehicle import px4
from tasks.vehicle.arm_map import actuator_params_from_joints, joints_from_actuator_params
from tasks.vehicle.link import Link, LinkFaults, connection_args
from tasks.vehicle.ned import (
    LocalFrame,
    R_world_flu_from_q_ned_frd,
    ned_from_world,
    q_ned_frd_from_R_world_flu,
    world_from_ned,
    yaw_ned_from_world,
    yaw_world_from_ned,
)


def test_ned_axes_and_round_trips():
    f = LocalFrame()
    # North along world +x, east along world -y, down along world -z.
    assert np.allclose(ned_from_world([1.0, 2.0, 3.0], f), [1.0, -2.0, -3.0])
    g = LocalFrame(origin_world_m=(0.5, -1.0, 0.2), north_heading_rad=0.7)
    P = np.random.default_rng(0).normal(size=(20, 3))
    assert np.allclose(world_from_ned(ned_from_world(P, g), g), P)
    # Heading: a base facing world +x faces north (0) when north is +x, and 90 deg east of it when north is +y.
    assert yaw_ned_from_world(0.0, f) == pytest.approx(0.0)
    assert yaw_ned_from_world(0.0, LocalFrame(north_heading_rad=np.pi / 2)) == pytest.approx(np.pi / 2)
    for yaw in np.linspace(-3, 3, 7):
        assert yaw_world_from_ned(yaw_ned_from_world(yaw, g), g) == pytest.approx(yaw)


def test_attitude_quaternion_is_frd_in_ned_and_round_trips():
    f = LocalFrame(north_heading_rad=0.3)
    assert np.allclose(q_ned_frd_from_R_world_flu(rotation_about_axis(np.array([0, 0, 1.0]), 0.3), f),
                       [1, 0, 0, 0], atol=1e-9)  # facing north, level: the identity attitude in PX4's frames
    R = rotation_about_axis(np.array([0.2, -0.5, 1.0]) / np.linalg.norm([0.2, -0.5, 1.0]), 1.1)
    assert np.allclose(R_world_flu_from_q_ned_frd(q_ned_frd_from_R_world_flu(R, f), f), R, atol=1e-9)


def test_px4_custom_modes_match_pymavlink():
    from pymavlink import mavutil

    for name in ("OFFBOARD", "LOITER", "LAND", "POSCTL", "MISSION"):
        base, main, sub = mavutil.px4_map[name]
        assert px4.mode_of_name(name) == (main, sub)
        assert px4.mode_name(px4.custom_mode(main, sub)) == name
        assert mavutil.interpret_px4_mode(base, px4.custom_mode(main, sub)) == name
    assert px4.mode_of_name("hold") == px4.mode_of_name("LOITER")
    with pytest.raises(ValueError, match="unknown PX4 mode"):
        px4.mode_of_name("WARP")


def test_connection_urls():
    assert connection_args("mavlink://127.0.0.1:14540") == ("udpout:127.0.0.1:14540", {})
    assert connection_args("udp:0.0.0.0:14540") == ("udpin:0.0.0.0:14540", {})
    assert connection_args("tcp:10.0.0.2:5760") == ("tcp:10.0.0.2:5760", {})
    assert connection_args("/dev/ttyACM0:921600") == ("/dev/ttyACM0", {"baud": 921600})
    assert connection_args("/dev/ttyUSB1,57600") == ("/dev/ttyUSB1", {"baud": 57600})
    for bad in ("mavlink://nohost", "http://x:1", "vehicle"):
        with pytest.raises(ValueError):
            connection_args(bad)


def test_actuator_mapping_round_trip_and_nan_keeps_a_joint():
    robot = load_robot("tarot650")
    q = np.array([0.1, -0.4, 1.2])
    params = actuator_params_from_joints(q, robot)
    assert len(params) == 7 and all(-1 <= v <= 1 for v in params[:3]) and np.isnan(params[3:6]).all()
    assert np.allclose(joints_from_actuator_params(params, robot, np.zeros(3)), q)
    lims = np.array([j.limits_rad for j in robot.arm.joints])
    assert np.allclose(joints_from_actuator_params([-1, 1, 0, *[np.nan] * 3, 0], robot, q),
                       [lims[0, 0], lims[1, 1], 0.0])
    params[1] = float("nan")
    assert joints_from_actuator_params(params, robot, [9.0, 9.0, 9.0])[1] == 9.0


def _pair(port, **faults):
    vehicle = Link(f"udp:127.0.0.1:{port}", source_system=1, source_component=1, faults=LinkFaults(**faults))
    gcs = Link(f"mavlink://127.0.0.1:{port}", source_system=245, source_component=191)
    return vehicle, gcs


def _free_port():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_link_is_mavlink2_taps_every_message_and_drops_per_the_faults():
    vehicle, gcs = _pair(_free_port(), loss=0.5, seed=1)
    seen = []
    gcs.tap = lambda d, m, raw: seen.append((d, m.get_type(), raw))
    try:
        n = 200
        got = 0
        for k in range(n):
            gcs.send(gcs.mav.heartbeat_encode(18, 8, 0, k % 256, 4))
            while vehicle.recv(timeout=0.01 if k == n - 1 else 0.0) is not None:
                got += 1
        while vehicle.recv(timeout=0.05) is not None:
            got += 1
        assert [d for d, _, _ in seen] == ["out"] * n and seen[0][2][0] == 0xFD  # MAVLink 2 magic
        assert 0.35 * n < got < 0.65 * n, got  # half of them lost at the vehicle's end
        assert vehicle.n_dropped == n - got
    finally:
        vehicle.close()
        gcs.close()


def test_a_cut_link_passes_nothing():
    clock = [0.0]
    vehicle, gcs = _pair(_free_port())
    vehicle.faults = LinkFaults(cut_at_s=1.0)
    vehicle.clock = lambda: clock[0]
    try:
        gcs.send(gcs.mav.heartbeat_encode(18, 8, 0, 0, 4))
        assert vehicle.recv(timeout=0.5) is not None
        clock[0] = 1.5
        gcs.send(gcs.mav.heartbeat_encode(18, 8, 0, 0, 4))
        assert vehicle.recv(timeout=0.3) is None
        vehicle.send(vehicle.mav.heartbeat_encode(2, 12, 0, 0, 4))
        assert gcs.recv(timeout=0.3) is None
    finally:
        vehicle.close()
        gcs.close()
