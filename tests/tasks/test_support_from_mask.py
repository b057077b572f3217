"""Grounding with no goal depth: the support under the goal mask's base (or a goal point) from the scene depth,
the position from the mask's outline alone (``estimate_depth.backend: none``)."""

import dataclasses

import numpy as np
import pytest

from artifacts.geometry import inv_T, look_at, pixels_from_points, transform_points
from artifacts.grounding import EstimatedDepth, Masks
from tasks.align_depth import align_depth
from tasks.config import AlignDepthConfig
from tasks.config_grounding import FootprintConfig, LiftCloudsConfig, PlaceObjectConfig
from tasks.footprint import footprint
from tasks.lift_clouds import lift_clouds
from tasks.place_object import grip_transform, place_object
from tasks.support_from_mask import BaseOccluded, base_band, base_rows
from tests.tasks.synth import CAM_OBJECT, K_BENCH, render_solids, tiny_task

BOX = (0.10, 0.07, 0.12)  # the real object: a 10 x 7 x 12 cm box
CAM_45 = look_at([0.0, -0.9, 0.95], [0.0, 0.0, 0.05])  # a table seen from above at about 45 degrees
SHELF = ((-0.4, 0.4, -0.15, 0.15, 0.30, 0.32), (-0.4, 0.4, -0.15, 0.15, 0.62, 0.64))  # two boards
CAM_SHELF = look_at([0.0, -1.1, 1.0], [0.0, 0.0, 0.4])


def _box(xy, z0=0.0, size=BOX):
    return (xy[0] - size[0] / 2, xy[0] + size[0] / 2, xy[1] - size[1] / 2, xy[1] + size[1] / 2, z0, z0 + size[2])


def _task(T_scene, scene_boxes=(), goal_point=None):
    """The real box seen at the origin by the object view, held where it stood (the grasp moved it by nothing), and
    a scene of ``scene_boxes`` on the floor z = 0 seen by ``T_scene``."""
    obj_depth, obj_mask = render_solids(CAM_OBJECT, boxes=[_box((0.0, 0.0))])
    scene_depth, _ = render_solids(T_scene, boxes=scene_boxes)
    T_ee, _ = grip_transform(tiny_task())
    task = tiny_task(scene_depth=scene_depth, obj_depth=obj_depth, obj_mask=obj_mask, T_world_ee_grasp=T_ee,
                     K=K_BENCH)
    return dataclasses.replace(
        task, object_view=dataclasses.replace(task.object_view, T_world_cam=CAM_OBJECT),
        scene_view=dataclasses.replace(task.scene_view, T_world_cam=T_scene),
        goal_point=None if goal_point is None else np.asarray(goal_point, np.float64))


def _goal_mask(T_scene, goal_box, scene_boxes=()):
    """The pixels where the drawn ``goal_box`` is the nearest thing among it and ``scene_boxes``."""
    d_goal, m_goal = render_solids(T_scene, boxes=[goal_box])
    d_all, _ = render_solids(T_scene, boxes=[goal_box, *scene_boxes])
    return m_goal & (np.abs(d_goal - d_all) < 1e-4)


def _ground(task, goal_mask, place_cfg=PlaceObjectConfig()):
    """lift_clouds -> footprint -> place_object with no goal depth (what ``estimate_depth.backend: none`` gives)."""
    grey = task.scene_view.rgb
    masks = Masks(obj_mask=task.object_view.mask, goal_mask=goal_mask, obj_confidence=1.0, goal_confidence=1.0,
                  method="test", obj_rgb=grey, goal_rgb=grey)
    none = EstimatedDepth(depth_est=np.zeros(goal_mask.shape, np.float32), valid=np.zeros(goal_mask.shape, bool),
                          kind="none", backend="none")
    clouds = lift_clouds(align_depth(none, masks, task, AlignDepthConfig()), masks, task, LiftCloudsConfig())
    assert len(clouds.P_obj_gen) == 0
    fp = footprint(clouds, task, FootprintConfig())
    return fp, place_object(fp, clouds, task, masks, place_cfg)


def _placed_centre(pl, true_centre=(0.0, 0.0, BOX[2] / 2)):
    """Where the planned motion takes the real box's true centre (the CPE's measure)."""
    T_motion = pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip)
    return transform_points(T_motion, np.array([true_centre]))[0]


def test_base_rows_and_band_follow_each_columns_lowest_mask_pixel():
    mask = np.zeros((10, 6), bool)
    mask[2:6, 1] = True
    mask[3:9, 3] = True
    cols, v = base_rows(mask)
    assert cols.tolist() == [1, 3] and v.tolist() == [5, 8]
    band = base_band(mask, 1)
    assert np.flatnonzero(band[:, 1]).tolist() == [4, 5] and np.flatnonzero(band[:, 3]).tolist() == [7, 8]


def test_a_box_on_a_table_seen_at_45_degrees_is_placed_within_1_cm_from_the_mask_alone():
    goal_xy = np.array([0.08, 0.05])
    task = _task(CAM_45)
    fp, pl = _ground(task, _goal_mask(CAM_45, _box(goal_xy)))
    assert fp.support_source == "goal_mask_base" and fp.height_m == pytest.approx(0.0, abs=0.003)
    assert pl.path == "mask" and pl.silhouette_applied
    err = np.linalg.norm(_placed_centre(pl) - np.r_[goal_xy, BOX[2] / 2])
    assert err < 0.01, err
    # The dense footprint lies on the table under the placed box.
    assert np.all(np.abs(pl.P_contact[:, 2]) < 0.011) and len(pl.P_contact) >= 3


def test_a_box_drawn_too_large_is_placed_at_its_real_size_where_the_mask_stands():
    """The editor drew the box 15 % larger: the fit finds the drawn size and places the real box where the drawn
    one stands (on the known support its base row fixes the distance)."""
    goal_xy = np.array([0.0, 0.1])
    task = _task(CAM_45)
    drawn = _box(goal_xy, size=tuple(1.15 * s for s in BOX))
    _, pl = _ground(task, _goal_mask(CAM_45, drawn))
    err = np.linalg.norm(_placed_centre(pl)[:2] - goal_xy)
    assert err < 0.01, err
    assert pl.drawn_scale > 1.05


def test_a_shelf_placement_picks_the_board_under_the_masks_base():
    task = _task(CAM_SHELF, scene_boxes=SHELF)
    for board_top, xy in ((0.32, (0.05, -0.02)), (0.64, (-0.1, 0.0))):
        fp, pl = _ground(task, _goal_mask(CAM_SHELF, _box(xy, z0=board_top), SHELF))
        assert fp.height_m == pytest.approx(board_top, abs=0.004), (board_top, fp.height_m)
        c = _placed_centre(pl)
        assert c[2] == pytest.approx(board_top + BOX[2] / 2, abs=0.004)
        assert np.linalg.norm(c[:2] - xy) < 0.015, (board_top, c, xy)


def test_a_base_hidden_behind_a_nearer_box_fails_with_the_reason():
    occluder = (-0.1, 0.1, -0.14, -0.06, 0.0, 0.16)
    task = _task(CAM_45, scene_boxes=[occluder])
    mask = _goal_mask(CAM_45, _box((0.0, 0.05)), [occluder])
    assert mask.any()  # the top of the box shows above the occluder
    with pytest.raises(BaseOccluded, match=r"base is hidden in the goal image: in \d+ of \d+ base columns"):
        _ground(task, mask)


def test_a_low_rim_just_in_front_of_the_base_hides_too_little_to_refuse():
    """A tray's 2.5 cm rim right in front of the box: the base's distance is uncertain by about 2.5 cm (the rim's
    height over tan 45 degrees) only, so the box is placed, within that of where it stands."""
    rim = (-0.15, 0.15, -0.045, -0.04, 0.0, 0.025)
    task = _task(CAM_45, scene_boxes=[rim])
    fp, pl = _ground(task, _goal_mask(CAM_45, _box((0.0, 0.0)), [rim]))
    assert np.linalg.norm(_placed_centre(pl)[:2]) < 0.03


@pytest.mark.parametrize("scene_boxes, T_scene, xy, top", [((), CAM_45, (0.06, 0.04), 0.0),
                                                           (SHELF, CAM_SHELF, (0.05, -0.03), 0.32)])
def test_a_goal_point_stands_the_object_on_the_support_under_it_centred_there(scene_boxes, T_scene, xy, top):
    p = np.array([[xy[0], xy[1], top]])
    uv, _ = pixels_from_points(transform_points(inv_T(T_scene), p), K_BENCH)
    task = _task(T_scene, scene_boxes, goal_point=uv[0])
    fp, pl = _ground(task, np.zeros((480, 640), bool))
    assert fp.support_source == "goal_point" and pl.path == "goal_point"
    assert fp.height_m == pytest.approx(top, abs=0.003)
    assert pl.P_obj_goal[:, 2].min() == pytest.approx(top, abs=0.003)  # standing on it
    # Its footprint's centre (the rectangle under it, on the support) projects onto the point.
    import cv2

    (cx, cy), _, _ = cv2.minAreaRect(pl.P_obj_goal[:, :2].astype(np.float32))
    uv_c, _ = pixels_from_points(transform_points(inv_T(T_scene), np.array([[cx, cy, top]])), K_BENCH)
    assert np.linalg.norm(uv_c[0] - uv[0]) < 3.0
    # ... and keeps the orientation it is held in.
    assert np.allclose(pl.T_world_obj_goal[:3, :3], pl.T_world_obj_grip[:3, :3], atol=1e-6)
