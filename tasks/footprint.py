"""``footprint``: where the placed object touches its support (paper section III-C).

The generated object's geometry is not the real one, but it stands at the right place. Its lowest
points (a height band above its robust minimum, world z) are contact candidates. For each, support
points of ``P_world`` are searched within a horizontal and vertical tolerance, keeping only points
whose normal is close to +z (a surface something can stand on). A robust plane through the matched
support gives the normal and height (level unless enough points show a tilt:
``min_tilted_support_points``). The dense footprint is the support surface under the generated object's
xy hull: ``P_world`` shows the scene *before* placement, so that surface is visible there.

The monocular depth may still be off in scale near the object (a few per cent of a few metres), so
its lowest points can float above or sink below the support by more than the search tolerance. The
error lies along the camera rays: when nothing matches, ``P_obj_gen`` is rescaled about the scene
camera's centre (``max_depth_rescale``) onto the up-facing support height that then supports most
candidates, and the match is redone; the factor is reported. Among the heights a rescale can reach,
the smallest change wins among those supporting nearly as many candidates as the best one.

A support the scene camera looks at edge-on or from below (a top shelf at or above eye height) leaves no
up-facing points in ``P_world``, and there the rescale is ill-posed (the rays run along the support).
When nothing matches and the view of the candidates' height is that flat (``grazing_view_deg``) or
from below, the candidates themselves give the support plane: along near-level rays a depth error
moves points sideways, so their height is the evidence least affected by it.

An object standing behind a nearer one (a box in front of it in the scene view) shows only its upper
part, so its lowest visible points float above its support. When nothing matches and the scene depth
just below the candidates is nearer than they are, the support is the highest up-facing surface below
them (``occluded_*``), not a rescale of the depth onto something else.

The height test (``check_heights``) measures a generated object that reads too tall again without its
points next to a nearer part of the goal image (``Clouds.gen_occluded``): the monocular depth blurred across
that edge pulls them towards the occluder and so only lifts them (a ring behind a can, seen above its lid).
A reading far too low stands for an object that is mostly low seen from above (an L-bracket whose plate
the mask holds, its upright missed).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from artifacts.grounding import Clouds, ContactFootprint
from artifacts.inputs import TaskInputs
from tasks.config_grounding import FootprintConfig
from tasks.errors import GroundingInconsistent, NoSupportFound
from tasks.overlays import footprint_overlay
from tasks.self_check import ray_on_plane
from tasks.support_from_mask import support_at_pixel, support_under_mask

__all__ = ["footprint", "footprint_without_depth", "contact_candidates", "fit_plane_robust", "inside_convex_hull_xy",
           "check_heights", "low_top_share", "rescale_along_rays", "view_elevation_deg"]


def contact_candidates(P_gen: np.ndarray, cfg: FootprintConfig) -> np.ndarray:
    """Lowest points (C, 3) of ``P_gen`` (M, 3) world metres: within ``contact_band_m`` of its low percentile."""
    z_low = float(np.percentile(P_gen[:, 2], cfg.low_percentile))
    return P_gen[P_gen[:, 2] <= z_low + cfg.contact_band_m]


def _match_support(cands: np.ndarray, P_sup: np.ndarray, cfg: FootprintConfig) -> tuple[np.ndarray, np.ndarray]:
    """Support points matched by any candidate (S,) bool and candidates with a match (C,) bool."""
    matched = np.zeros(len(P_sup), bool)
    has = np.zeros(len(cands), bool)
    reach = np.array([cfg.search_xy_m, cfg.search_xy_m, cfg.search_dz_m])
    for k in range(0, len(cands), 256):  # chunks bound the (C, S) distance matrices
        c = cands[k:k + 256]
        # Only the support points in the chunk's box grown by the search reach can match: the exact test
        # below on those alone (the support cloud is most of the scene, a chunk a few centimetres).
        idx = np.flatnonzero(np.all((P_sup >= c.min(axis=0) - reach) & (P_sup <= c.max(axis=0) + reach), axis=1))
        if len(idx) == 0:
            continue
        S = P_sup[idx]
        dxy = np.linalg.norm(c[:, None, :2] - S[None, :, :2], axis=-1)
        near = (dxy < cfg.search_xy_m) & (np.abs(c[:, None, 2] - S[None, :, 2]) < cfg.search_dz_m)
        matched[idx] |= near.any(axis=0)
        has[k:k + 256] = near.any(axis=1)
    return matched, has


def fit_plane_robust(P: np.ndarray, dist_m: float, max_tilt_deg: float, rng: np.random.Generator,
                     iterations: int = 200, min_tilted_points: int = 0) -> tuple[np.ndarray, float, np.ndarray]:
    """RANSAC plane through ``P`` (N, 3) with normal within ``max_tilt_deg`` of +z, refined on its inliers.
    A tilted plane with fewer than ``min_tilted_points`` inliers gives way to the level plane at their median
    height: through a handful of noisy points some tilted plane always fits (seven points of a box top
    under a sensor's centimetre of noise gave 23 degrees), and a level support is the likely one.

    Returns the unit normal n (3,) pointing up, the height h (median of n . p over inliers: p on the
    plane satisfy n . p = h) and the inlier mask (N,).
    """
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    best, best_count = (np.array([0.0, 0.0, 1.0]), float(np.median(P[:, 2]))), -1
    if len(P) >= 3:
        idx = rng.integers(0, len(P), (iterations, 3))
        n = np.cross(P[idx[:, 1]] - P[idx[:, 0]], P[idx[:, 2]] - P[idx[:, 0]])
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-12
        n[ok] /= norm[ok, None]
        n *= np.sign(n[:, 2:3] + 1e-12)
        for i in np.flatnonzero(ok & (n[:, 2] >= cos_tilt)):
            h = float(n[i] @ P[idx[i, 0]])
            count = int(np.count_nonzero(np.abs(P @ n[i] - h) < dist_m))
            if count > best_count:
                best, best_count = (n[i], h), count
    # A horizontal plane at the median height competes too: it wins on flat, noisy support.
    flat_h = float(np.median(P[:, 2]))
    if np.count_nonzero(np.abs(P[:, 2] - flat_h) < dist_m) > best_count:
        best = (np.array([0.0, 0.0, 1.0]), flat_h)
    n, h = best
    inl = np.abs(P @ n - h) < dist_m
    if inl.sum() >= 3:
        c = P[inl].mean(axis=0)
        n_ref = np.linalg.svd(P[inl] - c, full_matrices=False)[2][-1]
        n_ref *= np.sign(n_ref[2] + 1e-12)
        if n_ref[2] >= cos_tilt:
            n = n_ref
        inl = np.abs(P @ n - float(np.median(P[inl] @ n))) < dist_m
    if n[2] < 1.0 and inl.sum() < min_tilted_points:
        z_level = float(np.median(P[inl, 2] if inl.any() else P[:, 2]))
        n, inl = np.array([0.0, 0.0, 1.0]), np.abs(P[:, 2] - z_level) < dist_m
    return n, float(np.median(P[inl] @ n)) if inl.any() else h, inl


def inside_convex_hull_xy(P: np.ndarray, Q: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """(N,) bool: points ``P`` (N, 3) whose xy lies in the convex hull of ``Q``'s xy (M, 3), grown by ``margin_m``."""
    import cv2

    hull = cv2.convexHull(Q[:, :2].astype(np.float32)).reshape(-1, 2).astype(np.float64)
    if len(hull) < 3:
        return np.linalg.norm(P[:, None, :2] - Q[None, :, :2], axis=-1).min(axis=1) <= margin_m
    # Make it counter-clockwise, then inside == left of (or within margin of) every edge.
    area = np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    if area < 0:
        hull = hull[::-1]
    a, e = hull, np.roll(hull, -1, axis=0) - hull
    e_len = np.linalg.norm(e, axis=1)
    rel = P[:, None, :2] - a[None]
    cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
    return np.all(cross >= -margin_m * e_len[None], axis=1)


def check_heights(P_obj: np.ndarray, P_gen: np.ndarray, n: np.ndarray, h: float, cfg: FootprintConfig,
                  occluded: np.ndarray | None = None) -> float:
    """Ratio of the generated object's height above the support plane (n, h) to the real object's height;
    raise ``GroundingInconsistent`` outside ``cfg.height_ratio_range``.

    The real object stands upright in the object view (world z up) and keeps that orientation in the
    gripper and at the goal (orientation consistency), so the two heights are comparable. A ratio above
    the range is measured again without the points ``occluded`` (M,) bool flags (``Clouds.gen_occluded``)
    while at least ``occluder_min_kept`` of ``P_gen`` (M, 3) remains. A ratio below the range stands when the
    object is mostly low seen from above (``low_top_share`` of its top within ``low_top_tol_m`` of the reading
    at least ``low_top_min_share``): the mask then holds what is most of the object, an L-bracket's plate, and
    missed a thin part standing above it (its upright, shaded like a cast shadow). On a can or a box the
    camera sees the top above all, so a mask that reads that low there is not on the object."""
    lo_z, hi_z = np.percentile(P_obj[:, 2], [2, 98])
    h_real = float(hi_z - lo_z)
    h_div = max(h_real, 1e-3)  # a flat object: no division by zero
    lo, hi = cfg.height_ratio_range

    def height(P: np.ndarray) -> float:
        # The top is a small part of what the scene camera sees of some objects (an L-bracket's upright seen
        # edge-on above its plate): a high percentile, the cleaned cloud has few outliers.
        return float(np.percentile(P @ n, 99) - h)

    h_gen, note = height(P_gen), ""
    if (h_gen / h_div > hi and occluded is not None and occluded.any()
            and (~occluded).mean() >= cfg.occluder_min_kept):
        h_gen = height(P_gen[~occluded])
        note = f", without the {int(occluded.sum())} of {len(P_gen)} points next to a nearer part"
    ratio = h_gen / h_div
    if ratio < lo and h_gen > 0 and cfg.low_top_tol_m > 0 and (
            low_top_share(P_obj, h_gen + cfg.low_top_tol_m, cfg.low_top_cell_m) >= cfg.low_top_min_share):
        return ratio  # the mask saw the low part that is most of the object seen from above (the plate)
    if not lo <= ratio <= hi:
        raise GroundingInconsistent(
            f"the object in the goal image stands {h_gen * 100:.1f} cm above its support but the real object is "
            f"{h_real * 100:.1f} cm tall (ratio {ratio:.2f}, allowed {lo}-{hi}{note}): the goal mask or the "
            f"object-view mask is not the object")
    return ratio


def low_top_share(P_obj: np.ndarray, h: float, cell_m: float) -> float:
    """Share of the real object's footprint whose top, seen from above, stands at most ``h`` above its base:
    ``P_obj`` (N, 3) world metres (upright, z up) binned in world-xy cells of ``cell_m``, each cell's
    highest point against the object's base (2nd percentile of z). An L-bracket's plate: about 0.9; a can,
    a box: about 0."""
    z = P_obj[:, 2] - np.percentile(P_obj[:, 2], 2)
    _, cell = np.unique(np.floor(P_obj[:, :2] / cell_m).astype(np.int64), axis=0, return_inverse=True)
    top = np.full(int(cell.max()) + 1, -np.inf)
    np.maximum.at(top, cell.ravel(), z)
    return float((top <= h).mean())


def rescale_along_rays(P_gen: np.ndarray, o: np.ndarray, P_sup: np.ndarray, cfg: FootprintConfig
                       ) -> tuple[np.ndarray, float] | None:
    """``P_gen`` (M, 3) scaled about the camera centre ``o`` (3,) by the factor in [1/r, r]
    (r = ``cfg.max_depth_rescale``) that puts its lowest points on an up-facing support height of
    ``P_sup`` (S, 3) supporting the most candidates there; None when no height does."""
    z_low = float(np.percentile(P_gen[:, 2], cfg.low_percentile))
    if abs(z_low - o[2]) < 1e-6:
        return None
    hist, edges = np.histogram(P_sup[:, 2], bins=np.arange(P_sup[:, 2].min() - 0.01, P_sup[:, 2].max() + 0.02, 0.01))
    tried = []  # (supported candidates, factor, rescaled cloud)
    for i in np.flatnonzero(hist >= cfg.min_support_points):
        z_s = 0.5 * (edges[i] + edges[i + 1])
        t = (z_s - o[2]) / (z_low - o[2])  # the lowest point moves along its ray to height z_s
        if not 1.0 / cfg.max_depth_rescale <= t <= cfg.max_depth_rescale:
            continue
        P_t = o + t * (P_gen - o)
        _, has = _match_support(contact_candidates(P_t, cfg), P_sup, cfg)
        tried.append((int(has.sum()), float(t), P_t))
    most = max((n for n, _, _ in tried), default=0)
    if most == 0:
        return None
    # Supports reached by a smaller change are likelier (the depth's scale error is a few per cent); a
    # box top reached by a larger one must not win over the table for a few candidates more.
    _, t, P_t = min((c for c in tried if c[0] >= cfg.rescale_keep_fraction * most), key=lambda c: abs(np.log(c[1])))
    return P_t, t


def view_elevation_deg(o: np.ndarray, P: np.ndarray) -> float:
    """Elevation (degrees) at which a camera at ``o`` (3,) looks down (or up) at the centroid of ``P`` (N, 3)."""
    d = P.mean(axis=0) - o
    return float(np.degrees(np.arcsin(abs(d[2]) / max(np.linalg.norm(d), 1e-9))))


def footprint(clouds: Clouds, task: TaskInputs | None, cfg: FootprintConfig) -> ContactFootprint:
    """Contact footprint of the placed object; raise ``NoSupportFound`` when no support surface matches.

    ``task`` gives the scene camera for the depth-rescale fallback (None: no fallback)."""
    fp = _footprint(clouds, task, cfg)
    return fp if task is None else dataclasses.replace(fp, overlay=footprint_overlay(fp, task))


def _footprint(clouds: Clouds, task: TaskInputs | None, cfg: FootprintConfig) -> ContactFootprint:
    P_gen, P_world, N_world = clouds.P_obj_gen, clouds.P_world, clouds.N_world
    if len(P_gen) == 0 and task is not None and (task.goal_point is not None or clouds.goal_mask is not None):
        return footprint_without_depth(clouds, task, cfg)
    if len(P_gen) == 0 or len(P_world) == 0:
        raise NoSupportFound(f"empty cloud (P_obj_gen {len(P_gen)} points, P_world {len(P_world)} points)")
    cands = contact_candidates(P_gen, cfg)
    up = N_world[:, 2] >= np.cos(np.radians(cfg.normal_tol_deg))
    P_sup = P_world[up]
    matched, has = _match_support(cands, P_sup, cfg)
    rescale, source = 1.0, "scene"
    if matched.sum() < cfg.min_support_points and task is not None:
        o = task.scene_view.T_world_cam[:3, 3]
        # Seen edge-on or from below, an up-facing support leaves no points; and there the depth's error runs
        # along near-level rays, so the candidates' heights are the least affected by it.
        if view_elevation_deg(o, cands) < cfg.grazing_view_deg or o[2] < float(np.median(cands[:, 2])):
            z_low = float(np.percentile(P_gen[:, 2], cfg.low_percentile))
            return _footprint_on_plane(clouds, P_gen, cands, P_sup[:0], z_low, "goal_object", cfg)
        if bottom_occluded(cands, task, cfg):
            below = support_below(cands, P_sup, cfg)
            if below is not None:
                return _footprint_on_plane(clouds, P_gen, cands, P_sup, below, "scene_below_occluder", cfg)
        found = rescale_along_rays(P_gen, o, P_sup, cfg) if cfg.max_depth_rescale > 1.0 and len(P_sup) else None
        if found is not None:
            P_gen, rescale = found
            source = "scene_rescaled"
            cands = contact_candidates(P_gen, cfg)
            matched, has = _match_support(cands, P_sup, cfg)
    if matched.sum() < cfg.min_support_points:
        raise NoSupportFound(
            f"none of the {len(cands)} contact candidates (lowest points at z = {cands[:, 2].min():.3f} m) has an "
            f"upward-facing support surface within {cfg.search_xy_m * 100:.0f} cm horizontally and "
            f"{cfg.search_dz_m * 100:.0f} cm vertically ({int(matched.sum())} support points matched), "
            f"also after rescaling the goal depth by up to {cfg.max_depth_rescale:g}x along the camera rays")
    rng = np.random.default_rng(0)
    n, h, inl = fit_plane_robust(P_sup[matched], cfg.plane_dist_m, cfg.normal_tol_deg, rng,
                                 min_tilted_points=cfg.min_tilted_support_points)
    if inl.sum() < 3:  # up-facing points that lie on no level plane (a slope, scattered noise): no support
        raise NoSupportFound(
            f"the {int(matched.sum())} support points under the contact candidates lie on no plane within "
            f"{cfg.normal_tol_deg:g} deg of level (none holds 3 of them within {cfg.plane_dist_m * 100:.1f} cm)")
    # Dense footprint: the whole support plane under the generated object's xy extent.
    on_plane = np.abs(P_sup @ n - h) < cfg.plane_dist_m
    under = on_plane & inside_convex_hull_xy(P_sup, P_gen, cfg.hull_margin_m)
    P_contact = P_sup[under] if under.sum() >= 3 else P_sup[matched][inl]
    ratio = check_heights(clouds.P_obj, P_gen, n, h, cfg, clouds.gen_occluded)
    c = P_contact.mean(axis=0)
    centre = c - (n @ c - h) * n  # onto the plane
    return ContactFootprint(P_contact=P_contact, normal=n, height_m=h, centre=centre, n_candidates=int(len(cands)),
                            n_supported=int(has.sum()), P_candidates=cands, depth_rescale=rescale,
                            support_source=source, height_ratio=ratio)


def bottom_occluded(cands: np.ndarray, task: TaskInputs, cfg: FootprintConfig) -> bool:
    """Whether a nearer scene surface hides what lies just below the candidates (C, 3) in the scene view
    (an object standing behind a box): then its lowest visible points are not its contact.

    Each candidate is lowered by ``occlusion_probe_m`` and projected into the scene camera; it is hidden
    when the scene depth there is nearer than it by more than ``occlusion_margin_m``."""
    from artifacts.geometry import depth_at_points

    sv = task.scene_view
    inside, z, d = depth_at_points(cands - np.array([0.0, 0.0, cfg.occlusion_probe_m]), task.K, sv.T_world_cam,
                                   sv.depth)
    if not inside.any():
        return False
    d, z = d[inside], z[inside]
    valid = d > 0  # depth holes say nothing
    hidden = valid & (d < z - cfg.occlusion_margin_m)
    return bool(valid.any() and hidden.sum() > 0.5 * valid.sum())


def support_below(cands: np.ndarray, P_sup: np.ndarray, cfg: FootprintConfig) -> float | None:
    """Height of the highest up-facing surface of ``P_sup`` (S, 3) below the candidates (C, 3): within
    ``occluded_search_xy_m`` of their xy centre and ``occluded_drop_m`` below their lowest point, with at
    least ``min_support_points`` points in a 1 cm height band; None when there is none."""
    z_low = float(np.percentile(cands[:, 2], cfg.low_percentile))
    near = np.linalg.norm(P_sup[:, :2] - np.median(cands[:, :2], axis=0), axis=1) < cfg.occluded_search_xy_m
    z = P_sup[near, 2]
    z = z[(z < z_low + cfg.search_dz_m) & (z > z_low - cfg.occluded_drop_m)]
    if len(z) < cfg.min_support_points:
        return None
    hist, edges = np.histogram(z, bins=np.arange(z.min() - 0.005, z.max() + 0.015, 0.01))
    full = np.flatnonzero(hist >= cfg.min_support_points)
    if not len(full):
        return None
    i = full[-1]
    band = z[(z >= edges[i] - 0.005) & (z < edges[i + 1] + 0.005)]
    return float(np.median(band))


def _footprint_on_plane(clouds, P_gen, cands, P_sup, h, source, cfg) -> ContactFootprint:
    """The footprint on the level support at height ``h`` (the points of ``P_sup`` under the generated
    object's xy hull, else the candidates dropped onto it), centred under the generated object's xy
    median; for the fallbacks, whose support was not matched point by point."""
    n = np.array([0.0, 0.0, 1.0])
    ratio = check_heights(clouds.P_obj, P_gen, n, h, cfg, clouds.gen_occluded)
    under = (np.abs(P_sup[:, 2] - h) < cfg.plane_dist_m) & inside_convex_hull_xy(P_sup, P_gen, cfg.hull_margin_m)
    P_contact = P_sup[under] if under.sum() >= 3 else np.column_stack([cands[:, :2], np.full(len(cands), h)])
    centre = np.array([*np.median(P_gen[:, :2], axis=0), h])
    return ContactFootprint(P_contact=P_contact, normal=n, height_m=h, centre=centre, n_candidates=int(len(cands)),
                            n_supported=0, P_candidates=cands, support_source=source, height_ratio=ratio)


def footprint_without_depth(clouds: Clouds, task: TaskInputs, cfg: FootprintConfig) -> ContactFootprint:
    """The footprint with no goal depth (``estimate_depth.backend: none``): the level support the scene depth
    shows under the goal mask's base, or under the task's ``goal_point`` (tasks/support_from_mask.py).

    ``P_contact`` is that evidence (the scene points on the plane); ``centre`` is a first guess that
    ``place_object`` refines with the real object's outline: for a goal point, where its ray meets the plane;
    for a goal mask, where the ray through the mask's centroid pixel meets the plane at half the real object's
    height, dropped onto the plane (the mask's centroid is near the projection of the object's middle)."""
    if task.goal_point is not None:
        sup = support_at_pixel(task.goal_point, task, cfg.point_radius_px, cfg.mask_plane_dist_m,
                               cfg.min_support_points, cfg.mask_min_inlier_share)
        uv, source = task.goal_point, "goal_point"
        lift = 0.0
    else:
        mask = clouds.goal_mask
        sup = support_under_mask(mask, task, cfg.base_band_px, cfg.mask_plane_dist_m, cfg.min_support_points,
                                 cfg.mask_min_inlier_share, cfg.base_probe_px, cfg.base_hidden_above_m,
                                 cfg.max_hidden_base_share, cfg.max_hidden_base_m)
        ys, xs = np.nonzero(mask)
        uv, source = (float(xs.mean()), float(ys.mean())), "goal_mask_base"
        lo_z, hi_z = np.percentile(clouds.P_obj[:, 2], [2, 98])
        lift = 0.5 * float(hi_z - lo_z)
    h = sup.height_m
    # ray_on_plane takes an index's pixel as the square right and below it; uv follows K (integers are centres).
    p = ray_on_plane((uv[0] - 0.5, uv[1] - 0.5), sup.normal, h + lift, task.K, task.scene_view.T_world_cam)
    if p is None:
        raise NoSupportFound(f"the scene camera's ray through ({uv[0]:.0f}, {uv[1]:.0f}) does not meet the support "
                             f"plane z = {h:.3f} m in front of the camera")
    P_on = sup.P_band[:sup.n_inliers]
    return ContactFootprint(P_contact=P_on, normal=sup.normal, height_m=h, centre=np.array([p[0], p[1], h]),
                            n_candidates=len(sup.P_band), n_supported=sup.n_inliers, P_candidates=sup.P_band,
                            support_source=source)
