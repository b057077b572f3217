"""lift_clouds: world frame, outliers removed, voxel density, normals towards the camera."""

import numpy as np
import pytest

from artifacts.geometry import make_T
from artifacts.grounding import AlignedDepth, Masks
from tasks.config import LiftCloudsConfig
from tasks.errors import SegmentationFailed
from tasks.lift_clouds import lift_clouds
from tests.tasks.synth import tiny_task

H, W = 90, 120


def _inputs(rng):
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0])  # 1 m above the floor, looking down
    floor = np.full((H, W), 1.0, np.float32)
    box = np.zeros((H, W), bool)
    box[30:60, 45:75] = True
    depth = floor.copy()
    depth[box] = 0.9
    depth[35, 50] = 0.5  # a flying pixel inside the mask, 40 cm off the object
    task = tiny_task(scene_depth=floor + rng.normal(0, 0.001, floor.shape).astype(np.float32), obj_depth=depth, K=K)
    views = {name: type(getattr(task, name))(rgb=getattr(task, name).rgb, depth=getattr(task, name).depth,
                                             T_world_cam=T_world_cam) for name in ("object_view", "scene_view")}
    task = type(task)(**{**task.__dict__, **views})
    masks = Masks(obj_mask=box, goal_mask=box, obj_confidence=1.0, goal_confidence=1.0, method="test",
                  obj_rgb=np.zeros((H, W, 3), np.uint8), goal_rgb=np.zeros((H, W, 3), np.uint8))
    aligned = AlignedDepth(depth_gen=depth, scale=1.0, shift=0.0, space="depth", inlier_fraction=1.0,
                           residual_median_m=0.0, residual_p90_m=0.0, n_fit_pixels=1, residual_m=np.zeros((H, W)))
    return aligned, masks, task


def test_clouds_in_world_without_outliers():
    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    for P in (c.P_obj, c.P_obj_gen):
        assert np.allclose(P[:, 2], 0.1, atol=1e-3)  # the box top, 10 cm above the floor; the flying pixel is gone
        assert np.all(np.abs(P[:, :2]) < 0.16)
    assert np.allclose(c.P_world[:, 2], 0.0, atol=0.005)
    assert np.all(c.N_world[:, 2] > 0.95)  # towards the camera above
    # Voxel grid: no two points closer than about a voxel.
    d = np.linalg.norm(c.P_obj[:, None] - c.P_obj[None], axis=-1) + np.eye(len(c.P_obj))
    assert d.min() > 0.5 * c.voxel_m
    assert set(c.previews()) == {"clouds", "P_obj"}


def test_empty_object_mask_fails():
    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    masks = Masks(obj_mask=np.zeros((H, W), bool), goal_mask=masks.goal_mask, obj_confidence=1.0, goal_confidence=1.0,
                  method="test", obj_rgb=masks.obj_rgb, goal_rgb=masks.goal_rgb)
    with pytest.raises(SegmentationFailed, match="object mask holds 0 clean depth points"):
        lift_clouds(aligned, masks, task, LiftCloudsConfig())


def test_goal_depth_blurred_across_the_outline_is_left_out_of_the_core():
    """A monocular depth blurs the box top into the floor 10 cm below at the outline: P_obj_gen_core (the
    goal mask eroded by gen_core_erode_px) keeps those mixed pixels out; P_obj_gen keeps the outline."""
    import cv2

    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    sharp = np.where(masks.goal_mask, 0.9, 1.0).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": cv2.GaussianBlur(sharp, (0, 0), 1.5)})
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    depth_error = {k: float(np.mean(1.0 - P[:, 2]) - 0.9) for k, P in (("whole", c.P_obj_gen),
                                                                        ("core", c.P_obj_gen_core))}
    assert LiftCloudsConfig().gen_core_erode_px == 2 and LiftCloudsConfig().gen_erode_px == 0
    assert depth_error["whole"] > 0.002 and depth_error["core"] < 0.3 * depth_error["whole"], depth_error
    assert np.ptp(c.P_obj_gen[:, 0]) > np.ptp(c.P_obj_gen_core[:, 0]) + 0.02  # the outline: 2 px = 2 cm each side
