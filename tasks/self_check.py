"""Does a placement explain the evidence? The checks ``place_object`` judges before it hands a pose on.

A placement is the real object set on a support plane; the goal mask is where the editor drew the object
in the scene camera's image. Each check compares the two in the scene camera (K, ``T_world_cam``, the
scene depth for what hides the object), with the placed object's outline projected at its real size:

- ``outline_iou``: IoU of the projected outline with the goal mask (the fit's own figure). Low: the
  placement is not where the image shows the object.
- ``mask_scale``: sqrt(mask area / projected outline area), the size the mask implies the editor drew the
  object at. Editors draw the object up to ~1.4 times too large; far beyond that the mask holds more than
  the object (a neighbour it merged with, a recoloured box taken for the object) and the placement rests
  on a guess about which part is the object.
- ``unexplained_part``: the largest connected part of the goal mask the outline hardly covers, over the
  outline's area. An object-sized second blob means two objects look like the placed one: ambiguous.
- ``base_offset_m``: the goal mask's lowest point and the outline's, each cast onto the support plane,
  apart along the line of sight (+: the placement is farther from the camera than the mask's base). The
  lowest point of an object standing on a plane, seen from above, is its base's nearest edge, so this
  measures the distance from the camera directly, independent of the aligned depth. Checked only where
  the scene depth shows the support just under the mask (the base is visible); NaN where it is hidden.
- ``occupied_share``: of the goal mask's pixels on the placed object, the share where the scene depth is
  nearer than the object's front: the scene, seen before the placement, already holds something there, so
  the image cannot show the object there (``occupied_share``).

``confidence`` is the smallest margin of the checks to their limits, each scaled to [0, 1] (1: the
evidence agrees exactly; 0: at a limit). Frames: world z up, metres; pixels on the scene grid.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import inv_T, pixels_from_points, transform_points

__all__ = ["projected_outline", "lowest_point", "ray_on_plane", "base_offset", "placement_checks", "judge"]


def projected_outline(P_world: np.ndarray, shape: tuple[int, int], K: np.ndarray, T_world_cam: np.ndarray,
                      depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: the convex hull of ``P_world`` (N, 3) projected into the camera, less the pixels where the
    scene ``depth`` (H, W) is clearly nearer than the object's nearest point (they hide it), unless in ``mask``."""
    import cv2

    P = transform_points(inv_T(T_world_cam), P_world)
    P = P[P[:, 2] > 1e-3]
    pred = np.zeros(shape, np.uint8)
    if len(P) < 3:
        return pred > 0
    uv, _ = pixels_from_points(P, K)
    cv2.fillConvexPoly(pred, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    hidden = (depth > 0) & (depth < float(P[:, 2].min()) - 0.02)
    if mask is not None:
        hidden &= ~mask
    return (pred > 0) & ~hidden


def lowest_point(region: np.ndarray) -> tuple[float, float] | None:
    """(u, v) pixel of the lowest part of ``region`` (H, W) bool: the median column of its bottom-most row,
    and that row; None when empty."""
    ys, xs = np.nonzero(region)
    if len(ys) == 0:
        return None
    v = int(ys.max())
    return float(np.median(xs[ys == v])), float(v)


def ray_on_plane(uv: tuple[float, float], n: np.ndarray, h: float, K: np.ndarray, T_world_cam: np.ndarray
                 ) -> np.ndarray | None:
    """(3,) world point where the camera ray through pixel ``uv`` (its centre) meets the plane ``n . p = h``
    in front of the camera; None when it does not."""
    d = T_world_cam[:3, :3] @ np.linalg.solve(K, np.array([uv[0] + 0.5, uv[1] + 0.5, 1.0]))
    o = T_world_cam[:3, 3]
    denom = float(n @ d)
    if abs(denom) < 1e-9:
        return None
    t = (h - float(n @ o)) / denom
    return o + t * d if t > 0 else None


def base_offset(mask: np.ndarray, outline: np.ndarray, n: np.ndarray, h: float, K: np.ndarray,
                T_world_cam: np.ndarray, depth: np.ndarray, probe_px: tuple[int, int] = (2, 8),
                plane_tol_m: float = 0.025, min_seen: float = 0.5) -> float:
    """Along-sight distance (m, +: farther) from the goal ``mask``'s lowest point to the projected ``outline``'s,
    both cast onto the support plane ``n . p = h``; NaN where the base is not visible.

    Visible means: of the scene pixels ``probe_px`` rows under the mask's lowest point (5 columns wide), at
    least ``min_seen`` back-project within ``plane_tol_m`` of the plane (the support itself is seen there,
    not an occluder in front of the object or the floor beyond a board's edge)."""
    lo_m, lo_p = lowest_point(mask), lowest_point(outline)
    if lo_m is None or lo_p is None:
        return float("nan")
    H, W = depth.shape
    u, v = int(lo_m[0]), int(lo_m[1])
    rows = np.arange(v + probe_px[0], min(v + probe_px[1] + 1, H))
    cols = np.arange(max(u - 2, 0), min(u + 3, W))
    if len(rows) == 0 or len(cols) == 0:
        return float("nan")
    uu, vv = np.meshgrid(cols, rows)
    z = depth[vv, uu].astype(np.float64)
    ok = z > 0
    if not ok.any():
        return float("nan")
    rays = np.linalg.solve(K, np.stack([uu[ok] + 0.5, vv[ok] + 0.5, np.ones(int(ok.sum()))]))
    X = (T_world_cam[:3, :3] @ (rays * z[ok])).T + T_world_cam[:3, 3]
    if np.mean(np.abs(X @ n - h) < plane_tol_m) * ok.mean() < min_seen:
        return float("nan")
    a, b = ray_on_plane(lo_m, n, h, K, T_world_cam), ray_on_plane(lo_p, n, h, K, T_world_cam)
    if a is None or b is None:
        return float("nan")
    r = a - T_world_cam[:3, 3]
    r = r - (r @ n) * n
    if np.linalg.norm(r) < 1e-9:  # looking straight down: no along direction, the IoU judges alone
        return float("nan")
    return float((b - a) @ r / np.linalg.norm(r))


def occupied_share(P_outline: np.ndarray, mask: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                   depth: np.ndarray, margin_m: float = 0.03, margin_rel: float = 0.02, max_rays: int = 3000,
                   min_hits: int = 20) -> float:
    """Share of the goal ``mask``'s pixels on the placed object (the rays through them meet the convex hull of
    ``P_outline`` (N, 3) world) where the scene depth is nearer than the object's front by more than
    ``margin_m + margin_rel * depth``: the scene, seen before the placement, already holds something in front of
    or inside the placed object there, so the image cannot show the object there (a mask on an existing object the
    editor recoloured; a placement pushed behind it). NaN with fewer than ``min_hits`` such pixels."""
    from tasks.silhouette import convex_hull, hull_normals

    try:
        V, F = convex_hull(P_outline)
    except RuntimeError:
        return float("nan")
    N = hull_normals(V, F)
    c = np.einsum("ij,ij->i", N, V[F[:, 0]])  # faces: N . p = c, outward
    vs, us = np.nonzero(mask & (depth > 0))
    if len(vs) > max_rays:
        keep = np.linspace(0, len(vs) - 1, max_rays).astype(int)
        vs, us = vs[keep], us[keep]
    # Rays with camera z = 1, in the world: the ray parameter is the camera z-depth.
    d = (np.stack([(us - K[0, 2]) / K[0, 0], (vs - K[1, 2]) / K[1, 1], np.ones(len(us))], 1)
         @ T_world_cam[:3, :3].T)
    o = T_world_cam[:3, 3]
    denom = d @ N.T  # (P, F)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c - N @ o)[None, :] / denom
    t_in = np.where(denom < 0, t, -np.inf).max(axis=1)
    t_out = np.where(denom > 0, t, np.inf).min(axis=1)
    hit = (t_in <= t_out) & (t_in > 0)
    if hit.sum() < min_hits:
        return float("nan")
    z_scene = depth[vs[hit], us[hit]].astype(np.float64)
    return float(np.mean(z_scene < t_in[hit] - (margin_m + margin_rel * t_in[hit])))


def placement_checks(P_outline: np.ndarray, n: np.ndarray, h: float, mask: np.ndarray, K: np.ndarray,
                     T_world_cam: np.ndarray, depth: np.ndarray, outline_iou: float,
                     explained_below: float = 0.25) -> dict[str, float]:
    """The checks' values (module docstring) for the placed object's outline points ``P_outline`` (N, 3) on
    the plane ``n . p = h`` against the goal ``mask`` (H, W) bool. A part of the mask counts as unexplained
    when the outline covers less than ``explained_below`` of it."""
    import cv2

    pred = projected_outline(P_outline, mask.shape, K, T_world_cam, depth, mask)
    area = max(int(pred.sum()), 1)
    # What the outline leaves of the mask, less its rim (the editor's size error, the mask's blur): opened by a
    # disc a quarter of the outline's smaller side, only object-like parts remain.
    ys, xs = np.nonzero(pred)
    side = min(np.ptp(ys), np.ptp(xs)) + 1 if len(ys) else 4
    r = max(2, int(round(0.25 * side)))
    rest = mask & ~(cv2.dilate(pred.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)
    rest = cv2.morphologyEx(rest.astype(np.uint8), cv2.MORPH_OPEN,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    k, _, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    unexplained = int(stats[1:, cv2.CC_STAT_AREA].max()) if k > 1 else 0
    n_parts = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)[0] - 1
    return {"outline_iou": float(outline_iou), "mask_scale": float(np.sqrt(mask.sum() / area)),
            "unexplained_part": unexplained / area, "mask_parts": float(n_parts),
            "base_offset_m": base_offset(mask, pred, n, h, K, T_world_cam, depth),
            "occupied_share": occupied_share(P_outline, mask, K, T_world_cam, depth)}


def judge(checks: dict[str, float], min_outline_iou: float, max_mask_scale: float, max_unexplained_part: float,
          max_base_offset_m: float, max_occupied_share: float = 1.0, min_mask_scale: float = 0.0
          ) -> tuple[float, list[str]]:
    """(confidence, failures): the smallest margin to a limit in [0, 1], and one phrase per check past its
    limit (with its value). NaN values are not judged."""
    c = checks
    margins = {
        "outline_iou": ((c["outline_iou"] - min_outline_iou) / max(1 - min_outline_iou, 1e-9),
                        f"outline IoU with the goal mask {c['outline_iou']:.2f} < {min_outline_iou:.2f}"),
        "mask_scale": (1 - (c["mask_scale"] - 1) / max(max_mask_scale - 1, 1e-9),
                       f"the goal mask is {c['mask_scale']:.2f} times the object's size > {max_mask_scale:.2f}"),
        "mask_scale_low": ((c["mask_scale"] - min_mask_scale) / max(1 - min_mask_scale, 1e-9),
                           f"the goal mask is only {c['mask_scale']:.2f} times the object's size < "
                           f"{min_mask_scale:.2f}: it holds a part of the object, and which part is open"),
        "unexplained_part": (1 - c["unexplained_part"] / max(max_unexplained_part, 1e-9),
                             f"a part of the goal mask {c['unexplained_part']:.2f} times the object's area lies "
                             f"outside it (a second look-alike, or not the object) > {max_unexplained_part:.2f}"),
        "base_offset_m": (1 - abs(c["base_offset_m"]) / max(max_base_offset_m, 1e-9),
                          f"the goal mask's base is {100 * c['base_offset_m']:+.1f} cm along the line of sight from "
                          f"the placed object's (limit {100 * max_base_offset_m:.1f} cm)"),
        "occupied_share": (1 - c.get("occupied_share", np.nan) / max(max_occupied_share, 1e-9),
                           f"at {100 * c.get('occupied_share', np.nan):.0f} % of the goal mask on the placed object "
                           f"the scene already holds something nearer (limit {100 * max_occupied_share:.0f} %): the "
                           f"mask is on an existing object, or the placement lies behind one"),
    }
    judged = {k: m for k, m in margins.items() if np.isfinite(c.get(k.removesuffix("_low"), np.nan))}
    confidence = float(np.clip(min((m for m, _ in judged.values()), default=1.0), 0.0, 1.0))
    return confidence, [why for m, why in judged.values() if m < 0]
