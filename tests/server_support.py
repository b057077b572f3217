"""Real background services for the server-marked tests: free loopback ports, process groups that are always
stopped, a ``prefect server start`` waited on until healthy, a scratch folder per test module and
``python -m`` commands that must succeed."""

from __future__ import annotations

import contextlib
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def scratch_fixture(prefix: str):
    """A module-scoped fixture: a fresh folder named ``prefix...`` in the system's temporary folder, for the
    servers' homes and the sweeps' outputs, removed when the module's tests end (pytest's ``tmp_path_factory``
    would keep it for the next sessions). Use as ``scratch = scratch_fixture("aeroplace-x-")``."""

    @pytest.fixture(scope="module")
    def scratch():
        d = Path(tempfile.mkdtemp(prefix=prefix))
        yield d
        shutil.rmtree(d, ignore_errors=True)

    return scratch


def run_module(module: str, args: list[str], env: dict[str, str], timeout_s: float, what: str) -> str:
    """``python -m module *args`` in the repo with ``env``; its stdout. A non-zero exit fails the test with
    ``what`` and the tails of both outputs."""
    done = subprocess.run([sys.executable, "-m", module, *args], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=timeout_s)
    assert done.returncode == 0, f"{what}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def free_port() -> int:
    """A free loopback port below Linux's ephemeral range (32768-60999), so that no socket another process
    opens meanwhile (a client's, or a temporary Prefect server's) takes it before our server binds it."""
    rng = random.Random()
    for _ in range(200):
        port = rng.randrange(20000, 32000)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free port in 20000-32000")


class Processes:
    """Background processes in their own process groups, each logging to a file; ``stop`` ends them all."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, cmd: list[str], env: dict[str, str]) -> subprocess.Popen:
        with open(self.log_dir / f"{name}.log", "wb") as log:
            p = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs[name] = p
        return p

    def log(self, name: str, tail: int = 3000) -> str:
        p = self.log_dir / f"{name}.log"
        return p.read_text(errors="replace")[-tail:] if p.is_file() else ""

    def stop(self, grace_s: float = 10.0) -> None:
        """SIGTERM to every group and every descendant (a worker's flow-run process runs in a session of its
        own), SIGKILL to what is left after ``grace_s``."""
        kids = _descendants([p.pid for p in self.procs.values() if p.poll() is None])
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for p in self.procs.values():
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(p.pid, sig)
            for pid in kids:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, sig)
            deadline = time.monotonic() + grace_s
            for p in self.procs.values():
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
            while (kids := [k for k in kids if _alive(k)]) and time.monotonic() < deadline:
                time.sleep(0.2)
            if not kids and all(p.poll() is not None for p in self.procs.values()):
                break


def _stat(pid: int) -> list[str]:
    """/proc/PID/stat after the command name: [state, ppid, ...]; [] when the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return []


def _alive(pid: int) -> bool:
    return _stat(pid)[:1] not in ([], ["Z"], ["X"])


def _descendants(pids: list[int]) -> list[int]:
    """Every live descendant of ``pids`` (children, grandchildren, ...), from /proc."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))):
            children.setdefault(int(st[1]), []).append(int(d.name))
    out, todo = [], list(pids)
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def wait_for(check, timeout_s: float, what: str, logs) -> object:
    """Poll ``check`` until it returns something truthy; fail with the logs after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(2)
    pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}\n{logs()}")


class PrefectServer:
    """``prefect server start`` on a free loopback port, with its own home (SQLite); ``wait()`` until healthy.
    As a context manager, every process started through ``processes`` is stopped on leaving, pass or fail."""

    def __init__(self, scratch: Path):
        self.processes = Processes(scratch)
        port = str(free_port())
        self.api = f"http://127.0.0.1:{port}/api"
        base = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
        base.update(PREFECT_SERVER_ANALYTICS_ENABLED="false", MUJOCO_GL="egl", COLUMNS="200")
        self.client_env = {**base, "PREFECT_API_URL": self.api, "PREFECT_HOME": str(scratch / "client_home")}
        # The scheduler gives a new deployment its runs within seconds, not at its next one-minute loop.
        env = {**base, "PREFECT_HOME": str(scratch / "server_home"),
               "PREFECT_SERVER_SERVICES_SCHEDULER_LOOP_SECONDS": "5"}
        self.processes.start("server", [sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1",
                                        "--port", port, "--no-ui"], env)

    def __enter__(self) -> PrefectServer:
        return self

    def __exit__(self, *exc) -> None:
        self.processes.stop()

    def get(self, path: str):
        import httpx

        return httpx.get(self.api + path, timeout=30).json()

    def post(self, path: str, body: dict):
        import httpx

        r = httpx.post(self.api + path, json=body, timeout=30)
        r.raise_for_status()
        return r.json()

    def logs(self) -> str:
        return "\n".join(f"--- {n} ---\n{self.processes.log(n)}" for n in self.processes.procs)

    def wait(self) -> None:
        import httpx

        def healthy() -> bool:
            if self.processes.procs["server"].poll() is not None:
                pytest.fail(f"the Prefect server exited\n{self.logs()}")
            try:
                return httpx.get(self.api + "/health", timeout=5).status_code == 200
            except httpx.HTTPError:
                return False

        wait_for(healthy, 240, "the Prefect server's /api/health", self.logs)
