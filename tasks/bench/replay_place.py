"""Re-run the grounding's last stages on a sweep's stored inputs with today's code and config (not a test).

``python -m tasks.bench.replay_place RUNS_DIR [RUNS_DIR ...] [--from STAGE] [--set KEY=VALUE ...]`` loads
each run's stored artifacts, runs ``place_object`` again (``--from footprint`` or ``--from lift_clouds``:
from that stage on) with the pipeline config (``--set`` overrides one field: ``self_check=record`` is
``place_object``'s, ``lift_clouds.veil_max_angle_deg=80`` another section's), scores it against the
benchmark's truth and prints the per-class table of ``tasks.bench.grounding_table``. Nothing is written
into the runs: the tool answers "what would this change do" in seconds per hundred tasks, where a sweep
re-checks every cached stage. Runs that failed before the first re-run stage keep their failure.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

__all__ = ["replay_run", "with_overrides", "parse_sets", "main"]


FROM_STAGES = ("lift_clouds", "footprint", "place_object")
_BEFORE = ("load_task", "foresight", "register_goal", "segment", "estimate_depth", "align_depth")


def with_overrides(cfg, overrides: dict):
    """``cfg`` (PipelineConfig) with ``overrides`` {section: {field: value}} validated into it; ValueError
    names a section or field that does not exist or a value out of range."""
    from pydantic import ValidationError

    sections = {}
    for sec, kv in overrides.items():
        if not hasattr(cfg, sec):
            raise ValueError(f"no config section {sec!r}")
        try:
            sections[sec] = type(getattr(cfg, sec)).model_validate({**getattr(cfg, sec).model_dump(), **kv})
        except ValidationError as e:
            raise ValueError(f"{sec}: {e.errors()[0]['loc']}: {e.errors()[0]['msg']}") from None
    return cfg.model_copy(update=sections)


def parse_sets(items: list[str], default_section: str) -> dict:
    """``--set`` items ``KEY=VALUE`` (VALUE in YAML; KEY a field of ``default_section`` or ``SECTION.FIELD``) as
    {section: {field: value}}; ValueError names an item without ``=``."""
    overrides: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"{item!r}: expected KEY=VALUE")
        section, _, field = key.rpartition(".")
        overrides.setdefault(section or default_section, {})[field] = yaml.safe_load(value)
    return overrides


def replay_run(run_dir: Path, overrides: dict, start: str = "place_object") -> dict:
    """The result.json-like scores of one run with the stages from ``start`` redone (``failed_stage`` on a
    refusal). ``overrides``: {section: {field: value}}."""
    from artifacts.geometry import inv_T
    from artifacts.store import RunStore
    from tasks.bench import scoring
    from tasks.config import load_config
    from tasks.errors import AeroplaceError
    from tasks.footprint import footprint
    from tasks.lift_clouds import lift_clouds
    from tasks.place_object import place_object

    result = json.loads((run_dir / "result.json").read_text())
    keep = {k: result.get(k) for k in ("task_id", "class", "foresight_outcome")}
    store = RunStore(run_dir)
    before = _BEFORE + FROM_STAGES[:FROM_STAGES.index(start)]
    needed = {"lift_clouds": "align_depth", "footprint": "lift_clouds", "place_object": "footprint"}[start]
    if store.ref(needed) is None or result.get("failed_stage") in before:
        return {**keep, "failed_stage": result.get("failed_stage"), "error": result.get("error"), "cpe_cm": None}
    base = load_config()
    cfg = with_overrides(base, overrides)
    task, masks = store.load("load_task", verify=False), store.load("segment", verify=False)
    stage = start
    try:
        if start == "lift_clouds":
            clouds = lift_clouds(store.load("align_depth", verify=False), masks, task, cfg.lift_clouds)
        else:
            clouds = store.load("lift_clouds", verify=False)
        stage = "footprint"
        if start == "place_object":
            fp = store.load("footprint", verify=False)
        else:
            fp = footprint(clouds, task, cfg.footprint)
        stage = "place_object"
        pl = place_object(fp, clouds, task, masks, cfg.place_object, cfg.grounding)
    except AeroplaceError as e:
        return {**keep, "failed_stage": stage, "error": str(e), "cpe_cm": None}
    task_dir = Path(result["task_dir"])
    gt, record = scoring.load_ground_truth(task_dir), scoring.load_record(task_dir)
    motion = pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip)
    attempt = store.load("foresight", verify=False).attempt
    return {**keep, "failed_stage": None, "cpe_cm": scoring.cpe_cm(motion, gt),
            "grounding_error_cm": scoring.grounding_error_cm(motion, gt, record, attempt),
            "placed_in_goal_region": bool(scoring.in_goal_region(motion @ scoring.T_world_obj_grip_true(gt), gt)),
            "placement_confidence": pl.confidence, "self_checks": pl.checks, "estimates": pl.estimates,
            **_split(pl, motion, gt, record, attempt, task)}


def _split(pl, motion, gt, record, attempt: int, task) -> dict:
    """The grounding error's horizontal split along the scene camera's line of sight and across it, metres
    (``tasks.bench.error_model`` adds each estimate's offset to these)."""
    import numpy as np

    from tasks.bench import scoring

    e = scoring.centroid_after(motion, gt) - scoring.depicted_centroid(gt, record, attempt)
    n = pl.support_normal
    ray = pl.T_world_obj_goal[:3, 3] - task.scene_view.T_world_cam[:3, 3]
    r = ray - (ray @ n) * n
    if np.linalg.norm(r) < 1e-9:
        return {}
    r /= np.linalg.norm(r)
    return {"along_m": float(e @ r), "across_m": float(e @ np.cross(n, r)), "distance_m": float(np.linalg.norm(ray))}


def _job(args):
    return replay_run(Path(args[0]), args[1], args[2])


def main(argv: list[str] | None = None) -> int:
    from tasks.bench.grounding_table import print_table, rows_of

    p = argparse.ArgumentParser(prog="python -m tasks.bench.replay_place", description=__doc__.split("\n")[0])
    p.add_argument("runs_dirs", type=Path, nargs="+")
    p.add_argument("--from", dest="start", choices=FROM_STAGES, default="place_object",
                   help="the first stage to run again (default place_object)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field (YAML value): FIELD is place_object's, SECTION.FIELD another's")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", type=Path, help="write the per-task results here")
    args = p.parse_args(argv)
    from tasks.config import load_config

    try:
        overrides = parse_sets(args.set, "place_object")
        with_overrides(load_config(), overrides)
    except ValueError as e:
        p.error(f"--set: {e}")
    out = {}
    for d in args.runs_dirs:
        jobs = [(str(q), overrides, args.start) for q in sorted(d.iterdir()) if (q / "result.json").is_file()]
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
