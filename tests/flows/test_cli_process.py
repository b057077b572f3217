"""The real command line in fresh processes: help, and cache hits that persist across processes."""

import json
import os
import subprocess
import sys

COMMANDS = ("demo", "bench", "run", "sweep", "rerun", "execute")


def _aeroplace(*args, env=None, timeout=240):
    return subprocess.run([sys.executable, "-m", "flows.cli", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def test_help_lists_commands():
    out = _aeroplace("--help")
    assert out.returncode == 0
    for c in COMMANDS:
        assert c in out.stdout


def test_usage_errors_exit_2(tmp_path):
    assert _aeroplace("run", str(tmp_path / "nope")).returncode == 2
    assert _aeroplace("frobnicate").returncode == 2


def test_second_process_run_is_all_cached(toy_task_dir, tmp_path):
    env = {**os.environ, "PREFECT_HOME": str(tmp_path / "prefect_home")}
    env.pop("PREFECT_API_URL", None)
    runs = tmp_path / "runs"
    first = _aeroplace("run", str(toy_task_dir), "--runs", str(runs), "--until", "register_goal", env=env)
    assert first.returncode == 0, first.stderr
    second = _aeroplace("run", str(toy_task_dir), "--runs", str(runs), "--until", "register_goal", env=env)
    assert second.returncode == 0, second.stderr
    result = json.loads((runs / toy_task_dir.name / "result.json").read_text())
    assert {v["status"] for v in result["stages"].values() if v["status"] != "not_run"} == {"cached"}
    assert second.stdout.count("cached") == 3
