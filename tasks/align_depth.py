"""``align_depth``: metric goal depth from the monocular estimate (paper section III-C, after Dream2Flow).

A global affine ``y = s * D_est + b`` is fitted against the scene's metric depth on pixels the
placement did not change (outside the dilated goal mask), in the estimate's own space: inverse
depth ``y = 1 / D_scene`` for relative_inverse networks (their output is affine in disparity),
depth ``y = D_scene`` for relative and metric ones. RANSAC on pixel pairs finds the model (the
editor alters textures, lighting and sometimes geometry elsewhere: outliers); Huber IRLS then
refines it on all fit pixels. Inliers and residuals are judged in metres whatever the space.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import AlignedDepth, EstimatedDepth, Masks
from artifacts.inputs import TaskInputs
from tasks.config import AlignDepthConfig
from tasks.errors import AeroplaceError

__all__ = ["align_depth", "fit_affine", "depth_from_affine", "fit_space", "DepthAlignmentFailed"]

_EPS = 1e-6


class DepthAlignmentFailed(AeroplaceError):
    """The estimate could not be aligned to the scene depth."""


def fit_space(kind: str, cfg: AlignDepthConfig) -> str:
    """``inverse`` or ``depth``: the space of the affine fit for an estimate of ``kind``."""
    if cfg.space != "auto":
        return cfg.space
    return "inverse" if kind == "relative_inverse" else "depth"


def depth_from_affine(x: np.ndarray, s: float, b: float, space: str, max_depth_m: float = np.inf) -> np.ndarray:
    """Metric depth (metres) from estimates ``x`` and the affine (s, b); 0 where it is not positive/finite."""
    y = s * np.asarray(x, np.float64) + b
    with np.errstate(divide="ignore", invalid="ignore"):
        # Inverse space: y is disparity; y <= 0 is "beyond infinity", never a depth.
        d = np.where(y > _EPS, 1.0 / y, 0.0) if space == "inverse" else np.where(y > 0, y, 0.0)
    return np.where(np.isfinite(d) & (d <= max_depth_m), d, 0.0)


def _thresholds(d: np.ndarray, cfg: AlignDepthConfig) -> np.ndarray:
    return cfg.inlier_m + cfg.inlier_rel * d


def fit_affine(x: np.ndarray, d: np.ndarray, space: str, cfg: AlignDepthConfig, rng: np.random.Generator
               ) -> tuple[float, float, np.ndarray]:
    """Robust (s, b) with ``s * x + b ~ target(d)``; returns s, b and the inlier mask (N,).

    Args:
        x: (N,) estimates in the model's space.
        d: (N,) scene depth, metres (> 0).
        space: ``inverse`` (target 1/d) or ``depth`` (target d).
    """
    y = 1.0 / d if space == "inverse" else d
    thr = _thresholds(d, cfg)
    n = len(x)
    # RANSAC on pairs, all hypotheses at once: (iterations, N) residuals in metres.
    i, j = rng.integers(0, n, cfg.ransac_iterations), rng.integers(0, n, cfg.ransac_iterations)
    dx = x[i] - x[j]
    ok = np.abs(dx) > _EPS * max(float(np.abs(x).max()), 1.0)
    s_h = np.where(ok, (y[i] - y[j]) / np.where(ok, dx, 1.0), np.nan)
    b_h = y[i] - s_h * x[i]
    best_count, s, b = -1, np.nan, np.nan
    for k in range(0, cfg.ransac_iterations, 32):  # chunks bound memory for large N
        sk, bk = s_h[k:k + 32], b_h[k:k + 32]
        good = np.isfinite(sk) & (sk > 0)  # a negative scale inverts near and far: never right
        if not good.any():
            continue
        pred = depth_from_affine(x[None, :], sk[good, None], bk[good, None], space)
        counts = np.count_nonzero(np.abs(pred - d[None, :]) < thr[None, :], axis=1)
        m = int(np.argmax(counts))
        if counts[m] > best_count:
            best_count, s, b = int(counts[m]), float(sk[good][m]), float(bk[good][m])
    if best_count < 2:
        raise DepthAlignmentFailed("RANSAC found no positive-scale affine relating the estimate to the scene depth")
    inl = np.abs(depth_from_affine(x, s, b, space) - d) < thr
    # Huber IRLS in the fit space, starting from the RANSAC inliers' least-squares solution.
    w = inl.astype(np.float64)
    A = np.stack([x, np.ones(n)], axis=1)
    for it in range(cfg.irls_iterations + 1):
        sw = np.sqrt(w)
        sol, *_ = np.linalg.lstsq(A * sw[:, None], y * sw, rcond=None)
        s_new, b_new = float(sol[0]), float(sol[1])
        if not (np.isfinite(s_new) and s_new > 0):
            break
        s, b = s_new, b_new
        if it == cfg.irls_iterations:
            break
        r = y - (s * x + b)
        sigma = 1.4826 * float(np.median(np.abs(r[inl]) if inl.any() else np.abs(r))) + 1e-12
        a = np.abs(r) / (cfg.huber_k * sigma)
        w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
        # Gross outliers (far outside the metric threshold) get no say at all.
        w[np.abs(depth_from_affine(x, s, b, space) - d) > 5 * thr] = 0.0
    inl = np.abs(depth_from_affine(x, s, b, space) - d) < thr
    return s, b, inl


def _local_correction(depth_gen, d_scene, goal_mask, near_obj, both, cfg: AlignDepthConfig):
    """Rescale the aligned depth around the placed object by the median scene/goal depth ratio on a ring of
    unchanged pixels just outside it; returns (depth (H, W), the factor applied, 1.0 if none).

    Monocular models warp depth smoothly (a few % of depth: several cm at 2 m), which a global scale and
    shift cannot remove; over the object's small neighbourhood the warp is nearly a constant factor, and
    the ring (support, background) shows it against the metric scene depth."""
    import cv2

    if cfg.local_ring_px == 0:
        return depth_gen, 1.0
    k = 2 * (cfg.mask_dilate_px + cfg.local_ring_px) + 1
    ring = (cv2.dilate(goal_mask.astype(np.uint8), np.ones((k, k), np.uint8)) > 0) & ~near_obj & both
    if ring.sum() < cfg.min_local_pixels:
        return depth_gen, 1.0
    factor = float(np.median(d_scene[ring] / depth_gen[ring]))
    out = depth_gen.copy()
    out[near_obj] *= factor
    return out, factor


def align_depth(est: EstimatedDepth, masks: Masks, task: TaskInputs, cfg: AlignDepthConfig) -> AlignedDepth:
    """Metric depth of the goal image (H, W) on the scene grid; raise ``DepthAlignmentFailed`` if it cannot fit."""
    import cv2

    d_scene = task.scene_view.depth.astype(np.float64)
    if est.kind == "none":  # no estimate to align: the grounding stages work without a goal depth
        zero = np.zeros(d_scene.shape, np.float32)
        return AlignedDepth(depth_gen=zero, scale=float("nan"), shift=float("nan"), space="none",
                            inlier_fraction=float("nan"), residual_median_m=float("nan"),
                            residual_p90_m=float("nan"), n_fit_pixels=0, residual_m=zero)
    if est.depth_est.shape != d_scene.shape:
        raise ValueError(f"estimate shape {est.depth_est.shape} != scene depth shape {d_scene.shape}")
    space = fit_space(est.kind, cfg)
    k = 2 * cfg.mask_dilate_px + 1
    near_obj = cv2.dilate(masks.goal_mask.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    scene_ok = np.isfinite(d_scene) & (d_scene > 0)
    fit = est.valid & scene_ok & ~near_obj & np.isfinite(est.depth_est)
    idx = np.flatnonzero(fit)
    if len(idx) < cfg.min_fit_pixels:
        raise DepthAlignmentFailed(f"only {len(idx)} pixels outside the placed object are valid in both the scene "
                                   f"depth and the estimate (need {cfg.min_fit_pixels})")
    rng = np.random.default_rng(cfg.seed)
    sub = idx if len(idx) <= cfg.max_fit_pixels else rng.choice(idx, cfg.max_fit_pixels, replace=False)
    x, d = est.depth_est.reshape(-1)[sub].astype(np.float64), d_scene.reshape(-1)[sub]
    s, b, _ = fit_affine(x, d, space, cfg, rng)
    depth_gen = np.where(est.valid, depth_from_affine(est.depth_est, s, b, space, cfg.max_depth_m), 0.0)
    both = (depth_gen > 0) & scene_ok
    depth_gen, local_scale = _local_correction(depth_gen, d_scene, masks.goal_mask, near_obj, both, cfg)
    residual = np.where(both, np.abs(depth_gen - d_scene), 0.0)
    r_fit = np.abs(depth_gen.reshape(-1)[idx] - d_scene.reshape(-1)[idx])
    inlier_fraction = float(np.mean(r_fit < _thresholds(d_scene.reshape(-1)[idx], cfg)))
    return AlignedDepth(depth_gen=depth_gen.astype(np.float32), scale=s, shift=b, space=space,
                        inlier_fraction=inlier_fraction, residual_median_m=float(np.median(r_fit)),
                        residual_p90_m=float(np.percentile(r_fit, 90)), n_fit_pixels=int(len(idx)),
                        residual_m=residual.astype(np.float32), local_scale=local_scale)
