"""Object-view mask for ``segment``: what stands on the support in the object view.

A user mask is taken as is; otherwise the object is what stands above a near-horizontal support plane
(z-up RANSAC on the world-lifted depth, refitted on its inliers; later planes parallel to the first),
the object-sized connected component nearest the image centre for its size, joined by its pieces that
a depth hole cut off and by the thin flat parts touching it, refined by colour with ``cv2.grabCut``
(which may also take the pixels without depth next to it: a real sensor's holes).
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import near_in_xy, points_from_depth, transform_points
from artifacts.inputs import TaskInputs
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.memo import memo_on_content

__all__ = ["segment_object_view", "fit_support_plane", "horizontal_planes"]


def fit_support_plane(P_world: np.ndarray, cfg: SegmentConfig, rng: np.random.Generator,
                      n_ref: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """RANSAC plane ``n . p = d`` with unit normal n (3,) near world +z; returns (n, d), n pointing up.

    Args:
        P_world: (N, 3) world metres.
        n_ref: (3,) unit normal the plane must be parallel to, within ``cfg.plane_parallel_deg``; None: any
            normal within ``cfg.plane_max_tilt_deg`` of world +z.
    """
    if len(P_world) < 3:
        raise SegmentationFailed(f"object view has only {len(P_world)} valid depth pixels: no support plane")
    cos_tilt = np.cos(np.radians(cfg.plane_max_tilt_deg))
    sample = P_world[rng.choice(len(P_world), min(len(P_world), 20000), replace=False)]
    best, best_count = None, -1
    idx = rng.integers(0, len(sample), (cfg.plane_iterations, 3))
    a, b, c = sample[idx[:, 0]], sample[idx[:, 1]], sample[idx[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-12
    n[ok] /= norm[ok, None]
    n *= np.sign(n[:, 2:3] + 1e-12)  # up-pointing
    ok &= n[:, 2] >= cos_tilt  # a z-up world: the stand or floor is near horizontal
    if n_ref is not None:
        ok &= n @ n_ref >= np.cos(np.radians(cfg.plane_parallel_deg))
    for i in np.flatnonzero(ok):
        count = int(np.count_nonzero(np.abs(sample @ n[i] - a[i] @ n[i]) < cfg.plane_dist_m))
        if count > best_count:
            best, best_count = i, count
    if best is None or best_count < 3:
        raise SegmentationFailed("no near-horizontal support plane found in the object view depth")
    # Least-squares refit on the inliers (the sample model comes from three points only), repeated on the
    # refitted model's inliers: three nearby points give a model tilted by a degree or so, whose inlier
    # band cuts off the far end of a wide stand top, and one refit on that band keeps most of the tilt
    # (half a centimetre across the stand, as high as a thin plate on it).
    normal, dist = n[best], float(a[best] @ n[best])
    for _ in range(cfg.plane_refits):
        inl = sample[np.abs(sample @ normal - dist) < cfg.plane_dist_m]
        if len(inl) < 3:
            break
        centre = inl.mean(axis=0)
        normal = np.linalg.svd(inl - centre, full_matrices=False)[2][-1]
        normal *= np.sign(normal[2] + 1e-12)
        dist = float(normal @ centre)
    if n_ref is not None and normal @ n_ref < np.cos(np.radians(cfg.plane_parallel_deg)):
        # The refits left the parallel band: the inliers lie on a tilted plane that a sample crossed.
        raise SegmentationFailed("no support plane parallel to the first one in the object view depth")
    return normal, dist


def horizontal_planes(P_world: np.ndarray, cfg: SegmentConfig,
                      rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """Up to ``cfg.max_planes`` near-horizontal planes (n, d), found one after another by RANSAC, each
    holding at least 2% of the points (floor, stand top, a flat object top, ...).

    The planes after the first (the most points) are parallel to it: floors, stand tops and object tops
    are (within a degree, measured), whereas the leftovers of the first planes (a stand's front edge, the
    scatter of its far end, lines on a wall) fit planes tilted 6-13 deg, on which the stand top then
    "stands" as an object larger than the real one."""
    planes, rest = [], P_world
    min_inliers = max(50, int(0.02 * len(P_world)))
    for _ in range(cfg.max_planes):
        if len(rest) < min_inliers:
            break
        try:
            n, d = fit_support_plane(rest, cfg, rng, planes[0][0] if planes else None)
        except SegmentationFailed:
            break
        on = np.abs(rest @ n - d) < cfg.plane_dist_m
        if on.sum() < min_inliers:
            break
        planes.append((n, d))
        rest = rest[~on]
    return planes


def _centre_score(comp: np.ndarray) -> float:
    """How far the bool mask ``comp`` (H, W) lies from the image centre for its size: its centroid's distance
    over the square root of its area, both in pixels (smaller is nearer)."""
    ys, xs = np.nonzero(comp)
    h, w = comp.shape
    return float(np.hypot(xs.mean() - w / 2, ys.mean() - h / 2)) / np.sqrt(len(xs))


def _nearest_centre_component(mask: np.ndarray, min_area: int) -> np.ndarray | None:
    """The connected component of ``mask`` (H, W) nearest the image centre for its size (``_centre_score``),
    or None. A real sensor's holes can cut a small piece off the object, and that piece may lie nearer the
    centre than the object's bulk."""
    import cv2

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    comps = [labels == i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_area]
    return min(comps, key=_centre_score) if comps else None


def _missing_around(comp: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels without depth connected to ``comp`` (H, W) bool, within a box around it as
    large again as the object on each side. There the sensor measured nothing (a dark, shiny or thin part,
    a stereo shadow), so depth cannot say whether the object is there; elsewhere it measured the support or
    the background, or the object itself."""
    import cv2

    ys, xs = np.nonzero(comp)
    pad = max(ys.max() - ys.min() + 1, xs.max() - xs.min() + 1, 20)
    box = np.zeros(comp.shape, bool)
    box[max(ys.min() - pad, 0):ys.max() + pad + 1, max(xs.min() - pad, 0):xs.max() + pad + 1] = True
    _, labels = cv2.connectedComponents(((~valid & box) | comp).astype(np.uint8), connectivity=8)
    return np.isin(labels, np.unique(labels[comp])) & ~comp


def _grabcut(rgb: np.ndarray, seed: np.ndarray, iterations: int, unknown: np.ndarray | None = None) -> np.ndarray:
    """Refine the bool mask ``seed`` (H, W) by colour: eroded seed sure foreground, far pixels sure background,
    ``unknown`` pixels (H, W) bool left to the colour model wherever they are."""
    import cv2

    k = np.ones((5, 5), np.uint8)
    sure_fg = cv2.erode(seed.astype(np.uint8), k) > 0
    maybe = cv2.dilate(seed.astype(np.uint8), k, iterations=3) > 0
    if unknown is not None:
        maybe |= unknown
    gc = np.full(seed.shape, cv2.GC_BGD, np.uint8)
    gc[maybe] = cv2.GC_PR_BGD
    gc[seed] = cv2.GC_PR_FGD
    gc[sure_fg] = cv2.GC_FGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # grabCut's GMM initialisation uses OpenCV's RNG: keep the stage deterministic
    cv2.grabCut(np.ascontiguousarray(rgb[..., ::-1]), gc, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    return (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)


def _height_threshold(height: np.ndarray, z_cam: np.ndarray, cfg: SegmentConfig) -> np.ndarray:
    """(N,) per-point height (m) above which a point stands *on* the plane rather than being part of it.

    Depth noise grows with range (about quadratically for stereo and structured light), so the far end
    of a stand top scatters above a fixed threshold and would join the object. The noise scale ``a``
    of ``sigma(z) = a z^2`` is measured on the points near the plane (robustly, 1.4826 x median |h| / z^2);
    the threshold is 3 sigma(z), at least ``above_plane_m``."""
    near = np.abs(height) < 2 * cfg.plane_dist_m
    if near.sum() < 20:
        return np.full(len(height), cfg.above_plane_m)
    a = 1.4826 * float(np.median(np.abs(height[near]) / np.maximum(z_cam[near], 0.1) ** 2))
    return np.maximum(cfg.above_plane_m, 3.0 * a * z_cam ** 2)


def _object_above(plane, P_world, P_cam_z, uv, shape, cfg: SegmentConfig,
                  missing: np.ndarray | None = None) -> np.ndarray | None:
    """Mask (H, W) of the object standing on ``plane`` (n, d): the component nearest the image centre of
    what lies above it, or None when that is not object-sized (e.g. the stand seen above the floor).
    ``missing`` (H, W) bool: the pixels without depth, which may bridge the holes in the object's."""
    import cv2

    n, d = plane
    height = P_world @ n - d
    above = (height > _height_threshold(height, P_cam_z, cfg)) & (height < cfg.max_object_height_m)
    cand = np.zeros(shape, bool)
    cand[uv[above, 1], uv[above, 0]] = True
    # Closing first: specular surfaces drop depth pixels at random (salt and pepper), which an opening
    # alone would erase; then the opening removes isolated speckles of noise.
    cand = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    cand = cv2.morphologyEx(cand, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    if missing is not None:
        # A real sensor leaves holes in patches on dark, shiny and textureless parts of an object: bridge them
        # where the sensor measured nothing, never across pixels it measured (the support beside the object).
        bridged = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8)) > 0
        cand |= bridged & missing
    comp = _nearest_centre_component(cand, cfg.min_area_px)
    if comp is None:
        return None
    if missing is not None:
        comp = _pieces_across_holes(comp, cand, missing, P_world, uv, cfg)
    above = above & comp[uv[:, 1], uv[:, 0]]
    if not above.any():
        return None
    P = P_world[above]
    lo, hi = np.percentile(P[:, :2], [2, 98], axis=0)
    if np.linalg.norm(hi - lo) > cfg.max_object_extent_m:
        return None
    return comp


def _pieces_across_holes(comp: np.ndarray, cand: np.ndarray, missing: np.ndarray, P_world: np.ndarray,
                         uv: np.ndarray, cfg: SegmentConfig) -> np.ndarray:
    """``comp`` (H, W) bool grown by the other pieces of ``cand`` (H, W) bool that pixels without depth
    (``missing``, within a box as large again as ``comp`` on each side) join to it and that stand within
    ``cfg.hole_join_m`` of it in world xy.

    A real sensor's holes come in patches that can cut an object in bands (a dark bottle: body, shoulder
    and cap apart). The pieces of one upright object stand on the same footprint, so they lie side by side
    in world xy; the wall or a neighbour seen through the same hole does not.

    Args:
        P_world: (N, 3) world metres of the valid pixels ``uv`` (N, 2) (u, v).
    """
    import cv2

    ys, xs = np.nonzero(comp)
    pad = max(ys.max() - ys.min() + 1, xs.max() - xs.min() + 1, 20)
    box = np.zeros(comp.shape, bool)
    box[max(ys.min() - pad, 0):ys.max() + pad + 1, max(xs.min() - pad, 0):xs.max() + pad + 1] = True
    n, pieces = cv2.connectedComponents(cand.astype(np.uint8), connectivity=8)
    _, through = cv2.connectedComponents((cand | (missing & box)).astype(np.uint8), connectivity=8)
    joined = np.unique(pieces[through == through[comp][0]])
    todo = set(joined[joined > 0].tolist()) - set(np.unique(pieces[comp]).tolist())
    if not todo:
        return comp
    # World-xy cells of hole_join_m: pieces touching the object's cells or their 8 neighbours are joined.
    # Only the pieces' inner pixels count: at a depth edge a sensor's pixels mix the near and the far depth
    # ("flying pixels"), which would place a wall behind the object next to it.
    inner = cv2.erode(cand.astype(np.uint8), np.ones((5, 5), np.uint8))[uv[:, 1], uv[:, 0]] > 0
    piece_of = np.where(inner, pieces[uv[:, 1], uv[:, 0]], 0)
    out = comp.copy()
    while todo:
        P_out = P_world[inner & out[uv[:, 1], uv[:, 0]]]
        add = {j for j in todo if near_in_xy(P_out, P_world[piece_of == j], cfg.hole_join_m).any()}
        if not add:
            break
        out |= np.isin(pieces, list(add))
        todo -= add
    return out


def _with_thin_parts(comp: np.ndarray, plane, P_world: np.ndarray, uv: np.ndarray,
                     cfg: SegmentConfig) -> np.ndarray:
    """``comp`` (H, W) bool grown by the object's thin flat parts that touch it (an L-bracket's 4 mm plate).

    The global test (``_height_threshold``) cannot see a part a few millimetres high: across the whole
    view the measured support deviates from the RANSAC plane by that much (a slightly wrong camera pose,
    a range-dependent depth bias), and the far end's noise sets the threshold. Around the object,
    though, the support is flat and its noise small: a plane is refitted there (robustly, on what the
    global test calls support, away from the object), and what stands more than ``thin_noise_factor``
    x its noise (at least ``thin_above_m``) above it and is connected to ``comp`` is added."""
    import cv2

    h_img, w_img = comp.shape
    ys, xs = np.nonzero(comp)
    pad = max(ys.max() - ys.min() + 1, xs.max() - xs.min() + 1)  # a window the object's size around it
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + pad + 1, h_img)
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + pad + 1, w_img)
    win = (uv[:, 1] >= y0) & (uv[:, 1] < y1) & (uv[:, 0] >= x0) & (uv[:, 0] < x1)
    n, d = plane
    P = P_world[win]
    height = P @ n - d
    away = ~(cv2.dilate(comp.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0)[uv[win, 1], uv[win, 0]]
    keep = away & (np.abs(height) < cfg.plane_dist_m)
    if keep.sum() < 50:
        return comp
    A = np.column_stack([np.ones(len(P)), P[:, 0] - P[keep, 0].mean(), P[:, 1] - P[keep, 1].mean()])
    for _ in range(3):
        r = height - A @ np.linalg.lstsq(A[keep], height[keep], rcond=None)[0]
        sigma = 1.4826 * float(np.median(np.abs(r[keep])))
        keep = keep & (np.abs(r) < max(3.0 * sigma, 1e-4))
    above = (r > max(cfg.thin_noise_factor * sigma, cfg.thin_above_m)) & (height < cfg.max_object_height_m)
    cand = np.zeros(comp.shape, np.uint8)
    cand[uv[win][above, 1], uv[win][above, 0]] = 1
    cand = cv2.morphologyEx(cand, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    cand = (cv2.morphologyEx(cand, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0) | comp
    _, labels = cv2.connectedComponents(cand.astype(np.uint8), connectivity=8)
    grown = np.isin(labels, np.unique(labels[comp]))
    Pg = P_world[grown[uv[:, 1], uv[:, 0]]]
    lo, hi = np.percentile(Pg[:, :2], [2, 98], axis=0)
    return grown if np.linalg.norm(hi - lo) <= cfg.max_object_extent_m else comp


@memo_on_content()  # foresight's check and the segment stage both need it
def segment_object_view(task: TaskInputs, cfg: SegmentConfig) -> tuple[np.ndarray, float, str]:
    """Object mask (H, W) bool in the object view, its confidence, and the method name.

    The support is not always the dominant plane (the floor may fill more of the view than the stand
    top), and an object's own flat top is a plane too. So every near-horizontal plane is tried; each
    gives the object-sized component above it nearest the image centre, and the one nearest the centre
    for its size wins: the stand top yields the whole object, the floor only furniture (rejected by
    size) and the object's own top only what sits on it (smaller, as far off). A user's capture should
    frame the object near the image centre (or give a mask)."""
    import cv2

    view = task.object_view
    if view.mask is not None:
        return view.mask.astype(bool), 1.0, "user"
    rng = np.random.default_rng(0)
    P_cam, uv = points_from_depth(view.depth, task.K)
    P_world = transform_points(view.T_world_cam, P_cam)
    planes = horizontal_planes(P_world, cfg, rng)
    if not planes:
        raise SegmentationFailed("no near-horizontal support plane found in the object view depth")
    missing = view.depth <= 0
    comps = [(c, p) for c, p in ((_object_above(p, P_world, P_cam[:, 2], uv, view.depth.shape, cfg, missing), p)
                                 for p in planes) if c is not None]
    if not comps:
        raise SegmentationFailed(f"nothing object-sized stands more than {cfg.above_plane_m * 100:.1f} cm above "
                                 f"any of the {len(planes)} support planes in the object view")
    comp, plane = min(comps, key=lambda cp: _centre_score(cp[0]))
    comp = _with_thin_parts(comp, plane, P_world, uv, cfg)
    if cfg.grabcut_iterations == 0:
        return comp, 0.8, "depth-plane"
    valid = ~missing
    unknown = _missing_around(comp, valid)
    refined = _grabcut(view.rgb, comp, cfg.grabcut_iterations, unknown)
    # Colour may leak into similar-coloured background: keep the refinement near the depth evidence, or where
    # the sensor measured nothing next to it (a real sensor loses the dark, shiny and thin parts of objects).
    refined &= (cv2.dilate(comp.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0) | unknown
    # Agreement where depth has evidence only: growing into pixels without depth contradicts nothing.
    iou = float((refined & comp & valid).sum() / max(((refined | comp) & valid).sum(), 1))
    if iou < 0.5:  # grabCut went astray; the depth mask is the safer answer
        return comp, 0.5 * iou + 0.3, "depth-plane"
    return refined, iou, "depth-plane+grabcut"
