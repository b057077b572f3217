"""Arm joint angles <-> the normalised values of ``MAV_CMD_DO_SET_ACTUATOR`` (robot config ``vehicle:``)."""

from __future__ import annotations

import numpy as np

from tasks.errors import ConfigError

__all__ = ["actuator_params_from_joints", "joints_from_actuator_params"]


def _mapping(robot):
    if robot.vehicle is None:
        raise ConfigError(f"robot '{robot.name}': no 'vehicle' section (arm actuators and gripper) in its config")
    by_joint = {a.joint: a for a in robot.vehicle.arm_actuators}
    return [by_joint[j.name] for j in robot.arm.joints]


def actuator_params_from_joints(q, robot) -> list[float]:
    """The 7 params of ``MAV_CMD_DO_SET_ACTUATOR`` for joint angles ``q`` (J,) radians: values 1..6 in
    [-1, 1] (NaN: actuator left as it is, per the MAVLink spec) and the actuator set."""
    params = [float("nan")] * 6
    for a, qj in zip(_mapping(robot), np.asarray(q, float)):
        u = 2.0 * (qj - a.angle_at_minus1_rad) / (a.angle_at_plus1_rad - a.angle_at_minus1_rad) - 1.0
        params[a.index - 1] = float(np.clip(u, -1.0, 1.0))
    return params + [float(robot.vehicle.actuator_set)]


def joints_from_actuator_params(params, robot, q_prev) -> np.ndarray:
    """Joint angles (J,) commanded by ``MAV_CMD_DO_SET_ACTUATOR`` params (7,); NaN values keep ``q_prev``."""
    q = np.asarray(q_prev, float).copy()
    for j, a in enumerate(_mapping(robot)):
        u = params[a.index - 1]
        if u is not None and np.isfinite(u):
            u = float(np.clip(u, -1.0, 1.0))
            q[j] = a.angle_at_minus1_rad + (u + 1.0) / 2.0 * (a.angle_at_plus1_rad - a.angle_at_minus1_rad)
    return q
