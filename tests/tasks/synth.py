"""Tiny synthetic TaskInputs for stage unit tests."""

from __future__ import annotations

import numpy as np

from artifacts.geometry import make_T
from artifacts.inputs import CameraView, GripperState, TaskInputs
from tasks.robot import load_robot


def tiny_task(scene_depth=None, scene_rgb=None, obj_rgb=None, obj_depth=None, obj_mask=None, h=60, w=80,
              T_world_base=None, T_world_ee_grasp=None, K=None) -> TaskInputs:
    """A minimal valid TaskInputs; unspecified images are flat, poses identity, the robot the project's default."""
    if scene_depth is not None:
        h, w = scene_depth.shape
    K = np.array([[60.0, 0, w / 2], [0, 60.0, h / 2], [0, 0, 1]]) if K is None else K
    ones = np.ones((h, w), np.float32)
    grey = np.full((h, w, 3), 128, np.uint8)
    robot = load_robot("tarot650")
    return TaskInputs(
        task_id="synthetic", instruction="place the box on the table", object_name="box", scene_name="table", K=K,
        width=w, height=h,
        object_view=CameraView(rgb=grey if obj_rgb is None else obj_rgb, depth=ones if obj_depth is None else obj_depth,
                               T_world_cam=np.eye(4), mask=obj_mask),
        scene_view=CameraView(rgb=grey if scene_rgb is None else scene_rgb,
                              depth=ones if scene_depth is None else scene_depth, T_world_cam=np.eye(4)),
        gripper=GripperState(T_world_base=make_T(t=[1.0, 0.0, 1.5]) if T_world_base is None else T_world_base,
                             joint_angles=np.array(robot.arm.nominal_joint_angles),
                             T_world_ee_grasp=np.eye(4) if T_world_ee_grasp is None else T_world_ee_grasp),
        robot="tarot650", robot_config_sha256="synthetic")


def board_depth(K: np.ndarray, T_world_cam: np.ndarray, y: float, z_top: float, x_centre: float, half_width: float,
                shape=(480, 640)) -> np.ndarray:
    """(H, W) float32 z-depth of a vertical board in the world plane ``y`` (facing -y) up to ``z_top``,
    ``half_width`` either side of ``x_centre``; 0 (nothing measured) elsewhere."""
    u, v = np.meshgrid(np.arange(shape[1]), np.arange(shape[0]))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1) @ T_world_cam[:3, :3].T
    eye = T_world_cam[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (y - eye[1]) / rays[..., 1]  # the ray's camera z is 1, so t is the z-depth
    hit = eye + t[..., None] * rays
    on = (t > 0) & (hit[..., 2] < z_top) & (np.abs(hit[..., 0] - x_centre) < half_width)
    return np.where(on, t, 0.0).astype(np.float32)
