"""deployments/prefect.yaml deployed to a real ``prefect server start``, run by a real process worker.

The nightly deployment sweeps a 4-task benchmark (one task's goal images made blank, so foresight fails);
after the task is repaired, the retry-failed deployment reruns the failed tasks and leaves the others'
run folders untouched. Parameters are overridden at run time, as a user would (README, "Scheduled sweeps
on a Prefect server"). Every process started here is killed at the end, pass or fail.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from collections import Counter
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from server_support import REPO, PrefectServer, run_module, scratch_fixture
from server_support import wait_for as _wait

from flows.sweep import CLASSES, summarise

pytestmark = pytest.mark.server

FLOW = "aeroplace-sweep-dataset"
POOL = "aeroplace-local"
TERMINAL = {"COMPLETED", "FAILED", "CRASHED", "CANCELLED"}


scratch = scratch_fixture("aeroplace-deploy-")


@pytest.fixture(scope="module")
def server(scratch):
    """A Prefect server, started now (it comes up while the benchmark is generated); stopped at the end."""
    with PrefectServer(scratch) as srv:
        yield srv


def _prefect(srv, *args: str, env: dict | None = None, timeout: float = 180) -> str:
    return run_module("prefect", list(args), env or srv.client_env, timeout, f"prefect {' '.join(args)}")


def _trigger(srv, deployment: str, params: dict[str, str]) -> str:
    """``prefect deployment run`` with parameters overridden; returns the flow run's id."""
    args = [a for k, v in params.items() for a in ("--param", f"{k}={v}")]
    out = _prefect(srv, "deployment", "run", f"{FLOW}/{deployment}", *args)
    m = re.search(r"UUID: ([0-9a-f-]{36})", out)
    assert m, out
    return m.group(1)


def _finish(srv, run_id: str) -> dict:
    """Wait for a flow run to end (the worker picks it up and runs it); it must have completed."""
    run = _wait(lambda: (r := srv.get(f"/flow_runs/{run_id}")).get("state_type") in TERMINAL and r,
                420, f"flow run {run_id}", srv.logs)
    assert run["state_type"] == "COMPLETED", f"{run['state_name']}: {run['state']}\n{srv.logs()}"
    return run


def _snapshot(run_dir: Path) -> dict[str, int]:
    return {str(p.relative_to(run_dir)): p.stat().st_mtime_ns for p in run_dir.rglob("*") if p.is_file()}


def test_scheduled_deployments_sweep_and_retry_failed(server, small_bench, scratch):
    bench, index = small_bench  # generated while the server starts
    server.wait()
    ds, runs, summary = scratch / "ds", scratch / "runs", scratch / "nightly_summary.json"
    shutil.copytree(bench, ds)
    broken = sorted(t["id"] for t in index["tasks"])[0]
    _blank_goal_images(ds / broken)

    _prefect(server, "work-pool", "create", POOL, "--type", "process")
    _prefect(server, "deploy", "--prefect-file", "deployments/prefect.yaml", "--all",
             env={**server.client_env, "AEROPLACE_ROOT": str(REPO)})
    deps = {d["name"]: d for d in server.post("/deployments/filter", {"flows": {"name": {"any_": [FLOW]}}})}
    assert set(deps) == {"nightly-benchmark", "retry-failed"}
    for d in deps.values():
        assert d["work_pool_name"] == POOL and d["entrypoint"] == "flows/sweep.py:sweep_dataset"
        assert d["pull_steps"] == [{"prefect.deployments.steps.set_working_directory": {"directory": str(REPO)}}]
        assert [s["active"] for s in d["schedules"]] == [True]
    assert deps["nightly-benchmark"]["schedules"][0]["schedule"]["cron"] == "0 2 * * *"
    assert deps["retry-failed"]["parameters"]["retry_failed"] is True
    _check_schedules_gave_runs(server, deps)

    home = scratch / "worker_home"
    server.processes.start("worker", [sys.executable, "-m", "prefect", "worker", "start", "--pool", POOL],
                           {**server.client_env, "PREFECT_HOME": str(home), "PREFECT_WORKER_QUERY_SECONDS": "2"})
    params = {"dataset_dir": str(ds), "summary": str(summary), "runs": str(runs), "until": "place_object"}

    _finish(server, _trigger(server, "nightly-benchmark", params))
    first = {t: json.loads((runs / t / "result.json").read_text()) for t in _task_ids(index)}
    s = json.loads(summary.read_text())
    assert s["n_tasks"] == 4 and {c: s["classes"][c]["n"] for c in s["classes"]} == dict.fromkeys(CLASSES, 1)
    expected = summarise(list(first.values()), 0.0)
    assert s["overall"] == expected["overall"] and s["classes"] == expected["classes"]
    assert first[broken]["failed_stage"] == "foresight" and "blank" in first[broken]["error"]
    assert s["overall"]["failures"]["foresight"] >= 1
    failed = {t for t, r in first.items() if r["exit_code"] != 0}
    before = {t: _snapshot(runs / t) for t in first}

    shutil.copytree(bench / broken / "sim", ds / broken / "sim", dirs_exist_ok=True)  # the repair
    retry = _finish(server, _trigger(server, "retry-failed", params))
    assert retry["parameters"]["retry_failed"] is True and retry["parameters"]["until"] == "place_object"
    second = {t: json.loads((runs / t / "result.json").read_text()) for t in first}
    for t in first:
        now = _snapshot(runs / t)
        if t in failed:
            assert now["result.json"] != before[t]["result.json"], f"{t} failed but was not rerun"
        else:
            assert now == before[t] and second[t] == first[t], f"{t} succeeded before but its run folder changed"
    repaired = second[broken]
    assert repaired["stages"]["load_task"]["status"] == "completed"  # its input changed: not a cache hit
    assert repaired["stages"]["foresight"]["status"] == "completed" and repaired.get("failed_stage") != "foresight"
    # Prefect's own record: the stage task runs of each task, one per sweep that ran it.
    names = Counter(r["name"] for r in server.post("/task_runs/filter", {
        "task_runs": {"name": {"like_": "load_task["}}, "limit": 200}))
    assert names == {f"load_task[{t}]": 2 if t in failed else 1 for t in first}, names
    s = json.loads(summary.read_text())
    expected = summarise(list(second.values()), 0.0)
    assert s["n_tasks"] == 4 and s["overall"] == expected["overall"] and s["classes"] == expected["classes"]


def _task_ids(index: dict) -> list[str]:
    return sorted(t["id"] for t in index["tasks"])


def _blank_goal_images(task_dir: Path) -> None:
    """Every simulated editor candidate becomes a flat grey image of the same size: foresight's QA refuses it."""
    import cv2

    for p in sorted((task_dir / "sim").glob("goal_*.png")):
        if "mask" not in p.name:
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            cv2.imwrite(str(p), img * 0 + 128)


def _check_schedules_gave_runs(srv, deps: dict) -> None:
    """The server's scheduler gave each deployment runs at its cron times (UTC). Any that would start while
    this test runs are cancelled, so that the worker runs only the runs triggered here."""
    def scheduled():
        runs = srv.post("/flow_runs/filter", {"flow_runs": {"deployment_id": {"any_": [d["id"] for d in deps.values()]},
                                                            "state": {"type": {"any_": ["SCHEDULED"]}}}, "limit": 200})
        by_dep = {d: [r for r in runs if r["deployment_id"] == d and r["auto_scheduled"]]
                  for d in (x["id"] for x in deps.values())}
        return all(by_dep.values()) and by_dep

    by_dep = _wait(scheduled, 120, "the scheduler's runs of both deployments", srv.logs)
    soon = datetime.now(UTC) + timedelta(minutes=30)
    for name, hour in (("nightly-benchmark", 2), ("retry-failed", 6)):
        for r in by_dep[deps[name]["id"]]:
            start = datetime.fromisoformat(r["expected_start_time"].replace("Z", "+00:00"))
            assert (start.hour, start.minute) == (hour, 0), r["expected_start_time"]
            if start < soon:
                srv.post(f"/flow_runs/{r['id']}/set_state", {"state": {"type": "CANCELLED"}, "force": True})
