"""A tiny task folder made on the fly with a numpy ray caster (no MuJoCo): a textured table and a box.

Used by tests and as a fallback demo. The scene is a textured floor plane, a table top (an
axis-aligned box) and a box-shaped object; both cameras are pinhole, poses in OpenCV convention.
The goal image is the scene with the object on the table, cropped and resized like an editor's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from artifacts.geometry import look_at, make_T
from tasks.robot import T_world_ee_from_joints, load_robot

__all__ = ["write_toy_task", "TOY_INV_SCALE", "TOY_INV_SHIFT"]

TOY_INV_SCALE = 0.7
"""Scale of the toy's relative inverse-depth estimate, metres (the estimate is ``a / depth + c``)."""
TOY_INV_SHIFT = 0.15
"""Shift of the toy's relative inverse-depth estimate."""


def _texture(rng: np.random.Generator, n: int = 256) -> np.ndarray:
    """A random blob texture (n, n, 3) uint8 with corners SIFT can match."""
    import cv2

    tex = rng.integers(0, 255, (n // 16, n // 16, 3)).astype(np.uint8)
    tex = cv2.resize(tex, (n, n), interpolation=cv2.INTER_NEAREST)
    for _ in range(60):
        c = tuple(int(v) for v in rng.integers(0, n, 2))
        cv2.circle(tex, c, int(rng.integers(3, 14)), tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    return tex


def _render(T_world_cam, K, w, h, boxes, floor_tex):
    """Ray-cast boxes [(lo (3,), hi (3,), rgb (3,) or texture)] over a textured floor z=0.

    Returns rgb (h, w, 3) uint8 and z-depth (h, w) float32 metres in the camera frame."""
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))  # pixel centres at integers (OpenCV)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = d_cam @ R.T  # ray directions (unnormalised; t is then the camera z depth)
    t_best = np.full((h, w), np.inf)
    rgb = np.zeros((h, w, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = -o[2] / d[..., 2]
    hit = t_floor > 0
    t_best[hit] = t_floor[hit]
    p = o + d * t_floor[..., None]
    n = floor_tex.shape[0]
    iu = (np.floor(p[..., 0] / 2.0 * n) % n).astype(int)
    iv = (np.floor(p[..., 1] / 2.0 * n) % n).astype(int)
    rgb[hit] = floor_tex[iv[hit], iu[hit]]
    for lo, hi, colour in boxes:
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / d, (hi - o) / d
        tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
        m = (tmax >= tmin) & (tmin > 0) & (tmin < t_best)
        t_best[m] = tmin[m]
        q = o + d * tmin[..., None]
        # Face shading by which slab was entered, plus a stripe pattern for features.
        face = np.argmax(np.minimum(t1, t2), axis=-1)
        shade = np.array([0.8, 0.65, 1.0])[face]
        stripes = 0.85 + 0.15 * ((np.floor(q[..., 0] * 40) + np.floor(q[..., 1] * 40)) % 2)
        rgb[m] = (np.asarray(colour, float) * (shade * stripes)[..., None])[m]
    depth = np.where(np.isfinite(t_best), t_best, 0.0).astype(np.float32)
    return rgb.clip(0, 255).astype(np.uint8), depth


def write_toy_task(out: Path, seed: int = 0, width: int = 320, height: int = 240, goal: bool = True,
                   robot: str = "tarot650", goal_depth: str | None = None) -> Path:
    """Write a small valid task folder to ``out`` and return it (16-bit mm depth, inline K).

    ``goal_depth`` (needs ``goal``): also write the goal image's true z-depth, cropped and resized like the
    image, as ``goal_depth.npy``: ``"metric"`` as metres, ``"relative_inverse"`` as the affine
    ``TOY_INV_SCALE / depth + TOY_INV_SHIFT`` (what a relative inverse-depth network would output).
    """
    import cv2
    import yaml

    rng = np.random.default_rng(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f = 0.9 * width
    K = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
    tex = _texture(rng)
    table = (np.array([-0.5, -0.4, 0.0]), np.array([0.5, 0.4, 0.75]), (150, 110, 70))
    size = np.array([0.08, 0.06, 0.12])
    stand_xy = np.array([2.0, 0.0])
    obj_view = (np.r_[stand_xy - size[:2] / 2, 0.0], np.r_[stand_xy + size[:2] / 2, size[2]], (200, 30, 30))
    goal_xy = np.array([0.1, 0.05]) + rng.uniform(-0.05, 0.05, 2)
    obj_goal = (np.r_[goal_xy - size[:2] / 2, 0.75], np.r_[goal_xy + size[:2] / 2, 0.75 + size[2]], (200, 30, 30))

    T_obj_cam = look_at(np.array([2.0, -0.6, 0.5]), np.array([2.0, 0.0, 0.06]))
    T_scene_cam = look_at(np.array([-1.2, -0.9, 1.6]), np.array([0.0, 0.0, 0.75]))
    obj_rgb, obj_d = _render(T_obj_cam, K, width, height, [obj_view], tex)
    sc_rgb, sc_d = _render(T_scene_cam, K, width, height, [table], tex)

    def png16(d):
        return np.round(d * 1000).clip(0, 65535).astype(np.uint16)

    cv2.imwrite(str(out / "obj_rgb.png"), obj_rgb[..., ::-1])
    cv2.imwrite(str(out / "obj_depth.png"), png16(obj_d))
    cv2.imwrite(str(out / "scene_rgb.png"), sc_rgb[..., ::-1])
    cv2.imwrite(str(out / "scene_depth.png"), png16(sc_d))

    robot_cfg = load_robot(robot)
    q = np.array(robot_cfg.arm.nominal_joint_angles)
    T_world_base_grasp = make_T(t=[2.0 - 0.363, 0.0, size[2] / 2 + 0.433])
    T_world_ee_grasp = T_world_ee_from_joints(T_world_base_grasp, q, robot_cfg)
    spec = {
        "id": out.name,
        "instruction": "place the red box on the table",
        "object": "red box",
        "scene": "toy table",
        "K": K.tolist(),
        "width": width,
        "height": height,
        "depth_scale": 0.001,
        "object_view": {"rgb": "obj_rgb.png", "depth": "obj_depth.png", "T_world_cam": T_obj_cam.tolist()},
        "scene_view": {"rgb": "scene_rgb.png", "depth": "scene_depth.png", "T_world_cam": T_scene_cam.tolist()},
        "gripper": {"T_world_base": make_T(t=[1.0, -0.5, 1.6]).tolist(), "joint_angles": q.tolist(),
                    "T_world_ee_grasp": T_world_ee_grasp.tolist()},
        "robot": robot,
    }
    if goal:
        g_rgb, g_d = _render(T_scene_cam, K, width, height, [table, obj_goal], tex)
        # An editor's output: cropped by a few percent, resized to another aspect, RGBA.
        x0, y0 = int(0.03 * width), int(0.02 * height)
        crop = g_rgb[y0:height - y0, x0:width - int(0.02 * width)]
        g = cv2.resize(crop, (int(crop.shape[1] * 1.05), int(crop.shape[0] * 1.02)), interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(out / "goal.png"), np.dstack([g[..., ::-1], np.full(g.shape[:2], 255, np.uint8)]))
        spec["goal_image"] = "goal.png"
        if goal_depth is not None:
            gd = cv2.resize(g_d[y0:height - y0, x0:width - int(0.02 * width)], (g.shape[1], g.shape[0]),
                            interpolation=cv2.INTER_NEAREST)  # nearest: no depth mixed across edges
            if goal_depth == "relative_inverse":
                gd = np.where(gd > 0, TOY_INV_SCALE / np.maximum(gd, 1e-6) + TOY_INV_SHIFT, 0.0)
            elif goal_depth != "metric":
                raise ValueError(f"goal_depth must be None, 'metric' or 'relative_inverse', got {goal_depth!r}")
            np.save(out / "goal_depth.npy", gd.astype(np.float32))
            spec["goal_depth"] = "goal_depth.npy"
            spec["goal_depth_kind"] = goal_depth
    spec["ground_truth"] = {"class": "tabletop", "support": "table",
                            "T_world_obj_goal": make_T(t=np.r_[goal_xy, 0.75 + size[2] / 2]).tolist()}
    (out / "task.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return out
