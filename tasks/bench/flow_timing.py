"""Timing of ``seed_path`` + ``refine_flow`` on a sweep's stored inputs (a benchmark, not a test).

``python -m tasks.bench.flow_timing RUNS_DIR [--repeats 3] [--solvers piqp osqp]``

Each task folder under ``RUNS_DIR`` that reached ``refine_flow`` has its two stages re-run as plain
functions in this one process (no Prefect, no artifact I/O, nothing running beside them), from the
stored ``place_object``, ``lift_clouds`` and ``load_task`` artifacts and the run's own ``config.json``.
Per task the median over the repeats is kept; the p50 and p95 over tasks are printed, for each QP
solver named (the config's when none is). The sweep summary's ``timing_s`` measures the stages inside
the sweep instead, with the workers and the simulator competing for the cores.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["time_flows", "main"]


def time_flows(runs: Path, repeats: int = 3, solvers: tuple[str | None, ...] = (None,)) -> dict:
    """Per-task median seconds: ``{"tasks": [...], "seed_path": [...], "refine_flow": {solver: [...]},
    "failed": {solver: [task, ...]}, "seed_failed": [task, ...]}`` (solver None: the run's configured one).

    A task whose plan fails in some repeat is listed in ``seed_failed`` (OMPL draws this process's later
    samples, not the sweep worker's); the failures are timed too, and a task with no plan at all is left out."""
    import time

    from artifacts.store import load_artifact
    from tasks.config import PipelineConfig
    from tasks.errors import PlanningFailed
    from tasks.refine_flow import refine_flow
    from tasks.seed_path import seed_path

    out: dict = {"tasks": [], "seed_path": [], "refine_flow": {s: [] for s in solvers},
                 "failed": {s: [] for s in solvers}, "seed_failed": []}
    for d in sorted(p for p in Path(runs).iterdir() if (p / "refine_flow" / "artifact.json").is_file()):
        cfg = PipelineConfig.model_validate(json.loads((d / "config.json").read_text()))
        task, clouds, placement = (load_artifact(d / s) for s in ("load_task", "lift_clouds", "place_object"))
        secs, seed = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                seed = seed_path(placement, clouds, task, cfg.seed_path)
            except PlanningFailed:
                if d.name not in out["seed_failed"]:
                    out["seed_failed"].append(d.name)
            secs.append(time.perf_counter() - t0)
        if seed is None:
            continue
        out["tasks"].append(d.name)
        out["seed_path"].append(float(np.median(secs)))
        for s in solvers:
            rcfg = cfg.refine_flow if s is None else cfg.refine_flow.model_copy(update={"solver": s})
            secs = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                try:
                    refine_flow(seed, placement, clouds, task, rcfg)
                except Exception:  # noqa: BLE001 - a failure is counted, and still timed
                    if d.name not in out["failed"][s]:
                        out["failed"][s].append(d.name)
                secs.append(time.perf_counter() - t0)
            out["refine_flow"][s].append(float(np.median(secs)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tasks.bench.flow_timing", description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="a sweep's --runs folder")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--solvers", nargs="*", default=[], help="QP solvers to compare (default: the run's)")
    args = ap.parse_args(argv)
    if not args.runs.is_dir():
        print(f"error: {args.runs}: not a folder", file=sys.stderr)
        return 2
    r = time_flows(args.runs, args.repeats, tuple(args.solvers) or (None,))
    if not r["tasks"]:
        print(f"error: {args.runs}: no task folder there reached refine_flow", file=sys.stderr)
        return 2
    sp = np.array(r["seed_path"])
    print(f"{len(sp)} tasks, median of {args.repeats} runs each")
    print(f"seed_path: p50 {np.percentile(sp, 50):.4f} s, p95 {np.percentile(sp, 95):.4f} s; "
          f"a plan failed in some repeat: {len(r['seed_failed'])} {r['seed_failed']}")
    for s, v in r["refine_flow"].items():
        both = sp + np.array(v)
        print(f"refine_flow [{s or 'configured'}]: p50 {np.percentile(v, 50):.4f} s, p95 {np.percentile(v, 95):.4f} s; "
              f"both p50 {np.percentile(both, 50):.4f} s, p95 {np.percentile(both, 95):.4f} s; "
              f"failed: {len(r['failed'][s])} {r['failed'][s]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
