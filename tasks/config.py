"""Typed pipeline configuration, loaded from ``configs/pipeline.yaml`` and validated on load.

A user file given with ``--config`` holds only what it changes; it is merged over the defaults
key by key and validated like them. Every field is documented by the docstring below it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from tasks.errors import ConfigError

__all__ = ["CONFIG_DIR", "PipelineConfig", "load_config", "deep_merge", "read_yaml"]

CONFIG_DIR = Path(os.environ.get("AEROPLACE_CONFIG_DIR", Path(__file__).resolve().parents[1] / "configs"))


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)


class RetryConfig(_Section):
    retries: int = Field(3, ge=0)
    """How many times a stage is retried after a transient error (network, rate limit, link loss)."""
    backoff_s: float = Field(2.0, gt=0)
    """First retry delay, seconds; each further retry doubles it."""
    jitter: float = Field(0.0, ge=0)
    """Random jitter factor added to each delay (Prefect's retry_jitter_factor)."""


class LoadTaskConfig(_Section):
    max_depth_m: float = Field(30.0, gt=0)
    """Depth values above this (metres) are taken as a wrong depth_scale."""
    min_valid_depth_fraction: float = Field(0.05, ge=0, le=1)
    """A depth image with fewer valid pixels than this fraction is rejected."""
    principal_point_margin: float = Field(0.25, ge=0, le=0.5)
    """cx, cy must lie within this fraction of the image size from its centre."""


class ForesightConfig(_Section):
    backend: Literal["auto", "file", "sim"] = "auto"
    """Image editor: ``file`` takes the task's goal_image, ``sim`` the benchmark's candidates under
    sim/, ``auto`` picks file when the task has a goal_image, else sim when it has candidates."""
    max_attempts: int = Field(3, ge=1)
    """Images requested before giving up when QA rejects them."""
    prompt_template: str = (
        "Place the {object} from the first image {instruction_tail} in the second image, generate the "
        "image from exactly the same camera angle as in the second image, do not change anything else "
        "in the image, place the {object} with the same orientation as in the first image."
    )
    """Prompt sent to the editor (paper section IV-A); {object}, {instruction}, {instruction_tail}."""
    qa_max_aspect_change: float = Field(0.25, ge=0)
    """QA rejects a goal image whose aspect ratio differs from the scene's by more than this fraction."""
    qa_min_size_fraction: float = Field(0.3, gt=0, le=1)
    """QA rejects a goal image smaller than this fraction of the scene image's width."""


class RegisterGoalConfig(_Section):
    features: Literal["sift", "orb"] = "sift"
    """Feature detector/descriptor."""
    model: Literal["homography", "similarity"] = "homography"
    """Transform fitted from goal-image pixels to scene pixels."""
    max_features: int = Field(4000, ge=50)
    """Keypoints detected per image."""
    ratio: float = Field(0.75, gt=0, lt=1)
    """Lowe ratio-test threshold."""
    ransac_px: float = Field(3.0, gt=0)
    """RANSAC inlier threshold, pixels."""
    min_inliers: int = Field(25, ge=4)
    """Fewer inliers than this: RegistrationFailed (not the same scene)."""
    max_reproj_px: float = Field(2.5, gt=0)
    """Median inlier reprojection error above this: RegistrationFailed."""
    max_scale_change: float = Field(0.5, gt=0)
    """Relative scale of the fitted map must be within 1 +- this."""


class PipelineConfig(_Section):
    """All pipeline settings; one section per stage (the section is part of the stage's cache key)."""

    grounding: Literal["contact", "centroid"] = "contact"
    """Where the real object is set: on the contact footprint (paper) or at the generated object's
    centroid (ablation)."""
    retry: RetryConfig = RetryConfig()
    """Retries of transient errors."""
    load_task: LoadTaskConfig = LoadTaskConfig()
    """Task-folder validation."""
    foresight: ForesightConfig = ForesightConfig()
    """Visual foresight (goal image)."""
    register_goal: RegisterGoalConfig = RegisterGoalConfig()
    """Goal-to-scene registration."""


def deep_merge(base: dict, override: dict) -> dict:
    """Merge ``override`` over ``base`` recursively (mappings merge, everything else replaces)."""
    out = dict(base)
    for k, v in override.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a syntax error becomes a ConfigError naming the file."""
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}:{where} invalid YAML") from None


def _validate(data: dict, source: str) -> PipelineConfig:
    try:
        return PipelineConfig.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ConfigError(f"{source}: field '{field}': {err['msg']}") from None


def load_config(user_file: Path | None = None, config_dir: Path = CONFIG_DIR) -> PipelineConfig:
    """Defaults from ``config_dir/pipeline.yaml``, with ``user_file`` (partial) merged over them."""
    default_path = Path(config_dir) / "pipeline.yaml"
    data = read_yaml(default_path)
    _validate(data, str(default_path))
    if user_file is not None:
        user = read_yaml(Path(user_file))
        if not isinstance(user, dict):
            raise ConfigError(f"{user_file}: expected a mapping at the top level")
        _validate(deep_merge(data, user), str(user_file))
        data = deep_merge(data, user)
    return _validate(data, str(user_file or default_path))
