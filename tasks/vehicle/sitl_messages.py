"""The messages the SITL (``tasks.vehicle.sitl.Sitl``, here ``s``) streams and sends on request.

Frames: positions and velocities from the world frame to local NED, the attitude as FRD in NED and the
body rates from FLU to FRD, all through ``tasks.vehicle.ned``. Battery figures come from
``tasks.vehicle.sitl_config.Battery``.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import matrix_from_quat_wxyz
from tasks.vehicle import px4
from tasks.vehicle.link import mavutil
from tasks.vehicle.ned import R_FLU_FRD, ned_from_world, q_ned_frd_from_R_world_flu, vec_ned_from_world

__all__ = ["BUILDERS", "PX4_VERSION", "SENSORS", "time_boot_ms"]

M = mavutil.mavlink
PX4_VERSION = (1, 14, 0)  # reported in AUTOPILOT_VERSION (a release build)
SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
           | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_VISION_POSITION
           | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_SENSOR_BATTERY)
"""SYS_STATUS sensors: present, enabled and healthy."""


def time_boot_ms(s) -> int:
    """The vehicle's clock (sim time) in ms, as every stream stamps it."""
    return int(s.fc.t * 1000.0) & 0xFFFFFFFF


def heartbeat(s):
    """PX4 quadrotor, custom mode per ``tasks.vehicle.px4``, armed flag, STANDBY / ACTIVE."""
    fc = s.fc
    base = px4.BASE_MODE_CUSTOM | (px4.BASE_MODE_ARMED if fc.armed else 0)
    status = M.MAV_STATE_ACTIVE if fc.armed else M.MAV_STATE_STANDBY
    return s.link.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base,
                                       px4.custom_mode(*px4.mode_of_name(fc.mode)), status)


def local_position(s):
    """The noisy estimate's position and velocity in local NED."""
    x, v, _, _ = s.fc.est
    fr = s.cfg.local_frame
    p, u = ned_from_world(x, fr), vec_ned_from_world(v, fr)
    return s.link.mav.local_position_ned_encode(time_boot_ms(s), *map(float, p), *map(float, u))


def attitude_quaternion(s):
    """The estimated attitude, FRD in NED, and the body rates (FRD)."""
    _, _, R, W = s.fc.est
    q = q_ned_frd_from_R_world_flu(R, s.cfg.local_frame)
    w = R_FLU_FRD @ W  # body rates FLU -> FRD
    return s.link.mav.attitude_quaternion_encode(time_boot_ms(s), *map(float, q), *map(float, w))


def attitude(s):
    """The same attitude as roll, pitch, yaw (ZYX Euler angles of FRD in NED), for ground stations."""
    _, _, R, W = s.fc.est
    Rn = matrix_from_quat_wxyz(q_ned_frd_from_R_world_flu(R, s.cfg.local_frame))
    roll, pitch = np.arctan2(Rn[2, 1], Rn[2, 2]), -np.arcsin(np.clip(Rn[2, 0], -1, 1))
    yaw = np.arctan2(Rn[1, 0], Rn[0, 0])
    w = R_FLU_FRD @ W
    return s.link.mav.attitude_encode(time_boot_ms(s), float(roll), float(pitch), float(yaw), *map(float, w))


def sys_status(s):
    """Sensors, the SITL's CPU load (its busy share of the wall time), battery, the link's drop rate."""
    b = s.fc.battery
    load = int(min(1000, 1000 * s.busy_s / s.wall_s)) if s.wall_s > 0 else 0
    drop = int(min(10000, 10000 * s.link.n_dropped / max(1, s.link.n_dropped + s.link.n_recv)))
    # The geofence is reported healthy (no breach) though absent: ground stations warn of a breach otherwise.
    health = SENSORS | M.MAV_SYS_STATUS_GEOFENCE
    return s.link.mav.sys_status_encode(SENSORS, SENSORS, health, load, int(b.voltage_v * 1000),
                                        int(b.current_a * 100), int(round(100 * b.remaining)), drop, 0, 0, 0, 0, 0)


def battery_status(s):
    """The battery model's pack, per cell."""
    b, c = s.fc.battery, s.cfg.battery
    cell_mv = int(1000 * b.voltage_v / c.cells)
    cells = [cell_mv] * min(c.cells, 10) + [65535] * (10 - min(c.cells, 10))
    return s.link.mav.battery_status_encode(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
                                            cells, int(b.current_a * 100), int(b.used_mah), -1,
                                            int(round(100 * b.remaining)))


def extended_sys_state(s):
    """The landed state (on the stand or the ground, landing, in the air)."""
    return s.link.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, s.fc.landed_state())


def autopilot_version(s):
    """What a ground station asks at connect: MAVLink 2, COMMAND_INT, offboard position targets."""
    caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    major, minor, patch = PX4_VERSION
    sw = major << 24 | minor << 16 | patch << 8 | 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
    return s.link.mav.autopilot_version_encode(caps, sw, sw, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)


BUILDERS = {0: heartbeat, 1: sys_status, 30: attitude, 31: attitude_quaternion, 32: local_position,
            147: battery_status, 148: autopilot_version, 245: extended_sys_state}
"""Message id -> function of the SITL building that message now."""
