"""Noise profiles of the synthetic benchmark (``configs/bench/<profile>.yaml``).

A profile says how far the simulated sensors, image editor and monocular depth model stray from
the truth. Every field is documented below; the YAML files hold the numbers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError

from tasks.config_io import CONFIG_DIR, Section, read_yaml
from tasks.errors import ConfigError

__all__ = ["NoiseProfile", "load_profile", "PROFILES"]

PROFILES = ("clean", "realistic", "hard")



class SensorNoise(Section):
    """RGB-D camera realism of the rendered object and scene views."""

    depth_noise_at_1m_m: float = Field(ge=0)
    """Std of depth noise at 1 m, metres; it grows with the square of the distance (stereo-like)."""
    edge_invalid_px: int = Field(ge=0)
    """Pixels around depth discontinuities set invalid (0), like stereo shadowing."""
    edge_jump_m: float = Field(gt=0)
    """A depth jump larger than this between neighbours counts as a discontinuity, metres."""
    dark_invalid_below: float = Field(ge=0, le=1)
    """Pixels darker than this luminance (0-1) are invalid with probability ``dark_invalid_prob``."""
    dark_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability of dark pixels."""
    specular_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability on surfaces marked specular (metal, glass)."""
    random_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability of any pixel."""
    rgb_noise_std: float = Field(ge=0)
    """Std of additive RGB noise, in 0-255 units."""


class EditorSceneErrors(Section):
    """Errors of the simulated image editor that change what is rendered (3-D level)."""

    object_scale_error: float = Field(ge=0, lt=1)
    """The placed object is rendered scaled by a factor uniform in [1 - e, 1 + e]."""
    placement_jitter_m: float = Field(ge=0)
    """Rendered position offset on the support, uniform in a disc of this radius, metres."""
    yaw_jitter_deg: float = Field(ge=0)
    """Rendered yaw offset about the support normal, uniform in [-y, y], degrees."""
    incorrect_placement_rate: float = Field(ge=0, le=1)
    """Probability that an image shows the object in a wrong region or orientation."""
    hallucination_rate: float = Field(ge=0, le=1)
    """Probability that an image adds, removes or moves another object."""
    texture_change_rate: float = Field(ge=0, le=1)
    """Probability per other object that its colour or markings change (a small hallucination that
    does not count as a failure)."""


class EditorImageErrors(Section):
    """Errors of the simulated image editor applied to the rendered goal image (2-D level)."""

    max_crop_fraction: float = Field(ge=0, lt=0.5)
    """Total width (and proportional height) cropped, up to this fraction, split unevenly."""
    max_shift_px: int = Field(ge=0)
    """Extra translation of the crop window, pixels."""
    resize_range: tuple[float, float]
    """Output size factor range relative to the scene image (aspect changes independently)."""
    aspect_jitter: float = Field(ge=0)
    """Independent relative change of the height factor, so the aspect differs."""
    low_res_factor: float = Field(gt=0, le=1)
    """Resolution factor applied before resizing back (1 = none; `hard` uses 0.6)."""
    rgba: bool
    """Return an RGBA image (alpha 255), as real editors do."""
    brightness_jitter: float = Field(ge=0)
    """Global brightness gain uniform in [1 - b, 1 + b]."""
    colour_jitter: float = Field(ge=0)
    """Per-channel gain uniform in [1 - c, 1 + c]."""
    shadow_strength: float = Field(ge=0, le=1)
    """Darkening of a soft shadow drawn around the placed object."""
    blur_sigma_max_px: float = Field(ge=0)
    """Gaussian blur sigma uniform in [0, this], pixels."""
    jpeg_quality_range: tuple[int, int]
    """JPEG re-compression quality range (100 = off)."""


class MonoDepthErrors(Section):
    """The simulated monocular depth model: what a relative-depth network returns for the goal image."""

    kind: Literal["relative_inverse", "relative", "metric"]
    """Output space of the model."""
    scale_range: tuple[float, float]
    """Unknown scale of the affine map in the output space, uniform."""
    shift_range: tuple[float, float]
    """Unknown shift of the affine map in the output space, uniform."""
    warp_fraction: float = Field(ge=0)
    """Amplitude of a smooth low-frequency multiplicative warp of depth (0.03 = +-3%)."""
    warp_cells: int = Field(ge=1)
    """Number of cells per image side of the low-frequency warp."""
    noise_fraction: float = Field(ge=0)
    """Std of per-pixel multiplicative noise of depth."""
    edge_blur_px: float = Field(ge=0)
    """Sigma of the blur that smears depth edges, pixels."""


class NoiseProfile(Section):
    """One benchmark noise profile."""

    name: str
    """clean | realistic | hard."""
    n_candidates: int = Field(ge=1)
    """Candidate goal images written per task under sim/ (each with independent errors)."""
    sensor: SensorNoise
    """RGB-D sensor realism."""
    editor_scene: EditorSceneErrors
    """Editor errors rendered in 3-D."""
    editor_image: EditorImageErrors
    """Editor errors applied to the image."""
    mono_depth: MonoDepthErrors
    """Monocular depth model errors."""


def load_profile(name: str, config_dir: Path = CONFIG_DIR) -> NoiseProfile:
    """Load ``configs/bench/<name>.yaml``; an unknown name or a bad field raises ``ConfigError``."""
    path = Path(config_dir) / "bench" / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown noise profile '{name}' (available: {', '.join(PROFILES)})")
    try:
        return NoiseProfile.model_validate(read_yaml(path))
    except ValidationError as e:
        err = e.errors()[0]
        raise ConfigError(f"{path}: field '{'.'.join(map(str, err['loc']))}': {err['msg']}") from None
