"""Helpers for the AM tests: a tiny composed world and straight EE trajectories."""

from __future__ import annotations

import numpy as np

from artifacts.geometry import make_T, rotation_about_axis


def am_world(robot, T_world_base, table_top_z=None, box_pose=None, box_half=(0.03, 0.025, 0.04), cfg=None):
    import mujoco

    from tasks.sim.am_model import AMModelConfig, compose_world, tiny_world_xml

    xml = tiny_world_xml(table_top_z=table_top_z, box_pose=box_pose, box_half=box_half)
    return mujoco.MjModel.from_xml_string(compose_world(xml, robot, cfg or AMModelConfig(), T_world_base))


def level_base(p, yaw=0.0):
    return make_T(rotation_about_axis(np.array([0, 0, 1.0]), yaw), p)


def hold(T, duration):
    return np.array([0.0, duration]), np.stack([T, T])


def line(T0, T1, duration, n=60):
    """Min-jerk straight line T0 -> T1 (rotation of T1 throughout unless equal)."""
    s = np.linspace(0, 1, n)
    u = s ** 3 * (10 - 15 * s + 6 * s * s)
    Ts = np.repeat(T1[None], n, axis=0).copy()
    Ts[:, :3, 3] = T0[:3, 3] + u[:, None] * (T1[:3, 3] - T0[:3, 3])
    return s * duration, Ts
