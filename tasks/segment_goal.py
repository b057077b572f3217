"""Goal-image mask for ``segment``: the placed object, found by its appearance where the goal changed.

Editors alter other objects' textures too (DESIGN.md section 8), so "changed" is not "the placed
object". Candidates are the pixels that changed *and* look like the object (its colour palette from the
object view); each connected candidate is scored by its palette similarity and by how well its size
fits the object's expected size at that depth, look-alikes below a threshold are rejected, and the best
is grown into the whole outline with grabCut. Shadows change but are better explained by the darkened
scene, so they drop out; a recoloured or shaded neighbour keeps the scene's texture, which the placed object
hides, so it drops out too.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import GoalRegistration
from artifacts.inputs import TaskInputs
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.memo import memo_on_content

__all__ = ["segment_goal", "fill_holes", "colour_palette", "change_mask", "normalise_colour", "recolour_mask",
           "kept_texture", "drop_outline_parts", "expected_area_m2"]


def normalise_colour(goal: np.ndarray, scene: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: the registered goal mapped into the scene's colours.

    Editors shift brightness and colour globally (DESIGN.md section 8); a per-channel gain and offset,
    fitted robustly on every 7th covered pixel (three rounds of least squares dropping large residuals,
    started from all pixels and from those nearly unchanged),
    undoes that, so the change test and the colour model compare like with like. The placed object
    and recoloured regions are a small part of the image and fall out as residuals."""
    g = goal.reshape(-1, 3).astype(np.float32)
    s = scene.reshape(-1, 3).astype(np.float32)
    idx = np.flatnonzero(valid.reshape(-1))[::7]
    out = g.copy()
    for c in range(3):
        x, y = g[idx, c], s[idx, c]
        fits = []
        for keep in (np.ones(len(x), bool), np.abs(x - y) < max(3.0 * float(np.median(np.abs(x - y))), 4.0)):
            a, b = 1.0, 0.0
            for _ in range(3):
                if keep.sum() < 10:
                    break
                a, b = np.linalg.lstsq(np.stack([x[keep], np.ones(int(keep.sum()))], 1), y[keep], rcond=None)[0]
                r = np.abs(a * x + b - y)
                keep = r < max(3.0 * float(np.median(r)), 4.0)
            fits.append((int(np.count_nonzero(np.abs(a * x + b - y) < 6.0)), a, b))
        # The fit from all pixels, unless the one from the unchanged pixels explains far more of them (a large
        # recoloured surface pulled the first one off).
        _, a, b = fits[1] if fits[1][0] > 1.25 * fits[0][0] else fits[0]
        if 0.6 < a < 1.6:  # else degenerate (a nearly flat channel): leave the channel as it is
            out[:, c] = a * g[:, c] + b
    return np.clip(out, 0, 255).reshape(goal.shape).astype(np.uint8)


def _weighted_lab(rgb: np.ndarray, lightness_weight: float) -> np.ndarray:
    """(H, W, 3) float32 Lab (OpenCV 8-bit scaling) with L multiplied by ``lightness_weight``."""
    import cv2

    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float32)
    lab[..., 0] *= lightness_weight
    return lab


def colour_palette(rgb: np.ndarray, mask: np.ndarray, cfg: SegmentConfig) -> tuple[np.ndarray, np.ndarray]:
    """The object's appearance: (K, 3) weighted-Lab cluster centres and (K,) their pixel shares (sum 1).

    k-means (seeded, k-means++) over the mask eroded by one pixel, so background bleeding in at the
    outline does not become an object colour."""
    import cv2

    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    X = _weighted_lab(rgb, cfg.lightness_weight)[inner if inner.sum() >= 50 else mask]
    k = min(cfg.palette_size, len(X))
    cv2.setRNGSeed(0)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.5)
    _, labels, centres = cv2.kmeans(np.ascontiguousarray(X), k, None, crit, 3, cv2.KMEANS_PP_CENTERS)
    share = np.bincount(labels.ravel(), minlength=k).astype(np.float64) / len(labels)
    # An object of fewer than k colours gets duplicate centres; a goal pixel equally near them all would go
    # to any one of them (a float tie) and count for that one's tiny share only. Merge duplicates.
    keep: list[int] = []
    for i in np.argsort(-share):
        j = next((j for j in keep if np.linalg.norm(centres[i] - centres[j]) < 1.0), None)
        if j is None:
            keep.append(int(i))
        else:
            share[j] += share[i]
    return centres[keep], share[keep]


def change_mask(goal: np.ndarray, scene: np.ndarray, valid: np.ndarray, cfg: SegmentConfig) -> np.ndarray:
    """(H, W) bool: covered pixels where the (colour-normalised) goal's Lab colour differs from the scene's.

    The threshold adapts to the image's noise (resampling, JPEG, blur): most pixels are unchanged, so
    the 75th percentile of the distance measures that noise."""
    import cv2

    # Blur first: the warp resamples the goal, so single-pixel texture edges differ slightly everywhere.
    g = cv2.cvtColor(cv2.GaussianBlur(goal, (5, 5), 0), cv2.COLOR_RGB2LAB).astype(np.float32)
    s = cv2.cvtColor(cv2.GaussianBlur(scene, (5, 5), 0), cv2.COLOR_RGB2LAB).astype(np.float32)
    diff = np.linalg.norm(g - s, axis=-1)
    inner = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if not inner.any():
        return inner
    thr = float(np.clip(cfg.change_noise_factor * np.percentile(diff[inner], 75),
                        cfg.change_min_threshold, cfg.change_threshold))
    changed = ((diff > thr) & inner).astype(np.uint8)
    changed = cv2.morphologyEx(changed, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return cv2.morphologyEx(changed, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0


def _shadow_mask(goal: np.ndarray, scene: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels darker in the goal with the scene's chromaticity (a cast shadow, not an object)."""
    g = goal.astype(np.float32) + 4.0
    s = scene.astype(np.float32) + 4.0
    ratio = g / s
    mean = ratio.mean(axis=-1)
    return (mean < 0.92) & (ratio.max(axis=-1) - ratio.min(axis=-1) < 0.12 * mean)


def recolour_mask(goal: np.ndarray, scene: np.ndarray, region: np.ndarray, step: float = 0.08,
                  tol: float = 0.15) -> np.ndarray:
    """(H, W) bool: the part of ``region`` that looks like a recoloured surface rather than a new object.

    An editor's texture change multiplies a surface's colour by a constant per channel, shading and
    texture are kept: ``log(goal / scene)`` is then the same over the whole surface. The most common
    log ratio (quantised by ``step``) of the region is taken, and pixels within ``tol`` of it in every
    channel returned (none when that ratio is no colour change). A new object on a plain surface can
    look like this too, so this is used only to trim a candidate that is far too large."""
    lr = np.log((goal.astype(np.float32) + 4.0) / (scene.astype(np.float32) + 4.0))
    keys, counts = np.unique(np.round(lr[region] / step).astype(np.int32), axis=0, return_counts=True)
    mode = keys[np.argmax(counts)] * step
    if np.abs(mode).max() < tol:
        return np.zeros(region.shape, bool)
    return region & (np.abs(lr - mode).max(axis=-1) < tol)


def kept_texture(goal: np.ndarray, scene: np.ndarray, min_ncc: float, window: int = 7,
                 min_var: float = 25.0) -> np.ndarray:
    """(H, W) bool: pixels where the goal keeps the scene's own texture (none when ``min_ncc`` >= 1).

    In a ``window`` square around the pixel, a Lab channel of the goal correlates with the scene's by more
    than ``min_ncc`` (normalised cross-correlation, the best of the channels whose scene variance there
    exceeds ``min_var``: an untextured scene gives no evidence). An editor that recolours or shades a
    surface keeps its speckle, markings and checker pattern in place; an object placed over it hides them.
    On ten seed-0 realistic tasks (with a variance floor of 4) the goal-mask pixels beyond the true object
    had a median correlation of 0.3-0.95 (0.84-0.95 where a recoloured neighbour was taken in), the object's
    own pixels -0.14 to 0.48."""
    import cv2

    if min_ncc >= 1.0:
        return np.zeros(goal.shape[:2], bool)
    a_lab = cv2.cvtColor(goal, cv2.COLOR_RGB2LAB).astype(np.float32)
    b_lab = cv2.cvtColor(scene, cv2.COLOR_RGB2LAB).astype(np.float32)
    k = (window, window)
    best = np.full(goal.shape[:2], -1.0, np.float32)
    for c in range(3):
        a, b = a_lab[..., c], b_lab[..., c]
        mu_a, mu_b = cv2.blur(a, k), cv2.blur(b, k)
        var_a, var_b = cv2.blur(a * a, k) - mu_a ** 2, cv2.blur(b * b, k) - mu_b ** 2
        ncc = (cv2.blur(a * b, k) - mu_a * mu_b) / np.sqrt(np.maximum(var_a * var_b, 1e-9))
        best = np.where(var_b > min_var, np.maximum(best, ncc), best)
    return best > min_ncc


def expected_area_m2(task: TaskInputs, obj_mask: np.ndarray) -> float | None:
    """The object's apparent area in the object view, metres^2 (mask pixels x (median depth / f)^2), or
    None without valid depth under the mask. Seen from the scene camera at depth z it covers about
    ``area * (f / z)^2`` pixels (the view angle and the editor's size error change that by < 2x)."""
    d = task.object_view.depth
    z = d[obj_mask & np.isfinite(d) & (d > 0)]
    if len(z) == 0:
        return None
    f = float(np.sqrt(task.K[0, 0] * task.K[1, 1]))
    return float(obj_mask.sum() * (np.median(z) / f) ** 2)


def _grow_goal_candidate(goal: np.ndarray, seed: np.ndarray, changed: np.ndarray, like: np.ndarray,
                         iterations: int) -> np.ndarray:
    """Grow the candidate ``seed`` (H, W) bool into the object's outline with cv2.grabCut in a window
    around it: the colour model is learnt from the goal image itself (the object as lit there), pixels
    that did not change are sure background, the eroded seed sure foreground. Changed pixels near the
    seed start as probable foreground only where they are ``like`` (H, W) bool the object's palette: a
    recoloured neighbour or the cast shadow next to the object would otherwise teach grabCut's foreground
    model their colours, and the mask would spread over them. Returns the connected part holding the seed."""
    import cv2

    ys, xs = np.nonzero(seed)
    h, w = seed.shape
    bh, bw = ys.max() - ys.min() + 1, xs.max() - xs.min() + 1
    win = np.s_[max(ys.min() - bh, 0):min(ys.max() + bh + 1, h), max(xs.min() - bw, 0):min(xs.max() + bw + 1, w)]
    sd, ch = seed[win].astype(np.uint8), cv2.dilate(changed[win].astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    near = cv2.dilate(sd, np.ones((9, 9), np.uint8), iterations=2) > 0
    gc = np.full(sd.shape, cv2.GC_BGD, np.uint8)
    gc[ch] = cv2.GC_PR_BGD
    gc[ch & near & like[win]] = cv2.GC_PR_FGD
    sure = cv2.erode(sd, np.ones((3, 3), np.uint8)) > 0
    gc[sure if sure.sum() >= 5 else sd > 0] = cv2.GC_FGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # grabCut's GMM initialisation uses OpenCV's RNG: keep the stage deterministic
    try:
        cv2.grabCut(np.ascontiguousarray(goal[win][..., ::-1]), gc, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    except cv2.error:  # a degenerate window (one colour everywhere): the candidate is the answer
        return seed
    grown = np.zeros_like(seed)
    grown[win] = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    part = _part_holding(grown, seed)
    return seed if part is None else part


def _part_holding(mask: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
    """The 8-connected part of ``mask`` (H, W) bool holding most of ``seed`` (H, W) bool; None when they do
    not meet."""
    import cv2

    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    ids, counts = np.unique(labels[seed & mask], return_counts=True)
    return labels == ids[np.argmax(counts)] if len(ids) else None


def drop_outline_parts(mask: np.ndarray, flagged: np.ndarray, seed: np.ndarray, min_radius_px: float,
                       min_left: float = 0.25) -> np.ndarray:
    """``mask`` (H, W) bool less the scene surfaces it spread over: each connected part of ``mask & flagged``
    (opened by 3x3) that reaches the mask's outline, holds a disc of ``min_radius_px`` and at least 30 px and
    5 % of the mask is dropped, and the connected part left holding most of ``seed`` is returned; ``mask``
    itself when nothing is dropped or less than ``min_left`` of it would be left (with the default, a
    recoloured support can be larger than the object on it, but the object is more than a sliver of the mask).

    The thickness test keeps the strip where one of the object's straight edges lines up with one of the
    scene's (a tray's back rim against the shelf's back edge): correlated, but only along the edges."""
    import cv2

    parts = cv2.morphologyEx((mask & flagged).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(parts, connectivity=8)
    rim = mask & ~(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    drop = np.zeros_like(mask)
    for i in range(1, n):
        part = labels == i
        if (stats[i, cv2.CC_STAT_AREA] >= max(30, 0.05 * mask.sum()) and (part & rim).any()
                and cv2.distanceTransform(part.astype(np.uint8), cv2.DIST_L2, 3).max() >= min_radius_px):
            drop |= part
    left = _part_holding(mask & ~drop, seed) if drop.any() else None
    return left if left is not None and left.sum() >= min_left * mask.sum() else mask


def _merge_near(mask: np.ndarray, others: list[np.ndarray], near_px: int, max_area_px: float) -> np.ndarray:
    """``mask`` (H, W) bool with each of ``others`` (candidate regions, in order) that comes within ``near_px``
    of it added, as long as the union stays within ``max_area_px``."""
    import cv2

    near = cv2.dilate(mask.astype(np.uint8), np.ones((2 * near_px + 1,) * 2, np.uint8)) > 0
    for region in others:
        if (region & near).any() and (mask | region).sum() <= max_area_px:
            mask = mask | region
    return mask


def _trim_recoloured(region: np.ndarray, goal: np.ndarray, scene: np.ndarray, min_area_px: float) -> np.ndarray:
    """``region`` (H, W) bool less its recoloured surface (``recolour_mask``): the largest part left if it
    holds at least ``min_area_px`` pixels, else ``region`` unchanged."""
    import cv2

    trimmed = region & ~recolour_mask(goal, scene, region)
    trimmed = cv2.morphologyEx(trimmed.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    k, labels, stats, _ = cv2.connectedComponentsWithStats(trimmed, connectivity=8)
    if k > 1:
        j = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[j, cv2.CC_STAT_AREA] >= min_area_px:
            return labels == j
    return region


def _changed_around(mask: np.ndarray, changed: np.ndarray, max_area_px: float) -> np.ndarray:
    """The connected part of ``changed`` (H, W) bool, opened, that holds most of ``mask``; ``mask`` itself when
    that part is no larger or exceeds ``max_area_px``."""
    import cv2

    opened = cv2.morphologyEx(changed.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    part = _part_holding(opened | mask, mask)
    return part if part is not None and mask.sum() < part.sum() <= max_area_px else mask


@memo_on_content()  # foresight's check and the segment stage ask for the accepted image's mask alike
def segment_goal(reg: GoalRegistration, obj_rgb: np.ndarray, obj_mask: np.ndarray, scene_rgb: np.ndarray,
                 cfg: SegmentConfig, area_m2: float | None = None,
                 scene_depth: np.ndarray | None = None, f_px: float | None = None) -> tuple[np.ndarray, float]:
    """Placed-object mask (H, W) bool on the scene grid and its confidence (palette similarity in [0, 1]).

    1. The goal is colour-normalised to the scene and compared with it: changed pixels (adaptive threshold).
    2. The object's palette (k-means in lightness-weighted Lab) from the object view. A changed pixel
       is a candidate when it is nearer a palette colour than ``colour_tau`` *and* nearer the palette
       than the scene's own colour there, and is not shadow-like (darker, the scene's chromaticity).
    3. Each connected candidate is scored by the Bhattacharyya coefficient of its palette histogram with
       the object's (a recoloured neighbour matches at most part of the palette; below
       ``min_similarity`` it is rejected), times the square root of its area, times how well that area
       fits the object's expected pixel area at the scene depth there (when ``area_m2`` is given). A
       candidate far larger than expected (over 2 ``max_growth`` times) is first trimmed of a recoloured
       surface (``recolour_mask``), before it is judged: the surface's colours would swamp the object's.
    4. The best is grown with grabCut into the whole outline (shaded and achromatic parts the palette
       misses; its foreground model starts from the object-coloured changed pixels only), unless that
       spreads into a same-coloured neighbour (``max_growth``). Other accepted candidates right beside the
       mask are added while the size fits (``merge_near_px``: an object cut into parts by a band the change
       test misses), then thick parts of the mask at its outline that kept the scene's own texture
       (``kept_texture``: a neighbour recoloured or shaded) are dropped. A mask still far smaller than expected
       (under 1 / (2 ``max_growth``)) is replaced by the changed region around it, less cast shadows, when
       that fits the size. Holes are filled.

    Args:
        reg: the goal image registered onto the scene grid.
        obj_rgb, obj_mask: (H, W, 3) uint8 object view and (H, W) bool object mask (the appearance model).
        scene_rgb: (H, W, 3) uint8 scene before placement.
        area_m2: the object's apparent area (``expected_area_m2``); with ``scene_depth`` (H, W) metres and
            ``f_px`` (focal length, px) it gives the size prior. None: no size prior.
    """
    import cv2

    goal = normalise_colour(reg.rgb, scene_rgb, reg.valid)
    changed = change_mask(goal, scene_rgb, reg.valid, cfg)
    centres, share = colour_palette(obj_rgb, obj_mask, cfg)
    lab_goal = _weighted_lab(goal, cfg.lightness_weight)
    d_all = np.linalg.norm(lab_goal[..., None, :] - centres, axis=-1)  # (H, W, K)
    d_obj, nearest = d_all.min(axis=-1), d_all.argmin(axis=-1)
    d_scene = np.linalg.norm(lab_goal - _weighted_lab(scene_rgb, cfg.lightness_weight), axis=-1)
    looks = (d_obj < cfg.colour_tau) & (d_obj < d_scene)
    # Shadow-like pixels (darker, the scene's chromaticity) are never candidates, even when they match the
    # palette closely: the editor's cast shadow on a neighbour of the object's own colour (a purple
    # cylinder beside a purple torus, a grey table under a grey bracket) does. The object's own parts that
    # look like a darkened scene come back with the growth (step 4).
    shadow = _shadow_mask(goal, scene_rgb)
    cand = changed & looks & ~shadow
    cand = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    cand = (cv2.morphologyEx(cand, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0) & changed
    kept = kept_texture(goal, scene_rgb, cfg.kept_texture_ncc)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=8)
    best, best_score, best_sim, best_expected, rejected, accepted = None, -1.0, 0.0, None, [], []
    for i in range(1, n):
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < cfg.min_area_px:
            continue
        region = labels == i
        expected = None
        if area_m2 is not None and scene_depth is not None and f_px is not None:
            z = scene_depth[region]
            z = z[np.isfinite(z) & (z > 0)]
            if len(z):
                expected = area_m2 * (f_px / float(np.median(z))) ** 2
        if expected is not None and area > 2 * cfg.max_growth * expected:
            # Far too large: the object merged with a neighbour the editor recoloured in a colour near the
            # object's (a grey bracket on a mat turned grey). Trim the recoloured surface away before the
            # region is judged: its colours would otherwise swamp the object's in the palette histogram.
            region = _trim_recoloured(region, goal, scene_rgb, 0.3 * expected)
            area = int(region.sum())
        q = np.bincount(nearest[region & looks], minlength=len(share)).astype(np.float64)
        sim = float(np.sqrt(share * q / max(q.sum(), 1.0)).sum())
        if sim < cfg.min_similarity:
            rejected.append(f"{area} px at similarity {sim:.2f}")
            continue
        fit = 1.0 if expected is None else 0.3 + float(np.exp(-abs(np.log(area / expected))))
        # The pixels that kept the scene's texture are the scene's own surface, recoloured (a box the editor
        # turned from orange to the object's dark red): they are no evidence of the object.
        score = sim * np.sqrt(area) * fit * (1.0 - float(kept[region].mean()))
        accepted.append(region)
        if score > best_score:
            best, best_score, best_sim, best_expected = region, score, sim, expected
    if best is None:
        why = f"; rejected look-alike regions: {', '.join(rejected)}" if rejected else ""
        raise SegmentationFailed(f"no changed region of the goal image looks like the object "
                                 f"({int(changed.sum())} changed px, {n - 1} object-coloured changed regions){why}")
    mask = best
    if cfg.grabcut_goal_iterations > 0:
        grown = _grow_goal_candidate(goal, best, changed, d_obj < cfg.colour_tau, cfg.grabcut_goal_iterations)
        spread = best_expected is not None and grown.sum() > cfg.max_growth * max(best_expected, best.sum())
        mask = best if spread else grown
    if cfg.merge_near_px > 0 and best_expected is not None:
        # Only parts that hid the scene's texture: a recoloured neighbour beside the object is no part of it.
        mask = _merge_near(mask, [r for r in accepted if r is not best and kept[r].mean() < 0.5], cfg.merge_near_px,
                           cfg.merge_max_area * best_expected)
    # A neighbour the editor recoloured in the object's colours, or shaded, changed and looks like the object,
    # and too little to be trimmed as a recoloured surface by the size prior: it kept the scene's texture.
    # After the merge, so that a recoloured neighbour that was a candidate of its own is not added back.
    mask = drop_outline_parts(mask, kept, best, cfg.kept_texture_min_radius_px)
    if best_expected is not None and mask.sum() < best_expected / (2 * cfg.max_growth):
        # Far too small: only a part of the object looks like its palette (a grey body lit like the grey wall
        # behind it, only the red cap matching). The change itself still outlines the object: take the
        # changed region around the candidate, less cast shadows, when its size fits.
        mask = _changed_around(mask, changed & ~shadow, cfg.max_growth * best_expected)
    # Fill holes inside the object's outline (markings of another colour on its surface).
    return fill_holes(mask), best_sim


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool ``mask`` with every hole inside its outer outlines filled."""
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=-1)
    return filled > 0
