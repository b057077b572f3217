"""Stage previews drawn over the camera images: what a person checks a footprint and a placement against.

Drawn by the stages (they hold the images) and stored in the artifacts, downscaled, for their previews only.
Frames: world metres; pixels on the scene grid.
"""

from __future__ import annotations

import numpy as np

from artifacts import previews as pv
from artifacts.grounding import ContactFootprint
from artifacts.inputs import TaskInputs

__all__ = ["footprint_overlay", "placement_overlay", "MAX_SIDE"]

MAX_SIDE = 480
"""Longer side of the whole-image panel, pixels (the zoomed panel beside it is as tall)."""


def _panels(img: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The whole image at ``MAX_SIDE`` and beside it the part around ``region`` (H, W) bool, zoomed."""
    whole = pv.fit(img, MAX_SIDE, MAX_SIDE)
    return pv.stack_h(whole, pv.zoom_on(img, region, max_side=whole.shape[0])) if region.any() else whole


def _around(P: np.ndarray, task: TaskInputs) -> np.ndarray:
    """(H, W) bool: the box around the pixels of world points ``P`` (N, 3) in the scene camera."""
    region = np.zeros((task.height, task.width), bool)
    uv, z = pv.project_points(P, task.K, task.scene_view.T_world_cam)
    uv = np.round(uv[z > 0.05]).astype(int)
    uv = uv[(uv[:, 0] >= 0) & (uv[:, 0] < task.width) & (uv[:, 1] >= 0) & (uv[:, 1] < task.height)]
    if len(uv):
        region[uv[:, 1].min():uv[:, 1].max() + 1, uv[:, 0].min():uv[:, 0].max() + 1] = True
    return region


def footprint_overlay(fp: ContactFootprint, task: TaskInputs) -> np.ndarray:
    """(h, w, 3) uint8: the scene image with the fitted support plane as a 5 cm grid (amber), the contact
    candidates (blue, as in the 3-D preview) and the footprint on the plane (green), whole and zoomed on them."""
    sv = task.scene_view
    P = np.concatenate([fp.P_candidates, fp.P_contact])
    half = float(np.clip(np.ptp(P[:, :2], axis=0).max() if len(P) else 0.1, 0.1, 0.3))
    img = pv.plane_grid(sv.rgb, fp.normal, fp.height_m, fp.centre, task.K, sv.T_world_cam, half, 0.05, pv.AMBER)
    img = pv.points_over(img, fp.P_candidates, task.K, sv.T_world_cam, pv.BLUE, 1)
    img = pv.points_over(img, fp.P_contact, task.K, sv.T_world_cam, pv.GREEN, 1)
    img = pv.points_over(img, fp.centre[None], task.K, sv.T_world_cam, (0, 0, 0), 3)
    return _panels(img, _around(P, task))


def placement_overlay(P_obj_goal: np.ndarray, goal_rgb: np.ndarray | None, goal_mask: np.ndarray | None,
                      task: TaskInputs) -> np.ndarray:
    """(h, w, 3) uint8: the registered goal image (the scene image for a goal point) with the goal mask's
    outline (blue), the placed object's projected outline (orange) and the goal point (red), whole and zoomed."""
    sv = task.scene_view
    img = sv.rgb if goal_rgb is None else goal_rgb
    if goal_mask is not None and goal_mask.any():
        img = pv.mask_outline(img, goal_mask, pv.BLUE, 1, fill_alpha=0.0)
    img = pv.hull_outline(img, P_obj_goal, task.K, sv.T_world_cam, pv.ORANGE, 1)
    if task.goal_point is not None:
        import cv2

        u, v = np.round(task.goal_point).astype(int)
        img = np.ascontiguousarray(img)
        cv2.drawMarker(img, (int(u), int(v)), pv.RED, cv2.MARKER_CROSS, 9, 1)
    return _panels(img, _around(P_obj_goal, task) | (goal_mask if goal_mask is not None else False))
