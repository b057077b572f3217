"""Synthetic scenes for the segment tests: a grey block texture, a goal registered exactly onto the scene, a red
box placed in it, and object-view tasks with a depth image."""

import numpy as np

from artifacts.grounding import GoalRegistration
from tests.tasks.synth import tiny_task

H, W = 120, 160
RED, BLUE, GREEN = (200, 30, 30), (30, 60, 200), (40, 160, 60)


def background(rng):
    import cv2

    tex = rng.integers(90, 170, (H // 8, W // 8, 1)).repeat(3, axis=2).astype(np.uint8)  # grey blocks
    return cv2.resize(tex, (W, H), interpolation=cv2.INTER_NEAREST)


def registered_task(scene, goal, obj, obj_mask):
    """The goal registered exactly onto the scene grid, and a task with the user mask ``obj_mask``."""
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=goal, valid=np.ones((H, W), bool),
                           n_matches=100, n_inliers=100, reproj_error_px=0.5)
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_mask=obj_mask, scene_depth=np.ones((H, W), np.float32))
    return reg, task


def mask_iou(a, b):
    return (a & b).sum() / (a | b).sum()


def scenes(rng):
    scene = background(rng)
    scene[20:45, 110:140] = GREEN  # another object in the scene
    goal = scene.copy()
    goal[60:90, 40:70] = RED  # the placed red box
    goal[20:45, 110:140] = BLUE  # the editor recoloured the other object: changed, but not our object
    obj = background(rng)
    obj_mask = np.zeros((H, W), bool)
    obj_mask[40:80, 60:100] = True
    obj[obj_mask] = RED
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=goal, valid=np.ones((H, W), bool),
                           n_matches=100, n_inliers=100, reproj_error_px=0.5)
    return scene, goal, obj, obj_mask, reg


def object_view_task(depth, obj, rng, T_world_cam):
    scene, goal, _, _, reg = scenes(rng)
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_depth=depth, K=np.array([[100.0, 0, W / 2], [0, 100.0, H / 2],
                                                                                 [0, 0, 1]]),
                     scene_depth=np.ones((H, W), np.float32))
    return reg, type(task)(**{**task.__dict__, "object_view": type(task.object_view)(rgb=obj, depth=depth,
                                                                                      T_world_cam=T_world_cam)})
