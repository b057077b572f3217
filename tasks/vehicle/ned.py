"""World (z-up) <-> PX4 local NED, in one place: the only module that knows the vehicle's frames.

The local NED frame has its origin at ``origin_world_m`` and its north axis along world heading
``north_heading_rad`` (the angle from world +x to north, counter-clockwise seen from above); east
is north turned 90 degrees clockwise, down is world -z. PX4's body frame is FRD (x forward, y right,
z down); ours is FLU (x forward, y left, z up): ``R_flu_frd = diag(1, -1, -1)``. A PX4 heading (yaw)
is measured from north, clockwise seen from above; ours from world +x, counter-clockwise.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from artifacts.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix
from tasks.config_io import Section

__all__ = ["LocalFrame", "R_ned_world", "ned_from_world", "world_from_ned", "vec_ned_from_world",
           "vec_world_from_ned", "yaw_ned_from_world", "yaw_world_from_ned", "yaw_rate_ned_from_world",
           "q_ned_frd_from_R_world_flu", "R_world_flu_from_q_ned_frd"]

R_FLU_FRD = np.diag([1.0, -1.0, -1.0])


class LocalFrame(Section):
    origin_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Origin of the vehicle's local NED frame (where its EKF was initialised), in world coordinates, metres."""
    north_heading_rad: float = Field(0.0, ge=-np.pi, le=np.pi)
    """Heading of local north in the world frame: the angle from world +x to north, counter-clockwise
    seen from above, radians. 0: north along world +x, east along world -y."""


def R_ned_world(frame: LocalFrame) -> np.ndarray:
    """(3, 3) rotation mapping world-frame vectors into the local NED frame."""
    c, s = np.cos(frame.north_heading_rad), np.sin(frame.north_heading_rad)
    north, east, down = np.array([c, s, 0.0]), np.array([s, -c, 0.0]), np.array([0.0, 0.0, -1.0])
    return np.stack([north, east, down])


def vec_ned_from_world(v_world, frame: LocalFrame) -> np.ndarray:
    """A velocity/acceleration (..., 3) from world axes into NED axes."""
    return np.asarray(v_world, float) @ R_ned_world(frame).T


def vec_world_from_ned(v_ned, frame: LocalFrame) -> np.ndarray:
    """A velocity/acceleration (..., 3) from NED axes into world axes."""
    return np.asarray(v_ned, float) @ R_ned_world(frame)


def ned_from_world(p_world, frame: LocalFrame) -> np.ndarray:
    """Points (..., 3) in the world frame -> local NED, metres."""
    return vec_ned_from_world(np.asarray(p_world, float) - np.asarray(frame.origin_world_m), frame)


def world_from_ned(p_ned, frame: LocalFrame) -> np.ndarray:
    """Points (..., 3) in local NED -> world frame, metres."""
    return vec_world_from_ned(p_ned, frame) + np.asarray(frame.origin_world_m)


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def yaw_ned_from_world(yaw_world: float, frame: LocalFrame) -> float:
    """PX4 heading (from north, clockwise) of a world yaw (from +x, counter-clockwise), radians in [-pi, pi)."""
    return _wrap(frame.north_heading_rad - yaw_world)


def yaw_world_from_ned(yaw_ned: float, frame: LocalFrame) -> float:
    """World yaw of a PX4 heading, radians in [-pi, pi)."""
    return _wrap(frame.north_heading_rad - yaw_ned)


def yaw_rate_ned_from_world(rate_world: float) -> float:
    """PX4 yaw rate (about down) of a world yaw rate (about up), rad/s."""
    return -float(rate_world)


def q_ned_frd_from_R_world_flu(R_world_flu, frame: LocalFrame) -> np.ndarray:
    """ATTITUDE_QUATERNION's (w, x, y, z) of a base attitude (3, 3) given as FLU axes in the world frame."""
    return quat_wxyz_from_matrix(R_ned_world(frame) @ np.asarray(R_world_flu, float) @ R_FLU_FRD)


def R_world_flu_from_q_ned_frd(q_wxyz, frame: LocalFrame) -> np.ndarray:
    """The base attitude (3, 3), FLU axes in the world frame, from PX4's FRD-in-NED quaternion (w, x, y, z)."""
    return R_ned_world(frame).T @ matrix_from_quat_wxyz(np.asarray(q_wxyz, float)) @ R_FLU_FRD
