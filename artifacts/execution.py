"""Artifact of ``execute``: what happened when the flow was flown."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.store import register_artifact

__all__ = ["ExecutionReport"]


@register_artifact
@dataclass(frozen=True)
class ExecutionReport:
    """``execute``: telemetry and the verdict of one execution (MuJoCo or a MAVLink vehicle)."""

    SCHEMA = "1"

    target: str
    """sim | mavlink://HOST:PORT."""
    success: bool
    """Placement success (DESIGN.md section 7)."""
    reason: str
    """ok | collision:<geom> | dropped | off_target:<cm> | unstable | controller_diverged."""
    t: np.ndarray
    """(K,) float64 seconds since start."""
    base_pose: np.ndarray
    """(K, 7) float64 base position (m) and quaternion wxyz, world frame."""
    joints: np.ndarray
    """(K, J) float64 arm joint angles, radians."""
    ee_pose: np.ndarray
    """(K, 7) float64 end-effector position and quaternion wxyz, world frame."""
    obj_pose: np.ndarray
    """(K, 7) float64 object position and quaternion wxyz, world frame."""
    ee_error_rms_m: float
    """RMS end-effector tracking error, metres."""
    ee_error_max_m: float
    """Largest end-effector tracking error, metres."""
    release_error_m: float
    """Distance of the released object's centroid from the goal, metres."""
    mcap_path: str
    """Flight record (MCAP), relative to the run folder; empty if none."""
