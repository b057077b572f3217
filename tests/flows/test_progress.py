"""A sweep's progress from its runs folders: each task's state and the live panel's figures."""

import io
import json
import time

from flows.progress import SweepProgress, task_state
from flows.stage_names import STAGE_ORDER

STAGES = list(STAGE_ORDER)


def _stage(run, name):
    (run / name).mkdir(parents=True, exist_ok=True)
    (run / name / "artifact.json").write_text("{}")


def _result(run, exit_code, statuses, failed=None):
    run.mkdir(parents=True, exist_ok=True)
    (run / "result.json").write_text(json.dumps({
        "exit_code": exit_code, "failed_stage": failed, "error": "why" if failed else None,
        "stages": {s: {"status": st, "seconds": 0.5} for s, st in statuses.items()}}))


def test_task_states_from_the_folders(tmp_path):
    old = tmp_path / "old"
    _stage(old, "load_task")  # written before the sweep began: not this sweep's
    since = time.time() + 1e-3
    time.sleep(0.01)
    running, done, failed = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    _stage(running, "load_task")
    _stage(running, "foresight")
    _result(done, 0, {"load_task": "cached", "foresight": "cached", "execute": "not_run"})
    _result(failed, 1, {"load_task": "completed", "foresight": "failed"}, failed="foresight")
    assert task_state(old, since, STAGES)["state"] == "waiting"
    assert task_state(running, since, STAGES) == {"state": "running", "stage": "register_goal"}
    d = task_state(done, since, STAGES)
    assert d["state"] == "done" and d["cached"] and d["seconds"] == 1.0
    f = task_state(failed, since, STAGES)
    assert f["state"] == "failed" and f["stage"] == "foresight" and not f["cached"]


def test_lines_once_per_finished_task_and_the_live_panel(tmp_path):
    runs = [tmp_path / n for n in ("a", "b", "c")]
    out = io.StringIO()
    p = SweepProgress(runs, STAGES, live=False, out=out)
    _stage(runs[0], "load_task")
    _result(runs[1], 1, {"load_task": "failed"}, failed="load_task")
    p.poll()
    p.poll()
    assert out.getvalue().splitlines() == ["[1/3] b failed at load_task: why (0.5 s)"]
    from rich.console import Console

    con = Console(file=io.StringIO(), width=200)
    con.print(p.render(p.poll()))
    text = con.file.getvalue()
    assert "1/3 ended, 0 ok, 1 failed" in text and "a" in text and "foresight" in text
