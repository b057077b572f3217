"""Placement verdict (DESIGN.md section 7) from a flight's telemetry: ok, or why not.

Used by the ``execute`` stage against its own plan (a ``Goal``) and by the benchmark scorer against the
ground truth (a ``GroundTruth``); both only need ``T_world_obj_goal`` and ``true_centroid_obj``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.geometry import matrix_from_quat_wxyz

__all__ = ["Goal", "judge_placement"]


@dataclass(frozen=True)
class Goal:
    """What ``judge_placement`` compares with: a ``GroundTruth`` or this (the pipeline's own plan)."""

    T_world_obj_goal: np.ndarray
    """(4, 4) rest pose of the object at the goal."""
    true_centroid_obj: np.ndarray
    """(3,) centroid in the object frame, metres."""


def judge_placement(report, goal, drop_tol_m: float = 0.05, slip_tol_m: float = 0.03, support_window_m: float = 0.10,
                    max_dist_m: float = 0.05, max_speed_mps: float = 0.01,
                    max_tilt_deg: float = 10.0) -> tuple[bool, str]:
    """Placement verdict (DESIGN.md section 7) from a flight record and a goal; returns (success, reason).

    ``report`` is an ``ExecutionReport`` (or anything with its telemetry fields); ``goal`` anything with
    ``T_world_obj_goal`` (4, 4) and ``true_centroid_obj`` (3,) — the scorer passes ``GroundTruth``.
    Checks in order:

    - ``controller_diverged``: the flight was aborted (tilt, tracking error, non-finite state).
    - ``collision:<scene geom>``: the AM touched the scene at any time (its fingers may touch the final
      support while setting the object down), or the object touched it before the release, except for
      the final support (a geom the object rests on at the end) while the object was within
      ``support_window_m`` of its release position (a longer drag along the support still counts).
    - ``dropped``: the object slipped in the gripper by more than ``slip_tol_m`` before the release, fell
      more than ``drop_tol_m`` after it, or rests on nothing at the end.
    - ``unstable``: 2 s after the release the object moves faster than 1 cm/s or is tilted more than 10
      degrees from the goal's up axis.
    - ``off_target:<cm>``: the object's resting centroid is more than 5 cm from the goal centroid.
    """
    if report.diverged:
        return False, "controller_diverged"
    t = np.asarray(report.t)
    obj = np.asarray(report.obj_pose)
    tr = float(report.t_release)
    released = np.isfinite(tr)
    i_rel = int(np.searchsorted(t, tr)) if released else len(t) - 1
    i_rel = min(i_rel, len(t) - 1)
    support = set(report.final_contacts)
    for tc, pair in zip(np.asarray(report.contact_t), report.contact_pairs):
        mover, scene = pair.split("|", 1)
        # DESIGN.md section 7: contacts with the final support are not collisions. The fingers holding the
        # object may touch it while setting the object down; any other part of the AM may not.
        if mover.startswith("am/") and not ("finger" in mover and scene in support):
            return False, f"collision:{scene}"
        if released and tc >= tr:
            continue
        i = min(int(np.searchsorted(t, tc)), len(t) - 1)
        if scene in support and np.linalg.norm(obj[i, :3] - obj[i_rel, :3]) <= support_window_m:
            continue
        return False, f"collision:{scene}"
    if not released or report.max_slip_m > slip_tol_m:
        return False, "dropped"
    # DESIGN.md section 7 asks for a release within 5 cm of the goal: a fall of up to drop_tol_m (5 cm)
    # onto the support is a placement, a longer one a drop.
    if obj[i_rel, 2] - obj[-1, 2] > drop_tol_m or not support:
        return False, "dropped"
    R_end = matrix_from_quat_wxyz(obj[-1, 3:])
    R_goal = np.asarray(goal.T_world_obj_goal)[:3, :3]
    tilt = np.degrees(np.arccos(np.clip(R_end[:, 2] @ R_goal[:, 2], -1, 1)))
    if not report.obj_speed_final_mps < max_speed_mps or tilt > max_tilt_deg:
        return False, "unstable"
    c = np.asarray(goal.true_centroid_obj, float)
    c_end = R_end @ c + obj[-1, :3]
    c_goal = R_goal @ c + np.asarray(goal.T_world_obj_goal)[:3, 3]
    dist = float(np.linalg.norm(c_end - c_goal))
    if dist > max_dist_m:
        return False, f"off_target:{100 * dist:.1f}"
    return True, "ok"
