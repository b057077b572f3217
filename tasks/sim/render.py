"""Rendering with ``mujoco.Renderer`` (set ``MUJOCO_GL=egl``): RGB, metric z-depth, geom segmentation,
pinhole intrinsics from ``fovy``; the RGB-D sensor realism of ``profile.sensor`` is ``apply_sensor``
(tasks/sim/sensor.py, re-exported here).

Pixel convention: OpenCV's, integer coordinates are pixel centres. OpenGL's image plane spans
``[0, W]`` with the optical axis at ``W / 2`` in edge coordinates, i.e. at ``W / 2 - 0.5`` in
centre coordinates, which is the ``cx`` we report (checked against ``mj_ray`` in the tests).
"""

from __future__ import annotations

import cv2
import numpy as np

from tasks.sim.sensor import apply_sensor  # noqa: F401  (re-exported; the model lives in sensor.py)

__all__ = ["K_from_fovy", "render_views", "apply_sensor", "png_bytes", "depth_png_bytes",
           "ZFAR_M"]

ZFAR_M = 20.0
"""Far plane of every world (``map zfar`` x ``statistic extent`` in world.py); depth at it is "no geometry"."""


def K_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """(3, 3) pinhole K of a MuJoCo camera with vertical field of view ``fovy_deg`` (square pixels)."""
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2)
    return np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])


def render_views(model, cameras: list[str], width: int, height: int, seg: bool = True) -> dict:
    """Render each named camera of ``model`` at its qpos0.

    Returns:
        {camera: {"rgb": (H, W, 3) uint8, "depth": (H, W) float32 metres z-depth, 0 where nothing
        was hit, "geom": (H, W) int32 geom id, -1 for none}}.
    """
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out: dict = {}
    r = mujoco.Renderer(model, height, width)
    try:
        for cam in cameras:
            r.update_scene(data, camera=cam)
            out[cam] = {"rgb": r.render().copy()}
        r.enable_depth_rendering()
        for cam in cameras:
            r.update_scene(data, camera=cam)
            d = r.render().astype(np.float32)
            # The far plane means "no geometry": invalid, like a real sensor out of range.
            out[cam]["depth"] = np.where(d < 0.999 * ZFAR_M, d, np.float32(0))
        r.disable_depth_rendering()
        if seg:
            r.enable_segmentation_rendering()
            for cam in cameras:
                r.update_scene(data, camera=cam)
                s = r.render()
                is_geom = s[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
                out[cam]["geom"] = np.where(is_geom, s[..., 0], -1).astype(np.int32)
            r.disable_segmentation_rendering()
    finally:
        r.close()
    return out


def png_bytes(img: np.ndarray) -> bytes:
    """Deterministic PNG encoding of an RGB(A) uint8 image or a 1-channel image (fixed compression)."""
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[..., ::-1]
    elif img.ndim == 3 and img.shape[2] == 4:
        img = img[..., [2, 1, 0, 3]]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img), [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ValueError(f"could not encode PNG of shape {img.shape}")
    return buf.tobytes()


def depth_png_bytes(depth_m: np.ndarray, depth_scale: float = 0.001) -> bytes:
    """16-bit PNG of depth in units of ``depth_scale`` metres (0 stays invalid, clipped at 65535)."""
    units = np.clip(np.rint(np.asarray(depth_m, np.float64) / depth_scale), 0, 65535).astype(np.uint16)
    return png_bytes(units)
