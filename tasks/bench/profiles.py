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
    """RGB-D camera realism of the rendered object and scene views: a stereo depth sensor (RealSense D4xx /
    ZED-like) modelled in tasks/sim/sensor.py. Zero probabilities, widths and ranges switch an effect off."""

    depth_noise_at_1m_m: float = Field(ge=0)
    """Std of white depth noise at 1 m, metres; it grows with the square of the distance (stereo-like)."""
    correlated_noise_at_1m_m: float = Field(ge=0)
    """Std at 1 m of a spatially correlated depth noise component (smooth ripples), metres; grows with z^2."""
    correlated_noise_px: float = Field(ge=0)
    """Correlation length (Gaussian sigma) of the correlated depth noise, pixels."""
    edge_jump_m: float = Field(gt=0)
    """A depth jump larger than this between neighbours counts as a discontinuity, metres."""
    flying_px: int = Field(ge=0)
    """Half-width of the flying-pixel band at depth discontinuities, pixels on each side (0 = off)."""
    flying_prob: float = Field(ge=0, le=1)
    """Probability that a band pixel is a flying pixel: its depth a random mix of the two sides' depths."""
    baseline_m: float
    """Stereo baseline, metres: the second imager sits this far along the camera's +x (negative: -x). It casts
    the invalid shadow band of width f*|B|*(1/z_fg - 1/z_bg) px on the -x side of foreground edges (+x side
    for a negative baseline) and the border band f*|B|/z px wide with no stereo overlap. 0 = off."""
    grazing_start_deg: float = Field(ge=0, le=90)
    """Angle between surface normal and viewing ray where grazing dropout begins, degrees."""
    grazing_full_deg: float = Field(ge=0, le=90)
    """Angle where grazing dropout reaches ``grazing_prob`` (linear ramp from the start), degrees."""
    grazing_prob: float = Field(ge=0, le=1)
    """Dropout probability of faces seen at or beyond ``grazing_full_deg``."""
    dark_invalid_below: float = Field(ge=0, le=1)
    """Pixels darker than this luminance (0-1) are invalid with probability ``dark_invalid_prob``."""
    dark_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability of dark pixels."""
    specular_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability on surfaces marked specular (metal, glass)."""
    textureless_below: float = Field(ge=0, le=1)
    """Pixels whose luminance (0-1) std over a 15 px matching window is below this count as texture-poor."""
    textureless_prob: float = Field(ge=0, le=1)
    """Dropout probability of texture-poor pixels (low for an active projector, high for passive stereo)."""
    random_invalid_prob: float = Field(ge=0, le=1)
    """Dropout probability of any pixel (matching failures on texture-poor areas)."""
    patch_sigma_px: float = Field(ge=0)
    """Correlation length (Gaussian sigma) of the random field thresholded into coherent missing patches,
    pixels (0 = independent pixels)."""
    patch_morph_px: int = Field(ge=0)
    """Diameter of the elliptic kernel of the open-then-close cleaning the missing patches, pixels (< 2 = off)."""
    misregistration_px: tuple[float, float]
    """Range of the per-frame RGB-depth misregistration, pixels: the depth map is shifted against the RGB
    by a length uniform in this range in a uniform direction ([0, 0] = off)."""
    rgb_noise_std: float = Field(ge=0)
    """Std of additive RGB noise, in 0-255 units (at unit exposure gain)."""
    auto_exposure_target: float = Field(0.0, ge=0, le=1)
    """Mean luminance (0-1) the camera's auto exposure brings a darker frame up to, by a gain that also
    amplifies the RGB noise by its square root (a dim room looks noisy, not black); 0: off. The benchmark's
    default lighting renders at 0.39-0.60, so only darker set-ups are brightened."""
    max_exposure_gain: float = Field(4.0, ge=1)
    """The largest auto-exposure gain."""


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
    variety: SceneVariety = Field(default_factory=lambda: SceneVariety())
    """Per-task variety of the scene's look (lighting, surfaces, distance, stand, distractors); off when absent."""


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


class SceneVariety(Section):
    """Per-task look of the scene, drawn from the seed (tasks.bench.tasks_gen.draw_variant); the defaults
    are today's look (the ``clean`` profile has no ``variety`` section)."""

    lighting_weights: dict[Literal["default", "warm", "dim", "hard_shadows"], float] = {"default": 1.0}
    """Relative weights of the lighting set-ups (tasks.sim.scenes.LIGHTINGS): today's default, a warm spot
    key light, a dim room, a strong low sun with hard, dark shadows."""
    untextured_rate: float = Field(0.0, ge=0, le=1)
    """Probability that the table / shelf surfaces are plain (their texture's mean colour, no texture)."""
    far_rate: float = Field(0.0, ge=0, le=1)
    """Probability that the scene camera backs off along its axis until the goal is ``far_distance_m`` away."""
    far_distance_m: tuple[float, float] = (1.5, 2.5)
    """Range of the scene camera's distance to the goal centroid for far tasks, metres (uniform)."""
    pedestal_like_colour_rate: float = Field(0.0, ge=0, le=1)
    """Probability that the object-view stand's top takes the object's own colour (within about 0.1)."""
    colour_distractor_rate: float = Field(0.0, ge=0, le=1)
    """Probability of an item of the object's colour on (or beside) the goal support, clear of the goal."""


NoiseProfile.model_rebuild()
