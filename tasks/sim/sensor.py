"""A stereo RGB-D sensor model (RealSense D4xx / ZED-like) applied to a rendered frame.

Everything is computed in the depth sensor's frame from the TRUE z-depth (metres, 0 = no geometry),
the RGB and the (3, 3) intrinsics ``K`` (OpenCV convention), then the depth map is shifted against the
RGB (misregistration). Effects, each gated by its ``SensorNoise`` field (all off in ``clean``):

* flying pixels: depth in a band at depth jumps is a random mix of the foreground and background depth;
* depth noise: white plus spatially correlated, both with std growing with z^2;
* coherent missing patches on grazing faces, dark, specular and texture-poor surfaces (luminance std in a
  ``MATCH_WINDOW_PX`` window, like a stereo matcher's) and anywhere at random: a smooth
  random field with uniform marginals is thresholded at each pixel's dropout probability, then opened/closed;
* stereo shadow: background pixels the second imager (at ``baseline_m`` along +x) cannot see, i.e. left of a
  foreground edge for a positive baseline, ``f B (1/z_fg - 1/z_bg)`` px wide, and the image-border band
  ``f B / z`` px wide with no stereo overlap.
"""

from __future__ import annotations

import cv2
import numpy as np

from tasks.bench.profiles import SensorNoise

__all__ = ["apply_sensor", "surface_angle_deg", "stereo_shadow", "smooth_uniform", "exposure_gain", "expose"]

CAUSES = ("grazing", "dark", "specular", "textureless", "random", "shadow")
"""Causes of missing depth recorded per frame (``<cause>_fraction``); ``flying_fraction`` counts mixed pixels."""

MATCH_WINDOW_PX = 15
"""Side of the window whose luminance std says how much texture a stereo matcher sees, pixels."""


def _erf(x: np.ndarray) -> np.ndarray:
    """Abramowitz-Stegun 7.1.26 erf (abs error < 1.5e-7); numpy has none and scipy is not a dependency."""
    s, a = np.sign(x), np.abs(x)
    t = 1.0 / (1.0 + 0.3275911 * a)
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))))
    return s * (1 - poly * np.exp(-a * a))


def _smooth_normal(shape, sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 Gaussian field of std 1 with Gaussian correlation of ``sigma_px`` pixels."""
    f = rng.standard_normal(shape).astype(np.float32)
    if sigma_px > 0:
        f = cv2.GaussianBlur(f, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
        f /= max(float(f.std()), 1e-12)
    return f


def smooth_uniform(shape, sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 random field, marginally uniform on [0, 1], correlated over ``sigma_px`` pixels."""
    return (0.5 * (1 + _erf(_smooth_normal(shape, sigma_px, rng) / np.sqrt(2)))).astype(np.float32)


def _jumps(z: np.ndarray, jump_m: float) -> np.ndarray:
    """(H, W) bool: valid pixels with a valid 4-neighbour more than ``jump_m`` metres nearer or farther."""
    v = z > 0
    j = np.zeros_like(v)
    dx = (np.abs(np.diff(z, axis=1)) > jump_m) & v[:, 1:] & v[:, :-1]
    dy = (np.abs(np.diff(z, axis=0)) > jump_m) & v[1:, :] & v[:-1, :]
    j[:, 1:] |= dx
    j[:, :-1] |= dx
    j[1:, :] |= dy
    j[:-1, :] |= dy
    return j


def surface_angle_deg(z: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W) angle between the surface normal and the viewing ray, degrees (90 = grazing), from z-depth
    ``z`` (H, W) metres and intrinsics ``K``; per axis the one-sided difference with the smaller depth step
    is used so a depth jump does not spoil its neighbours. NaN where depth is missing."""
    H, W = z.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    P = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1).astype(np.float32)

    def diff(axis):
        d = np.diff(P, axis=axis)
        pad = [(0, 0)] * 3
        pad[axis] = (1, 0)
        back = np.pad(d, pad, mode="edge")
        pad[axis] = (0, 1)
        fwd = np.pad(d, pad, mode="edge")
        return np.where((np.abs(fwd[..., 2]) < np.abs(back[..., 2]))[..., None], fwd, back)

    n = np.cross(diff(1), diff(0))
    c = np.abs((n * P).sum(-1)) / np.maximum(np.linalg.norm(n, axis=-1) * np.linalg.norm(P, axis=-1), 1e-12)
    ang = np.degrees(np.arccos(np.clip(c, 0, 1)))
    return np.where(z > 0, ang, np.nan).astype(np.float32)


def stereo_shadow(z: np.ndarray, fx: float, baseline_m: float) -> np.ndarray:
    """(H, W) bool: pixels of the reference imager whose point the second imager, ``baseline_m`` metres
    along +x (negative: along -x), does not see: occluded by a nearer surface or outside its image."""
    if baseline_m < 0:
        return stereo_shadow(z[:, ::-1], fx, -baseline_m)[:, ::-1]
    W = z.shape[1]
    disp = np.where(z > 0, fx * baseline_m / np.maximum(z, 1e-6), 0.0)
    x_r = np.arange(W)[None, :] - disp  # column in the second image
    # Occluded when some pixel to the right lands at or left of this one's match (order inversion).
    right_min = np.minimum.accumulate(x_r[:, ::-1], axis=1)[:, ::-1]
    right_min = np.concatenate([right_min[:, 1:], np.full((z.shape[0], 1), np.inf)], 1)
    return (z > 0) & ((x_r > right_min + 0.5) | (x_r < -0.5))


def _morph(m: np.ndarray, k: int) -> np.ndarray:
    """Open then close a bool mask with a ``k`` px elliptic kernel (no-op for k < 2)."""
    if k < 2:
        return m
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_OPEN, ker)
    return cv2.morphologyEx(m, cv2.MORPH_CLOSE, ker) > 0


def _shift(d: np.ndarray, dx: float, dy: float, jump_m: float) -> np.ndarray:
    """Depth content moved by (dx, dy) px: bilinear inside continuous valid areas, nearest elsewhere."""
    H, W = d.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    mx, my = u - np.float32(dx), v - np.float32(dy)
    kw = dict(borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    lin = cv2.remap(d, mx, my, cv2.INTER_LINEAR, **kw)
    w = cv2.remap((d > 0).astype(np.float32), mx, my, cv2.INTER_LINEAR, **kw)
    near = cv2.remap(d, mx, my, cv2.INTER_NEAREST, **kw)
    return np.where((w > 0.999) & (np.abs(lin - near) < jump_m), lin, near).astype(np.float32)


def apply_sensor(rgb: np.ndarray, depth: np.ndarray, specular_px: np.ndarray, prof: SensorNoise,
                 rng: np.random.Generator, K: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Make a rendered RGB-D frame look like a stereo RGB-D sensor's.

    Args:
        rgb: (H, W, 3) uint8; depth: (H, W) float32 metres z-depth (0 = none); specular_px: (H, W) bool
            pixels on surfaces marked specular; K: (3, 3) intrinsics (needed for grazing angles and shadows;
            without it a 55 deg vertical field of view is assumed).
    Returns:
        rgb (H, W, 3) uint8, depth (H, W) float32 metres with 0 where invalid, and a JSON-able record:
        ``invalid_fraction`` (all pixels without depth, after the shift), ``no_geometry_fraction``,
        ``<cause>_fraction`` per cause in ``CAUSES`` (overlaps count in each), ``flying_fraction`` and
        ``misregistration_px`` [dx, dy] (depth content moved right/down against the RGB).
    """
    true = depth.astype(np.float32)
    H, W = true.shape
    if K is None:
        f = 0.5 * H / np.tan(np.deg2rad(55.0) / 2)
        K = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]])
    valid = true > 0
    out = true.copy()
    rec: dict = {"no_geometry_fraction": float((~valid).mean())}
    # Flying pixels: a random share of the band at depth jumps takes a mix of the two sides' depths.
    flying = np.zeros_like(valid)
    if prof.flying_px > 0 and prof.flying_prob > 0:
        k = 2 * prof.flying_px + 1
        ker = np.ones((k, k), np.uint8)
        band = cv2.dilate(_jumps(true, prof.edge_jump_m).astype(np.uint8), np.ones((k - 2, k - 2), np.uint8)) > 0
        fg = cv2.erode(np.where(valid, true, np.float32(np.inf)), ker)
        bg = cv2.dilate(true, ker)
        flying = band & valid & np.isfinite(fg) & (rng.random(true.shape) < prof.flying_prob)
        a = rng.uniform(0.1, 0.9, true.shape).astype(np.float32)
        # Written only where flying: fg is inf off the valid pixels, and inf - inf would warn.
        out[flying] = fg[flying] + a[flying] * (bg[flying] - fg[flying])
    # Depth noise, std ~ z^2: white plus a spatially correlated component.
    if prof.depth_noise_at_1m_m > 0:
        out = out + prof.depth_noise_at_1m_m * out ** 2 * rng.standard_normal(true.shape).astype(np.float32)
    if prof.correlated_noise_at_1m_m > 0:
        out = out + prof.correlated_noise_at_1m_m * out ** 2 * _smooth_normal(true.shape, prof.correlated_noise_px, rng)
    # Coherent missing patches where the matching is likely to fail.
    lum = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32) / 255.0
    p = {}
    if prof.grazing_prob > 0:
        ang = np.nan_to_num(surface_angle_deg(true, K), nan=0.0)
        span = max(prof.grazing_full_deg - prof.grazing_start_deg, 1e-6)
        p["grazing"] = prof.grazing_prob * np.clip((ang - prof.grazing_start_deg) / span, 0, 1)
    if prof.dark_invalid_prob > 0:
        p["dark"] = np.where(lum < prof.dark_invalid_below, prof.dark_invalid_prob, 0.0)
    if prof.specular_invalid_prob > 0:
        p["specular"] = np.where(specular_px, prof.specular_invalid_prob, 0.0)
    if prof.textureless_prob > 0:
        m = cv2.blur(lum, (MATCH_WINDOW_PX, MATCH_WINDOW_PX))
        std = np.sqrt(np.maximum(cv2.blur(lum * lum, (MATCH_WINDOW_PX, MATCH_WINDOW_PX)) - m * m, 0))
        p["textureless"] = np.where(std < prof.textureless_below, prof.textureless_prob, 0.0)
    if prof.random_invalid_prob > 0:
        p["random"] = np.full(true.shape, prof.random_invalid_prob)
    masks = {c: np.zeros_like(valid) for c in CAUSES}
    for c, pc in p.items():
        hit = (smooth_uniform(true.shape, prof.patch_sigma_px, rng) < pc) & valid
        masks[c] = _morph(hit, prof.patch_morph_px) & valid
    if prof.baseline_m != 0:
        masks["shadow"] = stereo_shadow(true, float(K[0, 0]), prof.baseline_m)
    invalid = ~valid
    for c in CAUSES:
        invalid |= masks[c]
        rec[f"{c}_fraction"] = float(masks[c].mean())
    rec["flying_fraction"] = float((flying & ~invalid).mean())
    out = np.where(invalid, np.float32(0), np.maximum(out, 0)).astype(np.float32)
    # RGB-depth misregistration: the whole depth map moved by a per-frame sub-pixel-to-pixels offset.
    lo, hi = prof.misregistration_px
    dxy = [0.0, 0.0]
    if hi > 0:
        r, th = rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
        dxy = [float(r * np.cos(th)), float(r * np.sin(th))]
        out = _shift(out, dxy[0], dxy[1], prof.edge_jump_m)
    rec["misregistration_px"] = dxy
    rec["invalid_fraction"] = float((out <= 0).mean())
    gain = exposure_gain(rgb, prof)
    rec["exposure_gain"] = gain
    rgb = expose(rgb, gain)
    if prof.rgb_noise_std > 0:
        std = prof.rgb_noise_std * np.sqrt(gain)
        noisy = rgb.astype(np.float32) + std * rng.standard_normal(rgb.shape).astype(np.float32)
        rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    return rgb, out, rec


def exposure_gain(rgb: np.ndarray, prof: SensorNoise) -> float:
    """The auto-exposure gain (>= 1) that brings the mean luminance of ``rgb`` (H, W, 3) uint8 up to
    ``prof.auto_exposure_target``, at most ``prof.max_exposure_gain``; 1 when off or bright enough."""
    if prof.auto_exposure_target <= 0:
        return 1.0
    lum = float((rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)).mean()) / 255.0
    return float(np.clip(prof.auto_exposure_target / max(lum, 1e-3), 1.0, prof.max_exposure_gain))


def expose(rgb: np.ndarray, gain: float) -> np.ndarray:
    """(H, W, 3) uint8 ``rgb`` times ``gain``, clipped (the same exposure for a goal image of the scene)."""
    if gain == 1.0:
        return rgb
    return np.clip(np.rint(rgb.astype(np.float32) * gain), 0, 255).astype(np.uint8)
