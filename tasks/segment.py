"""``segment``: the object's mask in the object view and the placed object's mask in the goal image.

Object view: a user mask is taken as is; otherwise the object is what stands above the dominant
support plane (z-up RANSAC on the world-lifted depth), the connected component nearest the image
centre, refined by colour with ``cv2.grabCut``.

Goal image (registered onto the scene grid): editors alter other objects' textures too
(DESIGN.md section 8), so "changed" is not "the placed object". Candidates are the pixels that
changed *and* look like the object (its hue-saturation histogram from the object view, back-projected);
each connected candidate is scored by its histogram similarity, look-alikes below a threshold are
rejected. Shadows change but do not look like the object, so they drop out.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import points_from_depth, transform_points
from artifacts.grounding import GoalRegistration, Masks
from artifacts.inputs import TaskInputs
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed

__all__ = ["segment", "segment_object_view", "segment_goal", "fit_support_plane", "hs_histogram"]


def fit_support_plane(P_world: np.ndarray, cfg: SegmentConfig, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """RANSAC plane ``n . p = d`` with unit normal n (3,) near world +z; returns (n, d), n pointing up.

    Args:
        P_world: (N, 3) world metres.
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
    for i in np.flatnonzero(ok):
        count = int(np.count_nonzero(np.abs(sample @ n[i] - a[i] @ n[i]) < cfg.plane_dist_m))
        if count > best_count:
            best, best_count = i, count
    if best is None or best_count < 3:
        raise SegmentationFailed("no near-horizontal support plane found in the object view depth")
    # Least-squares refit on the inliers (the sample model comes from three points only).
    inl = sample[np.abs(sample @ n[best] - a[best] @ n[best]) < cfg.plane_dist_m]
    centre = inl.mean(axis=0)
    normal = np.linalg.svd(inl - centre, full_matrices=False)[2][-1]
    normal *= np.sign(normal[2] + 1e-12)
    return normal, float(normal @ centre)


def horizontal_planes(P_world: np.ndarray, cfg: SegmentConfig, rng: np.random.Generator) -> list[tuple[np.ndarray, float]]:
    """Up to ``cfg.max_planes`` near-horizontal planes (n, d), found one after another by RANSAC, each
    holding at least 2% of the points (floor, stand top, a flat object top, ...)."""
    planes, rest = [], P_world
    min_inliers = max(50, int(0.02 * len(P_world)))
    for _ in range(cfg.max_planes):
        if len(rest) < min_inliers:
            break
        try:
            n, d = fit_support_plane(rest, cfg, rng)
        except SegmentationFailed:
            break
        on = np.abs(rest @ n - d) < cfg.plane_dist_m
        if on.sum() < min_inliers:
            break
        planes.append((n, d))
        rest = rest[~on]
    return planes


def _nearest_centre_component(mask: np.ndarray, min_area: int) -> np.ndarray | None:
    """The connected component of ``mask`` (H, W) whose centroid is nearest the image centre, or None."""
    import cv2

    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    best, best_d = None, np.inf
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < min_area:
            continue
        d = float(np.hypot(cents[i, 0] - w / 2, cents[i, 1] - h / 2))
        if d < best_d:
            best, best_d = i, d
    return None if best is None else labels == best


def _grabcut(rgb: np.ndarray, seed: np.ndarray, iterations: int) -> np.ndarray:
    """Refine the bool mask ``seed`` (H, W) by colour: eroded seed sure foreground, far pixels sure background."""
    import cv2

    k = np.ones((5, 5), np.uint8)
    sure_fg = cv2.erode(seed.astype(np.uint8), k) > 0
    maybe = cv2.dilate(seed.astype(np.uint8), k, iterations=3) > 0
    gc = np.full(seed.shape, cv2.GC_BGD, np.uint8)
    gc[maybe] = cv2.GC_PR_BGD
    gc[seed] = cv2.GC_PR_FGD
    gc[sure_fg] = cv2.GC_FGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # grabCut's GMM initialisation uses OpenCV's RNG: keep the stage deterministic
    cv2.grabCut(np.ascontiguousarray(rgb[..., ::-1]), gc, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    return (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)


def _object_above(plane, P_world, uv, shape, cfg: SegmentConfig) -> np.ndarray | None:
    """Mask (H, W) of the object standing on ``plane`` (n, d): the component nearest the image centre of
    what lies above it, or None when that is not object-sized (e.g. the stand seen above the floor)."""
    import cv2

    n, d = plane
    height = P_world @ n - d
    above = (height > cfg.above_plane_m) & (height < cfg.max_object_height_m)
    cand = np.zeros(shape, bool)
    cand[uv[above, 1], uv[above, 0]] = True
    # Closing first: specular surfaces drop depth pixels at random (salt and pepper), which an opening
    # alone would erase; then the opening removes isolated speckles of noise.
    cand = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    cand = cv2.morphologyEx(cand, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    comp = _nearest_centre_component(cand, cfg.min_area_px)
    if comp is None:
        return None
    above = above & comp[uv[:, 1], uv[:, 0]]
    if not above.any():
        return None
    P = P_world[above]
    lo, hi = np.percentile(P[:, :2], [2, 98], axis=0)
    if np.linalg.norm(hi - lo) > cfg.max_object_extent_m:
        return None
    return comp


def segment_object_view(task: TaskInputs, cfg: SegmentConfig) -> tuple[np.ndarray, float, str]:
    """Object mask (H, W) bool in the object view, its confidence, and the method name.

    The support is not always the dominant plane (the floor may fill more of the view than the stand
    top), and an object's own flat top is a plane too. So every near-horizontal plane is tried; each
    gives the object-sized component above it nearest the image centre, and the largest wins: the
    stand top yields the whole object, the floor only furniture (rejected by size) and the object's
    own top only what sits on it (smaller)."""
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
    comps = [c for c in (_object_above(p, P_world, uv, view.depth.shape, cfg) for p in planes) if c is not None]
    if not comps:
        raise SegmentationFailed(f"nothing object-sized stands more than {cfg.above_plane_m * 100:.1f} cm above "
                                 f"any of the {len(planes)} support planes in the object view")
    comp = max(comps, key=lambda c: int(c.sum()))
    if cfg.grabcut_iterations == 0:
        return comp, 0.8, "depth-plane"
    refined = _grabcut(view.rgb, comp, cfg.grabcut_iterations)
    # Colour may leak into similar-coloured background: keep the refinement near the depth evidence.
    refined &= cv2.dilate(comp.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0
    iou = float((refined & comp).sum() / max((refined | comp).sum(), 1))
    if iou < 0.5:  # grabCut went astray; the depth mask is the safer answer
        return comp, 0.5 * iou + 0.3, "depth-plane"
    return refined, iou, "depth-plane+grabcut"


def hs_histogram(rgb: np.ndarray, mask: np.ndarray, bins: tuple[int, int]) -> np.ndarray:
    """Normalised (sum 1) hue-saturation histogram (bins) float32 of ``rgb`` (H, W, 3) under ``mask`` (H, W)."""
    import cv2

    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    hist = cv2.calcHist([hsv], [0, 1], mask.astype(np.uint8), list(bins), [0, 180, 0, 256])
    return (hist / max(float(hist.sum()), 1e-9)).astype(np.float32)


def _change_mask(goal: np.ndarray, scene: np.ndarray, valid: np.ndarray, cfg: SegmentConfig) -> np.ndarray:
    """(H, W) bool: covered pixels where the registered goal's Lab colour differs from the scene's."""
    import cv2

    # Blur first: the warp resamples the goal, so single-pixel texture edges differ slightly everywhere.
    g = cv2.cvtColor(cv2.GaussianBlur(goal, (5, 5), 0), cv2.COLOR_RGB2LAB).astype(np.float32)
    s = cv2.cvtColor(cv2.GaussianBlur(scene, (5, 5), 0), cv2.COLOR_RGB2LAB).astype(np.float32)
    diff = np.linalg.norm(g - s, axis=-1)
    inner = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    changed = (diff > cfg.change_threshold) & inner
    changed = cv2.morphologyEx(changed.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return cv2.morphologyEx(changed, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0


def _shadow_mask(goal: np.ndarray, scene: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels darker in the goal with the scene's chromaticity (a cast shadow, not an object)."""
    g = goal.astype(np.float32) + 4.0
    s = scene.astype(np.float32) + 4.0
    ratio = g / s
    mean = ratio.mean(axis=-1)
    return (mean < 0.92) & (ratio.max(axis=-1) - ratio.min(axis=-1) < 0.12 * mean)


def segment_goal(reg: GoalRegistration, obj_rgb: np.ndarray, obj_mask: np.ndarray, scene_rgb: np.ndarray,
                 cfg: SegmentConfig) -> tuple[np.ndarray, float]:
    """Placed-object mask (H, W) bool on the scene grid and its confidence (the histogram similarity).

    Candidates are the pixels that changed (goal vs scene), are not a cast shadow, and look like the
    object (its hue-saturation histogram, back-projected). A changed region alone can hold the object *and*
    a neighbour whose texture the editor altered (an object put into a recoloured tray); the
    appearance gate splits them. Each connected candidate is scored by its histogram similarity to the
    object times the square root of its area; look-alikes below ``min_similarity`` are rejected.

    Args:
        reg: the goal image registered onto the scene grid.
        obj_rgb, obj_mask: (H, W, 3) uint8 object view and (H, W) bool object mask (the appearance model).
        scene_rgb: (H, W, 3) uint8 scene before placement.
    """
    import cv2

    obj_hist = hs_histogram(obj_rgb, obj_mask, cfg.hist_bins)
    changed = _change_mask(reg.rgb, scene_rgb, reg.valid, cfg) & ~_shadow_mask(reg.rgb, scene_rgb)
    hsv = cv2.cvtColor(reg.rgb, cv2.COLOR_RGB2HSV)
    # calcBackProject writes the bin values into an 8-bit image: scale the peak bin to 255 first, or every
    # value of the (sum-1) histogram truncates to 0. ``back`` is then in [0, 1] relative to the peak bin.
    peak = (obj_hist * (255.0 / max(float(obj_hist.max()), 1e-12))).astype(np.float32)
    back = cv2.calcBackProject([hsv], [0, 1], peak, [0, 180, 0, 256], scale=1).astype(np.float32) / 255.0
    looks = cv2.GaussianBlur((back > cfg.backproject_threshold).astype(np.float32), (5, 5), 0) > 0.5
    cand = changed & looks
    # Close small gaps (markings, specular spots the histogram misses), but never beyond the changed area.
    cand = (cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0) & changed
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=8)
    best, best_score, best_sim, rejected = None, -1.0, 0.0, []
    for i in range(1, n):
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < cfg.min_area_px:
            continue
        region = labels == i
        sim = 1.0 - float(cv2.compareHist(obj_hist, hs_histogram(reg.rgb, region, cfg.hist_bins),
                                          cv2.HISTCMP_BHATTACHARYYA))
        if sim < cfg.min_similarity:
            rejected.append(f"{area} px at similarity {sim:.2f}")
            continue
        score = sim * np.sqrt(area)
        if score > best_score:
            best, best_score, best_sim = region, score, sim
    if best is None:
        why = f"; rejected look-alike regions: {', '.join(rejected)}" if rejected else ""
        raise SegmentationFailed(f"no changed region of the goal image looks like the object "
                                 f"({int(changed.sum())} changed px, {n - 1} object-coloured changed regions){why}")
    # The colour gate loses the object's shaded or achromatic parts. When the changed region holding the
    # candidate looks like the object as a whole (no recoloured neighbour merged into it), take all of it.
    _, ch_labels = cv2.connectedComponents(changed.astype(np.uint8), connectivity=8)
    ids, counts = np.unique(ch_labels[best], return_counts=True)
    whole = ch_labels == ids[np.argmax(counts)]
    whole_sim = 1.0 - float(cv2.compareHist(obj_hist, hs_histogram(reg.rgb, whole, cfg.hist_bins),
                                            cv2.HISTCMP_BHATTACHARYYA))
    if whole_sim >= cfg.whole_region_similarity * best_sim:
        best = whole
    # Fill holes inside the object's outline (markings of another colour on its surface).
    contours, _ = cv2.findContours(best.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    filled = np.zeros(best.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=-1)
    return (filled > 0) & changed, float(best_sim)


def segment(reg: GoalRegistration, task: TaskInputs, cfg: SegmentConfig) -> Masks:
    """Object mask in the object view and placed-object mask in the registered goal image."""
    obj_mask, obj_conf, obj_method = segment_object_view(task, cfg)
    goal_mask, goal_conf = segment_goal(reg, task.object_view.rgb, obj_mask, task.scene_view.rgb, cfg)
    return Masks(obj_mask=obj_mask, goal_mask=goal_mask, obj_confidence=float(obj_conf),
                 goal_confidence=goal_conf, method=f"{obj_method}+appearance-change",
                 obj_rgb=task.object_view.rgb, goal_rgb=reg.rgb)
