"""Simulated monocular depth model: what a relative network (Depth-Anything-like) returns.

The true z-depth of the rendered goal scene is moved onto the goal image grid with the editor's map
``H_goal_scene``, distorted the way networks distort it (smooth low-frequency warp, per-pixel noise,
edges smeared across discontinuities), and written in the model's output space:

- ``relative_inverse``: ``out = a * (q + c)``, ``q = (1/d) / median(1/d)`` over pixels with geometry;
  i.e. ``out = A / d + C`` with ``A = a / median(1/d)``, ``C = a * c`` (an unknown affine of inverse
  depth whose level does not depend on the scene's metric scale, as with real models);
- ``relative``: ``out = a * (d / median(d) + c)``, i.e. ``out = A * d + C``, ``A = a / median(d)``;
- ``metric``: ``out = d`` (with the warp, noise and blur).

Pixels without geometry (sky, ``depth_true == 0``) get a far depth (``FAR_FACTOR`` times the
farthest true depth): networks always output a finite, small inverse depth there, never NaN.
"""

from __future__ import annotations

import cv2
import numpy as np

from tasks.bench.profiles import MonoDepthErrors

__all__ = ["FAR_FACTOR", "OUT_FLOOR", "simulate_mono_depth"]

FAR_FACTOR = 10.0
"""Far pixels get this multiple of the farthest true depth, metres."""
OUT_FLOOR = 1e-3
"""Relative outputs are clipped below at ``OUT_FLOOR * a``: networks' heads output non-negative
values, and a negative shift ``c`` could otherwise push far pixels below zero."""


def _warp_to_goal(depth: np.ndarray, H_goal_scene: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample (H, W) depth onto the (Hg, Wg) goal grid; nearest, so no depth mixes across edges."""
    w, h = size
    if np.allclose(H_goal_scene, np.eye(3), rtol=0, atol=1e-12) and depth.shape == (h, w):
        return depth.copy()
    H_scene_goal = np.linalg.inv(H_goal_scene)
    flags = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
    # Goal pixels on the scene border (half a pixel outside) take the nearest scene pixel.
    if np.allclose(H_goal_scene[2], [0.0, 0.0, 1.0], rtol=0, atol=1e-12):
        return cv2.warpAffine(depth, H_scene_goal[:2], (w, h), flags=flags, borderMode=cv2.BORDER_REPLICATE)
    return cv2.warpPerspective(depth, H_scene_goal, (w, h), flags=flags, borderMode=cv2.BORDER_REPLICATE)


def _low_freq_field(rng: np.random.Generator, cells: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A smooth (Hg, Wg) field in [-1, 1]: a random ``cells x cells`` grid, bicubic-upsampled."""
    grid = rng.uniform(-1.0, 1.0, size=(cells, cells)).astype(np.float32)
    field = cv2.resize(grid, size, interpolation=cv2.INTER_CUBIC)
    # Bicubic overshoots a little; the clip keeps the amplitude bound that the profile promises.
    return np.clip(field, -1.0, 1.0), grid


def simulate_mono_depth(
    depth_true: np.ndarray,
    H_goal_scene: np.ndarray,
    goal_size: tuple[int, int],
    rng: np.random.Generator,
    prof: MonoDepthErrors,
) -> tuple[np.ndarray, dict]:
    """Simulate a monocular depth network run on the goal image.

    Args:
        depth_true: (H, W) float32 true z-depth of the rendered goal scene, metres; 0 = no geometry.
        H_goal_scene: (3, 3) scene pixel coords -> goal pixel coords (from ``apply_image_errors``).
        goal_size: ``(Wg, Hg)`` of the goal image, px.
        rng: random generator; every draw comes from it.
        prof: the profile's ``mono_depth`` section.

    Returns:
        depth_est: (Hg, Wg) float32 in ``prof.kind``'s space (see the module docstring); finite.
        info: JSON-serialisable record: ``kind``, drawn ``scale_a``/``shift_c``, the effective affine
            ``A``, ``C`` of the output in terms of true (inverse) depth, medians, far depth, warp grid.
    """
    depth_true = np.asarray(depth_true, dtype=np.float32)
    if depth_true.ndim != 2:
        raise ValueError(f"depth_true must be (H, W), got {depth_true.shape}")
    H_goal_scene = np.asarray(H_goal_scene, dtype=np.float64)
    if H_goal_scene.shape != (3, 3):
        raise ValueError(f"H_goal_scene must be (3, 3), got {H_goal_scene.shape}")
    w, h = int(goal_size[0]), int(goal_size[1])
    if w < 1 or h < 1:
        raise ValueError(f"goal_size must be positive (Wg, Hg), got {goal_size}")

    d = _warp_to_goal(np.nan_to_num(depth_true, nan=0.0, posinf=0.0, neginf=0.0), H_goal_scene, (w, h))
    valid = d > 0
    # A scene with no geometry in view still gets a constant far output (level 1 m is arbitrary).
    d_far = float(FAR_FACTOR * (d[valid].max() if valid.any() else 1.0))
    d = np.where(valid, d, d_far).astype(np.float32)
    # The median is taken on the true (undistorted) goal depth over pixels with geometry, so that
    # A and C describe the output in terms of the true depth exactly.
    level = 1.0 / d[valid] if prof.kind == "relative_inverse" else d[valid]
    if valid.any():
        med = float(np.median(level))
    else:
        med = 1.0 / d_far if prof.kind == "relative_inverse" else d_far

    field, grid = _low_freq_field(rng, prof.warp_cells, (w, h))
    noise = rng.standard_normal((h, w)).astype(np.float32)
    a = float(rng.uniform(*prof.scale_range))
    c = float(rng.uniform(*prof.shift_range))

    # Multiplicative on depth: the warp is a smooth relative bias, the noise a relative jitter; the
    # noise factor is kept positive so that depth never flips sign.
    d = d * (1.0 + prof.warp_fraction * field)
    d = d * np.clip(1.0 + prof.noise_fraction * noise, 0.5, None)

    # The blur is done in the network's native space: inverse depth for relative_inverse (so a
    # near object bleeds its large disparity outwards, as real predictions do), depth otherwise.
    x = 1.0 / d if prof.kind == "relative_inverse" else d
    if prof.edge_blur_px > 0:
        x = cv2.GaussianBlur(x, (0, 0), prof.edge_blur_px, borderType=cv2.BORDER_REPLICATE)

    info: dict = {"kind": prof.kind, "scale_a": a, "shift_c": c, "far_depth_m": d_far,
                  "valid_fraction": float(valid.mean()), "warp_fraction": prof.warp_fraction,
                  "warp_grid": grid.tolist(), "noise_fraction": prof.noise_fraction,
                  "edge_blur_px": prof.edge_blur_px, "goal_size_px": [w, h]}
    if prof.kind == "metric":
        out = x
        info.update(A=1.0, C=0.0, median=None, clipped_fraction=0.0)
    else:
        out = a * (x / med + c)
        floor = OUT_FLOOR * a
        info.update(A=a / med, C=a * c, median=med, clipped_fraction=float((out < floor).mean()))
        out = np.maximum(out, floor)
    out = np.asarray(out, dtype=np.float32)
    assert np.isfinite(out).all()
    return out, info
