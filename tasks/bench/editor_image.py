"""Simulated image editor, 2-D level: what a real editor does to the rendered goal image.

Real generated goal images (DESIGN.md section 8) come back slightly cropped and shifted, at another
size and aspect, as RGBA, re-compressed, with changed lighting and a new shadow around the placed
object. ``apply_image_errors`` imitates that on the rendered goal scene. All geometric steps compose
into one scale+translation map ``H_goal_scene`` and the image is resampled with exactly that map, so
a registration stage can be scored against it.

Pixel convention: OpenCV's, integer coordinates are pixel centres; pixel ``u`` covers
``[u - 0.5, u + 0.5]``.
"""

from __future__ import annotations

import cv2
import numpy as np

from tasks.bench.profiles import EditorImageErrors

__all__ = ["apply_image_errors", "crop_resize_homography"]


def crop_resize_homography(
    x0: float, y0: float, crop_w: float, crop_h: float, out_w: int, out_h: int
) -> np.ndarray:
    """Map scene pixel coords to goal pixel coords for a crop window resized to ``(out_w, out_h)``.

    Args:
        x0, y0: left/top edge of the crop window in scene pixel-edge coordinates (0 = image edge), px.
        crop_w, crop_h: window size in scene pixels (may be fractional).
        out_w, out_h: goal image size, px.

    Returns:
        (3, 3) float64 ``H_goal_scene``: ``[u_g, v_g, 1] = H @ [u, v, 1]`` (pixel centres).
    """
    sx, sy = out_w / crop_w, out_h / crop_h
    # Edges, not centres, are mapped onto each other: u_g + 0.5 = sx * (u + 0.5 - x0).
    return np.array(
        [[sx, 0.0, sx * (0.5 - x0) - 0.5], [0.0, sy, sy * (0.5 - y0) - 0.5], [0.0, 0.0, 1.0]],
        dtype=np.float64,
    )


def _draw_geometry(rng: np.random.Generator, w: int, h: int, prof: EditorImageErrors) -> dict:
    """Draw crop, shift and resize; return the window and output size (all JSON-able)."""
    frac = float(rng.uniform(0.0, prof.max_crop_fraction))
    # Uneven split of the crop between the two sides, drawn independently for x and y.
    split_x, split_y = float(rng.uniform(0.0, 1.0)), float(rng.uniform(0.0, 1.0))
    crop_w, crop_h = w * (1.0 - frac), h * (1.0 - frac)
    shift_x = int(rng.integers(-prof.max_shift_px, prof.max_shift_px + 1))
    shift_y = int(rng.integers(-prof.max_shift_px, prof.max_shift_px + 1))
    # The window is kept inside the scene: editors do not return replicated borders, and every goal
    # pixel then has a scene pixel (and a true depth) behind it.
    x0 = float(np.clip(frac * w * split_x + shift_x, 0.0, w - crop_w))
    y0 = float(np.clip(frac * h * split_y + shift_y, 0.0, h - crop_h))
    scale = float(rng.uniform(*prof.resize_range))
    aspect = 1.0 + float(rng.uniform(-prof.aspect_jitter, prof.aspect_jitter))
    out_w = max(1, round(crop_w * scale))
    out_h = max(1, round(crop_h * scale * aspect))
    return {
        "crop_fraction": frac,
        "crop_left_px": x0,
        "crop_right_px": w - crop_w - x0,
        "crop_top_px": y0,
        "crop_bottom_px": h - crop_h - y0,
        "shift_px": [shift_x, shift_y],
        "resize_factor": scale,
        "aspect_change": aspect,
        "crop_size_px": [crop_w, crop_h],
        "out_size_px": [out_w, out_h],
    }


def _shadow_alpha(obj_mask: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Soft shadow coverage (H, W) in [0, 1] below/around the object, 0 on the object itself."""
    vs, us = np.nonzero(obj_mask)
    size = float(max(vs.max() - vs.min() + 1, us.max() - us.min() + 1))
    # The light is above and slightly to one side: the shadow falls below the object, a bit sideways.
    down = max(2.0, 0.10 * size)
    side = float(rng.uniform(-0.5, 0.5)) * down
    sigma = 1.0 + 0.08 * size
    grow = max(1, round(0.05 * size))
    m = cv2.dilate(obj_mask.astype(np.uint8), np.ones((2 * grow + 1, 2 * grow + 1), np.uint8))
    shifted = cv2.warpAffine(m.astype(np.float32), np.float32([[1, 0, side], [0, 1, down]]),
                             (obj_mask.shape[1], obj_mask.shape[0]), flags=cv2.INTER_LINEAR)
    alpha = cv2.GaussianBlur(shifted, (0, 0), sigma)
    # The object stands in front of its own shadow: its pixels keep their colour.
    alpha = np.clip(1.5 * alpha, 0.0, 1.0) * (~obj_mask)
    info = {"offset_px": [side, down], "sigma_px": sigma, "dilate_px": grow,
            "reach_px": float(np.hypot(side, down) + grow + 4.0 * sigma + 1.0)}
    return alpha.astype(np.float32), info


def _jpeg(img_u8: np.ndarray, quality: int) -> np.ndarray:
    """JPEG encode/decode an RGB uint8 image (chroma subsampling is done in OpenCV's BGR order)."""
    ok, buf = cv2.imencode(".jpg", img_u8[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV always encodes a valid uint8 image
        raise RuntimeError("JPEG encoding failed")
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


def apply_image_errors(
    rgb: np.ndarray, obj_mask: np.ndarray, rng: np.random.Generator, prof: EditorImageErrors
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Turn a rendered goal scene into what an image editor would return.

    Args:
        rgb: (H, W, 3) uint8 rendered goal scene, in the scene camera.
        obj_mask: (H, W) bool, pixels of the placed object (drives the shadow).
        rng: random generator; every draw comes from it.
        prof: the profile's ``editor_image`` section.

    Returns:
        image: (Hg, Wg, 4) uint8 RGBA with alpha 255 if ``prof.rgba``, else (Hg, Wg, 3) RGB.
        H_goal_scene: (3, 3) float64, scene pixel coords ``(u, v, 1)`` -> goal pixel coords.
        info: JSON-serialisable record of every error applied.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    obj_mask = np.asarray(obj_mask)
    if obj_mask.shape != rgb.shape[:2]:
        raise ValueError(f"obj_mask must be {rgb.shape[:2]}, got {obj_mask.shape}")
    obj_mask = obj_mask.astype(bool)
    h, w = rgb.shape[:2]

    geo = _draw_geometry(rng, w, h, prof)
    out_w, out_h = geo["out_size_px"]
    H = crop_resize_homography(geo["crop_left_px"], geo["crop_top_px"], *geo["crop_size_px"], out_w, out_h)
    brightness = float(rng.uniform(1.0 - prof.brightness_jitter, 1.0 + prof.brightness_jitter))
    gains = rng.uniform(1.0 - prof.colour_jitter, 1.0 + prof.colour_jitter, size=3)
    blur_sigma = float(rng.uniform(0.0, prof.blur_sigma_max_px))
    quality = int(rng.integers(prof.jpeg_quality_range[0], prof.jpeg_quality_range[1] + 1))

    img = rgb.astype(np.float32)
    # Shadow and lighting are scene-space effects (the editor re-lights the scene it sees); they are
    # applied before the geometric map so that the map stays the only 2-D displacement.
    shadow = None
    if prof.shadow_strength > 0 and obj_mask.any():
        alpha, shadow = _shadow_alpha(obj_mask, rng)
        shadow["strength"] = prof.shadow_strength
        img *= (1.0 - prof.shadow_strength * alpha)[..., None]
    img *= (brightness * gains).astype(np.float32)[None, None, :]

    warped = not (np.allclose(H, np.eye(3), rtol=0, atol=1e-12) and (out_w, out_h) == (w, h))
    if warped:
        # The inverse map is handed to OpenCV explicitly, so the resampling is exactly H.
        M_scene_goal = np.linalg.inv(H)[:2]
        img = cv2.warpAffine(img, M_scene_goal, (out_w, out_h),
                             flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
    if prof.low_res_factor < 1.0:
        # Generated at a lower resolution and upsampled: detail is lost, geometry is not moved
        # (cv2.resize aligns pixel edges, so the round trip has no offset).
        small = (max(1, round(out_w * prof.low_res_factor)), max(1, round(out_h * prof.low_res_factor)))
        img = cv2.resize(cv2.resize(img, small, interpolation=cv2.INTER_AREA), (out_w, out_h),
                         interpolation=cv2.INTER_LINEAR)
    if blur_sigma > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if quality < 100:
        out = _jpeg(out, quality)
    if prof.rgba:
        out = np.concatenate([out, np.full((out_h, out_w, 1), 255, np.uint8)], axis=2)

    info = {
        **geo,
        "in_size_px": [w, h],
        "H_goal_scene": H.tolist(),
        "warped": bool(warped),
        "low_res_factor": prof.low_res_factor,
        "brightness_gain": brightness,
        "colour_gains": [float(g) for g in gains],
        "shadow": shadow,
        "blur_sigma_px": blur_sigma if blur_sigma > 0.05 else 0.0,
        "jpeg_quality": quality if quality < 100 else None,
        "rgba": prof.rgba,
    }
    return out, H, info
