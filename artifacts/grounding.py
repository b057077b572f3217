"""Artifacts of the grounding stages: foresight to placement (paper section III-B/C)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from artifacts import previews as pv
from artifacts.store import register_artifact

__all__ = ["GoalImage", "GoalRegistration", "Masks", "EstimatedDepth", "AlignedDepth", "Clouds",
           "ContactFootprint", "Placement", "scatter_render"]


@register_artifact
@dataclass(frozen=True)
class GoalImage:
    """``foresight``: the imagined finished scene."""

    SCHEMA = "3"  # 2: model_id, request_id, seed, latency_s; 3: check_figures, rejected

    rgb: np.ndarray
    """(Hg, Wg, 3) uint8 RGB in the editor's own pixel grid (size and aspect may differ from the scene)."""
    backend: str
    """Backend that made it: file | sim | gemini | openai | diffusers | goal_point (no image was made: ``rgb``
    is the scene image, the task's goal point says where)."""
    prompt: str
    """Prompt sent to the editor (empty for ``file``)."""
    attempt: int
    """0-based attempt index (a rejected image is regenerated)."""
    qa_passed: bool
    """Whether the checks accepted the image (QA, and the goal check when it ran)."""
    qa_reason: str
    """Why the checks accepted it: QA's reason, then the goal check's (``tasks/goal_check.py``)."""
    model_id: str = ""
    """Model that made it (a model backend's id; empty for file and sim)."""
    request_id: str = ""
    """The API's id of the request that returned it (else one we made up and sent); empty without a request."""
    seed: int | None = None
    """Seed it was generated with (diffusers, gemini), or None."""
    latency_s: float = 0.0
    """Wall time of the request that returned it, seconds (0 without a request)."""
    check_figures: dict[str, float] = field(default_factory=dict)
    """What the goal check measured on it (``GoalCheck.figures``); empty when the check did not run."""
    rejected: list[str] = field(default_factory=list)
    """One line per earlier attempt that was rejected: ``attempt k (kind): reason`` (``tasks.foresight``)."""

    def previews(self) -> dict[str, np.ndarray]:
        return {"goal": self.rgb}


@register_artifact
@dataclass(frozen=True)
class GoalRegistration:
    """``register_goal``: the goal image mapped onto the scene camera's pixel grid."""

    SCHEMA = "1"

    H_scene_goal: np.ndarray
    """(3, 3) float64 homography mapping goal-image pixels (u, v, 1) to scene-image pixels."""
    model: str
    """homography | similarity | identity (a goal point's stand-in: the scene image itself)."""
    rgb: np.ndarray
    """(H, W, 3) uint8 goal image warped onto the scene grid."""
    valid: np.ndarray
    """(H, W) bool: scene pixels covered by the warped goal image."""
    n_matches: int
    """Feature matches after the ratio test."""
    n_inliers: int
    """RANSAC inliers."""
    reproj_error_px: float
    """Median inlier reprojection error, pixels."""

    def previews(self) -> dict[str, np.ndarray]:
        """The warped goal image, the edge of the scene area it covers in green, and the fit's figures."""
        img = _small(pv.mask_outline(self.rgb, self.valid, pv.GREEN, 2, fill_alpha=0.0))
        text = (f"{self.model}: {self.n_inliers}/{self.n_matches} inliers, "
                f"reprojection {self.reproj_error_px:.2f} px")
        return {"registered": pv.stack_v(img, pv.legend_strip(img.shape[1], [("covered by the goal image",
                                                                               pv.GREEN)]),
                                         pv.caption(img.shape[1], text))}


@register_artifact
@dataclass(frozen=True)
class Masks:
    """``segment``: object masks."""

    SCHEMA = "2"

    obj_mask: np.ndarray
    """(H, W) bool object pixels in the object view."""
    goal_mask: np.ndarray
    """(H, W) bool placed-object pixels in the registered goal image (scene pixel grid)."""
    obj_confidence: float
    """Confidence of ``obj_mask`` in [0, 1] (1 for a user-given mask)."""
    goal_confidence: float
    """Confidence of ``goal_mask`` in [0, 1]."""
    method: str
    """Segmentation backend / method (``user+appearance-change`` or ``depth-plane+grabcut+appearance-change``;
    ``...+sam`` when SAM refined them, ``segment.backend: sam``)."""
    obj_rgb: np.ndarray
    """(H, W, 3) uint8 RGB of the object view (kept for the overlay preview only)."""
    goal_rgb: np.ndarray
    """(H, W, 3) uint8 RGB of the registered goal image on the scene grid (kept for the overlay preview only)."""

    def previews(self) -> dict[str, np.ndarray]:
        """Each mask's outline (and a light fill) over its image, with its confidence."""
        obj = _small(pv.mask_outline(self.obj_rgb, self.obj_mask, pv.GREEN))
        goal = _small(pv.mask_outline(self.goal_rgb, self.goal_mask, pv.BLUE))
        return {"obj_mask": pv.with_legend(obj, [(f"object mask (conf. {self.obj_confidence:.2f})", pv.GREEN)]),
                "goal_mask": pv.with_legend(goal, [(f"generated-object mask (conf. {self.goal_confidence:.2f})",
                                                    pv.BLUE)])}


@register_artifact
@dataclass(frozen=True)
class EstimatedDepth:
    """``estimate_depth``: monocular depth of the registered goal image."""

    SCHEMA = "1"

    depth_est: np.ndarray
    """(H, W) float32 on the scene grid, in the space ``kind`` names (not metres unless metric)."""
    valid: np.ndarray
    """(H, W) bool: pixels with an estimate."""
    kind: str
    """relative_inverse | relative | metric | none (no estimate: nothing is valid)."""
    backend: str
    """file | sim | depth_anything | none."""

    def previews(self) -> dict[str, np.ndarray]:
        """The estimate colour-mapped near (red) to far (blue); inverse depth shown as its inverse, so that
        the colours read the same way for every kind (the end labels are in the estimate's own units)."""
        if self.kind == "none":
            img = _small(np.full((self.valid.shape[0], self.valid.shape[1], 3), 40, np.uint8))
            return {"depth_est": pv.stack_v(img, pv.caption(img.shape[1], "no goal depth: grounded from the goal "
                                                            "mask and the scene depth"))}
        d = np.where(self.valid, self.depth_est, 0).astype(np.float64)
        if self.kind == "relative_inverse":
            d = np.where(d > 0, 1.0 / np.maximum(d, 1e-12), 0)
        unit = "m" if self.kind == "metric" else None
        return {"depth_est": pv.depth_with_bar(d, f"{self.backend} {self.kind}", unit)}


@register_artifact
@dataclass(frozen=True)
class AlignedDepth:
    """``align_depth``: metric goal depth ``D_gen = s * D_est + b`` (in the fitted space)."""

    SCHEMA = "3"

    depth_gen: np.ndarray
    """(H, W) float32 metres; 0 where invalid."""
    scale: float
    """Fitted scale s."""
    shift: float
    """Fitted shift b."""
    space: str
    """inverse | depth: the space the fit was made in; none: there was no estimate (``depth_gen`` all 0)."""
    inlier_fraction: float
    """Fraction of fit pixels within the inlier threshold."""
    residual_median_m: float
    """Median |D_gen - D_scene| over fit pixels, metres."""
    residual_p90_m: float
    """90th percentile of |D_gen - D_scene| over fit pixels, metres."""
    n_fit_pixels: int
    """Pixels used for the fit (outside the dilated goal mask, valid in the scene depth)."""
    residual_m: np.ndarray
    """(H, W) float32 metres: |D_gen - D_scene| where both are valid, 0 elsewhere (for inspection)."""
    local_scale: float = 1.0
    """Factor applied to the depth near the placed object from the ring of unchanged pixels around it
    (1.0: no local correction)."""

    def previews(self) -> dict[str, np.ndarray]:
        import cv2

        if self.space == "none":
            return {}
        # Residuals colour-mapped over 0..10 cm: blue is good, red is off by 10 cm or more.
        r = np.clip(self.residual_m / 0.10, 0, 1)
        res = cv2.applyColorMap((255 * r).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1].copy()
        res[self.residual_m <= 0] = 0
        res = _small(res)
        bar = pv.colour_bar(res.shape[1], cv2.COLORMAP_JET, "0 cm", ">= 10 cm  (black: not compared)", "|D_gen - D|")
        text = (f"s={self.scale:.3g} b={self.shift:.3g} ({self.space}), inliers {100 * self.inlier_fraction:.0f}%, "
                f"median {100 * self.residual_median_m:.1f} cm, p90 {100 * self.residual_p90_m:.1f} cm")
        return {"depth_gen": pv.depth_with_bar(self.depth_gen, "aligned goal depth"),
                "residual": pv.stack_v(res, bar, pv.caption(res.shape[1], text))}


@register_artifact
@dataclass(frozen=True)
class Clouds:
    """``lift_clouds``: the three point clouds of the paper, in the world frame."""

    SCHEMA = "6"

    P_obj: np.ndarray
    """(N, 3) float64 world metres: the real object as seen in the object view (before grasp)."""
    P_obj_gen: np.ndarray
    """(M, 3) float64 world metres: the placed object as the goal image shows it."""
    P_world: np.ndarray
    """(S, 3) float64 world metres: the scene."""
    N_world: np.ndarray
    """(S, 3) float64 unit normals of ``P_world``."""
    voxel_m: float
    """Voxel size used for downsampling the object clouds P_obj and P_obj_gen, metres."""
    world_voxel_m: float
    """Voxel size used for downsampling P_world, metres."""
    P_obj_gen_core: np.ndarray | None = None
    """(M', 3) float64 world metres: ``P_obj_gen`` from the goal mask eroded by ``gen_core_erode_px``: without
    the outline, where the monocular depth mixes object and background (for the visible-surface alignment;
    the footprint needs the outline: the lowest points, the tops of thin parts). None: not made."""
    goal_mask: np.ndarray | None = None
    """(H, W) bool, scene camera grid: the goal mask ``P_obj_gen`` was lifted from: segment's, less the parts
    where the aligned goal depth shows the scene's surface unchanged (``lift_clouds.drop_unchanged``); the
    silhouette fit uses it too. None: segment's mask as it was."""
    gen_occluded: np.ndarray | None = None
    """(M,) bool per point of ``P_obj_gen``: next to a nearer part of the goal image outside the mask
    (``lift_clouds.next_to_occluder``), where the monocular depth is pulled towards that part. None: not
    tested."""
    n_obj_base: int = 0
    """How many of ``P_obj``'s last points are its base completion (tasks/object_base.py: the lower part the
    sensor left without depth, from the mask down to the stand), not measured; 0: none."""

    def __post_init__(self):
        if self.gen_occluded is not None and np.shape(self.gen_occluded) != (len(self.P_obj_gen),):
            raise ValueError(f"Clouds.gen_occluded has shape {np.shape(self.gen_occluded)}, P_obj_gen "
                             f"{len(self.P_obj_gen)} points: the flags belong to another cloud")

    def previews(self) -> dict[str, np.ndarray]:
        """The scene with the generated object (whole, and zoomed on the object), and the object view's cloud."""
        occ = np.zeros(len(self.P_obj_gen), bool) if self.gen_occluded is None else self.gen_occluded
        layers = [(self.P_world, pv.GREY, "scene P_world"), (self.P_obj_gen[~occ], pv.BLUE, "goal object P_obj_gen"),
                  (self.P_obj_gen[occ], pv.ORANGE, "next to an occluder")]
        whole = pv.scatter_render(layers, (400, 300), legend=False, title="scene")
        zoom = pv.scatter_render(layers, (400, 300), frame=self.P_obj_gen if len(self.P_obj_gen) else None,
                                 legend=False, title="around the object")
        both = pv.stack_h(whole, zoom)
        nb = self.n_obj_base
        obj = [(self.P_obj[:len(self.P_obj) - nb], pv.RED, "object view P_obj (measured)")]
        if nb:
            obj.append((self.P_obj[len(self.P_obj) - nb:], pv.PURPLE, "base completion (not measured)"))
        out = {"clouds": pv.with_legend(both, [(lab, c) for _, c, lab in layers]),
               "P_obj": pv.scatter_render(obj)}
        if self.goal_mask is not None:
            m = _small(np.repeat(255 * self.goal_mask[..., None].astype(np.uint8), 3, axis=2))
            out["lifted_goal_mask"] = pv.stack_v(m, pv.caption(m.shape[1], "white: the goal mask P_obj_gen was "
                                                               "lifted from (scene camera grid)"))
        return out


@register_artifact
@dataclass(frozen=True)
class ContactFootprint:
    """``footprint``: where the placed object touches its support."""

    SCHEMA = "6"

    P_contact: np.ndarray
    """(C, 3) float64 world metres: dense contact footprint on the support."""
    normal: np.ndarray
    """(3,) float64 unit support-plane normal (world, pointing up out of the support)."""
    height_m: float
    """Support-plane offset: points p on it satisfy normal . p = height_m."""
    centre: np.ndarray
    """(3,) float64 world metres: footprint centre on the support plane."""
    n_candidates: int
    """Lowest points of P_obj_gen taken as contact candidates."""
    n_supported: int
    """Candidates that found a support surface within tolerance."""
    P_candidates: np.ndarray
    """(n_candidates, 3) float64 world metres: the contact candidates (lowest points of P_obj_gen)."""
    depth_rescale: float = 1.0
    """Factor P_obj_gen was scaled by about the scene camera's centre to meet its support (1: none)."""
    support_source: str = "scene"
    """Where the support plane comes from: ``scene`` (P_world), ``scene_rescaled`` (P_world after the depth
    rescale), ``goal_object`` (the generated object's own lowest points: a support the scene camera sees
    edge-on leaves no points in P_world), ``scene_below_occluder``, or with no goal depth
    (tasks/support_from_mask.py) ``goal_mask_base`` (the scene depth under the goal mask's base; then
    ``P_candidates`` are those points, ``P_contact`` the ones on the plane, ``centre`` a first guess) or
    ``goal_point`` (the scene depth around a clicked pixel; ``centre`` where its ray meets the plane)."""
    height_ratio: float = float("nan")
    """The generated object's height above the support over the real object's (``footprint.check_heights``;
    without the points next to an occluder where that was needed). Below ``height_ratio_range``: a mostly low
    object whose low part alone the mask holds (``footprint.low_top_share``). NaN: not measured."""
    overlay: np.ndarray | None = None
    """(h, w, 3) uint8: the scene image with the support plane, the candidates and the footprint drawn
    (tasks/overlays.py; for the preview only); None: not drawn."""

    def previews(self) -> dict[str, np.ndarray]:
        """Contact candidates (blue), the footprint on the support (green) and its centre (black); and the same
        over the scene image with the fitted plane."""
        out = {"footprint": pv.scatter_render(
            [(self.P_candidates, pv.BLUE, f"contact candidates ({self.n_candidates})"),
             (self.P_contact, pv.GREEN, f"footprint ({self.n_supported} supported)"),
             (np.asarray(self.centre).reshape(1, 3), (0, 0, 0), "centre")])}
        if self.overlay is not None:
            out["over_scene"] = pv.with_legend(self.overlay, [
                (f"support plane z = {self.height_m:.3f} m (5 cm grid; {self.support_source})", pv.AMBER),
                ("contact candidates", pv.BLUE), ("footprint", pv.GREEN), ("centre", (0, 0, 0))])
        return out


@register_artifact
@dataclass(frozen=True)
class Placement:
    """``place_object``: the real object geometry in the gripper and set on the footprint."""

    SCHEMA = "12"

    T_world_ee: np.ndarray
    """(4, 4) float64 current end-effector pose from the AM pose, joints and forward kinematics."""
    P_obj_grip: np.ndarray
    """(N, 3) float64 world metres: object points as held in the gripper now: the observed cloud, then the
    ``n_completed`` points the shape completion added (a round object's unseen side, or a mirror image)."""
    T_world_obj_grip: np.ndarray
    """(4, 4) float64 pipeline object frame in the gripper: origin at the centroid of P_obj_grip, rotation
    that of ``T_world_ee @ inv(T_world_ee_grasp)`` (so the object frame is world-aligned in the object view)."""
    T_world_obj_goal: np.ndarray
    """(4, 4) float64 the same object frame at the placement."""
    P_obj_goal: np.ndarray
    """(N, 3) float64 world metres: P_obj_grip moved rigidly to the placement (same point order)."""
    yaw_correction_rad: float
    """Yaw applied about the support normal on top of the gripper orientation."""
    P_contact: np.ndarray
    """(C, 3) float64 world metres: the contact footprint it was set on (copied for the preview)."""
    grounding: str
    """contact | centroid: what the object's xy was set over (footprint centre, or P_obj_gen's centroid)."""
    silhouette_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) float64 world metres: in-plane shift applied by the silhouette fit (zeros when not applied)."""
    silhouette_iou: float = float("nan")
    """IoU of the placed object's projected outline with the goal mask (after the fit; NaN: not run)."""
    silhouette_iou_start: float = float("nan")
    """The same before the silhouette fit (after the visible alignment when that ran); NaN without a goal
    mask."""
    silhouette_applied: bool = False
    """Whether the silhouette fit moved the object (refine: silhouette, and its IoU reached the minimum)."""
    visible_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) float64 world metres: in-plane shift applied by the visible-surface alignment (refine: visible;
    zeros otherwise)."""
    support_normal: np.ndarray | None = None
    """(3,) float64 unit normal (world, up) of the support plane the object was set on (the footprint's);
    None: unknown (the planner then fits one to ``P_contact``)."""
    support_height_m: float | None = None
    """Its offset: points p on it satisfy ``support_normal . p = support_height_m``."""
    drawn_scale: float = float("nan")
    """The silhouette fit's estimate of the size the editor drew the object at, relative to the real one
    (used for the visible refit, never applied to the object: it keeps its size); NaN: no fit."""
    drawn_yaw_rad: float = float("nan")
    """... and of how far the drawn object is turned about the support normal from the placement."""
    level_correction_rad: float = 0.0
    """Tilt taken out of the held object at the placement (its up axis as held turned onto the support
    normal; place_object ``level``), radians."""
    along_disagreement_m: float = float("nan")
    """Where the silhouette fit puts the object along the scene camera's line of sight (projected on the
    support plane) minus where the visible alignment puts it, metres (+: the fit, farther from the camera).
    Centimetres mean one of the two is wrong (the depth's scale, or a hidden base): check the previews.
    NaN: no fit."""
    n_completed: int = 0
    """How many of the last points of ``P_obj_grip`` (and ``P_obj_goal``) the shape completion added, not
    observed (place_object ``complete``); 0: none."""
    visible_surface: str = ""
    """What the visible alignment drew of the object (place_object ``visible_model``): ``box``, or
    ``hull`` for an object that is not box-like, either with ``+open`` for a hollow one drawn as its open
    shell (``open_margin_m``); empty: the alignment did not run."""
    checks: dict[str, float] = field(default_factory=dict)
    """The self-checks' values (tasks/self_check.py): ``outline_iou``, ``mask_scale``, ``unexplained_part``,
    ``mask_parts``, ``base_offset_m`` (NaN: the base is hidden); empty without a goal mask."""
    confidence: float = float("nan")
    """The checks' smallest margin to their refusal limits, in [0, 1] (1: the evidence agrees exactly, 0: at
    a limit); NaN without a goal mask."""
    path: str = "depth"
    """Which grounding produced it: ``depth`` (the goal depth's clouds, then the outline), ``mask`` (no goal
    depth: the support under the goal mask's base, the position from its outline alone) or ``goal_point``
    (stood on the support under a clicked pixel, centred there)."""
    overlay: np.ndarray | None = None
    """(h, w, 3) uint8: the goal image (the scene image for a goal point) with the goal mask's outline and the
    placed object's projected outline drawn (tasks/overlays.py; for the preview only); None: not drawn."""
    estimates: dict[str, float] = field(default_factory=dict)
    """Where each position estimate would put the object, from the placement, metres, along the scene camera's
    line of sight projected on the support (+: farther) and across it: ``visible`` (the visible alignment),
    ``silhouette`` (the fit's own answer), ``refit`` (the visible alignment redone at the drawn size, before
    the robust mean), ``base_along_m`` (the goal mask's lowest point on the support). Empty without a fit."""

    def previews(self) -> dict[str, np.ndarray]:
        """The footprint (green), the held object (red) and the placed one (orange); added points in purple."""
        k = len(self.P_obj_grip) - self.n_completed
        layers = [(self.P_contact, pv.GREEN, "footprint"), (self.P_obj_grip[:k], pv.RED, "held object"),
                  (self.P_obj_goal[:k], pv.ORANGE, "placed object"),
                  (self.P_obj_grip[k:], pv.PURPLE, "shape completion"), (self.P_obj_goal[k:], pv.PURPLE, "")]
        whole = pv.scatter_render(layers, (400, 300), legend=False, title="gripper to placement")
        zoom = pv.scatter_render(layers, (400, 300), elevation_deg=85.0, legend=False, title="at the placement, "
                                 "from above", frame=np.concatenate([self.P_obj_goal, self.P_contact]))
        out = {"placement": pv.with_legend(pv.stack_h(whole, zoom),
                                           [(lab, c) for _, c, lab in layers if lab and len(_)])}
        if self.overlay is not None:
            iou = "" if np.isnan(self.silhouette_iou) else f", IoU {self.silhouette_iou:.2f}"
            out["over_goal"] = pv.with_legend(self.overlay, [
                ("goal mask", pv.BLUE), (f"placed object, real size ({self.path}{iou})", pv.ORANGE)]
                + ([("goal point", pv.RED)] if self.path == "goal_point" else []))
        return out


def _small(img: np.ndarray, max_side: int = 480) -> np.ndarray:
    """Downscale an RGB preview so its longer side is at most ``max_side`` pixels."""
    import cv2

    h, w = img.shape[:2]
    f = max_side / max(h, w)
    return img if f >= 1 else cv2.resize(img, (int(w * f), int(h * f)), interpolation=cv2.INTER_AREA)


def scatter_render(layers: list[tuple[np.ndarray, tuple[int, int, int]]], size: tuple[int, int] = (400, 300),
                   azimuth_deg: float = -60.0, elevation_deg: float = 30.0) -> np.ndarray:
    """Orthographic render of world point clouds with depth shading, axes and a scale bar (kept here for its
    importers; the renderer is ``artifacts.previews.scatter_render``)."""
    return pv.scatter_render(layers, size, azimuth_deg, elevation_deg)
