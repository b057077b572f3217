"""``estimate_depth``: monocular depth of the goal image, moved onto the scene grid.

Backends: ``file`` (the task's ``goal_depth``, estimated elsewhere), ``sim`` (the benchmark's
simulated network output for the chosen candidate), ``depth_anything`` (Depth Anything through
transformers on the goal image, whatever foresight backend made it, from the local folder
``estimate_depth.weights``; tasks/models/depth.py, torch imported there only) and ``none``: no estimate
(kind ``none``, nothing valid), for a task with no depth source or a goal point; the grounding stages then
work from the goal mask and the scene depth alone.

The estimate lives on the goal image's own grid; it is resampled onto the scene grid with the
registration's ``H_scene_goal`` by nearest neighbour, so no depth is interpolated across an edge.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import EstimatedDepth, GoalImage, GoalRegistration
from artifacts.inputs import TaskInputs
from tasks.config import EstimateDepthConfig
from tasks.errors import AeroplaceError

__all__ = ["estimate_depth", "choose_depth_backend", "goal_focal_px", "warp_to_scene", "DepthEstimationFailed"]


class DepthEstimationFailed(AeroplaceError):
    """No depth estimate of the goal image is available."""


def choose_depth_backend(task: TaskInputs, cfg: EstimateDepthConfig) -> str:
    """The backend to use: ``none`` for a goal point; the configured one; for ``auto`` file > sim >
    depth_anything (weights given) > none."""
    if task.goal_point is not None:
        return "none"  # no goal image to estimate the depth of
    if cfg.backend != "auto":
        return cfg.backend
    if task.goal_depth is not None:
        return "file"
    if task.sim_candidates:
        return "sim"
    if cfg.weights:
        return "depth_anything"
    return "none"


def goal_focal_px(reg: GoalRegistration, task: TaskInputs, goal_shape: tuple[int, int]) -> float:
    """The goal image's focal length in its own pixels: the scene camera's, divided by the registration's
    local scale (sqrt of the Jacobian determinant of ``H_scene_goal`` at the goal image's centre)."""
    hg, wg = goal_shape
    c = np.array([[wg / 2, hg / 2], [wg / 2 + 1, hg / 2], [wg / 2, hg / 2 + 1]], np.float64)
    p = np.c_[c, np.ones(3)] @ reg.H_scene_goal.T
    p = p[:, :2] / p[:, 2:]
    J = np.stack([p[1] - p[0], p[2] - p[0]], axis=1)
    scale = float(np.sqrt(abs(np.linalg.det(J))))
    return float(np.sqrt(task.K[0, 0] * task.K[1, 1])) / scale


def warp_to_scene(depth_goal: np.ndarray, H_scene_goal: np.ndarray, width: int, height: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour warp of a goal-grid map (Hg, Wg) onto the scene grid; returns (H, W) float32 and
    the (H, W) bool coverage."""
    import cv2

    d = np.ascontiguousarray(depth_goal, dtype=np.float32)
    out = cv2.warpPerspective(d, H_scene_goal, (width, height), flags=cv2.INTER_NEAREST,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    cover = cv2.warpPerspective(np.ones(d.shape, np.uint8), H_scene_goal, (width, height), flags=cv2.INTER_NEAREST,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    return out, cover


def estimate_depth(reg: GoalRegistration, goal: GoalImage, task: TaskInputs, cfg: EstimateDepthConfig
                   ) -> EstimatedDepth:
    """Depth estimate of ``goal`` on the scene grid; raise ``DepthEstimationFailed`` when there is none."""
    backend = choose_depth_backend(task, cfg)
    if backend == "none":
        shape = (task.height, task.width)
        return EstimatedDepth(depth_est=np.zeros(shape, np.float32), valid=np.zeros(shape, bool), kind="none",
                              backend="none")
    if backend == "file":
        if task.goal_depth is None or task.goal_depth_kind is None:
            raise DepthEstimationFailed("estimate_depth.backend is 'file' but the task has no goal_depth")
        if goal.backend != "file":
            raise DepthEstimationFailed(f"the task's goal_depth belongs to its goal_image, but the goal image "
                                        f"came from the '{goal.backend}' foresight backend")
        raw, kind = task.goal_depth, task.goal_depth_kind
    elif backend == "sim":
        if goal.backend != "sim":
            raise DepthEstimationFailed(f"estimate_depth.backend 'sim' needs a sim goal image, got '{goal.backend}'")
        if not 0 <= goal.attempt < len(task.sim_candidates):
            raise DepthEstimationFailed(f"goal attempt {goal.attempt} has no sim candidate "
                                        f"({len(task.sim_candidates)} candidates)")
        cand = task.sim_candidates[goal.attempt]
        raw, kind = cand.depth_est, cand.depth_kind
    elif backend == "depth_anything":
        from tasks.models.depth import estimate_depth_anything

        raw, kind = estimate_depth_anything(goal.rgb, cfg, f_px=goal_focal_px(reg, task, goal.rgb.shape[:2]))
    else:  # pragma: no cover - Literal validation makes this unreachable
        raise DepthEstimationFailed(f"unknown backend {backend}")
    if raw.shape != goal.rgb.shape[:2]:
        raise ValueError(f"goal depth shape {raw.shape} != goal image shape {goal.rgb.shape[:2]}")
    depth, cover = warp_to_scene(raw, reg.H_scene_goal, task.width, task.height)
    # NaN means "no estimate" (DESIGN.md section 4); so does 0 in metres, and in Depth Anything's output (its
    # relative head ends in a ReLU: 0 is where it clipped). A relative map from elsewhere is defined only up
    # to scale and shift: there any finite value, 0 included, is an estimate.
    valid = cover & reg.valid & np.isfinite(depth)
    if kind == "metric" or backend == "depth_anything":
        valid &= depth != 0
    return EstimatedDepth(depth_est=np.where(valid, depth, 0).astype(np.float32), valid=valid, kind=kind,
                          backend=backend)
