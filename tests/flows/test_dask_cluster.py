"""``aeroplace sweep --runner dask --address``: a sweep submitted to a running Dask scheduler on loopback.

A real ``dask scheduler`` and two ``dask worker`` processes (no nanny: each worker is the process started
here), a real Prefect server that the sweep and the workers report to, and one shared Prefect home and
result storage, as a cluster of machines would share an NFS path (README, "Dask cluster"). The same 4
tasks are swept with the thread runner for comparison. Every process started here is killed at the end.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import pytest

# The server and process helpers shared with the deployment test (tests/server_support.py).
from server_support import REPO, PrefectServer, run_module, scratch_fixture
from server_support import free_port as _free_port

from flows.cli import main

SCORES = ("exit_code", "class", "failed_stage", "error", "foresight_outcome", "cpe_cm", "grounding_error_cm",
          "placed_in_goal_region", "flow_valid", "flow_success", "placement_success")
"""The per-task fields of result.json that depend only on the task and the code (not on timing or paths)."""


def test_address_needs_the_dask_runner(tmp_path, capsys):
    assert main(["sweep", str(tmp_path), "--summary", str(tmp_path / "s.json"),
                 "--address", "tcp://127.0.0.1:8786"]) == 2
    assert "needs --runner dask" in capsys.readouterr().err


scratch = scratch_fixture("aeroplace-dask-")


@pytest.fixture(scope="module")
def cluster(scratch):
    """(Prefect server, scheduler address, env of the cluster): started now, ready once ``wait``ed for."""
    pytest.importorskip("prefect_dask", reason="the 'dask' extra (prefect-dask) is not installed")
    with PrefectServer(scratch) as srv:
        address = f"tcp://127.0.0.1:{_free_port()}"
        # What every machine of a cluster shares: the code, the Prefect API, the Prefect home / result storage.
        env = {**srv.client_env, "PYTHONPATH": str(REPO), "PREFECT_HOME": str(scratch / "cluster_home"),
               "PREFECT_LOCAL_STORAGE_PATH": str(scratch / "cluster_home" / "storage")}
        srv.processes.start("scheduler", [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                          "--port", address.rsplit(":", 1)[1], "--no-dashboard"], env)
        for i in (1, 2):
            srv.processes.start(f"worker{i}", [
                sys.executable, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                "--no-dashboard", "--name", f"w{i}", "--local-directory", str(scratch / f"w{i}")], env)
        yield srv, address, env


def _sweep(dataset: Path, out: Path, env: dict, *extra: str) -> tuple[dict, dict[str, dict], str]:
    """``aeroplace sweep`` through place_object in a fresh process: (summary, {task: result.json}, stdout)."""
    args = ["sweep", str(dataset), "--summary", str(out / "summary.json"), "--runs", str(out / "runs"),
            "--until", "place_object", "--workers", "2", *extra]
    stdout = run_module("flows.cli", args, env, 480, " ".join(extra))
    results = {p.parent.name: json.loads(p.read_text()) for p in sorted((out / "runs").glob("*/result.json"))}
    return json.loads((out / "summary.json").read_text()), results, stdout


def _same(a, b) -> bool:
    """Equal, floats within 1e-6 relative: bit-identical in practice, the tolerance only allows for another
    BLAS thread count in the workers."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)
    return a == b


@pytest.mark.server
def test_sweep_through_a_dask_scheduler_matches_the_thread_runner(cluster, small_bench, scratch):
    from distributed import Client

    srv, address, env = cluster
    bench, index = small_bench  # generated while the servers start
    srv.wait()
    with Client(address, timeout=120) as client:
        client.wait_for_workers(2, timeout=180)
        pids = client.run(os.getpid)
    workers = {srv.processes.procs[f"worker{i}"].pid for i in (1, 2)}
    assert set(pids.values()) == workers

    # The thread runner's sweep keeps result storage of its own, so that neither sweep reads the other's cache.
    thread_env = {**env, "PREFECT_HOME": str(scratch / "thread_home"),
                  "PREFECT_LOCAL_STORAGE_PATH": str(scratch / "thread_home" / "storage")}
    ref, ref_results, _ = _sweep(bench, scratch / "thread", thread_env, "--runner", "thread")
    got, got_results, stdout = _sweep(bench, scratch / "dask", env, "--runner", "dask", "--address", address)

    assert len([ln for ln in stdout.splitlines() if ln.startswith("[")]) == 4, stdout
    assert got["n_tasks"] == ref["n_tasks"] == len(index["tasks"]) == 4
    assert _same(got["overall"], ref["overall"]), (got["overall"], ref["overall"])
    assert _same(got["classes"], ref["classes"]), (got["classes"], ref["classes"])
    assert set(got_results) == set(ref_results) == {t["id"] for t in index["tasks"]}
    for t, r in ref_results.items():
        g = got_results[t]
        assert _same({k: g.get(k) for k in SCORES}, {k: r.get(k) for k in SCORES}), (t, g, r)
        assert {n: s["status"] for n, s in g["stages"].items()} == {n: s["status"] for n, s in r["stages"].items()}

    # The tasks ran in the two worker processes started here: each one's own log of the tasks it executed.
    def finished_place_tasks(dask_worker) -> list[str]:  # defined here: pickled by value, run in the workers
        return sorted({e[0] for e in dask_worker.state.log
                       if str(e[0]).startswith("place_one") and e[1:3] == ("executing", "memory")})

    with Client(address, timeout=120) as client:
        ran = client.run(finished_place_tasks)
    assert {pids[a] for a in ran} == workers
    assert sum(len(keys) for keys in ran.values()) == 4, ran
    assert all(ran.values()), f"a worker ran none of the tasks: {ran}"
