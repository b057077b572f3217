"""The report's input: a runs folder or a sweep summary JSON read into a ``SweepData``.

A runs folder holds one sub-folder per task with ``result.json`` and a folder per stage artifact; each result
is given what the report shows of its run folder (the foresight backend and latency, the instruction) under
``_``-prefixed keys. Nothing here recomputes a stage. The summary comes from ``flows.sweep.summarise``, so
the page and the sweep's own summary cannot disagree.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from flows.sweep import summarise

__all__ = ["ReportInputError", "SweepData", "load_sweep", "sweep_from_results", "stage_ran"]


class ReportInputError(ValueError):
    """The report's input is missing or is neither a runs folder nor a sweep summary (exit 2)."""


@dataclass
class SweepData:
    """One sweep as the report reads it."""

    source: Path
    """What was given: a runs folder or a summary JSON."""
    summary: dict
    """The sweep summary (DESIGN.md section 6): the file's, or ``summarise`` of the runs."""
    results: list[dict] | None
    """Each task's ``result.json`` plus ``_run_dir``, ``_backend``, ``_latency_s``, ``_instruction``; None for a
    summary without its run folders."""



def _fields(stage_dir: Path) -> dict:
    try:
        return json.loads((stage_dir / "artifact.json").read_text()).get("fields", {})
    except (OSError, ValueError):
        return {}


def stage_ran(r: dict, stage: str) -> bool:
    return r.get("stages", {}).get(stage, {}).get("status") in ("completed", "cached")


def _with_run(r: dict, run_dir: Path | None) -> dict:
    """``r`` plus what the report reads from its run folder: the foresight backend and latency, the instruction."""
    r = dict(r)
    r["_run_dir"] = str(run_dir) if run_dir is not None else None
    if run_dir is not None and stage_ran(r, "foresight"):
        f = _fields(run_dir / "foresight")
        r["_backend"], r["_latency_s"] = f.get("backend"), f.get("latency_s", 0.0)  # latency_s: GoalImage schema 2
    if run_dir is not None and stage_ran(r, "load_task"):
        r["_instruction"] = _fields(run_dir / "load_task").get("instruction")
    return r


def _read_runs(runs: Path) -> list[dict]:
    dirs = [runs] if (runs / "result.json").is_file() else sorted(
        d for d in runs.iterdir() if d.is_dir() and not d.name.startswith(".") and (d / "result.json").is_file())
    if not dirs:
        raise ReportInputError(f"{runs}: not a runs folder (no <task>/result.json in it)")
    out = []
    for d in dirs:
        try:
            r = json.loads((d / "result.json").read_text())
        except (OSError, ValueError) as e:
            raise ReportInputError(f"{d / 'result.json'}: unreadable ({e})") from None
        if not isinstance(r, dict) or "stages" not in r:
            raise ReportInputError(f"{d / 'result.json'}: not a run result (no 'stages')")
        out.append(_with_run(r, d))
    return out


def sweep_from_results(results: list[dict], source: Path | str = "", run_dirs: list | None = None) -> SweepData:
    """A ``SweepData`` of per-task results (as the sweep flow returns them), their run folders if known."""
    dirs = list(run_dirs) if run_dirs is not None else [r.get("_run_dir") for r in results]
    rs = [r if "_run_dir" in r and run_dirs is None else _with_run(r, Path(d) if d else None)
          for r, d in zip(results, dirs)]
    return SweepData(Path(source), summarise(rs, None), rs)


def load_sweep(path: Path | str) -> SweepData:
    """Read a runs folder or a sweep summary JSON; ``ReportInputError`` naming the path when it is neither."""
    path = Path(path)
    if not path.exists():
        raise ReportInputError(f"{path}: no such file or folder")
    if path.is_dir():
        return sweep_from_results(_read_runs(path), path)
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        raise ReportInputError(f"{path}: not a sweep summary (not JSON)") from None
    if not isinstance(summary, dict) or not {"n_tasks", "overall", "classes"} <= set(summary):
        raise ReportInputError(f"{path}: not a sweep summary (no n_tasks / overall / classes)")
    runs = next((summary[k] for k in ("runs", "runs_root", "runs_dir") if isinstance(summary.get(k), str)), None)
    if runs and Path(runs).is_dir():
        return SweepData(path, summary, _read_runs(Path(runs)))
    return SweepData(path, summary, None)
