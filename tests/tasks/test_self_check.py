"""Self-checks of a placement against the goal mask (tasks/self_check.py) and place_object's refusal."""

import dataclasses

import numpy as np
import pytest

from artifacts.geometry import look_at
from tasks.config_grounding import PlaceObjectConfig
from tasks.errors import GroundingInconsistent
from tasks.self_check import judge, placement_checks
from tests.tasks.synth import K_BENCH, render_solids

N_UP = np.array([0.0, 0.0, 1.0])
CAM = look_at(np.array([0.0, -1.0, 1.0]), np.array([0.0, 0.0, 0.0]))  # a table seen from above at 45 degrees
SIZE = (0.08, 0.06, 0.12)
CFG = PlaceObjectConfig()


def _box(x: float, y: float, s: float = 1.0) -> tuple:
    hx, hy, hz = 0.5 * s * SIZE[0], 0.5 * s * SIZE[1], s * SIZE[2]
    return (x - hx, x + hx, y - hy, y + hy, 0.0, hz)


def _corners(box: tuple) -> np.ndarray:
    return np.array([[x, y, z] for x in box[:2] for y in box[2:4] for z in box[4:]])


def _judge(mask_boxes, placed_xy, occluders=()):
    depth, _ = render_solids(CAM, boxes=occluders)  # the scene before the placement: the table, what stands on it
    _, mask = render_solids(CAM, boxes=list(mask_boxes) + list(occluders))
    _, hidden = render_solids(CAM, boxes=occluders)
    mask &= ~hidden
    from tasks.silhouette import silhouette_iou

    P = _corners(_box(*placed_xy))
    checks = placement_checks(P, N_UP, 0.0, mask, K_BENCH, CAM, depth, silhouette_iou(P, mask, K_BENCH, CAM, depth))
    return checks, *judge(checks, CFG.min_outline_iou, CFG.max_mask_scale, CFG.max_unexplained_part,
                          CFG.max_base_offset_m, CFG.max_occupied_share, CFG.min_mask_scale)


def test_a_correct_placement_passes_with_high_confidence():
    checks, confidence, failed = _judge([_box(0.0, 0.0)], (0.0, 0.0))
    assert failed == [] and confidence > 0.8, (checks, confidence)
    assert abs(checks["base_offset_m"]) < 0.01 and checks["mask_scale"] == pytest.approx(1.0, abs=0.05)


def test_the_editor_drawing_the_object_larger_still_passes():
    checks, confidence, failed = _judge([_box(0.0, 0.0, s=1.35)], (0.0, 0.0))
    assert failed == [] and 0.0 < confidence < 0.9, (checks, confidence)


def test_a_placement_10_cm_off_the_mask_is_refused():
    checks, confidence, failed = _judge([_box(0.0, 0.0)], (0.10, 0.0))
    assert confidence == 0.0 and any("IoU" in f for f in failed), checks


def test_a_placement_25_cm_too_far_along_the_line_of_sight_is_refused_by_its_base():
    checks, _, failed = _judge([_box(0.0, 0.0)], (0.0, 0.25))
    assert checks["base_offset_m"] == pytest.approx(0.25, abs=0.02)
    assert any("along the line of sight" in f for f in failed), checks


def test_a_hidden_base_is_not_judged():
    """A box in front hides the placed object's base: the mask's lowest point is the occluder's top edge."""
    checks, _, failed = _judge([_box(0.0, 0.0)], (0.0, 0.0), occluders=[(-0.1, 0.1, -0.2, -0.12, 0.0, 0.09)])
    assert np.isnan(checks["base_offset_m"]) and failed == [], checks


@pytest.mark.parametrize("placed_x", [-0.14, 0.0, 0.14])
def test_two_same_coloured_blobs_are_refused_never_merged(placed_x):
    """Two look-alikes 28 cm apart in the goal mask: on either one, or between them, the placement is refused."""
    checks, _, failed = _judge([_box(-0.14, 0.0), _box(0.14, 0.0)], (placed_x, 0.0))
    assert failed, checks
    if placed_x != 0.0:
        assert checks["mask_parts"] == 2 and any("lies outside it" in f for f in failed), checks


def test_a_mask_on_an_object_the_scene_already_holds_is_refused():
    """The editor recoloured a box standing in the scene and the mask took it: a placement that explains the mask
    puts the object behind the box's front (here 10 cm behind), where the scene already shows the box."""
    box = (-0.05, 0.05, -0.04, 0.04, 0.0, 0.14)
    depth, mask = render_solids(CAM, boxes=[box])  # the box is in the scene itself, and the mask is on it
    from tasks.silhouette import silhouette_iou

    P = _corners(_box(0.0, 0.10))
    checks = placement_checks(P, N_UP, 0.0, mask, K_BENCH, CAM, depth, silhouette_iou(P, mask, K_BENCH, CAM, depth))
    _, failed = judge(checks, CFG.min_outline_iou, CFG.max_mask_scale, CFG.max_unexplained_part,
                      CFG.max_base_offset_m, CFG.max_occupied_share)
    assert checks["occupied_share"] > 0.8 and any("already holds something nearer" in f for f in failed), checks
    # Placed in free space in front of the same scene, the object is not in conflict with it.
    free = _judge([_box(0.0, -0.2)], (0.0, -0.2), occluders=[box])[0]
    assert free["occupied_share"] < 0.05, free


def test_a_mask_on_a_small_part_of_the_object_is_refused():
    """The mask holds only a cap on the box's top (a lit patch, say): the box covers it from many places."""
    part = (-0.025, 0.025, -0.02, 0.02, 0.10, 0.12)
    checks, _, failed = _judge([part], (0.0, 0.0))
    assert checks["mask_scale"] < CFG.min_mask_scale and any("holds a part of the object" in f for f in failed), checks


def test_a_mask_far_larger_than_the_object_is_refused():
    checks, _, failed = _judge([_box(0.0, 0.0, s=2.6)], (0.0, 0.0))
    assert any("times the object's size" in f for f in failed), checks


def _place_task(mask_x: float):
    """place_object's inputs: the held box (8 x 6 x 12 cm) set on the table z = 0 over (0, 0), and a goal
    mask showing it at (mask_x, 0), seen by CAM."""
    from artifacts.grounding import Clouds, ContactFootprint
    from artifacts.inputs import CameraView
    from tests.tasks.synth import tiny_task
    from tests.tasks.test_footprint import box_surface

    rng = np.random.default_rng(0)
    depth, _ = render_solids(CAM)
    _, mask = render_solids(CAM, boxes=[_box(mask_x, 0.0)])
    task = tiny_task(scene_depth=depth, K=K_BENCH)
    task = dataclasses.replace(task, scene_view=CameraView(rgb=np.full((480, 640, 3), 128, np.uint8), depth=depth,
                                                           T_world_cam=CAM))
    from tasks.place_object import grip_transform

    T_ee, _ = grip_transform(task)
    task = dataclasses.replace(task, gripper=dataclasses.replace(task.gripper, T_world_ee_grasp=T_ee))
    P_obj = box_surface((0.0, 0.0), SIZE, 0.0, rng)
    clouds = Clouds(P_obj=P_obj, P_obj_gen=P_obj, P_world=np.zeros((1, 3)), N_world=np.array([[0, 0, 1.0]]),
                    voxel_m=0.005, world_voxel_m=0.01, goal_mask=mask)
    fp = ContactFootprint(P_contact=np.zeros((1, 3)), normal=N_UP, height_m=0.0, centre=np.zeros(3), n_candidates=1,
                          n_supported=1, P_candidates=np.zeros((1, 3)))
    return fp, clouds, task, None


def test_place_object_refuses_a_placement_the_mask_does_not_show_and_records_the_checks():
    from tasks.place_object import place_object

    cfg = PlaceObjectConfig(refine="none", complete="none")
    fp, clouds, task, masks = _place_task(0.0)
    ok = place_object(fp, clouds, task, masks, cfg)
    assert ok.confidence > 0.5 and ok.checks["outline_iou"] > 0.6, ok.checks
    fp, clouds, task, masks = _place_task(0.10)
    with pytest.raises(GroundingInconsistent, match="IoU with the goal mask"):
        place_object(fp, clouds, task, masks, cfg)
    recorded = place_object(fp, clouds, task, masks, cfg.model_copy(update={"self_check": "record"}))
    assert recorded.confidence == 0.0 and recorded.checks["outline_iou"] < 0.15
