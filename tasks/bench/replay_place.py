"""Re-run ``place_object`` on a sweep's stored inputs with today's code and config (not a test).

``python -m tasks.bench.replay_place RUNS_DIR [RUNS_DIR ...] [--set KEY=VALUE ...]`` loads each run's
stored footprint, clouds, task and masks, places the object again with the pipeline config's
``place_object`` section (``--set`` overrides one field, e.g. ``--set self_check=record``), scores it
against the benchmark's truth and prints the per-class table of ``tasks.bench.grounding_table``. Nothing
is written into the runs: the tool answers "what would this change do" in seconds per hundred tasks,
where a sweep re-checks every cached stage. Runs that failed before ``place_object`` keep their failure.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

__all__ = ["replay_run", "main"]


def replay_run(run_dir: Path, overrides: dict) -> dict:
    """The result.json-like scores of one run with ``place_object`` redone (``failed_stage`` on a refusal)."""
    from artifacts.geometry import inv_T
    from artifacts.store import RunStore
    from tasks.bench import scoring
    from tasks.config import load_config
    from tasks.errors import AeroplaceError
    from tasks.place_object import place_object

    result = json.loads((run_dir / "result.json").read_text())
    keep = {k: result.get(k) for k in ("task_id", "class", "foresight_outcome")}
    store = RunStore(run_dir)
    if store.ref("footprint") is None or result.get("failed_stage") in {
            "load_task", "foresight", "register_goal", "segment", "estimate_depth", "align_depth", "lift_clouds",
            "footprint"}:
        return {**keep, "failed_stage": result.get("failed_stage"), "error": result.get("error"), "cpe_cm": None}
    cfg = load_config().place_object.model_copy(update=overrides)
    inputs = (store.load(s, verify=False) for s in ("footprint", "lift_clouds", "load_task", "segment"))
    try:
        pl = place_object(*inputs, cfg)
    except AeroplaceError as e:
        return {**keep, "failed_stage": "place_object", "error": str(e), "cpe_cm": None}
    task_dir = Path(result["task_dir"])
    gt, record = scoring.load_ground_truth(task_dir), scoring.load_record(task_dir)
    motion = pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip)
    attempt = store.load("foresight", verify=False).attempt
    return {**keep, "failed_stage": None, "cpe_cm": scoring.cpe_cm(motion, gt),
            "grounding_error_cm": scoring.grounding_error_cm(motion, gt, record, attempt),
            "placed_in_goal_region": bool(scoring.in_goal_region(motion @ scoring.T_world_obj_grip_true(gt), gt)),
            "placement_confidence": pl.confidence, "self_checks": pl.checks}


def _job(args):
    return replay_run(Path(args[0]), args[1])


def main(argv: list[str] | None = None) -> int:
    from tasks.bench.grounding_table import print_table, rows_of

    p = argparse.ArgumentParser(prog="python -m tasks.bench.replay_place", description=__doc__.split("\n")[0])
    p.add_argument("runs_dirs", type=Path, nargs="+")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a place_object config field (YAML value)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", type=Path, help="write the per-task results here")
    args = p.parse_args(argv)
    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            p.error(f"--set {item!r}: expected KEY=VALUE")
        overrides[key] = yaml.safe_load(value)
    out = {}
    for d in args.runs_dirs:
        jobs = [(str(q), overrides) for q in sorted(d.iterdir()) if (q / "result.json").is_file()]
        if args.workers > 1:
            import multiprocessing as mp

            with mp.get_context("spawn").Pool(args.workers) as pool:
                results = pool.map(_job, jobs, chunksize=4)
        else:
            results = [_job(j) for j in jobs]
        out[str(d)] = results
        print_table(str(d), rows_of(results))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
