"""Scores of one run (DESIGN.md section 7). Benchmark ground truth is read here, never by a stage."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from artifacts.store import RunStore

__all__ = ["score_run", "read_ground_truth"]


def read_ground_truth(task_dir: Path) -> dict | None:
    """``ground_truth`` of task.yaml, or None for a user's task without one."""
    try:
        spec = yaml.safe_load((Path(task_dir) / "task.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    gt = spec.get("ground_truth") if isinstance(spec, dict) else None
    return gt if isinstance(gt, dict) else None


def _field(store: RunStore, stage: str, name: str) -> Any:
    try:
        return json.loads((store.stage_dir(stage) / "artifact.json").read_text())["fields"][name]
    except (OSError, ValueError, KeyError):
        return None


def score_run(task_dir: Path, store: RunStore, refs: dict[str, dict]) -> dict[str, Any]:
    """The result.json scores for the stages that ran; null where a stage did not run or no truth exists."""
    gt = read_ground_truth(task_dir)
    out: dict[str, Any] = {
        "class": gt.get("class") if gt else None,
        "cpe_cm": None,
        "grounding_error_cm": None,
        "placed_in_goal_region": None,
        "flow_valid": _field(store, "refine_flow", "flow_valid") if "refine_flow" in refs else None,
        "placement_success": _field(store, "execute", "success") if "execute" in refs else None,
    }
    if "load_task" in refs:
        out["task_id"] = _field(store, "load_task", "task_id")
    return out
