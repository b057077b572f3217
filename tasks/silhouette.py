"""Silhouette fit: slide the real object over its support plane until its outline matches the goal mask.

The footprint from the goal image's monocular depth puts the object a few centimetres off along the
camera rays (the depth model's warp), while the goal mask itself is sharp in the image. So the
placement is refined in the image: the real object's box (``box_outline``), resting on the support
plane, is projected into the scene camera, its convex hull is the predicted silhouette, and the in-plane
translation that maximises its IoU with the goal mask wins. Editors draw the object slightly larger
or smaller and turned (DESIGN.md section 8), so scale (about the object's base point on the plane)
and yaw are searched too, but only the translation is used: the real object keeps its own size and
its gripper orientation. Scene surfaces nearer the camera than the object hide part of its
silhouette in the goal image; such pixels are left out of both intersection and union.

Frames: points in world metres; ``T_world_cam`` the scene camera (OpenCV axes); pixels on the scene grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.geometry import inv_T, pixels_from_points, plane_basis, rotation_about_axis, transform_points

__all__ = ["SilhouetteFit", "box_outline", "with_base", "convex_hull", "hull_normals", "hull_outline", "min_area_rect",
           "fit_silhouette", "silhouette_iou"]


@dataclass(frozen=True)
class SilhouetteFit:
    shift: np.ndarray
    """(3,) world metres, in the support plane: move the object by this."""
    iou: float
    """IoU of the predicted silhouette with the goal mask at the optimum (visible pixels only)."""
    iou_start: float
    """The same at the starting placement (zero shift, scale 1, no turn)."""
    scale: float
    """Scale of the depicted object relative to the real one at the optimum (not applied)."""
    yaw_rad: float
    """Turn of the depicted object about the normal at the optimum (not applied)."""


class _Scorer:
    """IoU of the hull of projected points with a mask, inside a window around both (fast for many calls)."""

    def __init__(self, mask: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, scene_depth: np.ndarray):
        self.mask, self.K, self.T_cam_world, self.depth = mask, K, inv_T(T_world_cam), scene_depth
        ys, xs = np.nonzero(mask)
        self.box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)

    def __call__(self, P_world: np.ndarray) -> float:
        import cv2

        P = transform_points(self.T_cam_world, P_world)
        P = P[P[:, 2] > 1e-3]
        if len(P) < 3:
            return 0.0
        uv, _ = pixels_from_points(P, self.K)
        h, w = self.mask.shape
        x0 = int(max(min(self.box[0], np.floor(uv[:, 0].min())) - 2, 0))
        y0 = int(max(min(self.box[1], np.floor(uv[:, 1].min())) - 2, 0))
        x1 = int(min(max(self.box[2], np.ceil(uv[:, 0].max())) + 2, w))
        y1 = int(min(max(self.box[3], np.ceil(uv[:, 1].max())) + 2, h))
        if x1 <= x0 or y1 <= y0:
            return 0.0
        hull = cv2.convexHull(np.round(uv - [x0, y0]).astype(np.int32))
        pred = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(pred, hull, 1)
        pred = pred > 0
        m = self.mask[y0:y1, x0:x1]
        d = self.depth[y0:y1, x0:x1]
        # Scene surfaces clearly nearer than the object's nearest point hide it in the goal image.
        hidden = (d > 0) & (d < float(P[:, 2].min()) - 0.02) & ~m
        pred &= ~hidden
        union = np.count_nonzero(pred | m)
        return float(np.count_nonzero(pred & m) / union) if union else 0.0


def min_area_rect(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The minimum-area rectangle around the points ``Q`` (N, 2): its centre (2,), its axes as the rows of
    a (2, 2) rotation, and its sides (2,) along them."""
    import cv2

    (cx, cy), (w, h), deg = cv2.minAreaRect(np.asarray(Q).astype(np.float32))
    a = np.radians(deg)
    return np.array([cx, cy]), np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]), np.array([w, h])


def box_outline(P: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(8, 3) corners of the box around ``P`` (N, 3): its minimum-area rectangle in the plane of the unit
    normal ``n`` times its extent along ``n``.

    The object cloud is one-sided (seen from the object camera); the scene camera may see the other
    side, so the hull of the points themselves misses the near part of the outline. Its top is seen
    whole from above, so the box is a fair stand-in for a convex-ish object's silhouette."""
    import cv2

    B = plane_basis(n)
    rect = cv2.minAreaRect((P @ B.T).astype(np.float32))
    corners = cv2.boxPoints(rect).astype(np.float64) @ B
    z = P @ n
    return np.array([c + h * n for c in corners for h in (z.min(), z.max())])


def with_base(P: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(2N, 3) ``P`` (N, 3) and ``P`` dropped along the unit normal ``n`` onto its lowest level: the solid
    a prism-like object seen from one side and above stands for."""
    z = P @ n
    return np.concatenate([P, P - (z - z.min())[:, None] * n])


def convex_hull(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (M, 3) and triangles (F, 3) int of the convex hull of ``Q`` (N, 3); RuntimeError for a
    flat or collinear set."""
    import open3d as o3d

    Q = np.asarray(Q, np.float64)
    if len(Q) < 4 or np.linalg.svd(Q - Q.mean(axis=0), compute_uv=False)[2] < 1e-9:
        raise RuntimeError(f"convex hull of {len(Q)} points: the set is flat or collinear")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(Q))
    try:
        mesh, _ = cloud.compute_convex_hull()
    except RuntimeError:
        # Many coplanar points (a cloud dropped onto its base) can fail qhull's precision checks; joggling
        # the input by ~1e-11 m gets a hull that is the same to well under any tolerance here.
        mesh, _ = cloud.compute_convex_hull(joggle_inputs=True)
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def hull_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(F, 3) outward unit normals of the triangles ``F`` (F, 3) int of the convex hull with vertices ``V``
    (M, 3) (``convex_hull``'s answer; its triangles' winding is not relied on)."""
    T = V[F]
    N = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-15)
    return np.where(np.einsum("ij,ij->i", N, T.mean(axis=1) - V.mean(axis=0))[:, None] < 0, -N, N)


def hull_outline(P: np.ndarray, n: np.ndarray, inflate_m: float = 0.0, drop: bool = True) -> np.ndarray:
    """(M, 3) vertices of the convex hull of ``P`` (N, 3) and of ``P`` dropped along the unit normal ``n``
    onto its lowest level, each pushed ``inflate_m`` away from the hull's centre: a closer stand-in for the
    object's silhouette than ``box_outline`` (a cylinder's is a cylinder's, not its bounding box's).

    The object camera saw the object's top whole and one side: dropping the cloud onto the base the
    object stands on completes the far side for any prism-like object. Voxel-downsampled points lie up to
    half a voxel inside the surface, hence ``inflate_m``. ``drop=False``: the hull of ``P`` alone, for a
    cloud that already holds its far side and its base (a completed round object: dropped, a bowl's rim
    would widen its base). A degenerate cloud (flat or collinear) falls back to ``box_outline``."""
    try:
        V, _ = convex_hull(with_base(P, n) if drop else P)
    except RuntimeError:  # qhull refuses a flat or collinear set
        return box_outline(P, n)
    if len(V) < 4:
        return box_outline(P, n)
    D = V - V.mean(axis=0)
    return V + inflate_m * D / np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-12)


def silhouette_iou(P_world: np.ndarray, mask: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                   scene_depth: np.ndarray) -> float:
    """IoU of the convex hull of ``P_world`` (N, 3) projected into the camera with ``mask`` (H, W) bool."""
    return _Scorer(mask, K, T_world_cam, scene_depth)(P_world)


def fit_silhouette(P_goal: np.ndarray, base: np.ndarray, n: np.ndarray, mask: np.ndarray, K: np.ndarray,
                   T_world_cam: np.ndarray, scene_depth: np.ndarray, search_m: float = 0.06,
                   scales: tuple[float, ...] = (0.8, 0.9, 1.0, 1.1, 1.2),
                   yaws_deg: tuple[float, ...] = (-10.0, -5.0, 0.0, 5.0, 10.0), max_points: int = 600) -> SilhouetteFit:
    """The in-plane shift of ``P_goal`` that best matches ``mask``; see the module docstring.

    Coarse to fine: a 1 cm grid over +-``search_m`` at scale 1, then scale x yaw x a 5 mm grid around
    the best, then a 2 mm grid. Deterministic.

    Args:
        P_goal: (N, 3) world metres, the real object resting on the plane.
        base: (3,) its base point on the plane (scale and yaw are about it).
        n: (3,) unit support normal.
        mask: (H, W) bool goal mask on the scene grid; K (3, 3); T_world_cam (4, 4) scene camera;
            scene_depth (H, W) metres (0 = invalid).
    """
    if len(P_goal) > max_points:  # the hull needs the outline, not every point
        P_goal = P_goal[np.linspace(0, len(P_goal) - 1, max_points).astype(int)]
    score = _Scorer(mask, K, T_world_cam, scene_depth)
    e1, e2 = plane_basis(n)
    rel = P_goal - base
    poses = {}

    def shaped(s: float, yaw: float) -> np.ndarray:
        key = (s, yaw)
        if key not in poses:
            poses[key] = base + s * rel @ rotation_about_axis(n, np.radians(yaw)).T
        return poses[key]

    def best_on_grid(P: np.ndarray, centre: np.ndarray, half: float, step: float) -> tuple[float, np.ndarray]:
        k = np.arange(-half, half + 1e-9, step)
        best = (-1.0, centre)
        for a in k:
            for b in k:
                t = centre + a * e1 + b * e2
                v = score(P + t)
                if v > best[0]:
                    best = (v, t)
        return best

    iou0 = score(P_goal)
    iou, t = best_on_grid(shaped(1.0, 0.0), np.zeros(3), search_m, 0.01)
    s_best, yaw_best = 1.0, 0.0
    for s in scales:
        for yaw in yaws_deg:
            v, tt = best_on_grid(shaped(s, yaw), t, 0.01, 0.005)
            if v > iou:
                iou, t, s_best, yaw_best = v, tt, s, yaw
    v, tt = best_on_grid(shaped(s_best, yaw_best), t, 0.004, 0.002)
    if v > iou:
        iou, t = v, tt
    return SilhouetteFit(shift=t, iou=float(iou), iou_start=float(iou0), scale=float(s_best),
                         yaw_rad=float(np.radians(yaw_best)))
