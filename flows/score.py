"""Scores of one run (DESIGN.md section 7). Benchmark ground truth is read here, never by a stage."""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from artifacts.geometry import inv_T
from artifacts.record import canonical_json
from artifacts.store import RunStore, atomic_write_json, load_artifact
from tasks.config_io import safe_load

__all__ = ["score_run", "scores_of_run", "read_ground_truth"]

SCORES_FILE = "scores.json"
"""In a run folder: the scores last computed there, with the key of what they were computed from."""
_SCORERS = ("flows/score.py", "tasks/bench/scoring.py", "tasks/bench/flow_score.py", "tasks/sim/verdict.py")
"""The scorers' sources: an edit to any of them is a new score key."""


def read_ground_truth(task_dir: Path) -> dict | None:
    """``ground_truth`` of task.yaml, or None for a user's task without one."""
    try:
        spec = safe_load((Path(task_dir) / "task.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    gt = spec.get("ground_truth") if isinstance(spec, dict) else None
    return gt if isinstance(gt, dict) else None


def _field(store: RunStore, stage: str, name: str) -> Any:
    try:
        return json.loads((store.stage_dir(stage) / "artifact.json").read_text())["fields"][name]
    except (OSError, ValueError, KeyError):
        return None


def _benchmark_scores(task_dir: Path, store: RunStore, refs: dict[str, dict]) -> dict[str, Any]:
    """Foresight outcome, CPE, grounding error and goal-region check against the benchmark's truth."""
    from tasks.bench import scoring

    out: dict[str, Any] = {}
    try:
        gt = scoring.load_ground_truth(task_dir)
        record = scoring.load_record(task_dir)
    except (OSError, KeyError, ValueError):
        return out  # not a full benchmark task (e.g. a toy or a user's task with a partial ground truth)
    attempt = _field(store, "foresight", "attempt") if "foresight" in refs else None
    if attempt is not None and _field(store, "foresight", "backend") == "sim":
        out["foresight_outcome"] = scoring.foresight_outcome(gt, record, attempt)
    if "place_object" in refs:
        placement = load_artifact(store.stage_dir("place_object"))
        T_world_motion = placement.T_world_obj_goal @ inv_T(placement.T_world_obj_grip)
        out["cpe_cm"] = scoring.cpe_cm(T_world_motion, gt)
        out["placed_in_goal_region"] = bool(scoring.in_goal_region(
            T_world_motion @ scoring.T_world_obj_grip_true(gt), gt))
        if attempt is not None:
            out["grounding_error_cm"] = scoring.grounding_error_cm(T_world_motion, gt, record, attempt)
        out["T_world_motion"] = np.round(T_world_motion, 6).tolist()
    if "refine_flow" in refs and "place_object" in refs:
        from tasks.bench.flow_score import flow_success

        ok, reason, _ = flow_success(task_dir, load_artifact(store.stage_dir("refine_flow")), placement)
        out["flow_success"], out["flow_reason"] = bool(ok), reason
    if "execute" in refs:
        from tasks.sim.verdict import judge_placement

        ok, reason = judge_placement(load_artifact(store.stage_dir("execute")), gt)
        out["placement_success"], out["placement_reason"] = bool(ok), reason
    return out


def _foresight_verdicts(store: RunStore, refs: dict[str, dict], failure: tuple[str, str] | None) -> dict[str, Any]:
    """What foresight's own checks said: ``foresight_verdict`` (``ok`` for the image used; when every image was
    rejected, the last one's kind, ``tasks.foresight.REJECTION_KINDS``) and ``foresight_rejected`` (attempts
    rejected, per kind). They stand in for ``foresight_outcome`` where no benchmark truth says it."""
    from tasks.foresight import rejection_kinds

    if "foresight" in refs:
        kinds, verdict = rejection_kinds("\n".join(_field(store, "foresight", "rejected") or [])), "ok"
    elif failure is not None and failure[0] == "foresight":
        kinds = rejection_kinds(failure[1])
        verdict = kinds[-1] if kinds else None
    else:
        return {}
    return {"foresight_verdict": verdict, "foresight_rejected": {k: kinds.count(k) for k in sorted(set(kinds))}}


def score_run(task_dir: Path, store: RunStore, refs: dict[str, dict],
              failure: tuple[str, str] | None = None) -> dict[str, Any]:
    """The result.json scores for the stages that ran; null where a stage did not run or no truth exists.

    DESIGN.md section 7: CPE counts only when the goal image succeeded and the placement was
    reached; ``foresight_outcome`` lets the summary split the rest out. ``failure``: the failed stage
    and its one-line error, if one failed."""
    gt = read_ground_truth(task_dir)
    out: dict[str, Any] = {
        "class": gt.get("class") if gt else None,
        "foresight_outcome": None,
        "cpe_cm": None,
        "grounding_error_cm": None,
        "placed_in_goal_region": None,
        "flow_valid": _field(store, "refine_flow", "flow_valid") if "refine_flow" in refs else None,
        "envelope_unobserved_fraction": (_field(store, "refine_flow", "envelope_unobserved_fraction")
                                         if "refine_flow" in refs else None),
        "flow_success": None,
        "placement_success": _field(store, "execute", "success") if "execute" in refs else None,
    }
    if "load_task" in refs:
        out["task_id"] = _field(store, "load_task", "task_id")
    out.update(_foresight_verdicts(store, refs, failure))
    if "place_object" in refs:  # the self-checks the placement passed (a refusal's figures are in its reason)
        out["placement_confidence"] = _field(store, "place_object", "confidence")
        out["grounding_path"] = _field(store, "place_object", "path")  # depth | mask | goal_point
        out["self_checks"] = _field(store, "place_object", "checks")
    if gt is not None:
        out.update(_benchmark_scores(task_dir, store, refs))
    return out


@lru_cache(maxsize=1)
def _scorers_hash() -> str:
    root = Path(__file__).resolve().parents[1]
    return hashlib.sha256(b"".join((root / p).read_bytes() for p in _SCORERS)).hexdigest()


def scores_of_run(task_dir: Path, store: RunStore, refs: dict[str, dict], failure: tuple[str, str] | None,
                  source_hash: str) -> dict[str, Any]:
    """``score_run``, computed once per input: the run folder's ``scores.json`` keeps the last scores with the
    key of the task folder's hash, the artifacts' hashes, the failure and the scorers' sources, and is reused
    while the key matches. Scoring checks the flow against the true scene in MuJoCo (``flow_success``), which
    would otherwise be most of a warm sweep's time."""
    key = hashlib.sha256(canonical_json({"task": source_hash, "refs": {k: v["hash"] for k, v in refs.items()},
                                         "failure": list(failure) if failure else None,
                                         "scorers": _scorers_hash()}).encode()).hexdigest()
    memo = store.run_dir / SCORES_FILE
    try:
        kept = json.loads(memo.read_text())
        if kept["key"] == key:
            return kept["scores"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    scores = score_run(task_dir, store, refs, failure)
    atomic_write_json(memo, {"key": key, "scores": scores})
    return scores
