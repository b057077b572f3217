"""``register_goal``: map the goal image onto the scene image (DESIGN.md section 8).

Editors return another size and aspect, a crop or shift, and altered lighting. We match SIFT (or
ORB) features, keep Lowe-ratio survivors, fit a homography or similarity with RANSAC, then refit
on the inliers only. Features on the placed object mostly have no true match in the scene and fall
out as RANSAC outliers; those that pass by chance (a look-alike texture a pixel or two off) are
caught by a second pass, which drops the matches where the goal, warped by that fit, differs from the
scene (the placed object, its shadow: ``changed_grey``) and fits again on the rest.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import GoalImage, GoalRegistration
from artifacts.inputs import TaskInputs
from tasks.config import RegisterGoalConfig
from tasks.errors import RegistrationFailed

__all__ = ["register_goal", "match_features", "fit_map", "changed_at"]


def _gray(rgb: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def match_features(goal: np.ndarray, scene: np.ndarray, cfg: RegisterGoalConfig) -> tuple[np.ndarray, np.ndarray]:
    """Ratio-test matches between two RGB images; returns pixel coords (M, 2) in goal and in scene."""
    import cv2

    if cfg.features == "sift":
        det = cv2.SIFT_create(nfeatures=cfg.max_features)
        norm = cv2.NORM_L2
    else:
        det = cv2.ORB_create(nfeatures=cfg.max_features)
        norm = cv2.NORM_HAMMING
    kg, dg = det.detectAndCompute(_gray(goal), None)
    ks, ds = det.detectAndCompute(_gray(scene), None)
    if dg is None or ds is None or len(kg) < 2 or len(ks) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    pairs = cv2.BFMatcher(norm).knnMatch(dg, ds, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < cfg.ratio * p[1].distance]
    uv_goal = np.array([kg[m.queryIdx].pt for m in good], dtype=np.float64).reshape(-1, 2)
    uv_scene = np.array([ks[m.trainIdx].pt for m in good], dtype=np.float64).reshape(-1, 2)
    return uv_goal, uv_scene


def fit_map(uv_goal: np.ndarray, uv_scene: np.ndarray, cfg: RegisterGoalConfig) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC fit of H_scene_goal (3, 3); returns it and the inlier mask (M,)."""
    import cv2

    if len(uv_goal) < max(cfg.min_inliers, 4):
        raise RegistrationFailed(f"only {len(uv_goal)} feature matches (need {cfg.min_inliers}): "
                                 "the goal image does not show the same scene")
    if cfg.model == "homography":
        H, inl = cv2.findHomography(uv_goal, uv_scene, cv2.USAC_MAGSAC, cfg.ransac_px, maxIters=5000, confidence=0.999)
    else:
        A, inl = cv2.estimateAffinePartial2D(uv_goal, uv_scene, method=cv2.RANSAC,
                                             ransacReprojThreshold=cfg.ransac_px, maxIters=5000)
        H = None if A is None else np.vstack([A, [0.0, 0.0, 1.0]])
    if H is None or inl is None:
        raise RegistrationFailed("RANSAC found no consistent map: the goal image does not show the same scene")
    return np.asarray(H, dtype=np.float64), inl.reshape(-1).astype(bool)


def _reproj(H: np.ndarray, uv_goal: np.ndarray, uv_scene: np.ndarray) -> np.ndarray:
    p = np.c_[uv_goal, np.ones(len(uv_goal))] @ H.T
    return np.linalg.norm(p[:, :2] / p[:, 2:3] - uv_scene, axis=1)


def _warp(goal: np.ndarray, H: np.ndarray, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    import cv2

    rgb = cv2.warpPerspective(goal, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    cover = cv2.warpPerspective(np.full(goal.shape[:2], 255, np.uint8), H, (w, h), flags=cv2.INTER_NEAREST)
    # Erode so pixels interpolated against the black border do not count as covered.
    cover = cv2.erode(cover, np.ones((3, 3), np.uint8)) > 0
    return rgb, cover


def changed_at(goal: np.ndarray, scene: np.ndarray, H: np.ndarray, uv_scene: np.ndarray, cfg: RegisterGoalConfig
               ) -> np.ndarray:
    """(M,) bool: scene points ``uv_scene`` (M, 2) px where ``goal`` (RGB), warped into the scene by ``H``,
    differs from ``scene`` by more than ``cfg.changed_grey`` (mean absolute grey difference over a window)."""
    import cv2

    h, w = scene.shape[:2]
    warped, cover = _warp(goal, H, w, h)
    diff = np.abs(_gray(warped).astype(np.float32) - _gray(scene).astype(np.float32))
    k = cfg.changed_window_px
    diff = cv2.blur(np.where(cover, diff, 0.0).astype(np.float32), (k, k))
    u = np.clip(np.round(uv_scene[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv_scene[:, 1]).astype(int), 0, h - 1)
    return diff[v, u] > cfg.changed_grey


def register_goal(goal: GoalImage, task: TaskInputs, cfg: RegisterGoalConfig) -> GoalRegistration:
    """Warp ``goal.rgb`` into the scene camera; raise ``RegistrationFailed`` if it is not the same scene.
    A goal point's stand-in (``goal.backend`` goal_point) is the scene image itself: the identity."""
    scene = task.scene_view.rgb
    if goal.backend == "goal_point":
        return GoalRegistration(H_scene_goal=np.eye(3), model="identity", rgb=scene,
                                valid=np.ones(scene.shape[:2], bool), n_matches=0, n_inliers=0, reproj_error_px=0.0)
    uv_g, uv_s = match_features(goal.rgb, scene, cfg)
    H, inl = fit_map(uv_g, uv_s, cfg)
    # Refit on inliers by least squares (RANSAC's model comes from a minimal sample).
    H, inl2 = fit_map(uv_g[inl], uv_s[inl], cfg)
    uv_g, uv_s = uv_g[inl][inl2], uv_s[inl][inl2]
    if cfg.changed_grey > 0 and len(uv_g):
        # Matches on what the editor changed (the placed object, its shadow) can pass RANSAC by chance
        # (a repeated texture, a small shift): drop them and refit, if enough matches remain.
        keep = ~changed_at(goal.rgb, scene, H, uv_s, cfg)
        if 0 < keep.sum() < len(keep) and keep.sum() >= cfg.min_inliers:
            H, inl3 = fit_map(uv_g[keep], uv_s[keep], cfg)
            uv_g, uv_s = uv_g[keep][inl3], uv_s[keep][inl3]
    n_in = int(len(uv_g))
    err = _reproj(H, uv_g, uv_s)
    med = float(np.median(err)) if n_in else float("inf")
    scale = float(np.sqrt(abs(np.linalg.det(H[:2, :2] / H[2, 2]))))
    if n_in < cfg.min_inliers:
        raise RegistrationFailed(f"{n_in} RANSAC inliers (need {cfg.min_inliers}): not the same scene")
    if med > cfg.max_reproj_px:
        raise RegistrationFailed(f"median reprojection error {med:.2f} px exceeds {cfg.max_reproj_px} px")
    if abs(scale - 1.0) > cfg.max_scale_change:
        raise RegistrationFailed(f"fitted scale {scale:.2f} is implausible for the same camera")
    rgb, valid = _warp(goal.rgb, H, task.width, task.height)
    return GoalRegistration(H_scene_goal=H, model=cfg.model, rgb=rgb, valid=valid, n_matches=int(len(inl)),
                            n_inliers=n_in, reproj_error_px=med)
