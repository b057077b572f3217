"""``place_object``: the real object's geometry, moved to the gripper, then set on the footprint.

``P_obj`` was seen before the grasp; the grasp is rigid, so the object moved with the end effector:
``P_obj_grip = T_world_ee @ inv(T_world_ee_grasp) @ P_obj`` (DESIGN.md section 5). The pipeline's
object frame is ``T_world_obj_grip``: origin at the centroid of ``P_obj_grip``, rotation that of
``T_world_ee @ inv(T_world_ee_grasp)``, i.e. the object frame was world-aligned in the object view.

With ``complete: revolve+mirror`` (default) a round object's cloud first gets the unseen half of its side
wall (tasks/complete_shape.py): ``P_obj_grip`` is then the moved observation followed by those points, and
the silhouette model is their plain hull (not dropped onto the base: the completion holds the base). A
cloud that is not round gets instead its mirror image about the vertical symmetry planes its seen parts fix,
where that adds what the drop onto the base does not (tasks/complete_mirror.py: a toy car's far side,
hidden behind its cabin); it is still dropped and searched over turns like any prism.

The goal keeps the gripper's orientation (the prompt asks the editor for the same orientation; the
flow then needs no re-grasp), levelled (``level``: the object's up axis as held, tilted by the arm's
start posture, turned back onto the support normal, so it stands as the object view saw it) and
optionally turned about the support normal to match the generated object's principal xy axis. It is
then translated so that its lowest point along the normal lies exactly on the support plane, and its
anchor lies over the target in the plane:

- anchor: the centre of the minimum-area rectangle around the object's points projected on the
  plane (default). The cloud is one-sided, seen from one camera, so its point centroid is biased
  towards that camera; the bounding footprint's centre is not (for a box whose top is seen, it is
  exactly the true centre). ``anchor: centroid`` takes the point centroid instead.
- target: the footprint centre (``grounding="contact"``, the paper) or the centroid of ``P_obj_gen``
  projected on the plane (``grounding="centroid"``, the ablation).

With ``refine: visible`` the placement is then slid over the plane until the part of the object's box
the scene camera would see has its centroid on ``P_obj_gen``'s (tasks/visible_fit.py; its core, without
the outline where the monocular depth is blurred): both clouds are one-sided, seen from the same camera,
so the footprint's bias towards the camera (up to half the object's depth in a level view) cancels.

With ``refine: silhouette`` the object is slid over the plane until its projected outline matches the
goal mask best (tasks/silhouette.py); the outline is that of the convex hull of the object's cloud and
its base (``silhouette_model: hull``) or of its box (``box``). The fit also finds the size and turn the
editor drew the object at (``drawn_scale``, ``drawn_yaw_rad``; never applied to the real object); a
completed (round) object is not turned.
``refine: visible+silhouette`` (default) runs that fit from the visible alignment's answer. The visible
alignment draws the object's box, or its hull where the object is not box-like (``visible_model``). The
fit turns the drawn object about ``fit_pivot``: the rectangle's centre, or for an object whose mass lies
well off it (an L-bracket) its hull's volume centroid, so that the real object's centroid goes where the
drawn one's is. The two estimates have different errors: across the camera's line of sight the mask is
sharp, while along it the silhouette knows the distance only from the object's apparent size and image
height (confounded by the editor's size error) and the aligned depth is better. So the fit's shift is
applied with one weight across the line of sight and another along it (``silhouette_weight_across`` 0.9,
``silhouette_weight_along`` 0 by default); on the seed-0 benchmark this measured better than either
estimate alone or an isotropic blend. With ``visible_refit`` the position along the line of sight is
then taken from the visible alignment redone with the box drawn at the fit's size and turn (the
editor's size error biases the first one). With ``silhouette_along_huber_m`` > 0 the position along the
line of sight is finally the Huber-robust mean of that answer and the silhouette fit's own: the two fail
apart (the aligned depth's scale error grows with the distance, 1-2 % of 1.2-2.4 m on the benchmark; the
fit errs where the object's base is hidden or the mask is off), so their average is better than either
where they agree, and a gross error of one moves the answer by at most that threshold.

With no goal depth (``estimate_depth.backend: none``; ``Placement.path`` ``mask``) the footprint is the level
support under the goal mask's base and a first guess of the position (tasks/support_from_mask.py); the
silhouette fit then places the object alone, along the line of sight too (weight 1 both ways): on the known
support the outline's base row fixes the distance. (A score term asking the base rows of outline and mask to
meet measured 2.18 -> 2.04 cm mean on realistic seed 0 but nothing on the fresh seeds 7 and 8, so it went.)
For a goal point (``path``
``goal_point``) the object is stood on the support under the pixel, centred there, and nothing is fitted.
In both the dense footprint is the scene's support under the placed object.

Last, the placement is judged against the goal mask (tasks/self_check.py: the outline's IoU, the mask's size
over the object's, an object-sized part the outline leaves unexplained, the mask's base along the line of
sight): past a limit ``self_check: refuse`` raises ``GroundingInconsistent`` with the figures; the checks,
their ``confidence`` and where each position estimate would have put the object are stored in the Placement.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import inv_T, make_T, plane_basis, rotation_about_axis, rotation_angle, transform_points
from artifacts.grounding import Clouds, ContactFootprint, Masks, Placement
from artifacts.inputs import TaskInputs
from tasks.complete_mirror import mirror_completion
from tasks.complete_shape import revolution_rings
from tasks.config_grounding import PlaceObjectConfig
from tasks.errors import GroundingInconsistent
from tasks.overlays import placement_overlay
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.self_check import judge, placement_checks
from tasks.silhouette import (
    SilhouetteFit,
    box_outline,
    convex_hull,
    fit_silhouette,
    hull_outline,
    silhouette_iou,
    with_base,
)
from tasks.visible_fit import box_surface, hull_surface, open_top, visible_shift

__all__ = ["place_object", "grip_transform", "level_rotation", "anchor_in_plane", "principal_yaw", "mass_centre",
           "fit_pivot"]


def grip_transform(task: TaskInputs) -> tuple[np.ndarray, np.ndarray]:
    """``T_world_ee`` (4, 4) now, and the rigid motion ``T_world_ee @ inv(T_world_ee_grasp)`` (4, 4) of the object."""
    T_world_ee = T_world_ee_from_joints(task.gripper.T_world_base, task.gripper.joint_angles, load_robot(task.robot))
    return T_world_ee, T_world_ee @ inv_T(task.gripper.T_world_ee_grasp)


def level_rotation(up: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation taking the unit vector ``up`` (3,) onto the unit normal ``n`` (3,), about
    their common perpendicular (identity when they agree)."""
    axis = np.cross(up, n)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3)
    return rotation_about_axis(axis / s, float(np.arctan2(s, np.dot(up, n))))


def anchor_in_plane(P: np.ndarray, n: np.ndarray, anchor: str) -> np.ndarray:
    """In-plane anchor (3,) of points ``P`` (N, 3), as a point with zero normal component."""
    import cv2

    B = plane_basis(n)
    uv = P @ B.T
    if anchor == "centroid" or len(P) < 3:
        c2 = uv.mean(axis=0)
    else:
        (cx, cy), _, _ = cv2.minAreaRect(uv.astype(np.float32))
        c2 = np.array([cx, cy], np.float64)
    return c2 @ B


def principal_yaw(P: np.ndarray, n: np.ndarray) -> float:
    """Angle (rad) of the principal axis of ``P`` (N, 3) in the plane of ``n``, in (-pi/2, pi/2]."""
    uv = P @ plane_basis(n).T
    uv = uv - uv.mean(axis=0)
    w, V = np.linalg.eigh(uv.T @ uv)
    ax = V[:, -1]
    a = float(np.arctan2(ax[1], ax[0]))
    return a - np.pi if a > np.pi / 2 else a + np.pi if a <= -np.pi / 2 else a


def _hull_volume(Q: np.ndarray) -> tuple[float, np.ndarray]:
    """Volume and volume centroid (3,) of the convex hull of ``Q`` (N, 3)."""
    V, F = convex_hull(Q)
    o = V.mean(axis=0)
    a, b, c = V[F[:, 0]] - o, V[F[:, 1]] - o, V[F[:, 2]] - o
    vol = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0  # tetrahedra on the hull's faces
    return float(vol.sum()), o + (vol[:, None] * (a + b + c) / 4.0).sum(axis=0) / max(vol.sum(), 1e-15)


def mass_centre(P: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(3,) the volume centroid of the convex hull of ``P`` (N, 3) and of ``P`` dropped along the unit
    normal ``n`` onto its lowest level (the solid ``hull_outline`` stands for)."""
    return _hull_volume(with_base(P, n))[1]


def fit_pivot(P: np.ndarray, n: np.ndarray, cfg: PlaceObjectConfig) -> np.ndarray:
    """In-plane point (3,) of the placed object ``P`` (N, 3) that the silhouette fit turns the drawn object
    about (``fit_pivot``): its rectangle's centre, or its hull's volume centroid where that lies farther
    than ``fit_pivot_min_offset_m`` from it."""
    centre = anchor_in_plane(P, n, cfg.anchor)
    if cfg.fit_pivot == "mass":
        mass = anchor_in_plane(mass_centre(P, n)[None], n, "centroid")
        if np.linalg.norm(mass - centre) > cfg.fit_pivot_min_offset_m:
            return mass
    return centre


def _along(v: np.ndarray, ray: np.ndarray, n: np.ndarray) -> tuple[float, np.ndarray | None]:
    """Component of ``v`` (3,) along the camera ray's projection on the plane of the unit normal ``n``, and
    that unit direction (None, component 0, when the camera looks straight down the normal)."""
    r = ray - (ray @ n) * n
    if np.linalg.norm(r) < 1e-9:
        return 0.0, None
    r = r / np.linalg.norm(r)
    return float(v @ r), r


def _weighted_along_and_across(shift: np.ndarray, ray: np.ndarray, n: np.ndarray, w_along: float,
                               w_across: float) -> np.ndarray:
    """(3,) in-plane ``shift`` scaled by ``w_along`` along the camera ray's projection on the plane of the
    unit normal ``n`` and by ``w_across`` across it (``ray``: camera to object, world)."""
    a, r = _along(shift, ray, n)
    if r is None:  # looking straight down the normal: no along direction
        return w_across * shift
    return w_along * a * r + w_across * (shift - a * r)


def _refit_along(shift: np.ndarray, fit: SilhouetteFit, base: np.ndarray, corners: np.ndarray, n: np.ndarray,
                 ray: np.ndarray, P_gen: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                 scene_depth: np.ndarray, surface: tuple[np.ndarray, np.ndarray] | None = None,
                 self_occluding: bool = False) -> np.ndarray:
    """(3,) in-plane ``shift`` with its component along the camera ray's projection replaced by where the
    visible surface of the object's box ``corners`` (8, 3), drawn as the silhouette ``fit`` found it (scaled
    and turned about ``base``, at ``base + fit.shift``), has its centroid on ``P_gen``'s (M, 3) as the scene
    camera (K, T_world_cam, scene_depth) sees it.

    The first visible alignment used the real object's size, but the editor drew it up to 20 % larger or
    smaller: a smaller drawn object shows its visible faces nearer its base centre, so matching the real
    size's faces to them puts the object too far along the line of sight. ``surface`` (samples and normals,
    as ``visible_shift`` takes them, at the object's placement, ``self_occluding`` as there) is drawn so
    instead of the box."""
    R = rotation_about_axis(n, fit.yaw_rad)
    drawn = base + fit.shift + fit.scale * (corners - base) @ R.T
    if surface is not None:
        surface = (base + fit.shift + fit.scale * (surface[0] - base) @ R.T, surface[1] @ R.T)
    v = visible_shift(drawn, n, P_gen, K, T_world_cam, scene_depth, surface=surface, self_occluding=self_occluding)
    a, r = _along(shift, ray, n)
    return shift if r is None else shift - a * r + ((fit.shift + v) @ r) * r


def _fill(V: np.ndarray, corners: np.ndarray, n: np.ndarray) -> float:
    """Volume of the convex hull of ``V`` (M, 3) over that of the box ``corners`` (8, 3): 1 for a box,
    pi/4 for an upright cylinder, about half for an L-bracket."""
    lo = corners[0::2]
    box = np.linalg.norm(lo[1] - lo[0]) * np.linalg.norm(lo[3] - lo[0]) * float((corners[1] - corners[0]) @ n)
    return _hull_volume(V)[0] / max(box, 1e-12)


def _huber_along(shift: np.ndarray, fit_shift: np.ndarray, ray: np.ndarray, n: np.ndarray, delta_m: float
                 ) -> np.ndarray:
    """(3,) in-plane ``shift`` with its component along the camera ray's projection on the plane of ``n``
    replaced by the Huber-robust mean (threshold ``delta_m``) of it and ``fit_shift``'s: the average when
    they differ by up to ``2 * delta_m``, else ``shift``'s moved ``delta_m`` towards ``fit_shift``'s."""
    d, r = _along(fit_shift - shift, ray, n)
    return shift if r is None else shift + float(np.clip(0.5 * d, -delta_m, delta_m)) * r


def _estimates(est: dict[str, np.ndarray], final: np.ndarray, ray: np.ndarray, n: np.ndarray) -> dict[str, float]:
    """``Placement.estimates``: each in-plane shift of ``est`` less the ``final`` one, split along the camera
    ray's projection on the plane of ``n`` and across it (``<name>_along_m``, ``<name>_across_m``)."""
    r = _along(np.zeros(3), ray, n)[1]
    if r is None:
        return {}
    across = np.cross(n, r)
    out = {}
    for name, v in est.items():
        d = v - final
        out[f"{name}_along_m"] = float(d @ r)
        if name != "base":  # the base row says nothing across the line of sight
            out[f"{name}_across_m"] = float(d @ across)
    return out


def _support_under(P_goal: np.ndarray, clouds: Clouds, n: np.ndarray, h: float, fallback: np.ndarray,
                   tol_m: float = 0.01) -> np.ndarray:
    """(C, 3) the dense footprint: the points of the scene cloud within ``tol_m`` of the support plane
    (``n``, ``h``) under the placed object's xy hull (``P_goal`` (N, 3)); ``fallback`` when fewer than 3."""
    from tasks.footprint import inside_convex_hull_xy

    P = clouds.P_world
    on = np.abs(P @ n - h) < tol_m
    under = np.zeros(len(P), bool)
    under[on] = inside_convex_hull_xy(P[on], P_goal)
    return P[under] if under.sum() >= 3 else fallback


def place_object(fp: ContactFootprint, clouds: Clouds, task: TaskInputs, masks: Masks | None,
                 cfg: PlaceObjectConfig, grounding: str = "contact") -> Placement:
    """Set the real object (P_obj, moved to the gripper) on the footprint; see the module docstring.

    ``masks`` (the goal mask) is needed only by ``refine: silhouette``, and only when ``clouds`` carries no
    goal mask of its own; None and no such mask skips the fit."""
    if grounding not in ("contact", "centroid"):
        raise ValueError(f"grounding must be 'contact' or 'centroid', got {grounding!r}")
    T_world_ee, T_move = grip_transform(task)
    P_added = np.zeros((0, 3))
    ov, obj_mask = task.object_view, None if masks is None else masks.obj_mask
    if cfg.complete != "none":
        P_added, _ = revolution_rings(clouds.P_obj, task.K, ov.T_world_cam, ov.depth, obj_mask,
                                      slice_m=cfg.revolve_slice_m, max_residual=cfg.revolve_max_residual,
                                      min_span_deg=cfg.revolve_min_span_deg,
                                      min_box_over_circle=cfg.revolve_min_box_over_circle,
                                      free_space_m=cfg.revolve_free_space_m,
                                      max_contradicted=cfg.revolve_max_contradicted,
                                      spacing_m=0.5 * clouds.voxel_m)
    is_round = len(P_added) > 0
    if not is_round and cfg.complete == "revolve+mirror":
        P_added = mirror_completion(clouds.P_obj, task.K, ov.T_world_cam, ov.depth, obj_mask)
    P_grip = transform_points(T_move, np.concatenate([clouds.P_obj, P_added]))
    c_grip = P_grip.mean(axis=0)
    T_world_obj_grip = make_T(T_move[:3, :3], c_grip)
    n = np.asarray(fp.normal, np.float64) / np.linalg.norm(fp.normal)
    # The object frame was world-aligned in the object view, so its z axis is the object's up as it stood.
    R_level = level_rotation(T_world_obj_grip[:3, 2], n) if cfg.level else np.eye(3)
    yaw = 0.0
    if cfg.yaw == "align_to_generated" and len(clouds.P_obj_gen) >= 3:
        d = principal_yaw(clouds.P_obj_gen, n) - principal_yaw((P_grip - c_grip) @ R_level.T, n)
        yaw = float((d + np.pi / 2) % np.pi - np.pi / 2)  # an axis has no sign: the smallest turn mod pi
    R_turn = rotation_about_axis(n, yaw) @ R_level  # from the grip to the goal: levelled, then turned
    P_rot = (P_grip - c_grip) @ R_turn.T  # about the centroid, still to be translated
    target = fp.centre if grounding == "contact" else clouds.P_obj_gen.mean(axis=0)
    # In-plane: anchor over the target. Along the normal: lowest point on the plane (no gap, no penetration).
    t_plane = anchor_in_plane(target[None], n, "centroid") - anchor_in_plane(P_rot, n, cfg.anchor)
    t_normal = (fp.height_m - float((P_rot @ n).min())) * n
    c_goal = t_plane + t_normal
    T_world_obj_goal = make_T(R_turn @ T_world_obj_grip[:3, :3], c_goal)
    P_goal = transform_points(T_world_obj_goal @ inv_T(T_world_obj_grip), P_grip)
    shift, iou, iou0, applied = np.zeros(3), float("nan"), float("nan"), False
    v_shift = np.zeros(3)
    view = task.scene_view
    # The visible alignment compares centroids: the cloud without the blurred outline (lift_clouds).
    P_vis = clouds.P_obj_gen if clouds.P_obj_gen_core is None else clouds.P_obj_gen_core

    # A completed round cloud has its far side and its base already: dropping it would widen a bowl's base
    # to its rim. Its outline is then mostly its rings, on the wall the fit found (radii measured within
    # 0.1 cm of the true ones: tape roll, cans, jar, mug), so it is not inflated by the half voxel the
    # observed points may lie inside the surface.
    drop = not is_round
    inflate_m = 0.5 * clouds.voxel_m if drop else 0.0

    def outline(P: np.ndarray) -> np.ndarray:
        if cfg.silhouette_model == "box":
            return box_outline(P, n)
        return hull_outline(P, n, inflate_m, drop=drop)

    def surface(P: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray] | None, str]:
        """The surface ``visible_shift`` draws (samples, normals; None: the box) and its name
        (``Placement.visible_surface``)."""
        hull = cfg.visible_model == "hull" or (cfg.visible_model == "auto" and _fill(
            hull_outline(P, n, drop=drop), box_outline(P, n), n) <= cfg.visible_hull_max_fill)
        S = hull_surface(outline(P), n) if hull else None
        name = "hull" if hull else "box"
        if cfg.open_margin_m > 0:
            # A hollow object (a tray, a bowl) shows the scene camera its floor, not a lid at its rim.
            ov = task.object_view
            shell = open_top(*(S if hull else box_surface(box_outline(P, n), n)), n,
                             inv_T(T_world_obj_goal @ inv_T(T_world_obj_grip) @ T_move), task.K, ov.T_world_cam,
                             ov.depth, None if masks is None else masks.obj_mask, cfg.open_margin_m)
            if shell is not None:
                return shell, name + "+open"
        return S, name

    drawn_surface, S, shell = "", None, False
    if cfg.refine in ("visible", "visible+silhouette") and len(P_vis) >= 3:
        S, drawn_surface = surface(P_goal)
        shell = drawn_surface.endswith("+open")
        v_shift = visible_shift(box_outline(P_goal, n), n, P_vis, task.K, view.T_world_cam, view.depth, surface=S,
                                self_occluding=shell)
        T_world_obj_goal = T_world_obj_goal.copy()
        T_world_obj_goal[:3, 3] += v_shift
        P_goal = P_goal + v_shift
        S = None if S is None else (S[0] + v_shift, S[1])  # moved with the object, for the refit

    # The mask the goal cloud was lifted from (segment's, less the scene surface the depth showed unchanged).
    goal_mask = clouds.goal_mask
    if goal_mask is None and masks is not None:
        goal_mask = masks.goal_mask
    has_mask = goal_mask is not None and goal_mask.any()
    # Without a goal depth (tasks/support_from_mask.py) the outline is the only evidence of the position,
    # along the line of sight too: there its base row fixes the distance on the known plane.
    path = {"goal_mask_base": "mask", "goal_point": "goal_point"}.get(fp.support_source, "depth")
    w_along = 1.0 if path == "mask" else cfg.silhouette_weight_along
    w_across = 1.0 if path == "mask" else cfg.silhouette_weight_across
    drawn_scale = drawn_yaw = disagree = float("nan")
    est: dict[str, np.ndarray] = {}  # the position estimates, as in-plane shifts from the visible alignment's
    if cfg.refine in ("silhouette", "visible+silhouette") and has_mask:
        base = fit_pivot(P_goal, n, cfg) + fp.height_m * n
        # A completed object is round: turned about its axis its outline changes only by what is not round
        # (a mug's handle, the noise), so a turn search would fit those (seed 0 0.7282 -> 0.7127 cm without).
        fit = fit_silhouette(outline(P_goal), base, n, goal_mask, task.K, view.T_world_cam,
                             view.depth, search_m=cfg.silhouette_search_m, scales=cfg.silhouette_scales,
                             yaws_deg=(0.0,) if is_round else cfg.silhouette_yaws_deg)
        iou0 = fit.iou_start
        if fit.iou >= cfg.min_silhouette_iou:
            drawn_scale, drawn_yaw = fit.scale, fit.yaw_rad
            ray = P_goal.mean(axis=0) - view.T_world_cam[:3, 3]
            shift, applied = _weighted_along_and_across(fit.shift, ray, n, w_along, w_across), True
            if cfg.refine == "visible+silhouette" and cfg.visible_refit and len(P_vis) >= 3:
                shift = _refit_along(shift, fit, base, box_outline(P_goal, n), n, ray, P_vis, task.K,
                                     view.T_world_cam, view.depth, S, shell)
            disagree = _along(fit.shift - shift, ray, n)[0]
            est = {"visible": np.zeros(3), "silhouette": fit.shift, "refit": shift}
            if cfg.silhouette_along_huber_m > 0:
                shift = _huber_along(shift, fit.shift, ray, n, cfg.silhouette_along_huber_m)
            T_world_obj_goal = T_world_obj_goal.copy()
            T_world_obj_goal[:3, 3] += shift
            P_goal = P_goal + shift
        iou = silhouette_iou(outline(P_goal), goal_mask, task.K, view.T_world_cam, view.depth)
    elif has_mask:  # no fit: the outline's agreement with the goal mask, as a check
        iou0 = iou = silhouette_iou(outline(P_goal), goal_mask, task.K, view.T_world_cam, view.depth)
    checks, confidence, estimates = {}, float("nan"), {}
    if has_mask:
        checks = placement_checks(outline(P_goal), n, float(fp.height_m), goal_mask, task.K, view.T_world_cam,
                                  view.depth, float(iou))
        confidence, failed = judge(checks, cfg.min_outline_iou, cfg.max_mask_scale, cfg.max_unexplained_part,
                                   cfg.max_base_offset_m, cfg.max_occupied_share, cfg.min_mask_scale)
        ray = P_goal.mean(axis=0) - view.T_world_cam[:3, 3]
        if est and np.isfinite(checks["base_offset_m"]):
            r = _along(np.zeros(3), ray, n)[1]
            if r is not None:
                est["base"] = shift - checks["base_offset_m"] * r
        estimates = _estimates(est, shift, ray, n)
        if failed and cfg.self_check == "refuse":
            raise GroundingInconsistent("the placement does not explain the goal image: " + "; ".join(failed))
    P_contact = fp.P_contact if path == "depth" else _support_under(P_goal, clouds, n, float(fp.height_m),
                                                                      fp.P_contact)
    return Placement(T_world_ee=T_world_ee, P_obj_grip=P_grip, T_world_obj_grip=T_world_obj_grip,
                     T_world_obj_goal=T_world_obj_goal, P_obj_goal=P_goal, yaw_correction_rad=yaw,
                     level_correction_rad=rotation_angle(np.eye(3), R_level), path=path,
                     P_contact=P_contact, grounding=grounding, silhouette_shift=shift,
                     silhouette_iou=float(iou), silhouette_iou_start=float(iou0), silhouette_applied=applied,
                     visible_shift=v_shift, support_normal=n, support_height_m=float(fp.height_m),
                     drawn_scale=float(drawn_scale), drawn_yaw_rad=float(drawn_yaw),
                     along_disagreement_m=float(disagree), n_completed=len(P_added), visible_surface=drawn_surface,
                     checks=checks, confidence=confidence, estimates=estimates,
                     overlay=placement_overlay(P_goal, None if masks is None else masks.goal_rgb, goal_mask, task))
