"""``aeroplace sitl``: run the MuJoCo-backed PX4-dialect MAVLink vehicle (``tasks.vehicle.sitl``). Wiring only.

``aeroplace sitl --world RUN_OR_TASK [--listen udp:127.0.0.1:14540] [--speed-factor N] [--loss P]
[--latency S] [--cut-at T] [--reject-command NAME_OR_ID] [--truth OUT.npz] [--duration S] [--config YAML]``

Config, in order of precedence: the flags, ``--config`` (a partial ``SitlConfig`` in YAML), a run
folder's own ``execute`` section (model, controller, realism, flight: the physics its ``--execute sim``
flew), the defaults. Runs until SIGINT/SIGTERM (exit 0) or ``--duration`` sim seconds.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import traceback
from pathlib import Path

__all__ = ["add_sitl_parser", "sitl_main", "sitl_config_from_args"]


def add_sitl_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sitl`` sub-command to an ``argparse`` sub-parser set; returns its parser."""
    p = subparsers.add_parser("sitl", help="MuJoCo-backed PX4-dialect MAVLink vehicle",
                              description="A simulated PX4 vehicle over MAVLink 2: the task's true MuJoCo world "
                              "with the AM, its SE(3) controller as the flight controller.")
    p.add_argument("--world", type=Path, required=True, metavar="RUN_OR_TASK",
                   help="a benchmark task folder (with sim/world.json) or a run folder (result.json)")
    p.add_argument("--listen", default="udp:127.0.0.1:14540",
                   help="where the vehicle listens (udp:HOST:PORT; it answers whoever sends); default %(default)s")
    p.add_argument("--speed-factor", type=float, metavar="N", help="sim time runs N times faster than the wall clock "
                   "(flat out if the machine cannot keep up); default 1")
    p.add_argument("--loss", type=float, metavar="P", help="fraction 0..1 of messages dropped, both ways")
    p.add_argument("--latency", type=float, metavar="S", help="delay added to every message, both ways, wall seconds")
    p.add_argument("--cut-at", type=float, metavar="T", help="the link dies at sim time T seconds")
    p.add_argument("--reject-command", metavar="NAME_OR_ID", help="a MAV_CMD always answered DENIED "
                   "(e.g. MAV_CMD_DO_GRIPPER or 211)")
    p.add_argument("--truth", type=Path, metavar="OUT.npz", help="write the ground-truth flight record at exit "
                   "(OUT.npz and OUT.json)")
    p.add_argument("--duration", type=float, metavar="S", help="exit after S sim seconds (default: run until "
                   "SIGINT/SIGTERM)")
    p.add_argument("--config", type=Path, metavar="YAML", help="partial SitlConfig (tasks/vehicle/sitl_config.py)")
    return p


def sitl_config_from_args(args):
    """The ``SitlConfig`` of the parsed arguments (module docstring); ValueError / ConfigError if bad."""
    from pydantic import ValidationError

    from tasks.config_io import deep_merge, read_yaml
    from tasks.errors import ConfigError
    from tasks.vehicle.sitl import SitlConfig, command_id
    from tasks.vehicle.sitl_fc import resolve_world

    data: dict = {}
    _, run_config = resolve_world(args.world)
    if run_config and isinstance(run_config.get("execute"), dict):
        data = {k: run_config["execute"][k] for k in ("model", "controller", "realism", "flight")
                if k in run_config["execute"]}
    if args.config is not None:
        data = deep_merge(data, read_yaml(args.config))
    flags = {"speed_factor": args.speed_factor}
    faults = {"loss": args.loss, "latency_s": args.latency, "cut_at_s": args.cut_at}
    data = deep_merge(data, {k: v for k, v in flags.items() if v is not None})
    data = deep_merge(data, {"faults": {k: v for k, v in faults.items() if v is not None}})
    if args.reject_command is not None:
        data["reject_command"] = command_id(args.reject_command)
    try:
        return SitlConfig.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        raise ConfigError(f"config field '{'.'.join(map(str, err['loc']))}': {err['msg']}") from None


def sitl_main(args) -> int:
    """Run the SITL of ``args`` (``add_sitl_parser``); 0 when stopped or done, 2 for bad input."""
    from tasks.errors import ConfigError, TaskFormatError

    try:
        from tasks.vehicle.sitl import Sitl

        cfg = sitl_config_from_args(args)
        sitl = Sitl(args.world, args.listen, cfg)
    except (ValueError, ConfigError, TaskFormatError, OSError) as e:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"error: sitl: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    old = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, lambda *_: stop.set())
    print(f"sitl: {sitl.fc.task_dir.name}: PX4 quadrotor (system 1) listening on {args.listen}, "
          f"speed factor {cfg.speed_factor:g}", flush=True)
    try:
        sitl.run(stop, duration_s=args.duration)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        sitl.link.close()
    print(f"sitl: {sitl.sim_s:.1f} s sim in {sitl.wall_s:.1f} s wall: speed factor {sitl.speed_factor_achieved:.2f} "
          f"achieved ({cfg.speed_factor:g} asked); mode {sitl.mode}, {'armed' if sitl.armed else 'disarmed'}",
          flush=True)
    if args.truth is not None:
        print(f"truth: {sitl.write_truth(args.truth)}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="aeroplace")
    parser.add_argument("--debug", action="store_true")
    add_sitl_parser(parser.add_subparsers(dest="command", required=True))
    return sitl_main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
