"""Helpers for the client-against-SITL tests: a plain (Prefect-free) run folder, a free port, a SITL."""

from __future__ import annotations

import socket
from contextlib import contextmanager
from pathlib import Path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def plain_run(task_dir: Path, run_dir: Path, until: str = "execute") -> dict:
    """Every stage up to ``until`` as plain functions, stored in ``run_dir`` as a run folder; the config dict."""
    import json

    from artifacts.store import RunStore
    from flows.pipeline import DEFAULT
    from tasks.config import PipelineConfig, deep_merge, load_config

    config = deep_merge(load_config().model_dump(mode="json"), {"execute": {"flight": {"video": False}}})
    arts = DEFAULT.run_plain(task_dir, PipelineConfig.model_validate(config), until=until)
    store = RunStore(run_dir)
    for name, a in arts.items():
        store.save(name, a)
    (run_dir / "result.json").write_text(json.dumps({"task_dir": str(task_dir), "stages": {}}))
    return config


def vehicle_config(config: dict, speed_factor: float, **safety) -> dict:
    """``config`` with the vehicle section set for a SITL at ``speed_factor``."""
    from tasks.config import deep_merge

    return deep_merge(config, {"vehicle": {"speed_factor": speed_factor, "safety": safety}})


@contextmanager
def running_sitl(task_dir: Path, port: int, speed_factor: float, **cfg):
    """A SITL of ``task_dir``'s world on ``udp:127.0.0.1:port`` on a background thread."""
    from tasks.vehicle.sitl import Sitl
    from tasks.vehicle.sitl_config import SitlConfig

    sitl = Sitl(task_dir, listen=f"udp:127.0.0.1:{port}", cfg=SitlConfig(speed_factor=speed_factor, **cfg))
    sitl.start()
    try:
        yield sitl
    finally:
        sitl.stop()
