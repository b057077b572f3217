"""The part of the object a real sensor left without depth between its lowest seen points and its stand.

A stereo sensor loses depth in patches on dark, shiny and textureless surfaces, so the object view's cloud
can miss the lower part of an object (a black marker's body, a steel can's side): its lowest points then
hover centimetres above the stand, the object is taken for shorter than it is, and ``place_object`` would
set that hovering level on the goal support, the object's true base under it. The object stands on the
stand, though, and its mask (from colour, too) shows where: the ray through the mask's lowest pixel in a
column meets the stand's top at the object's base there. From each such base point up to the lowest cloud
point above it the silhouette is taken as vertical (a box's or a cylinder's side), sampled at the cloud's
spacing. Frames: world z up (the object view's stand is level), metres.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import points_from_depth, transform_points
from tasks.self_check import ray_on_plane
from tasks.support_from_mask import base_rows

__all__ = ["stand_height", "base_completion"]


def stand_height(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                 band_px: tuple[int, int] = (3, 15), max_spread_m: float = 0.01, min_pixels: int = 20
                 ) -> float | None:
    """World z (m) of the stand top just under the object: the median height of the valid depth pixels
    ``band_px`` rows under the ``mask``'s (H, W) bool lowest pixel of each column; None when too few, or
    when they spread more than ``max_spread_m`` (robust sd: the floor beyond a stand's edge, an occluder)."""
    H, W = mask.shape
    cols, bottom = base_rows(mask)
    if len(cols) == 0:
        return None
    probe = np.zeros(mask.shape, bool)
    for u, b in zip(cols, bottom):
        probe[min(b + band_px[0], H):min(b + band_px[1] + 1, H), u] = True
    probe &= (depth > 0) & ~mask
    if probe.sum() < min_pixels:
        return None
    P_cam, _ = points_from_depth(np.where(probe, depth, 0).astype(np.float32), K)
    z = transform_points(T_world_cam, P_cam)[:, 2]
    zm = float(np.median(z))
    return zm if 1.4826 * float(np.median(np.abs(z - zm))) <= max_spread_m else None


def base_completion(P_obj: np.ndarray, mask: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                    spacing_m: float, min_gap_m: float = 0.015) -> np.ndarray:
    """(M, 3) world points of the object's unseen lower part (module docstring); empty when the cloud
    ``P_obj`` (N, 3) reaches within ``min_gap_m`` of the stand or the stand is not seen under the mask."""
    z_stand = stand_height(mask, depth, K, T_world_cam)
    if z_stand is None or len(P_obj) == 0 or float(np.percentile(P_obj[:, 2], 2)) - z_stand <= min_gap_m:
        return np.zeros((0, 3))
    cols, bottom = base_rows(mask)
    hits = [ray_on_plane((float(u), float(b)), np.array([0.0, 0.0, 1.0]), z_stand, K, T_world_cam)
            for u, b in zip(cols, bottom)]
    base = np.array([p for p in hits if p is not None]).reshape(-1, 3)
    # Only base points under the seen object: a column whose lowest mask pixel is on the object's top edge (its
    # far side, past the seen faces) casts a ray that meets the stand beyond the object.
    import cv2

    hull = cv2.convexHull((P_obj[:, :2] * 1000).astype(np.float32))
    inside = [cv2.pointPolygonTest(hull, (float(x * 1000), float(y * 1000)), True) >= -500 * spacing_m
              for x, y in base[:, :2]]
    base = base[np.asarray(inside, bool)] if len(base) else base
    _, first = np.unique(np.floor(base[:, :2] / spacing_m).astype(np.int64), axis=0, return_index=True)
    out = []
    for b in base[np.sort(first)]:  # one base point per cell of the cloud's spacing
        near = np.linalg.norm(P_obj[:, :2] - b[:2], axis=1) < 2 * spacing_m
        if not near.any():
            continue
        top = float(P_obj[near, 2].min())  # the lowest seen point over this base point
        if top - z_stand > min_gap_m:
            zs = np.arange(z_stand, top, spacing_m)
            out.append(np.column_stack([np.full(len(zs), b[0]), np.full(len(zs), b[1]), zs]))
    return np.concatenate(out) if out else np.zeros((0, 3))
