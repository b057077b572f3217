"""The stage framework: a pure stage function wrapped by one generic, cached Prefect task.

A stage's cache key is sha256(stage name, stage version, input artifact hashes, its config
sections, and for ``load_task`` the task folder's content hash). The Prefect result is only an
``ArtifactRef`` (path + hash) serialised as JSON; the data lives in the run folder. Retries with
exponential backoff apply to transient errors only (``tasks.errors.is_transient``).

A cache hit costs one read: ``cached_ref`` looks the key up in the stage task's Prefect result store
before any task run is created, so a warm sweep is bound by reading references, not by creating task
runs and their state transitions on the API (about 0.1 s each). A stage taken from the cache so has no
task run of its own in the Prefect UI; its run's ``result.json`` says ``cached``.
"""

from __future__ import annotations

import hashlib
import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prefect import task
from prefect.tasks import exponential_backoff

from artifacts.record import canonical_json
from artifacts.store import ArtifactRef, RunStore, load_artifact
from tasks.config import PipelineConfig
from tasks.errors import is_transient

__all__ = ["Stage", "Pipeline", "PIPELINES", "register_pipeline", "stage_cache_key", "stage_key", "cached_ref",
           "remember_ref", "run_stage_task"]

SOURCE = "source"  # pseudo-input name: the task folder itself (load_task only)


@dataclass(frozen=True)
class Stage:
    """One pipeline stage: ``fn(*inputs, cfg) -> Artifact``."""

    name: str
    """Stage name; also the artifact folder name in the run."""
    fn: Callable[..., Any]
    """Pure function in ``tasks/``; receives the input artifacts in ``inputs`` order, then its config."""
    inputs: tuple[str, ...]
    """Upstream stage names (or ``source`` for the task folder path)."""
    config: tuple[str, ...]
    """PipelineConfig attributes hashed into the key: the first (a section) is passed to ``fn`` as its
    config, any others as keyword arguments of the same name (e.g. ``grounding``)."""
    version: str
    """Bump when the stage's logic changes: old cache entries stop matching."""

    def run(self, cfg: PipelineConfig, *inputs: Any) -> Any:
        """``fn`` on the input artifacts (or the task folder for ``source``), with its config from ``cfg``."""
        return self.fn(*inputs, getattr(cfg, self.config[0]), **{k: getattr(cfg, k) for k in self.config[1:]})


@dataclass(frozen=True)
class Pipeline:
    """An ordered stage graph (each stage's inputs come earlier in the list)."""

    name: str
    stages: tuple[Stage, ...]

    def names(self) -> list[str]:
        return [s.name for s in self.stages]

    def get(self, name: str) -> Stage:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(f"unknown stage '{name}' (stages: {', '.join(self.names())})")

    def downstream(self, name: str) -> set[str]:
        """``name`` and every stage that depends on it, directly or not."""
        out = {self.get(name).name}
        for s in self.stages:
            if any(i in out for i in s.inputs):
                out.add(s.name)
        return out

    def run_plain(self, task_dir: Path | str, cfg: PipelineConfig, until: str | None = None) -> dict[str, Any]:
        """Every stage up to ``until`` as a plain function (no Prefect, no store): {stage: artifact}."""
        out: dict[str, Any] = {}
        for s in self.upto(until):
            out[s.name] = s.run(cfg, *[task_dir if i == SOURCE else out[i] for i in s.inputs])
        return out

    def upto(self, until: str | None) -> list[Stage]:
        """Stages needed to produce ``until`` (all when None), in order."""
        if until is None:
            return list(self.stages)
        need = {until}
        for s in reversed(self.stages):
            if s.name in need:
                need.update(i for i in s.inputs if i != SOURCE)
        self.get(until)
        return [s for s in self.stages if s.name in need]


PIPELINES: dict[str, Pipeline] = {}


def register_pipeline(p: Pipeline) -> Pipeline:
    """Make a pipeline available to flows by name (flow parameters must stay JSON)."""
    PIPELINES[p.name] = p
    return p


def stage_cache_key(stage: str, version: str, input_hashes: list[str], config_json: str) -> str:
    """The cache key of a stage run."""
    payload = canonical_json({"stage": stage, "version": version, "inputs": input_hashes, "config": config_json})
    return f"aeroplace-{stage}-" + hashlib.sha256(payload.encode()).hexdigest()


def _cache_key_fn(context: Any, parameters: dict[str, Any]) -> str:
    return parameters["cache_key"]


def _retry_only_transient(task: Any, task_run: Any, state: Any) -> bool:
    exc = state.data if isinstance(state.data, BaseException) else state.result(raise_on_failure=False)
    return is_transient(exc)


@task(persist_result=True, result_serializer="json", cache_key_fn=_cache_key_fn)
def _stage_task(pipeline: str, stage: str, run_dir: str, inputs: list[Any], config: dict,
                cache_key: str) -> dict:
    """Run one stage and store its artifact; returns the ArtifactRef as JSON (what Prefect caches) with the
    seconds the stage's work took (``compute_s``)."""
    t0 = time.perf_counter()
    spec = PIPELINES[pipeline].get(stage)
    args = [x if name == SOURCE else load_artifact(Path(x["path"])) for name, x in zip(spec.inputs, inputs)]
    try:
        artifact = spec.run(PipelineConfig.model_validate(config), *args)
    except Exception as e:
        # Prefect keeps the exception in the task's state; drop the frames' locals (point clouds, open3d
        # indices) so they are freed, while the traceback's lines stay for --debug.
        traceback.clear_frames(e.__traceback__)
        raise
    ref = RunStore(Path(run_dir)).save(stage, artifact).to_json()
    # The work itself (inputs read, stage run, artifact written): what the orchestration's overhead is
    # measured against (``aeroplace bench perf --runs``).
    return {**ref, "compute_s": round(time.perf_counter() - t0, 4)}


def stage_key(stage: Stage, inputs: list[Any], config: dict, source_hash: str | None) -> str:
    """The cache key of ``stage`` on ``inputs`` (ArtifactRef JSONs, or the task folder for ``source``)."""
    hashes = [source_hash if name == SOURCE else x["hash"] for name, x in zip(stage.inputs, inputs)]
    return stage_cache_key(stage.name, stage.version, hashes, canonical_json({k: config[k] for k in stage.config}))


def _result_store():
    """The result store the stage task writes to: the flow's result storage with the task's JSON serializer."""
    from prefect.results import get_result_store

    return get_result_store().update_for_task(_stage_task)


def cached_ref(key: str) -> dict | None:
    """The ArtifactRef JSON stored under ``key`` (unexpired), or None; any unreadable record is a miss."""
    try:
        store = _result_store()
        if not store.exists(key):
            return None
        result = store.read(key).result
        return result if isinstance(result, dict) else json.loads(result)
    except Exception:  # noqa: BLE001 - a cache that cannot be read is a miss: the stage is computed
        return None


def remember_ref(key: str, ref: dict) -> None:
    """Store ``ref`` under ``key`` now. Prefect commits a task's result with the transaction of the task run
    around it: in a sweep, where a task's stages run inside its ``place-task`` run, a later stage's failure
    left the earlier stages' results uncommitted, so every rerun of a failed task recomputed all of them."""
    _result_store().write(ref, key=key)


def run_stage_task(pipeline: str, stage: Stage, run_dir: Path, inputs: list[Any], config: dict, key: str,
                   refresh: bool, retry: dict) -> Any:
    """Submit one stage as a Prefect task under its cache ``key`` (``stage_key``); returns its final state."""
    t = _stage_task.with_options(
        name=stage.name,
        task_run_name=f"{stage.name}[{Path(run_dir).name}]",
        retries=retry["retries"],
        retry_delay_seconds=exponential_backoff(backoff_factor=retry["backoff_s"]),
        retry_jitter_factor=retry["jitter"] or None,
        retry_condition_fn=_retry_only_transient,
        refresh_cache=refresh,
    )
    return t(pipeline, stage.name, str(run_dir), inputs, config, key, return_state=True)


def ref_from_result(result: Any) -> ArtifactRef:
    """The ArtifactRef a stage task returned (a dict, or JSON text from an older result)."""
    if isinstance(result, str):
        result = json.loads(result)
    return ArtifactRef.from_json(result)
