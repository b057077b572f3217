"""The ``load_task`` artifact: everything a pipeline stage may know about a task.

Ground truth and ``sim/record.json`` are deliberately absent: only scorers read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from artifacts.previews import depth_preview, mask_overlay
from artifacts.store import register_artifact

__all__ = ["CameraView", "GripperState", "SimCandidate", "TaskInputs"]


@dataclass(frozen=True)
class CameraView:
    """One RGB-D view with its pose."""

    rgb: np.ndarray
    """(H, W, 3) uint8 RGB."""
    depth: np.ndarray
    """(H, W) float32 metres; 0 where invalid."""
    T_world_cam: np.ndarray
    """(4, 4) float64 pose of the OpenCV camera frame in the world frame."""
    mask: np.ndarray | None = None
    """(H, W) bool object mask given by the user (object view only), or None."""


@dataclass(frozen=True)
class GripperState:
    """The aerial manipulator's state at the start of placement (object in the gripper)."""

    T_world_base: np.ndarray
    """(4, 4) float64 pose of the AM base (body FLU frame) in the world frame."""
    joint_angles: np.ndarray
    """(J,) float64 arm joint angles, radians, in the robot config's joint order."""
    T_world_ee_grasp: np.ndarray
    """(4, 4) float64 end-effector pose at the grasp, while the object still stood in the object view."""


@dataclass(frozen=True)
class SimCandidate:
    """One candidate goal image of the simulated editor, with its simulated monocular depth."""

    image: np.ndarray
    """(Hg, Wg, 3) uint8 RGB as the editor returned it (alpha dropped), in the editor's own pixel grid."""
    depth_est: np.ndarray
    """(Hg, Wg) float32 simulated monocular depth on the same grid, in the space ``depth_kind`` says."""
    depth_kind: str
    """relative_inverse | relative | metric."""


@register_artifact
@dataclass(frozen=True)
class TaskInputs:
    """A validated task folder (DESIGN.md section 5)."""

    SCHEMA = "3"

    task_id: str
    """Task identifier (``task.yaml: id``, else the folder name)."""
    instruction: str
    """Natural-language placement instruction."""
    object_name: str
    """Name of the object as used in the instruction ("the red mug")."""
    scene_name: str
    """Name of the placement scene."""
    K: np.ndarray
    """(3, 3) float64 pinhole intrinsics in pixels, shared by both views."""
    width: int
    """Image width in pixels."""
    height: int
    """Image height in pixels."""
    object_view: CameraView
    """The object before grasping."""
    scene_view: CameraView
    """The placement scene."""
    gripper: GripperState
    """AM state with the object gripped."""
    robot: str
    """Robot config name (``configs/robot/<robot>.yaml``)."""
    robot_config_sha256: str
    """sha256 of that robot config file: stages read the arm kinematics and limits from it, so a change
    of the file must change this artifact's hash and with it every downstream cache key."""
    goal_image: np.ndarray | None = None
    """(Hg, Wg, 3) uint8 RGB goal image made elsewhere (``foresight: file``), or None."""
    goal_depth: np.ndarray | None = None
    """(Hg, Wg) float32 depth of ``goal_image`` estimated elsewhere (``depth: file``), or None."""
    goal_depth_kind: str | None = None
    """relative_inverse | relative | metric, for ``goal_depth``."""
    sim_candidates: list[SimCandidate] = field(default_factory=list)
    """Simulated editor outputs under ``sim/`` (benchmark tasks), in attempt order; empty otherwise."""
    goal_point: np.ndarray | None = None
    """(2,) float64 pixel (u, v) of the scene image where the object is to stand (``goal_point`` in task.yaml,
    or ``aeroplace run --goal-point``; ``K``'s pixel convention), or None. Foresight then makes no goal image:
    the object is stood on the support under that pixel, centred there."""

    def previews(self) -> dict[str, np.ndarray]:
        out = {
            "object_rgb": self.object_view.rgb,
            "object_depth": depth_preview(self.object_view.depth),
            "scene_rgb": self.scene_view.rgb,
            "scene_depth": depth_preview(self.scene_view.depth),
        }
        if self.object_view.mask is not None:
            out["object_mask"] = mask_overlay(self.object_view.rgb, self.object_view.mask)
        return out
