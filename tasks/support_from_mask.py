"""The support under a goal mask's base, or under a clicked pixel, from the scene's own depth: no goal depth.

The scene image was taken before the placement, so each pixel of the (registered) goal mask sees, in the
scene depth, what lies behind the placed object. Along the mask's lower boundary (each column's lowest mask
pixel, seen from above) the object touches its support: the rays there and a few pixels above meet the
support right at the base and just behind it (``base_band``). The lowest level plane holding most of those
points is the support: a shelf board, not the floor under it (the board hides the floor at those pixels); a
stack top, not the table; a tray's floor seen behind its rim, not the rim.

Just below the boundary, outside the mask, the rays meet the support in front of the base, or, when the
object stands behind something nearer, that nearer thing: points standing well above the fitted support
(``occluded_columns``). Where most base columns are so hidden, by something tall enough to leave the base's
distance from the camera open by more than a limit, the stage refuses (``BaseOccluded``).

Frames: pixels on the scene grid (u right, v down; integer coordinates are pixel centres, as in ``K``);
points in world metres, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.geometry import points_from_depth, transform_points
from artifacts.inputs import TaskInputs
from tasks.errors import NoSupportFound

__all__ = ["MaskSupport", "BaseOccluded", "base_rows", "base_band", "occluded_columns", "support_under_mask",
           "support_at_pixel"]


class BaseOccluded(NoSupportFound):
    """The placed object's base is hidden in the goal image behind a nearer surface."""


@dataclass(frozen=True)
class MaskSupport:
    """A level support plane found from the scene depth, and its evidence."""

    normal: np.ndarray
    """(3,) unit normal, world, up."""
    height_m: float
    """Points p on the plane satisfy normal . p = height_m."""
    P_band: np.ndarray
    """(B, 3) world metres: the scene points the plane was fitted to (inliers first)."""
    n_inliers: int
    """How many of ``P_band``'s first points lie on the plane."""


def base_rows(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns ``u`` (C,) int holding mask pixels and each one's lowest mask row ``v`` (C,) int."""
    cols = np.flatnonzero(mask.any(axis=0))
    H = mask.shape[0]
    v = H - 1 - np.argmax(mask[::-1, cols], axis=0)
    return cols, v


def base_band(mask: np.ndarray, band_px: int) -> np.ndarray:
    """(H, W) bool: the pixels of ``mask`` (H, W) bool within ``band_px`` rows above their column's lowest."""
    cols, v_low = base_rows(mask)
    rows = np.arange(mask.shape[0])[:, None]
    band = np.zeros_like(mask, dtype=bool)
    band[:, cols] = mask[:, cols] & (rows >= v_low[None, :] - band_px) & (rows <= v_low[None, :])
    return band


def _lift(task: TaskInputs, region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sv = task.scene_view
    P_cam, uv = points_from_depth(sv.depth, task.K, region)
    return transform_points(sv.T_world_cam, P_cam), uv


def _level_plane(P: np.ndarray, dist_m: float, min_share: float) -> tuple[float, np.ndarray] | None:
    """Height of the lowest level plane through at least ``min_share`` of ``P`` (N, 3) within ``dist_m`` (at
    that level's peak), and its inliers (N,) bool; None when no level holds that many.

    The lowest, not the fullest: where the mask's lowest rows run along a nearer rim (a tray's, whose top then
    fills much of the band), the floor the object stands on shows just behind it, lower; a surface lower than
    the support cannot show above the base, since the support hides what lies under it."""
    z = np.sort(P[:, 2])
    # Each point's height as a candidate: the count within +-dist of it, by two binary searches.
    counts = np.searchsorted(z, z + dist_m, "right") - np.searchsorted(z, z - dist_m, "left")
    full = np.flatnonzero(counts >= min_share * len(z))
    if not len(full):
        return None
    level = (z >= z[full[0]]) & (z <= z[full[0]] + 2 * dist_m)  # the first full level, up to its peak
    best = int(np.argmax(np.where(level, counts, -1)))
    inl = np.abs(P[:, 2] - z[best]) <= dist_m
    return float(np.median(P[inl, 2])), inl


def occluded_columns(mask: np.ndarray, task: TaskInputs, height_m: float, probe_px: tuple[int, int],
                     margin_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which base columns of ``mask`` are hidden: ``cols`` (C,) int, ``hidden`` (C,) bool and ``ambiguity_m``
    (C,): how far the base may lie nearer the camera than the mask shows, metres (0 where not hidden).

    A column is hidden when the scene points ``probe_px`` = (first, last) rows below its lowest mask pixel,
    outside the mask, stand more than ``margin_m`` above the support plane z = ``height_m`` at their median:
    something nearer than the base covers it there. The base may then be anywhere behind that surface down to
    where the ray over its top meets the support: its height over tan(elevation of the ray). Columns with no
    valid probe depth are not hidden."""
    cols, v_low = base_rows(mask)
    H = mask.shape[0]
    hidden = np.zeros(len(cols), bool)
    above_col = np.zeros(len(cols))
    probe = np.zeros_like(mask, dtype=bool)
    rows = np.arange(H)[:, None]
    probe[:, cols] = ((rows >= v_low[None, :] + probe_px[0]) & (rows <= v_low[None, :] + probe_px[1])
                      & ~mask[:, cols])
    P, uv = _lift(task, probe)
    if not len(P):
        return cols, hidden, above_col
    idx = np.searchsorted(cols, uv[:, 0])
    above = P[:, 2] - height_m
    for i in np.unique(idx):
        above_col[i] = float(np.median(above[idx == i]))
    hidden = above_col > margin_m
    sv = task.scene_view
    d = np.stack([(cols - task.K[0, 2]) / task.K[0, 0], (v_low - task.K[1, 2]) / task.K[1, 1], np.ones(len(cols))],
                 1) @ sv.T_world_cam[:3, :3].T
    tan_elev = np.maximum(-d[:, 2], 1e-6) / np.maximum(np.linalg.norm(d[:, :2], axis=1), 1e-9)
    return cols, hidden, np.where(hidden, above_col / tan_elev, 0.0)


def support_under_mask(mask: np.ndarray, task: TaskInputs, band_px: int, plane_dist_m: float,
                       min_points: int, min_inlier_share: float, probe_px: tuple[int, int], occluded_margin_m: float,
                       max_occluded_share: float, max_ambiguity_m: float) -> MaskSupport:
    """The level support under the base of the goal ``mask`` (H, W) bool, scene grid; see the module docstring.

    Raises ``NoSupportFound`` when the scene depth along the base holds fewer than ``min_points`` valid
    points or lies on no level plane (less than ``min_inlier_share`` of them within ``plane_dist_m``), and
    ``BaseOccluded`` when more than ``max_occluded_share`` of the base columns are hidden by a surface that
    leaves the base's distance uncertain by more than ``max_ambiguity_m`` (median over the hidden columns;
    a tray's rim just in front of the base hides little, a box in front of it hides where it stands)."""
    if not mask.any():
        raise NoSupportFound("the goal mask is empty: no base to find a support under")
    P, _ = _lift(task, base_band(mask, band_px))
    if len(P) < min_points:
        raise NoSupportFound(f"the scene depth holds {len(P)} valid points along the goal mask's base "
                             f"(need {min_points}): the support there is not measured")
    found = _level_plane(P, plane_dist_m, min_inlier_share)
    if found is None or found[1].sum() < min_points:
        raise NoSupportFound(
            f"the scene depth along the goal mask's base lies on no level plane (no {100 * min_inlier_share:.0f} % "
            f"of its {len(P)} points within {plane_dist_m * 100:.1f} cm of one height)")
    h, inl = found
    cols, hidden, ambiguity = occluded_columns(mask, task, h, probe_px, occluded_margin_m)
    occ = float(hidden.mean()) if len(cols) else 0.0
    amb = float(np.median(ambiguity[hidden])) if hidden.any() else 0.0
    if occ > max_occluded_share and amb > max_ambiguity_m:
        raise BaseOccluded(
            f"the placed object's base is hidden in the goal image: in {int(hidden.sum())} of {len(cols)} base "
            f"columns the scene just below the goal mask stands more than {occluded_margin_m * 100:.0f} cm above "
            f"the support (z = {h:.3f} m), something nearer covers it; without a goal depth its distance from "
            f"the camera is uncertain by {amb * 100:.0f} cm (limit {max_ambiguity_m * 100:.0f} cm)")
    order = np.argsort(~inl, kind="stable")
    return MaskSupport(normal=np.array([0.0, 0.0, 1.0]), height_m=h, P_band=P[order], n_inliers=int(inl.sum()))


def support_at_pixel(uv: tuple[float, float], task: TaskInputs, radius_px: int, plane_dist_m: float,
                     min_points: int, min_inlier_share: float) -> MaskSupport:
    """The level support the scene camera sees at pixel ``uv`` (a tap on the scene image): the level plane
    through the most scene points within ``radius_px`` of it, of those, the one the pixel's own point (the
    median of the valid depth within 2 px) lies on. ``NoSupportFound`` when there is none."""
    H, W = task.scene_view.depth.shape
    u, v = uv
    yy, xx = np.mgrid[0:H, 0:W]
    r2 = (xx - u) ** 2 + (yy - v) ** 2
    P, uv_px = _lift(task, r2 <= radius_px ** 2)
    centre = np.hypot(uv_px[:, 0] - u, uv_px[:, 1] - v) <= 2.0
    if len(P) < min_points or not centre.any():
        raise NoSupportFound(f"the scene depth has {len(P)} valid points within {radius_px} px of the goal point "
                             f"({u:.0f}, {v:.0f}), none at the point itself: no support to stand the object on")
    z0 = float(np.median(P[centre, 2]))
    on = np.abs(P[:, 2] - z0) <= plane_dist_m
    if on.mean() < min_inlier_share or on.sum() < min_points:
        raise NoSupportFound(
            f"the scene at the goal point ({u:.0f}, {v:.0f}) is no level surface: {int(on.sum())} of {len(P)} "
            f"points within {radius_px} px lie within {plane_dist_m * 100:.1f} cm of its height {z0:.3f} m "
            f"(need {100 * min_inlier_share:.0f} %)")
    h = float(np.median(P[on, 2]))
    order = np.argsort(~on, kind="stable")
    return MaskSupport(normal=np.array([0.0, 0.0, 1.0]), height_m=h, P_band=P[order], n_inliers=int(on.sum()))
