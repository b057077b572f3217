"""``aeroplace execute RUN --target mavlink://HOST:PORT``: fly a run's flow on a PX4 vehicle (wiring only).

Each flight keeps its own record in ``RUN/flights/<UTC time>/``: ``flight.mcap`` (written in chunks
as the flight goes, so a crash leaves a file ``aeroplace audit`` reads up to its last chunk) and
``flight.json`` (outcome, checks, rates), written when the flight ends. A flight is never retried
on its own: the operator decides.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

__all__ = ["RunFlight", "load_run_flight", "fly_run", "flight_metadata"]


@dataclass(frozen=True)
class RunFlight:
    """What a flight needs from a run folder."""

    task_id: str
    run_id: str
    flow: object
    """``ObjectFlow`` (refine_flow)."""
    task: object
    """``TaskInputs`` (load_task)."""
    clouds: object | None
    """``Clouds`` (lift_clouds), for the record's 3-D panel; None if not stored."""
    goal_rgb: np.ndarray | None
    """The goal image (foresight), or None."""
    hashes: dict
    """Input artifact content hashes by stage."""


def load_run_flight(run_dir: Path) -> RunFlight:
    """Load the artifacts of ``run_dir`` a flight needs; ValueError naming what is missing."""
    from artifacts.store import RunStore

    store = RunStore(Path(run_dir))
    for stage in ("load_task", "refine_flow"):
        if store.ref(stage) is None:
            raise ValueError(f"{run_dir}: no {stage} artifact (run the pipeline through refine_flow first)")
    opt = {s: store.load(s) if store.ref(s) is not None else None for s in ("lift_clouds", "foresight")}
    task = store.load("load_task")
    hashes = {s: store.ref(s).hash for s in ("load_task", "foresight", "lift_clouds", "refine_flow")
              if store.ref(s) is not None}
    return RunFlight(task.task_id, Path(run_dir).name, store.load("refine_flow"), task, opt["lift_clouds"],
                     None if opt["foresight"] is None else opt["foresight"].rgb, hashes)


def flight_metadata(rf: RunFlight, target: str, config: dict) -> dict[str, str]:
    """The MCAP's metadata record: task, run, target, input hashes, the vehicle and flight config, version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("aeroplace-flow")
    except PackageNotFoundError:
        ver = "unknown"
    return {"task_id": rf.task_id, "run_id": rf.run_id, "target": target, "software_version": ver,
            "input_hashes": json.dumps(rf.hashes, sort_keys=True),
            "config_vehicle": json.dumps(config.get("vehicle", {}), sort_keys=True),
            "config_flight": json.dumps(config.get("execute", {}).get("flight", {}), sort_keys=True)}


def fly_run(rf: RunFlight, target: str, config: dict, out_dir: Path, *, dry_run: bool = False,
            abort: threading.Event | None = None, say=print):
    """Connect to ``target``, fly ``rf``'s flow and keep the record in ``out_dir``; the ``FlightOutcome``.

    Raises ``SafetyRefusal`` (a pre-flight check failed: nothing moved the vehicle) and ``LinkLost``
    (no vehicle at ``target``).
    """
    from artifacts.flight_record import FlightRecorder
    from tasks.config import PipelineConfig
    from tasks.robot import T_world_ee_from_joints, load_robot
    from tasks.vehicle.client import VehicleClient
    from tasks.vehicle.fly import fly_plan
    from tasks.vehicle.plan import VehiclePlan

    cfg = PipelineConfig.model_validate(config)
    robot = load_robot(rf.task.robot)
    if robot.vehicle is None:
        raise ValueError(f"robot '{robot.name}': its config has no 'vehicle' section (arm actuators, gripper)")
    T_b0 = np.asarray(rf.task.gripper.T_world_base, float)
    q0 = np.asarray(rf.task.gripper.joint_angles, float)
    plan = VehiclePlan(rf.flow.t, rf.flow.Ts_world_ee, T_b0, T_world_ee_from_joints(T_b0, q0, robot), robot,
                       cfg.execute.flight, joint_angles=rf.flow.joint_angles, q0=q0)
    # The record's clock is the vehicle's (its time_boot_ms, so a SITL's faster clock replays at its own
    # pace), offset to the wall-clock time the flight began.
    rec = None
    if not dry_run:
        out_dir.mkdir(parents=True, exist_ok=True)
        meta = flight_metadata(rf, target, config) | {"started_utc": datetime.now(UTC).isoformat()}
        rec = FlightRecorder(out_dir / "flight.mcap", meta, t0_ns=time.time_ns())
    holder: dict = {}

    def t_rec() -> float:
        return (holder["client"].vehicle_time() if "client" in holder else None) or 0.0

    def tap(direction, msg, raw):
        if rec is not None:
            rec.mavlink(t_rec(), direction, msg.get_type(), msg.to_dict(), raw)

    def on_event(kind, text, level):
        if rec is not None:
            rec.event(t_rec(), kind, text, level)

    client = holder["client"] = VehicleClient(target, cfg.vehicle, tap=tap, on_event=on_event)
    try:
        if rec is not None:  # what the flight was planned on, as a MuJoCo flight's record has it
            rec.scene(0.0, scene_rgb=rf.task.scene_view.rgb, goal_rgb=rf.goal_rgb,
                      P_world=None if rf.clouds is None else rf.clouds.P_world,
                      P_obj=None if rf.clouds is None else rf.clouds.P_obj, Ps_flow=np.asarray(rf.flow.P, float),
                      p_base_path=plan.base_path()[1])
        client.start()
        client.wait_connected()
        return fly_plan(client, plan, q0, robot, cfg.vehicle, flow_valid=bool(rf.flow.flow_valid),
                        min_clearance_m=float(rf.flow.min_clearance_m), abort=abort, recorder=rec,
                        ctrl=cfg.execute.controller, dry_run=dry_run, say=say)
    finally:
        client.close()
        if rec is not None:
            rec.close()


def cmd_execute_mavlink(args, run_dir: Path, config: dict) -> int:
    """The command: refuse (1), fly (0 / 1 on an abort), print where the record is."""
    import sys

    from tasks.vehicle.client import LinkLost
    from tasks.vehicle.fly import SafetyRefusal

    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    out_dir = run_dir / "flights" / stamp
    k = 1
    while out_dir.exists():  # a second flight within the same second keeps its own record
        k += 1
        out_dir = run_dir / "flights" / f"{stamp}-{k}"
    abort = threading.Event()
    handlers = {s: signal.signal(s, lambda *_: abort.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            rf = load_run_flight(run_dir)
        except ValueError as e:
            print(f"error: execute: {e}", file=sys.stderr)
            return 2
        print(f"flying {rf.task_id} on {args.target}" + (" (dry run: nothing is sent)" if args.dry_run else "")
              + ("" if args.dry_run else f"; record: {out_dir / 'flight.mcap'}"))
        try:
            out = fly_run(rf, args.target, config, out_dir, dry_run=args.dry_run, abort=abort)
        except SafetyRefusal as e:
            print(f"error: execute: safety: {e} (nothing was sent that moves the vehicle)", file=sys.stderr)
            return 1
        except LinkLost as e:
            print(f"error: execute: link: {e}", file=sys.stderr)
            return 1
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    if args.dry_run:
        return 0
    err = np.asarray(out.tracking_err_m)
    summary = {"target": args.target, "ok": out.ok, "reason": out.reason, "duration_s": out.duration_s,
               "setpoint_rate_hz": out.setpoint_rate_hz,
               "tracking_rms_m": float(np.sqrt(np.mean(err ** 2))) if len(err) else None,
               "tracking_max_m": float(err.max()) if len(err) else None,
               "checks": [{"name": c.name, "ok": c.ok, "detail": c.detail} for c in out.checks]}
    from artifacts.store import atomic_write_json

    atomic_write_json(out_dir / "flight.json", summary)
    if not out.ok:
        print(f"error: execute: {out.reason} (vehicle sent to {config['vehicle']['safety']['on_violation']}); "
              f"record: {out_dir / 'flight.mcap'}", file=sys.stderr)
        return 1
    print(f"flown: setpoints {out.setpoint_rate_hz:.1f} Hz, tracking RMS {100 * summary['tracking_rms_m']:.1f} cm; "
          f"record: {out_dir / 'flight.mcap'}")
    return 0
