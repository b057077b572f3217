"""The ``aeroplace`` command line (DESIGN.md section 6). Exit 0 ok, 1 task failed, 2 bad input/usage."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
import traceback
from pathlib import Path

from flows.prefect_env import PROJECT_ROOT, configure_prefect
from flows.stage_names import STAGE_ORDER

__all__ = ["main", "build_parser"]

STAGES_HELP = ", ".join(STAGE_ORDER)


class UsageError(Exception):
    """Bad command-line input (exit 2)."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aeroplace", description="Language-conditioned aerial object placement: "
                                "visual foresight -> metric 3-D grounding -> object flow -> execution.")
    p.add_argument("--debug", action="store_true", help="show tracebacks and Prefect's logs")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="one synthetic task end to end")
    d.add_argument("--out", type=Path, default=PROJECT_ROOT / "demo_out", help="folder for the task and its run")

    b = sub.add_parser("bench", help="benchmark tools: generate, perf")
    bsub = b.add_subparsers(dest="bench_command", metavar="BENCH_COMMAND")
    g = bsub.add_parser("generate", help="write the synthetic benchmark's task folders")
    g.add_argument("--out", type=Path, required=True)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--tasks", type=int, default=100)
    g.add_argument("--noise", choices=["clean", "realistic", "hard"], default="realistic")
    g.add_argument("--width", type=int, default=640)
    g.add_argument("--height", type=int, default=480)
    g.add_argument("--workers", type=int, default=2, help="rendering processes")
    g.add_argument("--robot", default="tarot650", help="robot config (configs/robot/NAME.yaml) the tasks are drawn for")
    g.add_argument("--classes", nargs="+", choices=["tabletop", "relative", "stacking", "shelf"],
                   help="only these classes' tasks out of the --tasks planned (same task ids)")

    pf = bsub.add_parser("perf", help="stage timings and orchestration overhead")
    pf.add_argument("--repeats", type=int, default=3)
    pf.add_argument("--runs", type=Path, help="instead: a sweep's runs folder, its per-stage orchestration overhead")

    r = sub.add_parser("run", help="run the pipeline on one task folder")
    r.add_argument("task_dir", type=Path)
    r.add_argument("--runs", type=Path, default=Path("runs"), help="runs root (run folder: RUNS/<task>)")
    r.add_argument("--until", metavar="STAGE", help=f"stop after this stage ({STAGES_HELP})")
    r.add_argument("--config", type=Path, help="partial YAML merged over configs/pipeline.yaml")
    r.add_argument("--execute", choices=["none", "sim"], default="none")
    r.add_argument("--goal-point", nargs=2, type=float, metavar=("U", "V"),
                   help="place at this pixel of the scene image instead of a goal image (overrides task.yaml)")

    s = sub.add_parser("sweep", help="run every task folder under a dataset folder")
    s.add_argument("dataset_dir", type=Path)
    s.add_argument("--summary", type=Path, required=True, help="summary JSON to write")
    s.add_argument("--runs", type=Path, default=Path("runs"))
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--runner", choices=["thread", "process", "dask"], default="process",
                   help="process (default): a worker process per --workers; thread: one process, whose stages "
                        "then take turns in Python (the flight's control loop), about 1.4x slower on 2 cores")
    s.add_argument("--address", metavar="tcp://HOST:8786", help="with --runner dask: submit to this running Dask "
                   "scheduler (its workers share the runs folder and Prefect's result storage; README) instead "
                   "of a private LocalCluster")
    s.add_argument("--execute", choices=["none", "sim"], default="none")
    s.add_argument("--config", type=Path)
    s.add_argument("--until", metavar="STAGE")
    s.add_argument("--retry-failed", action="store_true", help="rerun only tasks whose last run failed")
    s.add_argument("--videos", choices=["full", "keyframes", "none"],
                   help="the flights' chase camera (default keyframes, unless --config sets execute.flight.video): "
                        "full renders every MP4 video, keyframes only the start, release and end frames")

    ex = sub.add_parser("execute", help="execute a run's object flow: MuJoCo, or a PX4 vehicle over MAVLink")
    ex.add_argument("run_dir", type=Path)
    ex.add_argument("--target", default="sim", help="sim (MuJoCo), or a MAVLink vehicle: mavlink://HOST:PORT (UDP), "
                    "udpin:/udpout:/tcp: HOST:PORT, or a serial DEVICE:BAUD")
    ex.add_argument("--config", type=Path, help="partial YAML merged over the run's config (e.g. vehicle: safety:)")
    ex.add_argument("--dry-run", action="store_true", help="MAVLink: connect, print the checks and the first "
                    "setpoints, send nothing that moves the vehicle")

    from flows.sitl_cmd import add_sitl_parser

    add_sitl_parser(sub)
    au = sub.add_parser("audit", help="summary of one recorded flight (MCAP); exit 1 if truncated or unsafe")
    au.add_argument("mcap", type=Path)

    rr = sub.add_parser("rerun", help="recompute one stage of a run and everything downstream")
    rr.add_argument("run_dir", type=Path)
    rr.add_argument("--stage", required=True)

    rp = sub.add_parser("report", help="the paper's tables and figures for a sweep, as HTML + PNG")
    rp.add_argument("source", type=Path, metavar="RUNS_OR_SUMMARY", help="a runs folder or a sweep summary JSON")
    rp.add_argument("--compare", type=Path, metavar="OTHER", help="another sweep (runs folder or summary) to compare")
    rp.add_argument("--out", type=Path, required=True, help="folder for index.html and its PNGs")
    rp.add_argument("--rows", type=int, default=8, help="per-task rows (failures first, then the worst CPE)")
    return p


def _pipeline_config(path: Path | None) -> dict:
    from tasks.config import load_config

    return load_config(path).model_dump(mode="json")


def _check_stage(name: str | None) -> None:
    from flows.pipeline import DEFAULT

    if name is None:
        return
    if name not in STAGE_ORDER:
        raise UsageError(f"unknown stage '{name}' (stages: {STAGES_HELP})")
    if name not in DEFAULT.names():
        raise UsageError(f"stage '{name}' is not implemented yet (implemented: {', '.join(DEFAULT.names())})")


def _stage_line(name: str, st: dict) -> str:
    return f"  {name:<15} {st['status']:<10} {st['seconds']:.2f} s"


@contextlib.contextmanager
def _stages_as_they_go():
    """Print each stage's line when it ends (flows.place.STAGE_LISTENERS), not all at the end."""
    from flows.place import STAGE_LISTENERS

    def show(name: str, st: dict) -> None:
        print(_stage_line(name, st), flush=True)

    STAGE_LISTENERS.append(show)
    try:
        yield
    finally:
        STAGE_LISTENERS.remove(show)


def _print_result(result: dict, run_dir: Path, stages_shown: bool = False) -> int:
    for name, st in result["stages"].items():
        if st["status"] != "not_run" and not stages_shown:
            print(_stage_line(name, st))
    if result.get("failed_stage"):
        print(f"error: {result['failed_stage']}: {result['error']}", file=sys.stderr)
    else:
        print(f"run folder: {run_dir}")
    return int(result["exit_code"])


def cmd_run(args) -> int:
    from flows.place import place_flow

    _check_stage(args.until)
    if not (args.task_dir / "task.yaml").is_file():
        raise UsageError(f"{args.task_dir}: not a task folder (no task.yaml)")
    config = _pipeline_config(args.config)
    if args.goal_point is not None:
        config["load_task"]["goal_point"] = list(args.goal_point)
    run_dir = (args.runs / args.task_dir.resolve().name).resolve()
    with _stages_as_they_go():
        result = place_flow(str(args.task_dir), str(run_dir), config, until=_until(args))
    return _print_result(result, run_dir, stages_shown=True)


def _until(args) -> str | None:
    """``--until``, else the last stage ``--execute`` asks for (none: the flow; sim: its execution)."""
    return args.until or ("refine_flow" if args.execute == "none" else "execute")


def _load_run(run_dir: Path) -> tuple[dict, dict]:
    """A run folder's last result.json and the merged config it ran with (the defaults if absent)."""
    result_path = run_dir / "result.json"
    if not result_path.is_file():
        raise UsageError(f"{result_path}: missing (not a run folder)")
    result, config_path = json.loads(result_path.read_text()), run_dir / "config.json"
    if not config_path.is_file():
        return result, _pipeline_config(None)
    from tasks.config import validate_config

    # A run stored by an older release may hold a setting since removed: named here, before any stage runs.
    config = json.loads(config_path.read_text())
    validate_config(config, str(config_path))
    return result, config


def cmd_rerun(args) -> int:
    from flows.place import place_flow

    _check_stage(args.stage)
    prev, config = _load_run(args.run_dir)
    ran = [n for n, st in prev["stages"].items() if st["status"] != "not_run"]
    until = ran[-1] if ran and args.stage in ran else args.stage
    with _stages_as_they_go():
        result = place_flow(prev["task_dir"], str(args.run_dir.resolve()), config, until=until,
                            refresh_from=args.stage)
    return _print_result(result, args.run_dir, stages_shown=True)


def cmd_execute(args) -> int:
    from flows.place import place_flow

    prev, config = _load_run(args.run_dir)
    if args.config is not None:
        from tasks.config import deep_merge, read_yaml, validate_config

        config = validate_config(deep_merge(config, read_yaml(args.config)), str(args.config)).model_dump(mode="json")
    if args.target != "sim":
        from flows.vehicle_cmd import cmd_execute_mavlink
        from tasks.vehicle.link import connection_args

        try:
            connection_args(args.target)
        except ValueError as e:
            raise UsageError(f"--target {e}") from None
        return cmd_execute_mavlink(args, args.run_dir.resolve(), config)
    result = place_flow(prev["task_dir"], str(args.run_dir.resolve()), config, until="execute",
                        refresh_from="execute")
    code = _print_result(result, args.run_dir)
    if code == 0:
        flight = args.run_dir / "execute"
        print(f"flight record: {flight / 'flight.mcap'}; video: {flight / 'flight.mp4'}")
    return code


def cmd_sweep(args) -> int:
    from flows.sweep import find_tasks, sweep, sweep_config
    from tasks.errors import TaskFormatError

    _check_stage(args.until)
    if not args.dataset_dir.is_dir():
        raise UsageError(f"{args.dataset_dir}: no such dataset folder")
    try:
        find_tasks(args.dataset_dir)
    except TaskFormatError as e:
        raise UsageError(str(e)) from None
    if args.workers < 1:
        raise UsageError("--workers must be at least 1")
    if args.address is not None and args.runner != "dask":
        raise UsageError("--address is the address of a Dask scheduler: it needs --runner dask")
    config = sweep_config(args.config, args.videos)
    summary = sweep(args.dataset_dir, args.summary, args.runs, config, workers=args.workers, runner=args.runner,
                    until=_until(args), retry_failed=args.retry_failed, live=None, address=args.address)
    o = summary["overall"]
    print(f"{summary['n_tasks']} tasks, failures by stage: {o['failures'] or 'none'}; "
          f"wall {summary['timing_s']['wall']:.1f} s; summary: {args.summary}")
    return 0


def cmd_sitl(args) -> int:
    from flows.sitl_cmd import sitl_main

    return sitl_main(args)


def cmd_report(args) -> int:
    from flows.report import ReportInputError, write_report

    if args.rows < 0:
        raise UsageError("--rows must be at least 0")
    try:
        page = write_report(args.source, args.out, compare=args.compare, rows=args.rows)
    except ReportInputError as e:
        raise UsageError(str(e)) from None
    print(f"report: {page}")
    return 0


def cmd_audit(args) -> int:
    from flows.audit import audit_main

    return audit_main(args.mcap)


def cmd_bench_generate(args) -> int:
    from tasks.bench.generate import generate_benchmark

    t0 = time.perf_counter()
    info = generate_benchmark(args.out, seed=args.seed, n_tasks=args.tasks, noise=args.noise,
                              width=args.width, height=args.height, workers=args.workers, robot=args.robot,
                              classes=args.classes)
    n = info.get("n_tasks", args.tasks) if isinstance(info, dict) else args.tasks
    print(f"wrote {n} tasks to {args.out} in {time.perf_counter() - t0:.1f} s")
    return 0


def _print_runs_overhead(runs: Path) -> int:
    from flows.perf import runs_overhead

    if not runs.is_dir():
        raise UsageError(f"{runs}: no such runs folder")
    r = runs_overhead(runs)
    if not r["stages"]:
        raise UsageError(f"{runs}: no run folder with a result.json")
    print(f"{'stage':<15} {'computed':>8} {'sweep s':>9} {'work s':>9} {'overhead':>9} {'cached':>7} {'cached s':>9} "
          f"{'failed':>7} {'failed s':>9}")
    for name, row in [*r["stages"].items(), ("total", r["total"])]:
        ov = f"{100 * row['overhead']:.1f} %" if row["overhead"] is not None else "-"
        print(f"{name:<15} {row['n']:>8} {row['seconds']:>9.1f} {row['compute_s']:>9.1f} {ov:>9} {row['cached']:>7} "
              f"{row['cached_s']:>9.2f} {row['failed']:>7} {row['failed_s']:>9.2f}")
    return 0


def cmd_bench_perf(args) -> int:
    from flows.perf import perf

    if args.runs is not None:
        return _print_runs_overhead(args.runs)
    r = perf(repeats=args.repeats)
    print(f"prefect temporary server start: {r['prefect_server_start_s']:.2f} s")
    print(f"{'stage':<15} {'plain s':>9} {'prefect s':>10} {'cached s':>9} {'overhead s':>11}")
    for name, plain in r["plain_stage_s"].items():
        first = r["prefect_first_run"]["stages"][name]["seconds"]
        second = r["prefect_second_run"]["stages"][name]["seconds"]
        print(f"{name:<15} {plain:>9.3f} {first:>10.3f} {second:>9.3f} {first - plain:>11.3f}")
    print(f"flow wall: first {r['prefect_first_run']['wall_s']:.2f} s, second (cached) "
          f"{r['prefect_second_run']['wall_s']:.2f} s")
    from tasks.bench.perf_sim import real_time_factor

    for video in (False, True):
        f = real_time_factor(video=video)
        print(f"MuJoCo AM flight {'with' if video else 'without'} the chase video: {f['sim_s']:.2f} s simulated in "
              f"{f['wall_s']:.2f} s, real-time factor {f['rtf']:.2f}x")
    return 0


def cmd_demo(args) -> int:
    """Generate a small benchmark and run its tasks through execution in MuJoCo, one after another,
    until one goes end to end; every attempt's outcome is printed (no task is silently skipped)."""
    from flows.place import place_flow

    out = args.out.resolve()
    config = _pipeline_config(None)
    code = 1
    for task_dir in _demo_tasks(out):
        run_dir = out / "runs" / task_dir.name
        print(f"task folder: {task_dir}")
        print(f"instruction: {_instruction(task_dir)}")
        result = place_flow(str(task_dir), str(run_dir), config, until="execute")
        code = _print_result(result, run_dir)
        scores = {k: result.get(k) for k in ("cpe_cm", "flow_success", "placement_success", "placement_reason")}
        print("scores: " + ", ".join(f"{k}={v}" for k, v in scores.items() if v is not None))
        if code == 0:
            previews = sorted(run_dir.glob("*/preview_*.png"))
            print("previews: " + ", ".join(str(p.relative_to(run_dir)) for p in previews))
            for name in ("flight.mcap", "flight.mp4"):
                if (run_dir / "execute" / name).is_file():
                    print(f"{name}: {run_dir / 'execute' / name}")
            print(f"report: {run_dir / 'result.json'}")
            break
        print("(this task failed at a stage; trying the next one)\n")
    return code


def _instruction(task_dir: Path) -> str:
    import yaml

    return str(yaml.safe_load((task_dir / "task.yaml").read_text()).get("instruction", ""))


def _demo_tasks(out: Path) -> list[Path]:
    """The demo's benchmark tasks (generated once into ``out/bench``), in index order."""
    from tasks.bench.generate import generate_benchmark

    bench = out / "bench"
    if not (bench / "dataset.json").is_file():
        generate_benchmark(bench, seed=0, n_tasks=8, noise="realistic")
    index = json.loads((bench / "dataset.json").read_text())
    return [bench / t["id"] for t in index["tasks"]]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None or (args.command == "bench" and args.bench_command is None):
        parser.print_help()
        return 2
    # MuJoCo's offscreen rendering (videos, the benchmark's images) needs a headless GL unless told otherwise.
    os.environ.setdefault("MUJOCO_GL", "egl")
    configure_prefect(debug=args.debug)
    handlers = {"run": cmd_run, "rerun": cmd_rerun, "sweep": cmd_sweep, "demo": cmd_demo, "execute": cmd_execute,
                "sitl": cmd_sitl, "audit": cmd_audit, "report": cmd_report}
    if args.command == "bench":
        handler = cmd_bench_generate if args.bench_command == "generate" else cmd_bench_perf
    else:
        handler = handlers[args.command]
    from tasks.errors import ConfigError, TaskFormatError

    try:
        return handler(args)
    except (UsageError, ConfigError, TaskFormatError) as e:
        if args.debug:
            traceback.print_exc()
        print(f"error: {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
