"""Config plumbing: the section base class, the config folder, a safe YAML reader, the override merge.

Kept apart from ``tasks/config.py`` (which imports stage modules for their sections) so that
low-level modules such as ``tasks/robot.py`` can read YAML without an import cycle.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict

from tasks.errors import ConfigError

__all__ = ["CONFIG_DIR", "Section", "deep_merge", "read_yaml"]

class Section(BaseModel):
    """Base of every config model: unknown keys are errors, values are frozen, each field's docstring
    is its description."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)


CONFIG_DIR = Path(os.environ.get("AEROPLACE_CONFIG_DIR", Path(__file__).resolve().parents[1] / "configs"))


def deep_merge(base: dict, override: dict) -> dict:
    """Merge ``override`` over ``base`` recursively (mappings merge, everything else replaces)."""
    out = dict(base)
    for k, v in override.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser where PyYAML was built with it: the same safe constructors, about ten times faster (a sweep
reads every task.yaml several times)."""


def safe_load(text: str) -> Any:
    """``yaml.safe_load`` of ``text``, with libyaml's parser when available."""
    return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a syntax error becomes a ConfigError naming the file."""
    try:
        return safe_load(Path(path).read_text()) or {}
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}:{where} invalid YAML") from None
