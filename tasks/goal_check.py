"""``check_goal``: does the registered goal image show the scene with only the object placed in it?

Runs right after ``register_goal`` (issue #25 point 5). An image editor hallucinates: it adds an object,
removes or moves one; it also recolours other objects and relights the scene, which is harmless
(DESIGN.md section 8). The check tells them apart by *structure*: an added, removed or moved object
changes edges (new outlines, hidden texture, uncovered background); a recolour or a shadow changes colour
and brightness but keeps the edges where they were, and the editor's blur and compression lose fine edges
but make none.

1. The goal, registered and colour-normalised, is compared with the scene: changed pixels
   (``segment_goal.change_mask``).
2. Edges of both images are taken on the brightness-normalised colour gradient (a recolour or a shadow
   scales a surface's colour, so its edges keep their relative contrast); an edge pixel of one image is
   *kept* when the other has an edge of about the same orientation within a pixel, else *changed*, and
   *new* when it is the goal's.
3. The placed object (the goal mask of ``segment_goal``, run here unless given), a band around it and its
   cast shadow (shadow-like changed pixels within reach of its height) explain their change. In the rest of
   the changed pixels, the parts where changed edges make at least ``min_changed_share`` of the edge length
   around them (15 px windows) are measured: changed, new and kept edge length (cm, through the scene depth
   and K), and how much of the outline of the changed region holding them changed. A part is a change of
   structure when it has many changed edges along a changed outline, many new edges, or very many changed
   edges (``structural_changes``): a second object when it looks like the object (its palette), else a
   hallucination.
4. The placed object must look like the object view (palette histogram similarity) and itself change the
   scene's edges: a goal mask that keeps them lies on a recoloured surface. Then, if exactly that kind of
   object-like change of structure is elsewhere, it is taken as the placed object and the image judged again.

Thresholds (``GoalCheckConfig``) were set on the benchmark's tuning seeds 0 and 1 (realistic and hard,
every candidate image): ``python -m tasks.bench.foresight_check``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from artifacts.grounding import GoalRegistration, Masks
from artifacts.inputs import TaskInputs
from tasks.config import GoalCheckConfig, SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.segment_goal import change_mask, colour_palette, expected_area_m2, fill_holes, normalise_colour, segment_goal

__all__ = ["GoalCheck", "GoalEvidence", "ChangedRegion", "EdgeMaps", "check_goal", "goal_evidence", "judge",
           "structural_changes", "edge_maps", "relative_gradient"]

_BINS = 12
"""Edge orientations are compared in bins of 15 degrees; a neighbouring bin still matches (about +-22 degrees)."""
_WEAK = 0.4
"""An edge is kept when the other image's gradient there reaches this fraction of ``edge_contrast``: a recolour
may lower an edge's contrast, and blur and JPEG soften the goal's edges."""
_DARK = 20.0
"""Grey levels added to the local brightness that normalises the gradient: in dark areas the sensor's noise
(4 grey levels on the hard profile) would otherwise make edges everywhere."""
_SHARE_WINDOW_PX = 15
"""Side of the square window over which the share of changed edges is measured, pixels (a small object's
size at the benchmark's far cameras)."""
_BORDER_PX = 8
"""Pixels this close to the image border or the registered image's edge are not judged (resampling, crop)."""


@dataclass(frozen=True)
class GoalCheck:
    """The verdict of ``check_goal``."""

    ok: bool
    """Whether the goal image may be used."""
    reason: str
    """One line naming the figures that decided."""
    kind: str = "ok"
    """What a rejected image shows, for the sweep's Table I counts: ``hallucination`` (the scene changed,
    a second object, an object unlike the object view) or ``incorrect_placement`` (no placed object)."""
    figures: dict[str, float] = field(default_factory=dict)
    """The figures measured (``object_*`` as in ``GoalEvidence``; ``largest_*`` of the largest change of
    structure, else of the largest changed part; ``goal_mask_on_recolour`` when set), for reports and sweeps."""


@dataclass(frozen=True)
class ChangedRegion:
    """A part of the goal outside the placed object and its shadow where the scene's edges changed."""

    px: int
    """Pixels."""
    area_cm2: float
    """Area on the scene surface it covers, cm^2 (each pixel (z / f)^2 at its scene depth)."""
    changed_edge_cm: float
    """Length of the edges within 2 px of it (the goal's and the scene's) that the other image lacks, cm."""
    kept_edge_cm: float
    """Length of the edges within 2 px of it that the other image has too, cm."""
    new_edge_cm: float
    """The part of ``changed_edge_cm`` that is the goal's (edges the scene lacks), cm."""
    outline_changed_share: float
    """Share of changed edge length along the outline of the changed region holding it, in [0, 1]: a recoloured
    body keeps its outline even where it loses its markings; an added, removed or moved one does not."""
    similarity: float
    """Bhattacharyya coefficient of its palette histogram with the object's (``segment_goal``'s measure)."""
    centre_uv: tuple[int, int]
    """Centre of its bounding box, scene pixels."""
    mask: np.ndarray = field(repr=False, compare=False)
    """(H, W) bool its pixels."""


@dataclass(frozen=True)
class GoalEvidence:
    """What ``goal_evidence`` measured on one registered goal image."""

    object_px: int
    """Pixels of the placed object's mask."""
    object_similarity: float
    """Palette similarity of the whole mask with the object view (pixels unlike every palette colour count
    against it), in [0, 1]."""
    object_changed_share: float
    """Share of the edges in and around the mask that the scene lacks or the goal hid, in [0, 1]."""
    regions: tuple[ChangedRegion, ...]
    """Changed regions outside the object and its shadow, largest changed edge length first."""


def relative_gradient(rgb: np.ndarray, sigma: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Colour edge strength and orientation of ``rgb`` (H, W, 3): (H, W) float32 each.

    The Di Zenzo colour gradient (largest eigenvalue of the summed channel structure tensors, so an edge
    between two colours of equal brightness counts) of the image blurred by ``sigma`` px, divided by the
    local brightness (+ ``_DARK`` grey levels): a multiplicative change (a recolour, a shadow, a global gain)
    leaves it nearly unchanged. Strength: relative change per pixel; orientation: radians in (-pi/2, pi/2]."""
    import cv2

    f = cv2.GaussianBlur(rgb.astype(np.float32), (0, 0), sigma)
    norm = cv2.GaussianBlur(f.mean(axis=-1), (0, 0), 2.0)[..., None] + _DARK
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3) / (8.0 * norm)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3) / (8.0 * norm)
    a, b, c = (gx * gx).sum(-1), (gx * gy).sum(-1), (gy * gy).sum(-1)
    mag = np.sqrt(0.5 * (a + c + np.sqrt((a - c) ** 2 + 4.0 * b * b)))
    return mag.astype(np.float32), (0.5 * np.arctan2(2.0 * b, a - c)).astype(np.float32)


def _kept(mag_a, th_a, mag_b, th_b, strong: float) -> tuple[np.ndarray, np.ndarray]:
    """(edges of a, those kept): a's pixels over ``strong`` and the ones where b has a gradient over
    ``_WEAK * strong`` of a neighbouring orientation bin within one pixel. The other image's edge is not asked
    to be as strong as a's: a recolour changes an outline's contrast (on seed-0 realistic and hard, asking for
    a quarter of a's strength rejected 12 % of the good images instead of 4 %)."""
    import cv2

    edges = mag_a > strong
    bin_a = (((th_a + np.pi / 2) / np.pi) * _BINS).astype(int) % _BINS
    bin_b = (((th_b + np.pi / 2) / np.pi) * _BINS).astype(int) % _BINS
    weak_b = mag_b > _WEAK * strong
    k = np.ones((3, 3), np.uint8)
    near = [cv2.dilate((weak_b & (bin_b == i)).astype(np.uint8), k) > 0 for i in range(_BINS)]
    kept = np.zeros(edges.shape, bool)
    for i in range(_BINS):
        kept |= edges & (bin_a == i) & (near[i] | near[i - 1] | near[(i + 1) % _BINS])
    return edges, kept


class EdgeMaps(NamedTuple):
    """Edges of a goal and a scene image compared (``edge_maps``); all (H, W)."""

    changed: np.ndarray
    """bool: edge pixels of either image that the other lacks."""
    new: np.ndarray
    """bool: the goal's edge pixels that the scene lacks (a part of ``changed``)."""
    kept: np.ndarray
    """bool: edge pixels of either image that the other has too."""
    strength: np.ndarray
    """float32: the larger of the two images' relative gradients."""
    theta: np.ndarray
    """float32: the gradient orientation of the image with the larger gradient, radians in (-pi/2, pi/2]."""


def edge_maps(goal: np.ndarray, scene: np.ndarray, contrast: float) -> EdgeMaps:
    """Compare the edges of ``goal`` (colour-normalised, registered) and ``scene`` (H, W, 3) uint8; an edge is a
    relative gradient (``relative_gradient``) over ``contrast``."""
    mg, tg = relative_gradient(goal)
    ms, ts = relative_gradient(scene)
    eg, kg = _kept(mg, tg, ms, ts, contrast)
    es, ks = _kept(ms, ts, mg, tg, contrast)
    return EdgeMaps(changed=(eg & ~kg) | (es & ~ks), new=eg & ~kg, kept=kg | ks, strength=np.maximum(mg, ms),
                    theta=np.where(mg >= ms, tg, ts))


def _outline_changed_share(comp: np.ndarray, near: np.ndarray, edges: EdgeMaps, weight: np.ndarray) -> float:
    """Share of changed edge strength (x ``weight``) along the outline of ``comp`` (H, W) bool where it passes
    ``near`` (H, W) bool, counting only the edges that run along the outline (gradient within 22.5 degrees of
    its normal): the texture the outline crosses is no evidence of what happened to it."""
    import cv2

    m = cv2.GaussianBlur(comp.astype(np.float32), (0, 0), 1.5)
    nx, ny = cv2.Sobel(m, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(m, cv2.CV_32F, 0, 1, ksize=3)
    rim = (cv2.dilate(comp.astype(np.uint8), _disc(2)) > 0) & ~(cv2.erode(comp.astype(np.uint8), _disc(2)) > 0)
    rim &= near & (np.hypot(nx, ny) > 1e-3)
    d = np.abs(np.arctan2(ny, nx) - edges.theta) % np.pi
    rim &= np.minimum(d, np.pi - d) < np.pi / 8
    c, k = float(weight[rim & edges.changed].sum()), float(weight[rim & edges.kept].sum())
    return c / max(c + k, 1e-9)


def _disc(r: int) -> np.ndarray:
    import cv2

    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _shadow_like(goal: np.ndarray, scene: np.ndarray) -> np.ndarray:
    """(H, W) bool: goal pixels darker than the scene's by over 8 % with the scene's chromaticity (every
    channel scaled alike, within 12 % of the mean ratio): a cast shadow."""
    ratio = (goal.astype(np.float32) + 4.0) / (scene.astype(np.float32) + 4.0)
    mean = ratio.mean(axis=-1)
    return (mean < 0.92) & (np.ptp(ratio, axis=-1) < 0.12 * mean)


def _explained(goal_mask: np.ndarray, changed: np.ndarray, goal: np.ndarray, scene: np.ndarray,
               cfg: GoalCheckConfig) -> np.ndarray:
    """(H, W) bool: what the placed object explains: the mask, a band around it of ``object_band`` x its
    height (its outline, the parts the mask missed), and the shadow-like changed pixels within ``shadow_reach``
    x its height. The shadow need not touch the object: an object set on a box casts it past the table's edge
    onto the floor."""
    import cv2

    ys = np.flatnonzero(goal_mask.any(axis=1))
    height = int(ys[-1] - ys[0] + 1)

    def grown(factor: float) -> np.ndarray:
        return cv2.dilate(goal_mask.astype(np.uint8), _disc(max(3, round(factor * height)))) > 0

    return grown(cfg.object_band) | (changed & _shadow_like(goal, scene) & grown(cfg.shadow_reach))


def _palette_similarity(lab_goal: np.ndarray, centres: np.ndarray, share: np.ndarray, region: np.ndarray,
                        tau: float, whole: bool) -> float:
    """Bhattacharyya coefficient of ``region``'s nearest-palette-colour histogram with the object's shares;
    with ``whole`` the pixels farther than ``tau`` from every palette colour count as a colour the object lacks."""
    d = np.linalg.norm(lab_goal[region][:, None, :] - centres[None], axis=-1)
    near = d.min(axis=1) < tau
    q = np.bincount(d.argmin(axis=1)[near], minlength=len(share)).astype(np.float64)
    n = float(region.sum()) if whole else max(float(q.sum()), 1.0)
    return float(np.sqrt(share * q / max(n, 1.0)).sum())


def goal_evidence(goal_rgb: np.ndarray, valid: np.ndarray, scene_rgb: np.ndarray, scene_depth: np.ndarray,
                  K: np.ndarray, obj_rgb: np.ndarray, obj_mask: np.ndarray, goal_mask: np.ndarray,
                  cfg: GoalCheckConfig, seg_cfg: SegmentConfig) -> GoalEvidence:
    """Measure the placed object and every other changed region of a registered goal image.

    Args:
        goal_rgb, valid: (H, W, 3) uint8 goal image on the scene grid and (H, W) bool its covered pixels.
        scene_rgb, scene_depth: (H, W, 3) uint8 scene and (H, W) float32 metres (0 / NaN invalid).
        K: (3, 3) intrinsics, pixels.
        obj_rgb, obj_mask: (H, W, 3) uint8 object view and (H, W) bool its object mask (the palette).
        goal_mask: (H, W) bool placed-object mask on the scene grid (non-empty).
    """
    import cv2

    from tasks.segment_goal import _weighted_lab  # the palette's own colour space

    goal = normalise_colour(goal_rgb, scene_rgb, valid)
    changed = change_mask(goal, scene_rgb, valid, seg_cfg)
    frame = np.zeros(valid.shape, np.uint8)
    frame[_BORDER_PX:-_BORDER_PX, _BORDER_PX:-_BORDER_PX] = 1
    inner = (cv2.erode(valid.astype(np.uint8), _disc(_BORDER_PX)) > 0) & (frame > 0)
    f_px = float(np.sqrt(K[0, 0] * K[1, 1]))
    z = np.where(np.isfinite(scene_depth) & (scene_depth > 0), scene_depth, np.nan)
    z = np.where(np.isnan(z), np.nanmedian(z) if np.isfinite(z).any() else 1.0, z)
    cm_px = (100.0 * z / f_px).astype(np.float32)  # length on the scene surface one pixel spans
    edges = edge_maps(goal, scene_rgb, cfg.edge_contrast)
    edge_changed, edge_kept = edges.changed, edges.kept
    centres, share = colour_palette(obj_rgb, obj_mask, seg_cfg)
    lab = _weighted_lab(goal, seg_cfg.lightness_weight)

    around = cv2.dilate(goal_mask.astype(np.uint8), _disc(2)) > 0
    oc, ok_ = float(cm_px[around & edge_changed].sum()), float(cm_px[around & edge_kept].sum())
    object_share = oc / max(oc + ok_, 1e-9)
    object_sim = _palette_similarity(lab, centres, share, goal_mask, seg_cfg.colour_tau, whole=True)

    rest = changed & inner & ~_explained(goal_mask, changed, goal, scene_rgb, cfg)
    # The share of changed edges is judged locally: a removed box beside a recoloured one is one changed region,
    # whose kept edges (the recoloured box's) would dilute the removed box's changed ones.
    win = (_SHARE_WINDOW_PX, _SHARE_WINDOW_PX)
    ce = cv2.blur(np.where(edge_changed, cm_px, 0).astype(np.float32), win)
    ke = cv2.blur(np.where(edge_kept, cm_px, 0).astype(np.float32), win)
    structural = rest & (ce > 0) & (ce >= cfg.min_changed_share * (ce + ke))
    structural = cv2.morphologyEx(structural.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(structural, connectivity=8)
    _, rest_labels = cv2.connectedComponents(
        cv2.morphologyEx(rest.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)), connectivity=8)
    regions = []
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < seg_cfg.min_area_px:
            continue
        region = labels == i
        near = cv2.dilate(region.astype(np.uint8), _disc(2)) > 0
        j = int(np.bincount(rest_labels[region]).argmax())
        # The outline of the changed region holding it, where it passes this part: an object added beside a
        # recoloured tray merges with the tray's change, whose outline elsewhere is the tray's (kept).
        local = cv2.dilate(region.astype(np.uint8), _disc(_SHARE_WINDOW_PX)) > 0
        outline = _outline_changed_share(rest_labels == j, local, edges, cm_px * edges.strength)
        x, y, w, h = (int(v) for v in stats[i, :4])
        regions.append(ChangedRegion(
            px=int(stats[i, cv2.CC_STAT_AREA]), area_cm2=float((cm_px[region] ** 2).sum()),
            changed_edge_cm=float(cm_px[near & edge_changed].sum()), kept_edge_cm=float(cm_px[near & edge_kept].sum()),
            new_edge_cm=float(cm_px[near & edges.new].sum()),
            outline_changed_share=outline,
            similarity=_palette_similarity(lab, centres, share, region, seg_cfg.colour_tau, whole=False),
            centre_uv=(x + w // 2, y + h // 2), mask=region))
    regions.sort(key=lambda r: -r.changed_edge_cm)
    return GoalEvidence(object_px=int(goal_mask.sum()), object_similarity=object_sim,
                        object_changed_share=object_share, regions=tuple(regions))


def structural_changes(ev: GoalEvidence, cfg: GoalCheckConfig) -> list[ChangedRegion]:
    """The regions of ``ev`` that are a change of the scene's structure, not a recolour or a shadow: over
    ``min_changed_edge_cm`` of changed edges with an outline that changed too (``min_changed_share``), over
    ``min_new_edge_cm`` of edges the scene lacks (something appeared), or over ``large_changed_edge_cm``."""
    return [r for r in ev.regions
            if r.changed_edge_cm >= cfg.large_changed_edge_cm or r.new_edge_cm >= cfg.min_new_edge_cm
            or (r.changed_edge_cm >= cfg.min_changed_edge_cm and r.outline_changed_share >= cfg.min_changed_share)]


def _figures(ev: GoalEvidence, structural: list[ChangedRegion]) -> dict[str, float]:
    top = max(structural or ev.regions, key=lambda r: r.changed_edge_cm, default=None)
    return {"object_px": float(ev.object_px), "object_similarity": ev.object_similarity,
            "object_changed_share": ev.object_changed_share, "structural_changes": float(len(structural)),
            "largest_changed_edge_cm": top.changed_edge_cm if top else 0.0,
            "largest_new_edge_cm": top.new_edge_cm if top else 0.0,
            "largest_outline_changed_share": top.outline_changed_share if top else 0.0,
            "largest_changed_area_cm2": top.area_cm2 if top else 0.0}


def _describe(r: ChangedRegion) -> str:
    return (f"at {r.centre_uv} px: {r.area_cm2:.0f} cm^2, {r.changed_edge_cm:.0f} cm of new or lost edges "
            f"({r.new_edge_cm:.0f} cm new), {100 * r.outline_changed_share:.0f} % of its outline changed")


def judge(ev: GoalEvidence, cfg: GoalCheckConfig, seg_cfg: SegmentConfig) -> GoalCheck:
    """The verdict on measured evidence (``goal_evidence``); the first failing check gives the reason."""
    structural = structural_changes(ev, cfg)
    fig = _figures(ev, structural)
    if ev.object_changed_share < cfg.min_object_changed_share:
        return GoalCheck(False, f"no placed object: the goal mask ({ev.object_px} px) keeps the scene's edges "
                                f"({100 * ev.object_changed_share:.0f} % of them changed < "
                                f"{100 * cfg.min_object_changed_share:.0f} %): a recoloured surface",
                         "incorrect_placement", fig)
    if ev.object_similarity < cfg.min_object_similarity:
        return GoalCheck(False, f"the placed object does not look like the object view: palette similarity "
                                f"{ev.object_similarity:.2f} < {cfg.min_object_similarity:.2f}", "hallucination", fig)
    like = [r for r in structural if r.similarity >= seg_cfg.min_similarity]
    if like:
        return GoalCheck(False, f"more than one object: a second object-like change (palette similarity "
                                f"{like[0].similarity:.2f}) {_describe(like[0])}", "hallucination", fig)
    if structural:
        return GoalCheck(False, f"scene changed outside the placed object: {len(structural)} region(s), the largest "
                                f"{_describe(structural[0])} (limits: {cfg.min_changed_edge_cm:.0f} cm with "
                                f"{100 * cfg.min_changed_share:.0f} % of the outline, {cfg.min_new_edge_cm:.0f} cm "
                                f"new or {cfg.large_changed_edge_cm:.0f} cm)", "hallucination", fig)
    top = ev.regions[0] if ev.regions else None
    why = f"largest other change {top.changed_edge_cm:.0f} cm of new or lost edges" if top else "nothing else changed"
    return GoalCheck(True, f"ok: one placed object ({ev.object_px} px, palette similarity "
                           f"{ev.object_similarity:.2f}); {why}", figures=fig)


def check_goal(reg: GoalRegistration, task: TaskInputs, cfg: GoalCheckConfig,
               seg_cfg: SegmentConfig = SegmentConfig(), masks: Masks | None = None) -> GoalCheck:
    """Check a registered goal image: one placed object that looks like the object view, nothing else moved.

    ``masks`` (the ``segment`` stage's) gives the object-view and goal masks; without it they are computed
    here with the weight-free segmentation (``segment_object_view``, ``segment_goal``). A goal image in
    which no object is found is rejected; a failing object view raises ``SegmentationFailed`` (the image
    is not at fault). When the goal mask lies on a recoloured surface (its edges are the scene's) and one
    object-like change of structure is found elsewhere, that change is the placed object: the image is judged
    with it, and ``figures["goal_mask_on_recolour"]`` is 1 (the ``segment`` stage would take the wrong
    region). ``cfg.enabled`` False accepts every image."""
    from tasks.segment_object import segment_object_view

    if not cfg.enabled:
        return GoalCheck(True, "goal check disabled")
    scene = task.scene_view
    if masks is not None:
        obj_mask, goal_mask = masks.obj_mask, masks.goal_mask
    else:
        obj_mask = segment_object_view(task, seg_cfg)[0]
        f_px = float(np.sqrt(task.K[0, 0] * task.K[1, 1]))
        try:
            goal_mask = segment_goal(reg, task.object_view.rgb, obj_mask, scene.rgb, seg_cfg,
                                     area_m2=expected_area_m2(task, obj_mask), scene_depth=scene.depth, f_px=f_px)[0]
        except SegmentationFailed as e:
            return GoalCheck(False, f"no placed object found: {e}", "incorrect_placement", {"object_px": 0.0})
    if not goal_mask.any():
        return GoalCheck(False, "no placed object found: the goal mask is empty", "incorrect_placement",
                         {"object_px": 0.0})

    def evidence(mask: np.ndarray) -> GoalEvidence:
        return goal_evidence(reg.rgb, reg.valid, scene.rgb, scene.depth, task.K, task.object_view.rgb, obj_mask,
                             mask, cfg, seg_cfg)

    ev = evidence(goal_mask)
    verdict = judge(ev, cfg, seg_cfg)
    if ev.object_changed_share >= cfg.min_object_changed_share:
        return verdict
    like = [r for r in structural_changes(ev, cfg) if r.similarity >= seg_cfg.min_similarity]
    if not like:
        return verdict
    best = max(like, key=lambda r: r.similarity * np.sqrt(r.area_cm2))
    second = judge(evidence(fill_holes(best.mask)), cfg, seg_cfg)
    figures = {**second.figures, "goal_mask_on_recolour": 1.0}
    note = (f"the goal mask ({ev.object_px} px) lies on a recoloured surface; the placed object is the change "
            f"at {best.centre_uv} px")
    return GoalCheck(second.ok, f"{second.reason} ({note})", second.kind, figures)
