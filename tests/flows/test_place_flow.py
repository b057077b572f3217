"""The stage framework: cache hits across runs, rerun --stage, retries of transient errors only."""

import json
import shutil

import numpy as np
import pytest

from artifacts.grounding import GoalImage
from flows.cli import main
from flows.place import place_flow
from flows.stages import SOURCE, Pipeline, Stage, register_pipeline, run_stage_task
from tasks.config import load_config
from tasks.errors import PlanningFailed, TaskFormatError, TransientError
from tasks.load_task import load_task

CALLS: dict[str, int] = {}
# The framework is tested on the first stages; the toy task has no goal depth for the later ones
# (tests/tasks/test_place_object.py runs the whole chain).
UNTIL = ("--until", "register_goal")


def _config(**retry):
    cfg = load_config().model_dump(mode="json")
    cfg["retry"].update({"backoff_s": 0.01, **retry})
    return cfg


@pytest.fixture
def task_copy(task_copy, request):
    """The toy task with a test-specific instruction, so no test sees another test's cache entries."""
    spec = task_copy / "task.yaml"
    spec.write_text(spec.read_text().replace("on the table", f"on the table ({request.node.name})"))
    return task_copy


def _stages(run_dir):
    return {k: v["status"] for k, v in json.loads((run_dir / "result.json").read_text())["stages"].items()
            if v["status"] != "not_run"}


def test_second_run_is_all_cache_hits(task_copy, tmp_path, prefect_harness, capsys):
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), *UNTIL]) == 0
    run_dir = runs / task_copy.name
    assert set(_stages(run_dir).values()) == {"completed"}
    assert main(["run", str(task_copy), "--runs", str(runs), *UNTIL]) == 0
    assert set(_stages(run_dir).values()) == {"cached"}  # Prefect state 'Cached' for every stage
    # A changed input file invalidates load_task and, through its hash, everything downstream.
    (task_copy / "task.yaml").write_text((task_copy / "task.yaml").read_text().replace("red box", "crimson box"))
    assert main(["run", str(task_copy), "--runs", str(runs), *UNTIL]) == 0
    assert _stages(run_dir) == {"load_task": "completed", "foresight": "completed", "register_goal": "completed"}


def test_run_prints_each_stage_once_as_it_ends(task_copy, tmp_path, prefect_harness, capsys):
    from flows.place import STAGE_LISTENERS

    seen = []
    STAGE_LISTENERS.append(lambda name, st: seen.append((name, st["status"], capsys.readouterr().out)))
    try:
        assert main(["run", str(task_copy), "--runs", str(tmp_path / "runs"), *UNTIL]) == 0
    finally:
        STAGE_LISTENERS.pop()
    # Ours runs before the CLI's (added later), so at each stage's end the previous stage's line is out
    # already: the lines come as the stages go, and the end prints no second copy.
    assert [n for n, _, _ in seen] == ["load_task", "foresight", "register_goal"]
    assert seen[0][2] == "" and all(f"  {seen[i - 1][0]:<15} completed" in seen[i][2] for i in (1, 2)), seen
    rest = capsys.readouterr().out
    assert "  register_goal   completed" in rest and "load_task" not in rest and "foresight" not in rest


def test_a_warm_run_takes_every_stage_from_the_cache_without_a_task_run(task_copy, tmp_path, prefect_harness,
                                                                       monkeypatch):
    import flows.place

    cfg = _config()
    first = place_flow(str(task_copy), str(tmp_path / "a" / "t"), cfg, until=UNTIL[1])
    submitted = []

    def counted(pipeline, stage, *args, **kwargs):
        submitted.append(stage.name)
        return run_stage_task(pipeline, stage, *args, **kwargs)

    monkeypatch.setattr(flows.place, "run_stage_task", counted)
    r = place_flow(str(task_copy), str(tmp_path / "b" / "t"), cfg, until=UNTIL[1])
    assert submitted == [] and r["exit_code"] == 0
    # A computed stage records the seconds its work took inside the task (what bench perf --runs compares).
    done = [st for st in first["stages"].values() if st["status"] == "completed"]
    assert len(done) == 3 and all(0 <= st["compute_s"] <= st["seconds"] for st in done)
    assert all("compute_s" not in st for st in r["stages"].values())
    assert _stages(tmp_path / "b" / "t") == {"load_task": "cached", "foresight": "cached", "register_goal": "cached"}
    assert r.get("foresight_verdict") == first.get("foresight_verdict") == "ok"
    # A changed config section is a miss: the stages that hash it run as task runs again.
    cfg["register_goal"]["ratio"] = 0.7
    place_flow(str(task_copy), str(tmp_path / "c" / "t"), cfg, until=UNTIL[1])
    assert submitted == ["foresight", "register_goal"]


def test_cache_hit_into_another_runs_folder_and_deleted_artifact(task_copy, tmp_path, prefect_harness):
    cfg = _config()
    a, b = tmp_path / "a" / "t", tmp_path / "b" / "t"
    place_flow(str(task_copy), str(a), cfg, until=UNTIL[1])
    r = place_flow(str(task_copy), str(b), cfg, until=UNTIL[1])
    assert {v["status"] for v in r["stages"].values() if v["status"] != "not_run"} == {"cached"}
    assert (b / "register_goal" / "artifact.json").is_file()  # the cached artifact was brought over
    shutil.rmtree(a)
    shutil.rmtree(b / "foresight")
    r = place_flow(str(task_copy), str(b), cfg, until=UNTIL[1])
    assert r["exit_code"] == 0 and r["stages"]["foresight"]["status"] == "completed"


def test_rerun_recomputes_stage_and_downstream_only(task_copy, tmp_path, prefect_harness, capsys):
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), *UNTIL]) == 0
    run_dir = runs / task_copy.name
    assert main(["rerun", str(run_dir), "--stage", "foresight"]) == 0
    assert _stages(run_dir) == {"load_task": "cached", "foresight": "completed", "register_goal": "completed"}
    assert main(["rerun", str(run_dir), "--stage", "register_goal"]) == 0
    assert _stages(run_dir) == {"load_task": "cached", "foresight": "cached", "register_goal": "completed"}
    assert main(["rerun", str(run_dir), "--stage", "nonsense"]) == 2
    # A bad --config for `execute` is refused before anything runs, the file and the field named.
    bad = tmp_path / "bad.yaml"
    bad.write_text("execute:\n  flight:\n    hold_s: -1\n")
    capsys.readouterr()
    assert main(["execute", str(run_dir), "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.yaml" in err and "execute.flight.hold_s" in err and len(err.splitlines()) == 1
    # A run stored with a setting since removed is refused up front, the file and the field named.
    cfg = json.loads((run_dir / "config.json").read_text())
    cfg["execute"]["flight"]["retreat_s"] = 1.2
    (run_dir / "config.json").write_text(json.dumps(cfg))
    capsys.readouterr()
    assert main(["rerun", str(run_dir), "--stage", "foresight"]) == 2
    err = capsys.readouterr().err.strip()
    assert "config.json" in err and "execute.flight.retreat_s" in err and len(err.splitlines()) == 1


def test_until_stops_after_stage(task_copy, tmp_path, prefect_harness, capsys):
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), "--until", "foresight"]) == 0
    result = json.loads((runs / task_copy.name / "result.json").read_text())
    assert result["stages"]["register_goal"]["status"] == "not_run"
    assert not (runs / task_copy.name / "register_goal").exists()
    assert main(["run", str(task_copy), "--runs", str(runs), "--until", "bogus"]) == 2


def test_partial_config_changes_only_its_key_and_the_cache(task_copy, tmp_path, prefect_harness, capsys):
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), *UNTIL]) == 0
    user = tmp_path / "user.yaml"
    user.write_text("register_goal:\n  features: orb\n  min_inliers: 10\n")
    assert main(["run", str(task_copy), "--runs", str(runs), "--config", str(user), *UNTIL]) == 0
    run_dir = runs / task_copy.name
    # foresight registers each candidate to check it, so the register_goal section is in its key too.
    assert _stages(run_dir) == {"load_task": "cached", "foresight": "completed", "register_goal": "completed"}
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["register_goal"]["features"] == "orb" and cfg["register_goal"]["ratio"] == 0.75
    user.write_text("register_goal:\n  featurs: orb\n")
    assert main(["run", str(task_copy), "--runs", str(runs), "--config", str(user), *UNTIL]) == 2
    assert "register_goal.featurs" in capsys.readouterr().err


def _flaky(task, cfg):
    CALLS["flaky"] = CALLS.get("flaky", 0) + 1
    if CALLS["flaky"] < 3:
        raise TransientError("rate limited (simulated)")
    return GoalImage(rgb=task.scene_view.rgb, backend="test", prompt="", attempt=CALLS["flaky"], qa_passed=True,
                     qa_reason="ok")


def _bad_format(task_dir, cfg):
    CALLS["format"] = CALLS.get("format", 0) + 1
    raise TaskFormatError("task.yaml: field 'x': simulated")


def _fails_for_t1(goal, task, cfg):
    if "(t1)" in task.instruction:
        raise PlanningFailed("no path (simulated)")
    return goal


register_pipeline(Pipeline("test_late_failure", (
    Stage("load_task", load_task, inputs=(SOURCE,), config=("load_task",), version="1"),
    Stage("foresight", _flaky, inputs=("load_task",), config=("foresight",), version="late-1"),
    Stage("register_goal", _fails_for_t1, inputs=("foresight", "load_task"), config=("register_goal",),
          version="late-1"),
)))
register_pipeline(Pipeline("test_retry", (
    Stage("load_task", load_task, inputs=(SOURCE,), config=("load_task",), version="1"),
    Stage("foresight", _flaky, inputs=("load_task",), config=("foresight",), version="flaky-1"),
)))
register_pipeline(Pipeline("test_format", (
    Stage("load_task", _bad_format, inputs=(SOURCE,), config=("load_task",), version="bad-1"),
)))


def test_transient_error_is_retried(task_copy, tmp_path, prefect_harness):
    CALLS.clear()
    r = place_flow(str(task_copy), str(tmp_path / "run"), _config(retries=3), pipeline="test_retry")
    assert r["exit_code"] == 0 and CALLS["flaky"] == 3
    CALLS.clear()
    r = place_flow(str(task_copy), str(tmp_path / "run2"), _config(retries=1), pipeline="test_retry",
                   refresh_from="foresight")
    assert CALLS["flaky"] == 2 and r["failed_stage"] == "foresight" and r["exit_code"] == 1
    assert "rate limited" in r["error"]
    saved = json.loads((tmp_path / "run2" / "result.json").read_text())
    assert saved["failed_stage"] == "foresight" and saved["stages"]["load_task"]["status"] == "cached"


def test_a_failed_sweep_tasks_completed_stages_are_cached_for_its_rerun(task_copy, tmp_path, prefect_harness):
    from prefect.task_runners import ThreadPoolTaskRunner

    from flows.sweep import sweep_flow

    tasks = []
    for name in ("t0", "t1"):  # t1 fails at its last stage
        shutil.copytree(task_copy, tmp_path / "ds" / name)
        spec = tmp_path / "ds" / name / "task.yaml"
        spec.write_text(spec.read_text().replace("on the table", f"on the table ({name})"))
        tasks.append(str(tmp_path / "ds" / name))
    CALLS["flaky"] = 10  # _flaky succeeds at once
    for runs in ("a", "b"):
        sweep_flow.with_options(task_runner=ThreadPoolTaskRunner(max_workers=2))(
            tasks, [str(tmp_path / runs / "t0"), str(tmp_path / runs / "t1")], _config(), None, "test_late_failure")
    assert _stages(tmp_path / "b" / "t1") == {"load_task": "cached", "foresight": "cached", "register_goal": "failed"}
    assert set(_stages(tmp_path / "b" / "t0").values()) == {"cached"}


def test_task_format_error_is_not_retried(task_copy, tmp_path, prefect_harness):
    CALLS.clear()
    r = place_flow(str(task_copy), str(tmp_path / "run"), _config(retries=3), pipeline="test_format")
    assert CALLS["format"] == 1 and r["exit_code"] == 2
    assert not (tmp_path / "run").exists()


def test_results_are_json_references_not_pickles(task_copy, tmp_path, prefect_harness):
    import os
    from pathlib import Path

    place_flow(str(task_copy), str(tmp_path / "run"), _config(), until=UNTIL[1])
    storage = Path(os.environ["PREFECT_HOME"]) / "storage"
    files = [p for p in storage.rglob("*") if p.is_file()]
    assert files
    for p in files:
        record = json.loads(p.read_text())  # every persisted Prefect result is JSON
        assert record["metadata"]["serializer"]["type"] == "json"


def test_registered_goal_recovers_editor_crop(task_copy, tmp_path, prefect_harness):
    r = place_flow(str(task_copy), str(tmp_path / "run"), _config(), until=UNTIL[1])
    from artifacts.store import load_artifact

    reg = load_artifact(tmp_path / "run" / "register_goal")
    # The toy editor cropped 3% / 2% off and scaled by 1.05 x 1.02 (tasks/bench/toy.py).
    H = reg.H_scene_goal / reg.H_scene_goal[2, 2]
    np.testing.assert_allclose([H[0, 0], H[1, 1]], [1 / 1.05, 1 / 1.02], atol=0.01)
    assert r["exit_code"] == 0 and reg.n_inliers >= 25
