"""Artifacts of the grounding stages: foresight to placement (paper section III-B/C)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.previews import depth_preview
from artifacts.store import register_artifact

__all__ = ["GoalImage", "GoalRegistration", "Masks", "EstimatedDepth", "AlignedDepth", "Clouds",
           "ContactFootprint", "Placement"]


@register_artifact
@dataclass(frozen=True)
class GoalImage:
    """``foresight``: the imagined finished scene."""

    SCHEMA = "1"

    rgb: np.ndarray
    """(Hg, Wg, 3) uint8 RGB in the editor's own pixel grid (size and aspect may differ from the scene)."""
    backend: str
    """Backend that made it: file | sim | gemini | openai | ..."""
    prompt: str
    """Prompt sent to the editor (empty for ``file``)."""
    attempt: int
    """0-based attempt index (a rejected image is regenerated)."""
    qa_passed: bool
    """Whether the QA check accepted the image."""
    qa_reason: str
    """Why QA accepted or rejected it."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"goal": self.rgb}


@register_artifact
@dataclass(frozen=True)
class GoalRegistration:
    """``register_goal``: the goal image mapped onto the scene camera's pixel grid."""

    SCHEMA = "1"

    H_scene_goal: np.ndarray
    """(3, 3) float64 homography mapping goal-image pixels (u, v, 1) to scene-image pixels."""
    model: str
    """homography | similarity."""
    rgb: np.ndarray
    """(H, W, 3) uint8 goal image warped onto the scene grid."""
    valid: np.ndarray
    """(H, W) bool: scene pixels covered by the warped goal image."""
    n_matches: int
    """Feature matches after the ratio test."""
    n_inliers: int
    """RANSAC inliers."""
    reproj_error_px: float
    """Median inlier reprojection error, pixels."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"registered": self.rgb}


@register_artifact
@dataclass(frozen=True)
class Masks:
    """``segment``: object masks."""

    SCHEMA = "1"

    obj_mask: np.ndarray
    """(H, W) bool object pixels in the object view."""
    goal_mask: np.ndarray
    """(H, W) bool placed-object pixels in the registered goal image (scene pixel grid)."""
    obj_confidence: float
    """Confidence of ``obj_mask`` in [0, 1] (1 for a user-given mask)."""
    goal_confidence: float
    """Confidence of ``goal_mask`` in [0, 1]."""
    method: str
    """Segmentation backend / method."""


@register_artifact
@dataclass(frozen=True)
class EstimatedDepth:
    """``estimate_depth``: monocular depth of the registered goal image."""

    SCHEMA = "1"

    depth_est: np.ndarray
    """(H, W) float32 on the scene grid, in the space ``kind`` names (not metres unless metric)."""
    valid: np.ndarray
    """(H, W) bool: pixels with an estimate."""
    kind: str
    """relative_inverse | relative | metric."""
    backend: str
    """file | sim | depth_anything | ..."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"depth_est": depth_preview(np.where(self.valid, self.depth_est, 0))}


@register_artifact
@dataclass(frozen=True)
class AlignedDepth:
    """``align_depth``: metric goal depth ``D_gen = s * D_est + b`` (in the fitted space)."""

    SCHEMA = "1"

    depth_gen: np.ndarray
    """(H, W) float32 metres; 0 where invalid."""
    scale: float
    """Fitted scale s."""
    shift: float
    """Fitted shift b."""
    space: str
    """inverse | depth: the space the fit was made in."""
    inlier_fraction: float
    """Fraction of fit pixels within the inlier threshold."""
    residual_median_m: float
    """Median |D_gen - D_scene| over fit pixels, metres."""
    residual_p90_m: float
    """90th percentile of |D_gen - D_scene| over fit pixels, metres."""
    n_fit_pixels: int
    """Pixels used for the fit (outside the dilated goal mask, valid in the scene depth)."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"depth_gen": depth_preview(self.depth_gen)}


@register_artifact
@dataclass(frozen=True)
class Clouds:
    """``lift_clouds``: the three point clouds of the paper, in the world frame."""

    SCHEMA = "1"

    P_obj: np.ndarray
    """(N, 3) float64 world metres: the real object as seen in the object view (before grasp)."""
    P_obj_gen: np.ndarray
    """(M, 3) float64 world metres: the placed object as the goal image shows it."""
    P_world: np.ndarray
    """(S, 3) float64 world metres: the scene."""
    N_world: np.ndarray
    """(S, 3) float64 unit normals of ``P_world``."""
    voxel_m: float
    """Voxel size used for downsampling, metres."""


@register_artifact
@dataclass(frozen=True)
class ContactFootprint:
    """``footprint``: where the placed object touches its support."""

    SCHEMA = "1"

    P_contact: np.ndarray
    """(C, 3) float64 world metres: dense contact footprint on the support."""
    normal: np.ndarray
    """(3,) float64 unit support-plane normal (world, pointing up out of the support)."""
    height_m: float
    """Support-plane offset: points p on it satisfy normal . p = height_m."""
    centre: np.ndarray
    """(3,) float64 world metres: footprint centre on the support plane."""
    n_candidates: int
    """Lowest points of P_obj_gen taken as contact candidates."""
    n_supported: int
    """Candidates that found a support surface within tolerance."""


@register_artifact
@dataclass(frozen=True)
class Placement:
    """``place_object``: the real object geometry in the gripper and set on the footprint."""

    SCHEMA = "1"

    T_world_ee: np.ndarray
    """(4, 4) float64 current end-effector pose from the AM pose, joints and forward kinematics."""
    P_obj_grip: np.ndarray
    """(N, 3) float64 world metres: object points as held in the gripper now."""
    T_world_obj_grip: np.ndarray
    """(4, 4) float64 pipeline object frame (origin at the centroid of P_obj_grip) in the gripper."""
    T_world_obj_goal: np.ndarray
    """(4, 4) float64 the same object frame at the placement."""
    P_obj_goal: np.ndarray
    """(N, 3) float64 world metres: P_obj_grip moved rigidly to the placement (same point order)."""
    yaw_correction_rad: float
    """Yaw applied about the support normal on top of the gripper orientation."""
