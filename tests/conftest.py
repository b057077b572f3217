"""Shared fixtures. Prefect gets a throw-away home and one session-scoped test harness."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

_PREFECT_HOME = tempfile.mkdtemp(prefix="aeroplace-prefect-")
atexit.register(shutil.rmtree, _PREFECT_HOME, ignore_errors=True)  # the harness's SQLite and storage
os.environ["PREFECT_HOME"] = _PREFECT_HOME
os.environ["PREFECT_SERVER_ANALYTICS_ENABLED"] = "false"
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "CRITICAL")
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def prefect_harness():
    """One temporary Prefect server for the whole session (started on first use)."""
    from prefect.testing.utilities import prefect_test_harness

    # A busy CI machine (the suite beside other CPU-heavy work) can take minutes to bring the server up.
    with prefect_test_harness(server_startup_timeout=600):
        yield


@pytest.fixture(scope="session")
def toy_task_dir(tmp_path_factory):
    """A small valid task folder with a goal image (read-only by convention: copy before editing)."""
    from tasks.bench.toy import write_toy_task

    return write_toy_task(tmp_path_factory.mktemp("toy") / "toy_task", seed=0)


@pytest.fixture
def task_copy(toy_task_dir, tmp_path):
    """A private copy of the toy task folder, free to break."""
    import shutil

    dst = tmp_path / "task"
    shutil.copytree(toy_task_dir, dst)
    return dst


@pytest.fixture(scope="session")
def small_bench(tmp_path_factory):
    """(out_dir, dataset index) of a small benchmark (4 tasks, one per class), generated once; read-only."""
    from tests_support import SMALL

    from tasks.bench.generate import generate_benchmark

    out = tmp_path_factory.mktemp("bench") / "b"
    index = generate_benchmark(out, workers=1, contact_sheet=False, **SMALL)
    return out, index
