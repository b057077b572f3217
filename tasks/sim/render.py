"""Rendering with ``mujoco.Renderer`` (set ``MUJOCO_GL=egl``): RGB, metric z-depth, geom segmentation,
pinhole intrinsics from ``fovy``, and the RGB-D sensor realism of ``profile.sensor``.

Pixel convention: OpenCV's, integer coordinates are pixel centres. OpenGL's image plane spans
``[0, W]`` with the optical axis at ``W / 2`` in edge coordinates, i.e. at ``W / 2 - 0.5`` in
centre coordinates, which is the ``cx`` we report (checked against ``mj_ray`` in the tests).
"""

from __future__ import annotations

import cv2
import numpy as np

from tasks.bench.profiles import SensorNoise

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


def apply_sensor(rgb: np.ndarray, depth: np.ndarray, specular_px: np.ndarray, prof: SensorNoise,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict]:
    """Make a rendered RGB-D frame look like a stereo RGB-D sensor's.

    Args:
        rgb: (H, W, 3) uint8; depth: (H, W) float32 metres (0 = none); specular_px: (H, W) bool
            pixels on surfaces marked specular.
    Returns:
        rgb (H, W, 3) uint8, depth (H, W) float32 metres with 0 where invalid, and a record of
        the invalid fractions (JSON-able).
    """
    true = depth.astype(np.float32)
    valid = true > 0
    invalid = ~valid
    # Stereo-like noise: std grows with the square of the distance.
    depth = true + (prof.depth_noise_at_1m_m * true ** 2 * rng.standard_normal(true.shape)).astype(np.float32)
    if prof.edge_invalid_px > 0:
        jump = np.zeros_like(valid)
        dz_x = np.abs(np.diff(true, axis=1)) > prof.edge_jump_m
        dz_y = np.abs(np.diff(true, axis=0)) > prof.edge_jump_m
        jump[:, 1:] |= dz_x
        jump[:, :-1] |= dz_x
        jump[1:, :] |= dz_y
        jump[:-1, :] |= dz_y
        k = 2 * prof.edge_invalid_px + 1
        jump = cv2.dilate(jump.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        invalid |= jump
    lum = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32) / 255.0
    u = rng.random(depth.shape)
    invalid |= (lum < prof.dark_invalid_below) & (u < prof.dark_invalid_prob)
    invalid |= specular_px & (rng.random(depth.shape) < prof.specular_invalid_prob)
    invalid |= rng.random(depth.shape) < prof.random_invalid_prob
    depth = np.where(invalid, np.float32(0), np.maximum(depth, 0)).astype(np.float32)
    if prof.rgb_noise_std > 0:
        noisy = rgb.astype(np.float32) + prof.rgb_noise_std * rng.standard_normal(rgb.shape).astype(np.float32)
        rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    return rgb, depth, {"invalid_fraction": float(invalid.mean()), "no_geometry_fraction": float((~valid).mean())}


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
