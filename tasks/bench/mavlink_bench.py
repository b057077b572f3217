"""Benchmark tasks flown over MAVLink against our SITL, next to their MuJoCo executions (not a test).

Run ``python -m tasks.bench.mavlink_bench RUNS_DIR [--tasks N] [--speed-factor F]`` on the runs folder of
a sweep made with ``--execute sim``: for each run that has an ``execute`` artifact (in name order, the
first N), a SITL of the task's true world starts on a free loopback port, the offboard client flies
the run's stored flow through it, and the SITL's own record of the object is judged against the
benchmark's ground truth exactly as the scorer judges a MuJoCo execution. Printed per task: both
placement verdicts, how far apart the two executions left the object, the achieved setpoint rate,
the wall time and the MCAP size.
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["fly_one", "main"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly_one(run_dir: Path, speed_factor: float, out_dir: Path) -> dict:
    """Fly one run over MAVLink against a SITL; its figures next to the run's MuJoCo execution."""
    from artifacts.store import RunStore
    from flows.vehicle_cmd import fly_run, load_run_flight
    from tasks.bench.scoring import load_ground_truth
    from tasks.config import PipelineConfig, deep_merge, load_config
    from tasks.execute import ExecuteConfig, report_from_telemetry
    from tasks.sim.verdict import judge_placement
    from tasks.vehicle.sitl import Sitl, SitlConfig

    result = json.loads((run_dir / "result.json").read_text())
    task_dir = Path(result["task_dir"])
    config = json.loads((run_dir / "config.json").read_text())
    # The stages as the sweep ran them; the vehicle client as configured now (no stage reads it).
    config["vehicle"] = load_config().vehicle.model_dump(mode="json")
    config = PipelineConfig.model_validate(deep_merge(config, {"vehicle": {"speed_factor": speed_factor}}))
    config = config.model_dump(mode="json")
    sim = RunStore(run_dir).load("execute")
    gt = load_ground_truth(task_dir)
    port = _free_port()
    t0 = time.perf_counter()
    with Sitl(run_dir, listen=f"udp:127.0.0.1:{port}", cfg=SitlConfig(speed_factor=speed_factor)) as sitl:
        out = fly_run(load_run_flight(run_dir), f"mavlink://127.0.0.1:{port}", config, out_dir, say=lambda s: None)
        wall = time.perf_counter() - t0
        tel = sitl.telemetry()
    achieved = sitl.speed_factor_achieved  # counted when its loop ends
    rep = report_from_telemetry(tel, gt, ExecuteConfig(mcap=False, flight={"video": False}), target="mavlink")
    ok, reason = judge_placement(rep, gt)
    ok_sim, reason_sim = judge_placement(sim, gt)
    return {"task": run_dir.name, "flown": out.reason, "placement_success": bool(ok), "placement_reason": reason,
            "sim_placement_success": bool(ok_sim), "sim_placement_reason": reason_sim,
            "object_apart_cm": 100 * float(np.linalg.norm(rep.obj_pose[-1, :3] - sim.obj_pose[-1, :3])),
            "setpoint_rate_hz": out.setpoint_rate_hz, "sim_s": float(tel.sim_time_s), "wall_s": wall,
            "speed_factor_achieved": achieved, "mcap_mb": (out_dir / "flight.mcap").stat().st_size / 1e6}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tasks.bench.mavlink_bench", description=__doc__.split("\n")[0])
    p.add_argument("runs_dir", type=Path)
    p.add_argument("--tasks", type=int, default=10)
    p.add_argument("--speed-factor", type=float, default=3.0)
    p.add_argument("--out", type=Path, help="JSON of the per-task figures")
    args = p.parse_args(argv)
    runs = [d for d in sorted(args.runs_dir.iterdir()) if (d / "execute" / "artifact.json").is_file()][:args.tasks]
    rows = []
    with tempfile.TemporaryDirectory(prefix="aeroplace-mavbench-") as tmp:
        for d in runs:
            r = fly_one(d, args.speed_factor, Path(tmp) / d.name)
            rows.append(r)
            print(f"{r['task']:<16} mavlink {r['placement_reason']:<16} sim {r['sim_placement_reason']:<16} "
                  f"apart {r['object_apart_cm']:5.2f} cm  {r['setpoint_rate_hz']:5.1f} Hz  "
                  f"{r['sim_s']:5.1f} s sim in {r['wall_s']:5.1f} s wall (x{r['speed_factor_achieved']:.2f})  "
                  f"MCAP {r['mcap_mb']:.2f} MB  [{r['flown']}]", flush=True)
    if not rows:
        print(f"{args.runs_dir}: no run with an execute artifact (sweep with --execute sim first)")
        return 1
    n = len(rows)
    apart = np.array([r["object_apart_cm"] for r in rows])
    print(f"{n} tasks: placement success over MAVLink {sum(r['placement_success'] for r in rows)}/{n}, "
          f"MuJoCo {sum(r['sim_placement_success'] for r in rows)}/{n}; same verdict "
          f"{sum(r['placement_reason'] == r['sim_placement_reason'] for r in rows)}/{n}; object apart median "
          f"{np.median(apart):.2f} cm, max {apart.max():.2f} cm; setpoint rate min "
          f"{min(r['setpoint_rate_hz'] for r in rows):.1f} Hz; wall {sum(r['wall_s'] for r in rows):.1f} s for "
          f"{sum(r['sim_s'] for r in rows):.1f} s simulated; MCAP median "
          f"{np.median([r['mcap_mb'] for r in rows]):.2f} MB")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
