"""Completing the one-sided object cloud of a mirror-symmetric object (used by ``place_object``).

The object view sees the object from one side and above. Dropping the cloud onto its base completes a
prism (a box's far faces lie under its seen top), but not an object whose far part the near part hides:
a toy car's cabin hides the far strip of its body and its far wheels (realistic seed 0, after lift_clouds'
fill: the car's cloud ends 4.6-18.8 mm short of its far side, and the centre of its rectangle lies 3.8 mm
towards the object camera on average; once the editor draws the car turned by a right angle, that offset
lies across the goal image's line of sight).

Most made objects are mirror-symmetric about a vertical plane along one of their axes, and the parts seen
whole (a car's cabin top, a box's top) fix where that plane is. So, for each axis of the cloud's
minimum-area rectangle in the horizontal plane:

1. **Plane**: mirror the cloud about vertical planes across that axis, offset in 1 mm steps around the
   rectangle's centre, and keep the offset at which the mirrored points lie nearest the cloud (their
   distances truncated at ``tol_m``, averaged): the parts seen whole overlap themselves only about the
   true plane.
2. **Symmetric?** That share must reach ``min_overlap``, and the mirrored points must not lie where the
   object view saw something else (``complete_shape.view_allows``: the camera sees past them, or they
   fall off the object's mask with nothing nearer): at most ``max_contradicted`` of those it checks. An
   object that is not symmetric about that plane (a mug's handle side, an L-bracket across its upright)
   fails one test or the other.
3. The mirrored points more than ``min_gain_m`` outside the hull of the cloud and of the cloud dropped onto
   its base (what the placement's models hold already) are the completion, when there are at least
   ``min_new_points`` of them: the unseen side. A tray or a box seen from above gets nothing.

Frames: world metres, z up (the object view is world-aligned); ``T_world_cam`` the object camera.
"""

from __future__ import annotations

import numpy as np

from tasks.complete_shape import view_allows
from tasks.silhouette import convex_hull, hull_normals, min_area_rect, with_base

__all__ = ["mirror_completion"]


def _nearest_distances(Q: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(M,) distance of each point of ``Q`` (M, 3) to the nearest of ``P`` (N, 3)."""
    import open3d as o3d

    pq = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(Q, np.float64)))
    return np.asarray(pq.compute_point_cloud_distance(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))))


def _outside(Q: np.ndarray, hull: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(M,) how far each point of ``Q`` (M, 3) lies outside the convex hull (vertices, triangles), metres
    (<= 0 inside): the largest signed distance to the planes of its faces."""
    V, F = hull
    N, A = hull_normals(V, F), V[F[:, 0]]
    return (Q @ N.T - np.einsum("ij,ij->i", N, A)[None]).max(axis=1)


def mirror_completion(P: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, depth: np.ndarray,
                      mask: np.ndarray | None = None, *, tol_m: float = 0.004, search_frac: float = 0.3,
                      step_m: float = 0.001, min_overlap: float = 0.5, free_space_m: float = 0.01,
                      max_contradicted: float = 0.1, mask_grow_px: int = 2, min_gain_m: float = 0.005,
                      min_new_points: int = 10) -> np.ndarray:
    """Points (M, 3) that complete the object cloud ``P`` (N, 3, world, object view) by its mirror images
    about the symmetry planes found (see the module docstring); (0, 3) when none is found. The object view:
    camera ``K``, ``T_world_cam``, ``depth`` (H, W) metres, the object's ``mask`` (H, W) bool or None, grown
    by ``mask_grow_px`` for its blurred edge. Offsets are searched over ``search_frac`` of the rectangle's
    side each way."""
    P = np.asarray(P, np.float64)
    none = np.zeros((0, 3))
    if len(P) < 20:
        return none
    c, axes, sides = min_area_rect(P[:, :2])
    try:
        hull = convex_hull(with_base(P, np.array([0.0, 0.0, 1.0])))
    except RuntimeError:  # a flat cloud (a sheet lying on the support): nothing to mirror
        return none
    allows = view_allows(K, T_world_cam, depth, mask, free_space_m, max_contradicted, mask_grow_px)
    added = []
    for axis, side in zip(axes, sides):
        proj = (P[:, :2] - c) @ axis
        best = (np.inf, None, 0.0)
        for s in np.arange(-search_frac * side, search_frac * side + 1e-9, step_m):
            Q = P.copy()
            Q[:, :2] -= 2.0 * (proj - s)[:, None] * axis
            d = _nearest_distances(Q, P)
            # The mean truncated distance, not the share within tol_m: that share is flat over the offsets
            # within about tol_m of the plane, and its first maximum lies off it.
            cost = float(np.minimum(d, tol_m).mean())
            if cost < best[0]:
                best = (cost, Q, float(np.mean(d < tol_m)))
        _, Q, overlap = best
        if Q is None or overlap < min_overlap:
            continue
        new = Q[_outside(Q, hull) > min_gain_m]
        if len(new) < min_new_points:  # nothing the seen side and the drop onto the base do not hold already
            continue
        if allows(new):
            added.append(new)
    return np.concatenate(added) if added else none
