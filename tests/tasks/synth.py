"""Tiny synthetic TaskInputs, and a ray caster of boxes and cylinders, for stage unit tests."""

from __future__ import annotations

import numpy as np

from artifacts.geometry import look_at, make_T, rotation_about_axis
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


K_BENCH = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])  # the benchmark's 640 x 480 at 55 degrees
CAM_OBJECT = look_at([0.55, 0.2, 0.45], [0.0, 0.0, 0.07])  # an object view from one side and above, for K_BENCH


def render_solids(T_world_cam, cylinders=(), boxes=(), K=K_BENCH, shape=(480, 640)):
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


def l_bracket_boxes(turn_deg: float = 0.0, about=(0.0, 0.0)) -> list[tuple]:
    """An L-bracket (a 12 x 5 x 0.6 cm plate, a 0.6 x 5 x 8 cm wall at its -x end) as axis-aligned boxes,
    turned by a multiple of 90 degrees about the vertical line through ``about``."""
    R = rotation_about_axis(np.array([0, 0, 1.0]), np.radians(turn_deg))[:2, :2]
    out = []
    for x0, x1, y0, y1, z0, z1 in ((-0.06, 0.06, -0.025, 0.025, 0.0, 0.006),
                                   (-0.06, -0.054, -0.025, 0.025, 0.006, 0.086)):
        xy = (np.array([[x0, y0], [x1, y1]]) - about) @ R.T + about
        out.append((*np.sort(xy[:, 0]), *np.sort(xy[:, 1]), z0, z1))
    return out
