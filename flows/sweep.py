"""Sweep every task folder under a dataset folder and write the summary JSON (DESIGN.md section 6)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from prefect import flow, task
from prefect.task_runners import ProcessPoolTaskRunner, ThreadPoolTaskRunner

from artifacts.store import atomic_write_json
from flows.place import run_stages
from flows.progress import SweepProgress
from flows.stage_names import STAGE_ORDER
from tasks.errors import TaskFormatError

__all__ = ["sweep", "summarise", "find_tasks", "CLASSES"]

CLASSES = ("tabletop", "relative", "stacking", "shelf")


def find_tasks(dataset_dir: Path) -> list[Path]:
    """Task folders (holding task.yaml) under ``dataset_dir``, sorted by path. Each run folder is named by its
    task folder's name, so two task folders of one name (in different sub-folders) raise ``TaskFormatError``."""
    tasks = sorted(p.parent for p in Path(dataset_dir).rglob("task.yaml"))
    seen: dict[str, Path] = {}
    for t in tasks:
        if t.name in seen:
            raise TaskFormatError(f"{seen[t.name]} and {t}: two task folders named '{t.name}' (each run folder is "
                                  f"named by its task folder: rename one, or sweep the sub-folders apart)")
        seen[t.name] = t
    return tasks


@task(name="place-task", persist_result=False)
def place_one(task_dir: str, run_dir: str, config: dict, until: str | None, pipeline: str = "default",
              cached_only: bool = False) -> dict | None:
    """One task of the sweep; its stages run as nested, cached tasks. A crash becomes a failed result
    so that one task never stops the sweep. ``cached_only``: as in ``run_stages``."""
    try:
        return run_stages(task_dir, run_dir, config, until=until, pipeline=pipeline, cached_only=cached_only)
    except Exception as e:  # noqa: BLE001 - recorded, not swallowed: it lands in the summary
        return {"task_id": Path(task_dir).name, "task_dir": task_dir, "stages": {}, "failed_stage": "orchestration",
                "error": f"{type(e).__name__}: {e}", "exit_code": 1}


@flow(name="aeroplace-sweep", persist_result=False, validate_parameters=False)
def sweep_flow(task_dirs: list[str], run_dirs: list[str], config: dict, until: str | None,
               pipeline: str = "default") -> list[dict]:
    # A task the cache holds whole is only read: here, in this process. Sent to a worker process it paid
    # the submission and the result's trip (a warm 100-task sweep: 40 s on worker processes, 21 s here).
    futures, done = {}, {}
    for i, (t, r) in enumerate(zip(task_dirs, run_dirs)):
        done[i] = place_one.fn(t, r, config, until, pipeline, cached_only=True)
        if done[i] is None:
            futures[i] = place_one.submit(t, r, config, until, pipeline)
    results = [futures[i].result() if i in futures else done[i] for i in range(len(task_dirs))]
    from flows.report import publish_report_artifacts  # here: flows.report imports flows.sweep

    publish_report_artifacts(results, run_dirs)
    return results


def _runner(kind: str, workers: int, address: str | None = None):
    """The sweep's task runner. ``dask`` with an ``address`` (``tcp://HOST:8786``) submits to that running
    scheduler, whose workers need this code, the Prefect API and a shared runs folder and result storage
    (README, "Dask cluster"); without one it starts a private LocalCluster of ``workers`` processes."""
    if address is not None and kind != "dask":
        raise ValueError(f"a scheduler address ({address}) needs the dask runner, not '{kind}'")
    if kind == "thread":
        return ThreadPoolTaskRunner(max_workers=workers)
    if kind == "process":
        return ProcessPoolTaskRunner(max_workers=workers)
    try:
        from prefect_dask import DaskTaskRunner
    except ImportError:
        raise RuntimeError("--runner dask needs the 'dask' extra: pip install 'aeroplace-flow[dask]'") from None
    if address is not None:
        return DaskTaskRunner(address=address)
    return DaskTaskRunner(cluster_kwargs={"n_workers": workers, "threads_per_worker": 1})


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "median": None, "p95": None}
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "median": float(np.median(a)), "p95": float(np.percentile(a, 95))}


def _block(results: list[dict]) -> dict[str, Any]:
    """Counts and CPE statistics over ``results`` (DESIGN.md section 7)."""
    def count(key: str, value: Any = True) -> int:
        return sum(1 for r in results if r.get(key) == value)

    # Table I: the benchmark's truth where it is known, else foresight's own verdict (a user's task, or a
    # task whose every goal image the check rejected).
    outcome = [r.get("foresight_outcome") or (r.get("foresight_verdict") if r.get("foresight_verdict") in
                                               ("hallucination", "incorrect_placement") else None) for r in results]
    # CPE only over tasks whose goal image succeeded (or is not scored, outside the benchmark) and that
    # reached the placement (a CPE was measured); a wrong goal image counts as a foresight failure, so
    # it cannot help CPE.
    ok = [r for r in results if r.get("foresight_outcome") in ("success", None) and r.get("cpe_cm") is not None]
    cpe = [r["cpe_cm"] for r in ok if r.get("cpe_cm") is not None]
    grounding = [r["grounding_error_cm"] for r in ok if r.get("grounding_error_cm") is not None]
    failures: dict[str, int] = {}
    for r in results:
        stage = r.get("failed_stage") or (
            "foresight" if r.get("foresight_outcome") not in ("success", None) else None)
        if stage:
            failures[stage] = failures.get(stage, 0) + 1
    s = _stats(cpe)
    placement = [r.get("placement_success") for r in results if r.get("placement_success") is not None]
    return {
        "foresight_success": outcome.count("success"),
        "incorrect_placement": outcome.count("incorrect_placement"),
        "hallucination": outcome.count("hallucination"),
        "placed_in_goal_region": sum(1 for r in ok if r.get("placed_in_goal_region")),
        "flow_success": count("flow_success"),
        "cpe_cm_mean": s["mean"], "cpe_cm_median": s["median"], "cpe_cm_p95": s["p95"],
        "grounding_error_cm_mean": _stats(grounding)["mean"],
        "placement_success": sum(placement) if placement else None,
        "failures": failures,
    }


def summarise(results: list[dict], wall_s: float) -> dict[str, Any]:
    """The sweep summary of DESIGN.md section 6 from per-task ``result.json`` contents."""
    timing: dict[str, Any] = {}
    stage_names = {n for r in results for n in r.get("stages", {})}
    for name in sorted(stage_names):
        secs = [r["stages"][name]["seconds"] for r in results
                if r.get("stages", {}).get(name, {}).get("status") in ("completed", "cached")]
        if secs:
            timing[name] = {"p50": float(np.percentile(secs, 50)), "p95": float(np.percentile(secs, 95))}
    timing["wall"] = wall_s
    classes = {}
    for c in CLASSES:
        sub = [r for r in results if r.get("class") == c]
        if sub:
            classes[c] = {**_block(sub), "n": len(sub)}
    return {"n_tasks": len(results), "overall": _block(results), "classes": classes, "timing_s": timing}


def sweep(dataset_dir: Path, summary_path: Path, runs_root: Path, config: dict, workers: int = 2,
          runner: str = "process", until: str | None = None, retry_failed: bool = False,
          pipeline: str = "default", live: bool | None = False, address: str | None = None) -> dict:
    """Run every task under ``dataset_dir``; write and return the summary. ``runner``: ``process`` runs
    each task in one of ``workers`` processes; with ``thread`` they share one process, where the stages'
    Python loops (the flight's control, the silhouette search) take turns: a cold 10-task sweep with the
    flights took 93 s on threads and 82 s on processes here. ``retry_failed`` reuses the
    result of each task whose last run succeeded and reruns the others. Progress (flows/progress.py): a
    live panel with ``live=True``, one line per finished task with ``False``, by the terminal with None.
    ``address``: a running Dask scheduler to submit the tasks to (``runner="dask"`` only)."""
    tasks = find_tasks(dataset_dir)
    runs_root = Path(runs_root).resolve()
    run_dirs = [runs_root / t.name for t in tasks]
    kept: dict[int, dict] = {}
    if retry_failed:
        for i, rd in enumerate(run_dirs):
            p = rd / "result.json"
            if p.is_file() and json.loads(p.read_text()).get("exit_code") == 0:
                kept[i] = json.loads(p.read_text())
    todo = [i for i in range(len(tasks)) if i not in kept]
    t0 = time.perf_counter()
    flow_fn = sweep_flow.with_options(task_runner=_runner(runner, workers, address))
    progress = SweepProgress([run_dirs[i] for i in todo], list(STAGE_ORDER), live=live).start() if todo else None
    out = None
    try:
        out = flow_fn([str(tasks[i]) for i in todo], [str(run_dirs[i]) for i in todo], config, until, pipeline) \
            if todo else []
    finally:
        if progress is not None:
            progress.stop(out)
    wall = time.perf_counter() - t0
    results = [kept[i] if i in kept else out[todo.index(i)] for i in range(len(tasks))]
    summary = summarise(results, wall)
    atomic_write_json(Path(summary_path), summary)
    return summary


def sweep_config(config_file: Path | None, videos: str | None = None) -> dict:
    """The pipeline config of a sweep: ``config_file`` over the defaults, with the chase video rendered as
    ``videos`` (full | keyframes | none). Unless asked (``videos``, or ``execute.flight.video`` in the
    file), a sweep renders only each flight's keyframes: the full videos were 40 % of a cold sweep's
    work, the report's rows need the keyframes only, and ``aeroplace run TASK --execute sim`` renders a
    task's whole video when it is wanted."""
    from tasks.config import load_config
    from tasks.config_io import read_yaml

    config = load_config(config_file).model_dump(mode="json")
    user = read_yaml(config_file) if config_file else {}
    if videos is None and "video" not in ((user.get("execute") or {}).get("flight") or {}):
        videos = "keyframes"
    if videos is not None:
        if videos not in ("full", "keyframes", "none"):
            raise ValueError(f"videos: '{videos}' is not one of full, keyframes, none")
        config["execute"]["flight"]["video"] = videos
    return config


@flow(name="aeroplace-sweep-dataset", persist_result=False)
def sweep_dataset(dataset_dir: str, summary: str, runs: str = "runs", config_file: str | None = None,
                  workers: int = 2, until: str | None = None, retry_failed: bool = False,
                  videos: str | None = None, runner: str = "process") -> dict:
    """Deployable sweep (``deployments/prefect.yaml``): every task under ``dataset_dir``, summary JSON out;
    ``videos`` as in ``sweep_config``, ``runner`` as ``aeroplace sweep --runner``."""
    config = sweep_config(Path(config_file) if config_file else None, videos)
    return sweep(Path(dataset_dir), Path(summary), Path(runs), config, workers=workers, runner=runner, until=until,
                 retry_failed=retry_failed)
