"""``estimate_depth``: monocular depth of the goal image, moved onto the scene grid.

Backends: ``file`` (the task's ``goal_depth``, estimated elsewhere) and ``sim`` (the benchmark's
simulated network output for the chosen candidate). A model backend (e.g. Depth-Anything) plugs in
here with the same contract: it would import torch lazily, inside its function, and take a local
weights path from this stage's config.

The estimate lives on the goal image's own grid; it is resampled onto the scene grid with the
registration's ``H_scene_goal`` by nearest neighbour, so no depth is interpolated across an edge.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import EstimatedDepth, GoalImage, GoalRegistration
from artifacts.inputs import TaskInputs
from tasks.config import EstimateDepthConfig
from tasks.errors import AeroplaceError

__all__ = ["estimate_depth", "choose_depth_backend", "warp_to_scene", "DepthEstimationFailed"]


class DepthEstimationFailed(AeroplaceError):
    """No depth estimate of the goal image is available."""


def choose_depth_backend(task: TaskInputs, cfg: EstimateDepthConfig) -> str:
    """The backend to use: the configured one, or for ``auto`` file > sim."""
    if cfg.backend != "auto":
        return cfg.backend
    if task.goal_depth is not None:
        return "file"
    if task.sim_candidates:
        return "sim"
    raise DepthEstimationFailed("no goal_depth in the task and no sim/ candidates; a monocular depth model "
                                "backend is needed (estimate_depth.backend)")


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
    else:  # pragma: no cover - Literal validation makes this unreachable
        raise DepthEstimationFailed(f"unknown backend {backend}")
    if raw.shape != goal.rgb.shape[:2]:
        raise ValueError(f"goal depth shape {raw.shape} != goal image shape {goal.rgb.shape[:2]}")
    depth, cover = warp_to_scene(raw, reg.H_scene_goal, task.width, task.height)
    # 0 / NaN mean "no estimate" (DESIGN.md section 4), whatever the space.
    valid = cover & reg.valid & np.isfinite(depth) & (depth != 0)
    return EstimatedDepth(depth_est=np.where(valid, depth, 0).astype(np.float32), valid=valid, kind=kind,
                          backend=backend)
