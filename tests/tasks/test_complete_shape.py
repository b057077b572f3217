"""Shape completion by revolution: a round object seen from one side gets its unseen half about its true
axis (a hollow one's inner wall, a lid or a handle do not pull it); a box does not; a ring the object view
contradicts is left out; place_object uses the completion."""

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from artifacts.geometry import inv_T, look_at, make_T, rotation_about_axis, transform_points
from artifacts.grounding import Clouds, ContactFootprint, Masks
from tasks.complete_shape import fit_revolution, revolution_rings
from tasks.config_grounding import PlaceObjectConfig
from tasks.lift_clouds import lift_masked
from tasks.place_object import grip_transform, place_object
from tests.tasks.synth import CAM_OBJECT, K_BENCH, tiny_task
from tests.tasks.synth import render_solids as render

K = K_BENCH


def rect(P):
    """Centre (2,) and sorted sides (2,) of the minimum-area rectangle around P's xy."""
    (cx, cy), (w, h), _ = cv2.minAreaRect(P[:, :2].astype(np.float32))
    return np.array([cx, cy]), np.sort([w, h])


CAM = CAM_OBJECT
CAM_LEVEL = look_at([0.55, 0.2, 0.1], [0.0, 0.0, 0.07])  # below the top: the front half of the wall only
CYLINDER = (0.0, 0.0, 0.035, 0.0, 0.14)  # a 7 cm bottle-like cylinder at the origin


def test_a_round_object_seen_from_one_side_is_completed_about_its_true_axis():
    depth, mask = render(CAM_LEVEL, cylinders=[CYLINDER])
    P = lift_masked(depth, K, CAM_LEVEL, mask)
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
    P = lift_masked(depth, K, CAM, mask)
    rings, rev = revolution_rings(P, K, CAM, depth, mask)
    assert rings.shape == (0, 3)
    assert rev is not None and rev.residual_ratio > 0.05  # the corners miss the circle, but not by enough:
    loose, _ = revolution_rings(P, K, CAM, depth, None, free_space_m=0.5, min_box_over_circle=0.0)
    assert len(loose)  # without the object view's word, nor the rectangle's, the rings would stand
    assert rev.box_ratio < rev.residual_ratio  # the rectangle test alone refuses it as well
    assert revolution_rings(P, K, CAM, depth, None, free_space_m=0.5)[0].shape == (0, 3)


def test_a_ring_the_object_view_contradicts_is_left_out():
    """A can on a long plate: the plate's slices fit circles that reach past its long sides onto the floor.
    The floor there is at the rings' own depth, so only the object mask rules those rings out."""
    plate = (-0.08, 0.08, -0.03, 0.03, 0.0, 0.012)
    can = (0.0, 0.0, 0.03, 0.012, 0.17)
    depth, mask = render(CAM, cylinders=[can], boxes=[plate])
    P = lift_masked(depth, K, CAM, mask)
    rings, rev = revolution_rings(P, K, CAM, depth, mask)
    assert rev.radii[0] > 0.05  # the plate's slice
    assert len(rings) and rings[:, 2].min() > 0.02  # the can's rings only (the slices up to the plate top left out)
    np.testing.assert_allclose(np.linalg.norm(rings[:, :2] - rev.axis_xy, axis=1).max(), 0.03, atol=0.003)
    no_mask, _ = revolution_rings(P, K, CAM, depth, None)
    assert no_mask[:, 2].min() < 0.012  # by depth alone the plate's ring stands


def _tape_roll_cloud(cam_xy, r_out=0.047, r_in=0.033, h=0.05, noise=0.0005):
    """A tape roll's cloud as a camera at ``cam_xy`` (and above it) sees it: the outer wall where it faces
    the camera and, through the hole, the inner wall's far side, in 5 mm rings up its height."""
    rng = np.random.default_rng(3)
    a = np.radians(np.arange(0.0, 360.0, 4.0))
    u = np.c_[np.cos(a), np.sin(a)]
    to_cam = np.asarray(cam_xy, float) - u * r_out
    outer = u[np.einsum("ij,ij->i", u, to_cam) > 0] * r_out
    inner = u[np.einsum("ij,ij->i", -u, np.asarray(cam_xy, float) - u * r_in) > 0] * r_in
    ring = np.concatenate([outer, inner])
    P = np.concatenate([np.c_[ring, np.full(len(ring), z)] for z in np.arange(0.0025, h, 0.005)])
    return P + rng.normal(0.0, noise, P.shape)


def test_a_hollow_object_is_fitted_on_the_wall_that_faces_the_camera():
    """Seen from above, a tape roll shows its outer wall's near half and its inner wall's far half. One
    circle through both is 4.0 cm across a 4.7 cm roll, 0.7 cm nearer the camera; fitted to the points whose
    normal faces the camera, it is the outer wall."""
    cam_xy = np.array([0.6, 0.0])
    P = _tape_roll_cloud(cam_xy)
    both = fit_revolution(P, slice_m=0.01)
    assert both.axis_xy[0] > 0.005 and np.median(both.radii) < 0.042  # pulled towards the camera, shrunk
    rev = fit_revolution(P, slice_m=0.01, cam_xy=cam_xy)
    np.testing.assert_allclose(rev.axis_xy, [0, 0], atol=0.001)
    np.testing.assert_allclose(rev.radii, 0.047, atol=0.001)
    assert rev.span_deg == 360  # the far inner wall and the near outer wall: the whole turn


def test_a_lidded_can_and_a_mug_are_fitted_on_their_walls():
    """A can seen from above: its lid's slice holds points at every radius up to the wall's. A mug: its
    handle stands off the wall. Neither may pull the shared axis or the other slices' radii."""
    can = (0.0, 0.0, 0.033, 0.0, 0.12)
    handle = (0.03, 0.05, -0.006, 0.006, 0.03, 0.09)
    for name, boxes in (("can", []), ("mug", [handle])):
        depth, mask = render(CAM, cylinders=[can], boxes=boxes)
        P = lift_masked(depth, K, CAM, mask)
        rev = fit_revolution(P, slice_m=0.01, cam_xy=CAM[:2, 3])
        np.testing.assert_allclose(rev.axis_xy, [0, 0], atol=0.001, err_msg=name)
        assert np.median(rev.radii) == pytest.approx(0.033, abs=0.001), name
    rings, _ = revolution_rings(P, K, CAM, depth, mask)  # the mug (this handle fails the roundness test)
    assert len(rings) == 0
    depth, mask = render(CAM, cylinders=[can])
    rings, _ = revolution_rings(lift_masked(depth, K, CAM, mask), K, CAM, depth, mask)
    r = np.linalg.norm(rings[:, :2], axis=1)
    assert np.median(r) == pytest.approx(0.033, abs=0.001) and r.max() < 0.035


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
    P = lift_masked(depth, K, CAM_LEVEL, mask)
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
    P = lift_masked(depth, K, CAM_LEVEL, mask)
    rings, _ = revolution_rings(P, K, CAM_LEVEL, depth, mask, spacing_m=0.0025)
    assert len(rings) and rings[:, 2].min() == P[:, 2].min()
    Q, n = np.concatenate([P, rings]), np.array([0, 0, 1.0])
    scene = look_at([0.1, -0.8, 0.5], [0.0, 0.0, 0.03])
    _, goal = render(scene, cylinders=BOWL)
    no_depth = np.zeros(goal.shape, np.float32)
    iou = {drop: silhouette_iou(hull_outline(Q, n, drop=drop), goal, K, scene, no_depth) for drop in (True, False)}
    assert iou[False] > 0.82 and iou[True] < iou[False] - 0.08, iou


def test_place_object_drops_and_inflates_only_an_uncompleted_cloud(monkeypatch):
    import tasks.place_object as po

    task, clouds, fp, masks = _round_object_task()
    masks = dataclasses.replace(masks, goal_mask=np.pad(np.ones((40, 40), bool), ((200, 240), (300, 300))))
    drops = []
    real = po.hull_outline

    def spy(P, n, inflate_m=0.0, drop=True):
        drops.append((drop, inflate_m))
        return real(P, n, inflate_m, drop=drop)

    monkeypatch.setattr(po, "hull_outline", spy)
    for complete in ("revolve", "none"):
        drops.clear()
        cfg = PlaceObjectConfig(refine="silhouette", complete=complete, self_check="record")  # the mask is arbitrary
        out = place_object(fp, clouds, task, masks, cfg)
        # The completed outline is its rings, on the fitted wall: not inflated by the observed voxels' half.
        expected = (False, 0.0) if complete == "revolve" else (True, 0.5 * clouds.voxel_m)
        assert drops and set(drops) == {expected} and (out.n_completed > 0) == (complete == "revolve")


def test_a_completed_object_is_fitted_to_the_goal_mask_unturned(monkeypatch):
    """Turned about its axis, a round object's outline changes only by what is not round (the noise)."""
    import tasks.place_object as po

    task, clouds, fp, masks = _round_object_task()
    masks = dataclasses.replace(masks, goal_mask=np.pad(np.ones((40, 40), bool), ((200, 240), (300, 300))))
    yaws = []
    real = po.fit_silhouette
    monkeypatch.setattr(po, "fit_silhouette", lambda *a, **k: yaws.append(k["yaws_deg"]) or real(*a, **k))
    cfg = PlaceObjectConfig(refine="silhouette", silhouette_yaws_deg=(-10.0, 0.0, 10.0),
                            self_check="record")  # about the completion; the mask is arbitrary
    for complete, expected in (("revolve", (0.0,)), ("none", (-10.0, 0.0, 10.0))):
        yaws.clear()
        out = place_object(fp, clouds, task, masks, cfg.model_copy(update={"complete": complete}))
        assert yaws == [expected] and (out.n_completed > 0) == (complete == "revolve"), complete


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
    P = lift_masked(depth, K, CAM, mask)
    assert po._fill(hull_outline(P, n), box_outline(P, n), n) > 0.95
    depth, mask = render(CAM_LEVEL, cylinders=[CYLINDER])
    P = lift_masked(depth, K, CAM_LEVEL, mask)
    Q = np.concatenate([P, revolution_rings(P, K, CAM_LEVEL, depth, mask)[0]])
    assert abs(po._fill(hull_outline(Q, n, drop=False), box_outline(Q, n), n) - np.pi / 4) < 0.02


def _wooden_block():
    """A wooden block's object cloud from the seed-1 benchmark (t006), whose near face is almost straight,
    and the object camera's xy."""
    f = Path(__file__).parent / "data" / "wooden_block_cloud.txt"
    with open(f) as fh:
        cam_xy = np.array([float(v) for v in fh.readline().split("camera_xy")[1].split()])
    return np.loadtxt(f), cam_xy


def test_a_refit_circle_far_larger_than_the_object_is_not_kept():
    """The block's near face is almost straight: a circle kilometres across fits it with a tiny residual
    ratio. Its rings would have been billions of points (seed-1 t006 ran out of memory)."""
    P, cam_xy = _wooden_block()
    assert fit_revolution(P, 0.01, cam_xy=cam_xy, max_radius_growth=np.inf).radii.max() > 100.0
    rev = fit_revolution(P, 0.01, cam_xy=cam_xy)
    assert rev.radii.max() < 0.06
    np.testing.assert_allclose(rev.radii, fit_revolution(P, 0.01).radii)  # the plain fit's


def test_a_circle_wider_than_the_cloud_is_no_wall_of_it(monkeypatch):
    import tasks.complete_shape as cs

    P, cam_xy = _wooden_block()
    huge = cs.Revolution(axis_xy=np.array([0.0, 0.0]), heights=np.array([0.01, 0.02]), radii=np.array([50.0, 50.0]),
                         residual_ratio=0.01, span_deg=360.0, box_ratio=1.0)
    monkeypatch.setattr(cs, "fit_revolution", lambda *a, **k: huge)
    rings, rev = cs.revolution_rings(P, K, CAM, np.ones((480, 640), np.float32))
    assert len(rings) == 0 and rev is huge


def _benchmark_cloud(name):
    """An object cloud from a benchmark run (tests/tasks/data) and its object view's T_world_cam (4, 4)."""
    f = Path(__file__).parent / "data" / name
    with open(f) as fh:
        T = np.array([float(v) for v in fh.readline().split("T_world_cam")[1].split()]).reshape(4, 4)
    return np.loadtxt(f), T


def test_a_cube_a_circle_nearly_fits_is_not_round_but_a_mug_is():
    """Seen from above, a cube's corners miss its circles by less than a box's: the seed-0 t064 green
    cube passed the residual and span tests and got rings. The rectangle around its points explains them
    about twice as well; a red mug's (the least round of the round objects, by its handle) do not."""
    no_view = np.zeros((480, 640), np.float32)  # no valid depth: the carve contradicts no ring
    P, T = _benchmark_cloud("green_cube_cloud.txt")
    rings, rev = revolution_rings(P, K, T, no_view, min_box_over_circle=0.0)
    assert rev.residual_ratio < 0.1 and rev.span_deg >= 120 and len(rings)  # round by the other tests
    assert rev.box_ratio < 0.5 * rev.residual_ratio
    assert revolution_rings(P, K, T, no_view)[0].shape == (0, 3)
    P, T = _benchmark_cloud("red_mug_cloud.txt")
    rings, rev = revolution_rings(P, K, T, no_view)
    assert len(rings) and rev.box_ratio > 1.5 * rev.residual_ratio
