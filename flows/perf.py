"""``aeroplace bench perf``: stage timings and orchestration overhead (a benchmark, not a test).

Measures, on a toy task made on the fly (stages up to ``place_object``): the temporary Prefect
server's start time, each stage called as a plain function, the same stages through Prefect (first
run: computed; second: cache hits), and so the orchestration overhead per stage. With ``--runs DIR``
it reads a sweep's run folders instead (``runs_overhead``): per stage, the seconds the sweep spent on it
against the seconds its work took inside the stage task (``compute_s`` in ``result.json``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

__all__ = ["perf", "runs_overhead", "UNTIL"]

UNTIL = "place_object"
"""The toy task has no simulated world, so the measured graph ends at the placement."""


def _plain_stage_times(task_dir: Path, config: dict, repeats: int) -> dict[str, float]:
    """Median seconds of each stage function without Prefect."""
    import numpy as np

    from flows.pipeline import DEFAULT
    from flows.stages import SOURCE
    from tasks.config import PipelineConfig

    cfg = PipelineConfig.model_validate(config)
    stages = DEFAULT.upto(UNTIL)
    times: dict[str, list[float]] = {s.name: [] for s in stages}
    for _ in range(repeats):
        out: dict[str, object] = {}
        for s in stages:
            args = [task_dir if i == SOURCE else out[i] for i in s.inputs]
            t0 = time.perf_counter()
            out[s.name] = s.run(cfg, *args)
            times[s.name].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in times.items()}


def perf(repeats: int = 3) -> dict:
    """Run the measurements and return them (also printed by the command line)."""
    from prefect.server.api.server import SubprocessASGIServer
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from flows.place import place_flow
    from tasks.bench.toy import write_toy_task
    from tasks.config import load_config

    config = load_config().model_dump(mode="json")
    with tempfile.TemporaryDirectory(prefix="aeroplace-perf-") as tmp:
        task_dir = write_toy_task(Path(tmp) / "toy", seed=0, width=640, height=480, goal_depth="metric")
        plain = _plain_stage_times(task_dir, config, repeats)
        t0 = time.perf_counter()
        server = SubprocessASGIServer()
        server.start(timeout=120)
        server_start = time.perf_counter() - t0
        try:
            with temporary_settings({PREFECT_API_URL: server.api_url}):
                runs = []
                for _ in range(2):
                    t0 = time.perf_counter()
                    r = place_flow(str(task_dir), str(Path(tmp) / "runs" / "toy"), config, until=UNTIL)
                    runs.append({"wall": time.perf_counter() - t0, "stages": r["stages"]})
        finally:
            server.stop()
    ran = [n for n, st in runs[0]["stages"].items() if st["status"] != "not_run"]
    return {
        "prefect_server_start_s": server_start,
        "plain_stage_s": plain,
        "prefect_first_run": {"wall_s": runs[0]["wall"], "stages": {n: runs[0]["stages"][n] for n in ran}},
        "prefect_second_run": {"wall_s": runs[1]["wall"], "stages": {n: runs[1]["stages"][n] for n in ran}},
        "overhead_per_stage_s": {n: runs[0]["stages"][n]["seconds"] - plain[n] for n in ran},
    }


def runs_overhead(runs_dir: Path) -> dict:
    """Orchestration overhead of a sweep from its run folders' ``result.json``: per stage, the computed runs
    (``n``, ``seconds``: as the sweep saw them, ``compute_s``: the work inside the stage task), the cache hits
    (``cached``, ``cached_s``) and the failures (``failed``, ``failed_s``: a failure is not cached, so every sweep
    runs it again); ``overhead`` = (seconds - compute_s) / compute_s. ``total`` sums them."""
    import json

    keys = ("n", "seconds", "compute_s", "cached", "cached_s", "failed", "failed_s")
    per: dict[str, dict[str, float]] = {}
    for p in sorted(Path(runs_dir).glob("*/result.json")):
        for name, st in json.loads(p.read_text()).get("stages", {}).items():
            row = per.setdefault(name, dict.fromkeys(keys, 0))
            if st.get("status") == "completed" and "compute_s" in st:
                row["n"] += 1
                row["seconds"] += st["seconds"]
                row["compute_s"] += st["compute_s"]
            elif st.get("status") in ("cached", "failed"):
                row[st["status"]] += 1
                row[st["status"] + "_s"] += st["seconds"]
    total = {k: sum(r[k] for r in per.values()) for k in keys}
    for row in (*per.values(), total):
        row["overhead"] = (row["seconds"] - row["compute_s"]) / row["compute_s"] if row["compute_s"] > 0 else None
    return {"stages": per, "total": total}
