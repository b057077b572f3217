"""Visible-surface alignment of the placed object with the generated one (used by ``place_object``).

``P_obj_gen`` holds only the part of the generated object the scene camera sees: its front and, from
above, its top. Its centroid is therefore pulled towards the camera, by up to half the object's depth
when the view is level (a shelf at eye height), and setting the real object's centre there, or over
the support under those points, inherits that bias. Here the real object's box (``box_outline``) is
put at the candidate placement, its surface is sampled, and only the samples the scene camera would
see are kept: faces turned towards the camera, not hidden behind nearer scene surfaces (the scene
depth). The in-plane offset between the centroid of those samples and the centroid of ``P_obj_gen`` is
the shift that makes the two views agree.

An object that is not box-like (an L-bracket, a cone, a bowl, a bottle) is drawn by the convex hull of
its cloud instead (``hull_surface``; ``place_object``'s ``visible_model``): the visible faces of its box
can lie centimetres from its own. A hollow one (a tray, a bowl), into which the object view saw, is drawn
as its open shell (``open_top``): the scene camera sees its floor and far inner wall, not a lid at its rim.

Known bias (measured on the seed-0 benchmark, not yet corrected): the box samples are uniform per
surface area, ``P_obj_gen`` is not (a voxel grid keeps more points per area on faces oblique to it, and
the outlier filters thin the edges).
For the true box of a box-shaped object at its true pose, against the goal cloud lifted from the true
depth (15 realistic seed-0 tasks), the two centroids differ by 0.69 cm RMS along the line of sight
(mean +0.56: the samples' centroid is farther) and 0.67 cm across it. Casting the camera's pixel rays at
the box and treating the hits like the goal cloud leaves 0.17 and 0.06 cm, but on the pipeline's goal depth
that placed objects worse (grounding error 1.52 -> 1.76 cm mean, realistic seed 0): this bias partly
cancels others (the one-sided object cloud is shallower than the object; the aligned depth is blurred
outward), so those must be fixed first (``python -m tasks.bench.error_budget``).
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import depth_at_points, pixels_from_points, plane_basis, transform_points
from tasks.silhouette import convex_hull, hull_normals

__all__ = ["box_surface", "hull_surface", "visible_samples", "visible_shift", "open_top", "nearest_first"]


def box_surface(corners: np.ndarray, n: np.ndarray, step_m: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Samples (S, 3) on the top and the four sides of the box ``corners`` (8, 3) (``box_outline``: each
    rectangle corner at its low then its high end along the unit normal ``n``), about ``step_m`` apart,
    and their outward normals (S, 3). The bottom rests on the support and is never seen."""
    lo, hi = corners[0::2], corners[1::2]
    height = float((hi[0] - lo[0]) @ n)
    P, N = [], []
    e1, e2 = lo[1] - lo[0], lo[3] - lo[0]
    u = (np.arange(max(1, round(np.linalg.norm(e1) / step_m))) + 0.5) / max(1, round(np.linalg.norm(e1) / step_m))
    v = (np.arange(max(1, round(np.linalg.norm(e2) / step_m))) + 0.5) / max(1, round(np.linalg.norm(e2) / step_m))
    top = hi[0] + u[:, None, None] * e1 + v[None, :, None] * e2
    P.append(top.reshape(-1, 3))
    N.append(np.tile(n, (P[-1].shape[0], 1)))
    centre = lo.mean(axis=0)
    k = max(1, round(height / step_m))
    h = (np.arange(k) + 0.5) / k * height
    for i in range(4):
        a, b = lo[i], lo[(i + 1) % 4]
        m = max(1, round(np.linalg.norm(b - a) / step_m))
        s = (np.arange(m) + 0.5) / m
        side = a + s[:, None, None] * (b - a) + h[None, :, None] * n
        out = np.cross(b - a, n)
        out /= max(np.linalg.norm(out), 1e-12)
        if out @ (0.5 * (a + b) - centre) < 0:
            out = -out
        P.append(side.reshape(-1, 3))
        N.append(np.tile(out, (P[-1].shape[0], 1)))
    return np.concatenate(P), np.concatenate(N)


def hull_surface(V: np.ndarray, n: np.ndarray, step_m: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Samples (S, 3) on the faces of the convex hull of ``V`` (M, 3) (``hull_outline``'s vertices), one per
    ``step_m``^2 of area, and their outward normals (S, 3). Faces turned down along the unit normal ``n``
    (the base, resting on the support) are left out. Deterministic: the samples are spread over the
    faces by cumulative area and within a face by a low-discrepancy (R2) sequence, so that the density
    is the same on a hull's many small faces as on its large ones."""
    Vh, F = convex_hull(V)
    T, N = Vh[F], hull_normals(Vh, F)  # (F, 3, 3), (F, 3)
    up = N @ n >= -0.9
    T, N = T[up], N[up]
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    S = max(int(area.sum() / step_m**2), len(T))
    m = np.arange(S)
    face = np.minimum(np.searchsorted(np.cumsum(area), (m + 0.5) / S * area.sum()), len(T) - 1)
    g = 1.32471795724474602596  # the plastic number: R2 sequence
    r1, r2 = (0.5 + m / g) % 1.0, (0.5 + m / g**2) % 1.0
    flip = r1 + r2 > 1  # fold the unit square onto the triangle
    r1, r2 = np.where(flip, 1 - r1, r1), np.where(flip, 1 - r2, r2)
    A, B, C = T[face, 0], T[face, 1], T[face, 2]
    return A + r1[:, None] * (B - A) + r2[:, None] * (C - A), N[face]


def visible_samples(P: np.ndarray, N: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, scene_depth: np.ndarray,
                    occlusion_margin_m: float = 0.02) -> np.ndarray:
    """(S,) bool: samples ``P`` (S, 3, world) with normals ``N`` that the camera would see: facing it,
    inside the image, and not behind the scene depth (H, W; 0 = no measurement, taken as free)."""
    facing = np.einsum("ij,ij->i", N, T_world_cam[:3, 3] - P) > 0
    inside, z, d = depth_at_points(P, K, T_world_cam, scene_depth)
    hidden = (d > 0) & (d < z - occlusion_margin_m)
    return facing & inside & ~hidden


def open_top(S: np.ndarray, N: np.ndarray, n: np.ndarray, T_view_goal: np.ndarray, K: np.ndarray,
             T_world_cam: np.ndarray, depth: np.ndarray, mask: np.ndarray | None, margin_m: float,
             min_open: float = 0.5) -> tuple[np.ndarray, np.ndarray] | None:
    """The drawn surface of a hollow object (a tray, a bowl) as an open shell, or None for a closed one.

    ``S``, ``N`` (S, 3): the closed surface's samples and outward normals at the goal (world), ``n`` the
    support's unit normal; ``T_view_goal`` (4, 4) moves the goal back to where the object view (camera
    ``T_world_cam``, ``depth`` (H, W) metres, object ``mask`` (H, W) bool or None) saw the object. Where the
    object camera looked through the top (the object it met on that ray lies more than ``margin_m`` under
    the top) at ``min_open`` of the top samples it saw, the object is hollow: its top is dropped, its walls
    get an inner side (the samples flipped inward), and the top comes back as the floor, at the base (the
    floor of a tray, a bowl or a mug is within a centimetre of it; a deep mug's is often not seen at all).
    The scene camera sees that floor and the far inner wall, not a lid at the rim. The shell is not convex:
    draw it with ``visible_shift(..., self_occluding=True)``."""
    cam = np.asarray(T_world_cam, float)
    top = N @ n > 0.9
    side = np.abs(N @ n) < 0.5
    S_view = transform_points(T_view_goal, S[top])
    inside, z, d = depth_at_points(S_view, K, cam, depth)
    if mask is not None:
        inside &= depth_at_points(S_view, K, cam, mask.astype(np.float32))[2] > 0
    seen = inside & (d > 0)
    # Where the camera's ray meets the object, in the goal frame: more than ``margin_m`` under the top there,
    # the camera looked into the object (a tissue box's tuft above its top is not an opening).
    rays = (S_view - cam[:3, 3]) / np.maximum(z, 1e-9)[:, None]
    P_hit = transform_points(np.linalg.inv(T_view_goal), cam[:3, 3] + rays * d[:, None])
    through = seen & ((S[top] - P_hit) @ n > margin_m)
    if seen.sum() < 10 or through.sum() < min_open * seen.sum():
        return None
    floor = S[top] - ((S[top] @ n) - float((S @ n).min()))[:, None] * n  # at the base: a tray's, a mug's
    P = np.concatenate([S[~top], S[side], floor])
    return P, np.concatenate([N[~top], -N[side], np.tile(n, (len(floor), 1))])


def nearest_first(P: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, shape: tuple[int, int],
                  cell_px: int = 4, tol_m: float = 0.01) -> np.ndarray:
    """(S,) bool: the points ``P`` (S, 3, world) not hidden behind others of them from the camera: within
    ``tol_m`` of the nearest point in their ``cell_px`` square of the image (H, W = ``shape``). Needed for
    a surface that is not convex (``open_top``): the tray's front wall hides part of its floor."""
    uv, z = pixels_from_points(transform_points(np.linalg.inv(np.asarray(T_world_cam, float)), P), K)
    H, W = shape
    cu = np.clip(np.floor(uv[:, 0] / cell_px), 0, (W - 1) // cell_px).astype(int)
    cv = np.clip(np.floor(uv[:, 1] / cell_px), 0, (H - 1) // cell_px).astype(int)
    cell = cv * (W // cell_px + 1) + cu
    nearest = np.full(cell.max() + 1, np.inf)
    np.minimum.at(nearest, cell, z)
    return z <= nearest[cell] + tol_m


def visible_shift(corners: np.ndarray, n: np.ndarray, P_gen: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                  scene_depth: np.ndarray, iterations: int = 2,
                  surface: tuple[np.ndarray, np.ndarray] | None = None, self_occluding: bool = False
                  ) -> np.ndarray:
    """(3,) in-plane shift (world metres, orthogonal to ``n``) that puts the centroid of the camera-visible
    surface of the box ``corners`` (8, 3) on the centroid of ``P_gen`` (M, 3); zeros when no part of the
    box would be visible. Visibility changes a little as the box moves, so it is recomputed
    ``iterations`` times. ``surface``: samples and normals ((S, 3), (S, 3), e.g. ``hull_surface``) drawn
    instead of the box's (``corners`` is then not used); ``self_occluding``: that surface is not convex
    (``open_top``), and its samples hidden behind its others are left out (``nearest_first``)."""
    B = plane_basis(n)
    shift = np.zeros(3)
    P0, N = box_surface(corners, n) if surface is None else surface
    c_gen = P_gen.mean(axis=0)
    for _ in range(iterations):
        P = P0 + shift
        vis = visible_samples(P, N, K, T_world_cam, scene_depth)
        if self_occluding and vis.any():
            vis[vis] = nearest_first(P[vis], K, T_world_cam, scene_depth.shape)
        if vis.sum() < 3:
            break
        d = c_gen - P[vis].mean(axis=0)
        shift = shift + (d @ B.T) @ B  # in the support plane only: the height is the footprint's
    return shift
