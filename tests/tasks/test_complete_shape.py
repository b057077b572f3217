"""Shape completion by revolution: a round object seen from one side gets its unseen half about its true
axis; a box does not; a ring the object view contradicts is left out; place_object uses the completion."""

import dataclasses

import cv2
import numpy as np
import pytest

from artifacts.geometry import inv_T, make_T, rotation_about_axis, transform_points
from artifacts.grounding import Clouds, ContactFootprint, Masks
from tasks.complete_shape import fit_revolution, revolution_rings
from tasks.config import PlaceObjectConfig
from tasks.place_object import grip_transform, place_object
from tests.tasks.synth import tiny_task

K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])  # the benchmark's 640 x 480 at 55 degrees


def look_at(eye, target) -> np.ndarray:
    """(4, 4) T_world_cam of a camera (OpenCV axes) at ``eye`` looking at ``target``, world z up."""
    z = np.subtract(target, eye, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    return make_T(np.stack([x, np.cross(z, x), z], axis=1), eye)


def render(T_world_cam, cylinders=(), boxes=(), shape=(480, 640)):
    """Ray-cast z-depth (H, W) float32 and object mask (H, W) of vertical ``cylinders`` (cx, cy, r, z0, z1)
    and axis-aligned ``boxes`` (x0, x1, y0, y1, z0, z1) standing on the floor z = 0."""
    u, v = np.meshgrid(np.arange(shape[1]), np.arange(shape[0]))
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1) @ T_world_cam[:3, :3].T
    e = T_world_cam[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):  # rays parallel to a face: inf, never the nearest
        t_floor = np.where(d[..., 2] < 0, -e[2] / d[..., 2], np.inf)
        t_obj = np.full(u.shape, np.inf)
        for cx, cy, r, z0, z1 in cylinders:
            ox, oy = e[0] - cx, e[1] - cy
            a = d[..., 0] ** 2 + d[..., 1] ** 2
            b = 2 * (ox * d[..., 0] + oy * d[..., 1])
            disc = b * b - 4 * a * (ox * ox + oy * oy - r * r)
            t_side = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
            z_side = e[2] + t_side * d[..., 2]
            t_side = np.where((disc >= 0) & (t_side > 0) & (z_side >= z0) & (z_side <= z1), t_side, np.inf)
            t_top = (z1 - e[2]) / d[..., 2]
            hx, hy = ox + t_top * d[..., 0], oy + t_top * d[..., 1]
            t_top = np.where((t_top > 0) & (hx * hx + hy * hy <= r * r), t_top, np.inf)
            t_obj = np.minimum(t_obj, np.minimum(t_side, t_top))
        for box in boxes:
            lo, hi = np.array(box[0::2]), np.array(box[1::2])
            t1, t2 = (lo - e) / d, (hi - e) / d
            t_near, t_far = np.minimum(t1, t2).max(axis=-1), np.maximum(t1, t2).min(axis=-1)
            t_obj = np.minimum(t_obj, np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf))
    mask = t_obj < t_floor
    depth = np.minimum(t_obj, t_floor)
    return np.where(np.isfinite(depth), depth, 0).astype(np.float32), mask


def lift(depth, mask, T_world_cam) -> np.ndarray:
    """(N, 3) world points of the masked depth pixels."""
    v, u = np.nonzero(mask & (depth > 0))
    z = depth[v, u]
    P_cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
    return transform_points(T_world_cam, P_cam)


def rect(P):
    """Centre (2,) and sorted sides (2,) of the minimum-area rectangle around P's xy."""
    (cx, cy), (w, h), _ = cv2.minAreaRect(P[:, :2].astype(np.float32))
    return np.array([cx, cy]), np.sort([w, h])


CAM = look_at([0.55, 0.2, 0.45], [0.0, 0.0, 0.07])
CAM_LEVEL = look_at([0.55, 0.2, 0.1], [0.0, 0.0, 0.07])  # below the top: the front half of the wall only
CYLINDER = (0.0, 0.0, 0.035, 0.0, 0.14)  # a 7 cm bottle-like cylinder at the origin


def test_a_round_object_seen_from_one_side_is_completed_about_its_true_axis():
    depth, mask = render(CAM_LEVEL, cylinders=[CYLINDER])
    P = lift(depth, mask, CAM_LEVEL)
    c, sides = rect(P)
    assert np.linalg.norm(c) > 0.015 and sides[0] < 0.04  # the one-sided cloud: half as deep, off the axis
    rings, rev = revolution_rings(P, K, CAM_LEVEL, depth, mask, spacing_m=0.0025)
    np.testing.assert_allclose(rev.axis_xy, [0, 0], atol=0.0015)
    assert np.median(rev.radii) == pytest.approx(0.035, abs=0.0015)
    assert rev.residual_ratio < 0.02 and 120 <= rev.span_deg <= 180  # a level view: about half a turn
    # Every slice completed, and the end slices' rings laid again at the cloud's lowest and highest points.
    assert len(np.unique(rings[:, 2])) == len(rev.radii) + 2
    assert rings[:, 2].min() == P[:, 2].min() and rings[:, 2].max() == P[:, 2].max()
    c, sides = rect(np.concatenate([P, rings]))
    assert np.linalg.norm(c) < 0.002
    np.testing.assert_allclose(sides, [0.07, 0.07], atol=0.003)


def test_a_box_is_not_taken_for_a_round_object():
    box = (-0.04, 0.04, -0.03, 0.03, 0.0, 0.12)
    depth, mask = render(CAM, boxes=[box])
    P = lift(depth, mask, CAM)
    rings, rev = revolution_rings(P, K, CAM, depth, mask)
    assert rings.shape == (0, 3)
    assert rev is not None and rev.residual_ratio > 0.05  # the corners miss the circle, but not by enough:
    loose, _ = revolution_rings(P, K, CAM, depth, None, free_space_m=0.5)
    assert len(loose)  # without the object view's word the rings would stand


def test_a_ring_the_object_view_contradicts_is_left_out():
    """A can on a long plate: the plate's slices fit circles that reach past its long sides onto the floor.
    The floor there is at the rings' own depth, so only the object mask rules those rings out."""
    plate = (-0.08, 0.08, -0.03, 0.03, 0.0, 0.012)
    can = (0.0, 0.0, 0.03, 0.012, 0.17)
    depth, mask = render(CAM, cylinders=[can], boxes=[plate])
    P = lift(depth, mask, CAM)
    rings, rev = revolution_rings(P, K, CAM, depth, mask)
    assert rev.radii[0] > 0.05  # the plate's slice
    assert len(rings) and rings[:, 2].min() > 0.02  # the can's rings only (the slices up to the plate top left out)
    np.testing.assert_allclose(np.linalg.norm(rings[:, :2] - rev.axis_xy, axis=1).max(), 0.03, atol=0.003)
    no_mask, _ = revolution_rings(P, K, CAM, depth, None)
    assert no_mask[:, 2].min() < 0.012  # by depth alone the plate's ring stands


def test_fit_revolution_needs_two_slices():
    P = np.random.default_rng(0).normal(size=(50, 3)) * [0.03, 0.03, 0.001]
    assert fit_revolution(P, slice_m=0.01) is None


def _round_object_task():
    """The cylinder seen by the object view, grasped and carried as in test_place_object, and a footprint."""
    depth, mask = render(CAM_LEVEL, cylinders=[CYLINDER])
    T_world_base = make_T(rotation_about_axis(np.array([0, 0, 1.0]), 0.4), [1.0, -0.5, 1.6])
    T_ee, _ = grip_transform(tiny_task(T_world_base=T_world_base))
    task = tiny_task(T_world_base=T_world_base, T_world_ee_grasp=make_T(T_ee[:3, :3], [0.0, 0.0, 0.1]), K=K,
                     obj_depth=depth, obj_mask=mask, h=480, w=640)
    task = dataclasses.replace(task, object_view=dataclasses.replace(task.object_view, T_world_cam=CAM_LEVEL))
    P = lift(depth, mask, CAM_LEVEL)
    clouds = Clouds(P_obj=P, P_obj_gen=P + [0.3, 0.2, 0.75], P_world=np.zeros((1, 3)),
                    N_world=np.array([[0, 0, 1.0]]), voxel_m=0.005, world_voxel_m=0.01)
    fp = ContactFootprint(P_contact=np.array([[0.3, 0.2, 0.75]]), normal=np.array([0, 0, 1.0]), height_m=0.75,
                          centre=np.array([0.3, 0.2, 0.75]), n_candidates=1, n_supported=1,
                          P_candidates=np.array([[0.3, 0.2, 0.75]]))
    grey = np.zeros((480, 640, 3), np.uint8)
    masks = Masks(obj_mask=mask, goal_mask=np.zeros((480, 640), bool), obj_confidence=1.0, goal_confidence=1.0,
                  method="synthetic", obj_rgb=grey, goal_rgb=grey)
    return task, clouds, fp, masks


def test_place_object_sets_a_round_object_over_the_footprint_by_its_completed_axis():
    task, clouds, fp, masks = _round_object_task()
    _, T_move = grip_transform(task)
    errors = {}
    for complete in ("revolve", "none"):
        out = place_object(fp, clouds, task, masks, PlaceObjectConfig(refine="none", complete=complete))
        T_motion = out.T_world_obj_goal @ inv_T(out.T_world_obj_grip) @ T_move
        axis = transform_points(T_motion, np.array([[0.0, 0.0, 0.07]]))[0]
        errors[complete] = np.linalg.norm(axis[:2] - fp.centre[:2])
        n_obs = len(clouds.P_obj)
        assert len(out.P_obj_grip) == n_obs + out.n_completed == len(out.P_obj_goal)
        # The observed points come first, unchanged by the completion.
        np.testing.assert_allclose(out.P_obj_grip[:n_obs], transform_points(T_move, clouds.P_obj), atol=1e-9)
    assert errors["revolve"] < 0.002 < 0.005 < errors["none"]
    assert out.n_completed == 0  # the last run: complete "none"


BOWL = [(0.0, 0.0, 0.03 + 0.01 * i, 0.015 * i, 0.015 * (i + 1)) for i in range(4)]  # 6 cm base, 12 cm rim


def test_a_completed_bowl_keeps_its_narrow_base_in_the_silhouette_model():
    """A round object wider at the top: its completed cloud already holds its far side and its base, so
    the silhouette model is its plain hull. Dropped onto the base like a prism's, the rim would widen the
    base and the outline would miss the scene camera's view of it."""
    from tasks.silhouette import hull_outline, silhouette_iou

    depth, mask = render(CAM_LEVEL, cylinders=BOWL)
    P = lift(depth, mask, CAM_LEVEL)
    rings, _ = revolution_rings(P, K, CAM_LEVEL, depth, mask, spacing_m=0.0025)
    assert len(rings) and rings[:, 2].min() == P[:, 2].min()
    Q, n = np.concatenate([P, rings]), np.array([0, 0, 1.0])
    scene = look_at([0.1, -0.8, 0.5], [0.0, 0.0, 0.03])
    _, goal = render(scene, cylinders=BOWL)
    no_depth = np.zeros(goal.shape, np.float32)
    iou = {drop: silhouette_iou(hull_outline(Q, n, drop=drop), goal, K, scene, no_depth) for drop in (True, False)}
    assert iou[False] > 0.82 and iou[True] < iou[False] - 0.08, iou


def test_place_object_drops_only_an_uncompleted_cloud_onto_its_base(monkeypatch):
    import tasks.place_object as po

    task, clouds, fp, masks = _round_object_task()
    masks = dataclasses.replace(masks, goal_mask=np.pad(np.ones((40, 40), bool), ((200, 240), (300, 300))))
    drops = []
    real = po.hull_outline
    monkeypatch.setattr(po, "hull_outline", lambda *a, drop=True, **k: drops.append(drop) or real(*a, drop=drop, **k))
    for complete in ("revolve", "none"):
        drops.clear()
        out = place_object(fp, clouds, task, masks, PlaceObjectConfig(refine="silhouette", complete=complete))
        assert drops and set(drops) == {complete == "none"} and (out.n_completed > 0) == (complete == "revolve")


def test_place_object_draws_the_visible_surface_from_the_hull_of_what_is_not_a_box(monkeypatch):
    """``visible_model: auto``: the completed cylinder fills about pi/4 of its box, so its hull is drawn;
    a box fills all of its own."""
    import tasks.place_object as po

    task, clouds, fp, masks = _round_object_task()
    calls = []
    real = po.hull_surface
    monkeypatch.setattr(po, "hull_surface", lambda *a, **k: calls.append(1) or real(*a, **k))
    for model, used in (("auto", True), ("box", False), ("hull", True)):
        calls.clear()
        out = place_object(fp, clouds, task, masks, PlaceObjectConfig(refine="visible", visible_model=model))
        assert bool(calls) == used and out.visible_surface == ("hull" if used else "box"), model
    from tasks.silhouette import box_outline, hull_outline

    n = np.array([0, 0, 1.0])
    depth, mask = render(CAM, boxes=[(-0.04, 0.04, -0.03, 0.03, 0.0, 0.12)])
    P = lift(depth, mask, CAM)
    assert po._fill(hull_outline(P, n), box_outline(P, n), n) > 0.95
    depth, mask = render(CAM_LEVEL, cylinders=[CYLINDER])
    P = lift(depth, mask, CAM_LEVEL)
    Q = np.concatenate([P, revolution_rings(P, K, CAM_LEVEL, depth, mask)[0]])
    assert abs(po._fill(hull_outline(Q, n, drop=False), box_outline(Q, n), n) - np.pi / 4) < 0.02
