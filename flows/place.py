"""The placement flow of one task: run the stage graph, record ``result.json``. Wiring only."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from prefect import flow

import flows.pipeline  # noqa: F401  (registers the default pipeline)
from artifacts.store import ArtifactRef, RunStore, atomic_write_json
from flows.pipeline import STAGE_ORDER
from flows.score import scores_of_run
from flows.stages import PIPELINES, SOURCE, cached_ref, ref_from_result, remember_ref, run_stage_task, stage_key
from tasks.errors import ConfigError, TaskFormatError
from tasks.load_task import task_folder_hash

__all__ = ["place_flow", "run_stages", "BAD_INPUT_ERRORS"]

BAD_INPUT_ERRORS = (TaskFormatError, ConfigError)


def _error_text(exc: BaseException | Any) -> str:
    if isinstance(exc, BaseException):
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return str(exc)


STAGE_LISTENERS: list[Callable[[str, dict], None]] = []
"""Called in this process after each stage with its name and its result.json status entry: ``aeroplace run``
prints the stages as they go. A sweep's tasks may run in other processes; flows/progress.py reads folders."""


def _tell(name: str, status: dict) -> None:
    for listener in list(STAGE_LISTENERS):
        listener(name, status)


def _from_cache(store: RunStore, key: str) -> ArtifactRef | None:
    """The artifact cached under ``key``, brought into this run, or None (not cached, or its artifact is gone)."""
    cached = cached_ref(key)
    if cached is None:
        return None
    try:
        return store.adopt(ref_from_result(cached))
    except (FileNotFoundError, KeyError, ValueError):
        return None  # the cache names an artifact deleted or changed since: the stage is computed again


def run_stages(task_dir: str | Path, run_dir: str | Path, config: dict, until: str | None = None,
               refresh_from: str | None = None, pipeline: str = "default", cached_only: bool = False) -> dict | None:
    """Run (or take from cache) every stage up to ``until``; ``refresh_from`` recomputes that stage and
    everything downstream of it. Writes and returns the run's ``result.json`` content. Must be called
    inside a Prefect flow or task. With ``cached_only`` a stage the cache lacks ends it: None, and no
    ``result.json`` written (a sweep then sends the task to a worker)."""
    task_dir, run_dir = Path(task_dir).resolve(), Path(run_dir).resolve()
    pipe = PIPELINES[pipeline]
    stages = pipe.upto(until)
    refresh = pipe.downstream(refresh_from) if refresh_from else set()
    names = [n for n in STAGE_ORDER if n in pipe.names()] + [n for n in pipe.names() if n not in STAGE_ORDER]
    status: dict[str, dict[str, Any]] = {n: {"status": "not_run", "seconds": 0.0} for n in names}
    existed = run_dir.exists()
    store = RunStore(run_dir)
    source_hash = task_folder_hash(task_dir)
    refs: dict[str, dict] = {}
    failed_stage = error = None
    bad_input = False
    for st in stages:
        inputs = [str(task_dir) if i == SOURCE else refs[i] for i in st.inputs]
        t0 = time.perf_counter()
        key = stage_key(st, inputs, config, source_hash)
        ref = _from_cache(store, key) if st.name not in refresh else None
        if ref is not None:
            refs[st.name] = ref.to_json()
            status[st.name] = {"status": "cached", "seconds": round(time.perf_counter() - t0, 4)}
            _tell(st.name, status[st.name])
            continue
        if cached_only:
            return None
        state = run_stage_task(pipeline, st, run_dir, inputs, config, key,
                               refresh=st.name in refresh, retry=config["retry"])
        if state.is_completed():
            try:
                ref = store.adopt(ref_from_result(state.result()))
            except FileNotFoundError:
                # The cache names an artifact that was deleted or changed since: recompute it.
                state = run_stage_task(pipeline, st, run_dir, inputs, config, key,
                                       refresh=True, retry=config["retry"])
                ref = store.adopt(ref_from_result(state.result())) if state.is_completed() else None
        if state.is_completed():
            refs[st.name] = ref.to_json()
            status[st.name] = {"status": "cached" if state.name == "Cached" else "completed",
                               "seconds": round(time.perf_counter() - t0, 4)}
            if state.name != "Cached":
                remember_ref(key, refs[st.name])
                compute = state.result()
                if isinstance(compute, dict) and "compute_s" in compute:
                    status[st.name]["compute_s"] = compute["compute_s"]
            _tell(st.name, status[st.name])
            continue
        exc = state.result(raise_on_failure=False)
        status[st.name] = {"status": "failed", "seconds": round(time.perf_counter() - t0, 4)}
        _tell(st.name, status[st.name])
        failed_stage, error = st.name, _error_text(exc)
        bad_input = isinstance(exc, BAD_INPUT_ERRORS)
        break
    result: dict[str, Any] = {"task_id": task_dir.name, "task_dir": str(task_dir), "stages": status}
    if bad_input and not existed:
        # Bad input: leave nothing half-written behind.
        shutil.rmtree(run_dir, ignore_errors=True)
    else:
        result.update(scores_of_run(task_dir, store, refs, (failed_stage, error) if failed_stage else None,
                                    source_hash))
    if failed_stage is not None:
        result.update(failed_stage=failed_stage, error=error, exit_code=2 if bad_input else 1)
    else:
        result["exit_code"] = 0
    if not (bad_input and not existed):
        atomic_write_json(run_dir / "config.json", config)  # what `rerun` reuses
        store.write_result(result)
    return result


@flow(name="aeroplace-place", persist_result=False, validate_parameters=False)
def place_flow(task_dir: str, run_dir: str, config: dict, until: str | None = None,
               refresh_from: str | None = None, pipeline: str = "default") -> dict:
    """One task through the stage graph (see ``run_stages``)."""
    return run_stages(task_dir, run_dir, config, until=until, refresh_from=refresh_from, pipeline=pipeline)
