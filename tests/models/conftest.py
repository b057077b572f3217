"""Fixtures of the model backends' tests: the API under test with its key (``api``), the retry loop's waits
(``waits``), a tiny Depth Anything folder (``da_relative``) and the toy task chained up to its registered
goal image (``toy_registered``)."""

from __future__ import annotations

import time
import types

import pytest
from editors_api_support import APIS, KEY
from local_models_support import _depth_anything

from tasks.config import ForesightConfig

# -- the image APIs ------------------------------------------------------------------------------------------


@pytest.fixture(params=APIS)
def api(request, monkeypatch):
    """One API, its SDK present (else skipped), its key set to ``KEY`` and no other key around."""
    reason = {"gemini": "google-genai is not installed (pip install -e \".[apis]\")",
              "openai": "openai is not installed (pip install -e \".[apis]\")"}[request.param.name]
    pytest.importorskip(request.param.module, reason=reason)
    for var in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "OPENAI_BASE_URL", "OPENAI_ORG_ID",
                "OPENAI_PROJECT_ID"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv(request.param.key_var, KEY)
    return request.param


@pytest.fixture
def waits(monkeypatch):
    """The backoff waits the retry loop asks for (recorded, not slept: the loop's behaviour, not the clock)."""
    from tasks.models import editors

    asked: list[float] = []
    monkeypatch.setattr(editors, "time", types.SimpleNamespace(sleep=asked.append, perf_counter=time.perf_counter))
    return asked


# -- local models --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def da_relative(tmp_path_factory):
    return _depth_anything(tmp_path_factory.mktemp("da") / "depth-anything-tiny")


@pytest.fixture(scope="module")
def toy_registered(toy_task_dir):
    """(TaskInputs, GoalImage, GoalRegistration) of the toy task, chained as flows/pipeline.py does."""
    from tasks.config import RegisterGoalConfig
    from tasks.foresight import foresight
    from tasks.load_task import load_task
    from tasks.register_goal import register_goal

    task = load_task(toy_task_dir)
    goal = foresight(task, ForesightConfig())
    return task, goal, register_goal(goal, task, RegisterGoalConfig())
