"""Small image helpers for artifact previews (RGB uint8 in, RGB uint8 out)."""

from __future__ import annotations

import numpy as np

__all__ = ["depth_preview", "mask_overlay"]


def depth_preview(depth: np.ndarray) -> np.ndarray:
    """Colour-map a depth image (H, W) metres to RGB (H, W, 3) uint8; invalid pixels black."""
    import cv2

    d = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    out = np.zeros(d.shape + (3,), np.uint8)
    if not valid.any():
        return out
    lo, hi = np.percentile(d[valid], [1, 99])
    norm = np.clip((d - lo) / max(hi - lo, 1e-6), 0, 1)
    img = cv2.applyColorMap((255 * (1 - norm)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    out[valid] = img[valid]
    return out


def mask_overlay(rgb: np.ndarray, mask: np.ndarray, colour=(0, 255, 0), alpha: float = 0.5) -> np.ndarray:
    """Blend ``colour`` over ``rgb`` (H, W, 3) where ``mask`` (H, W) is true."""
    out = np.asarray(rgb, dtype=np.float64).copy()
    m = np.asarray(mask, bool)
    out[m] = (1 - alpha) * out[m] + alpha * np.asarray(colour, dtype=np.float64)
    return out.clip(0, 255).astype(np.uint8)
