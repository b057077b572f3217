"""scores_of_run: a run's scores are computed once per input (task folder, artifacts, failure, scorers)."""

import json

import flows.score
from artifacts.store import RunStore
from flows.score import SCORES_FILE, scores_of_run


def test_scores_are_reused_while_their_inputs_match_and_recomputed_when_one_changes(tmp_path, monkeypatch):
    calls = []

    def fake_score_run(task_dir, store, refs, failure=None):
        calls.append(dict(refs))
        return {"cpe_cm": float(len(calls))}

    monkeypatch.setattr(flows.score, "score_run", fake_score_run)
    store = RunStore(tmp_path / "run")
    store.run_dir.mkdir()
    refs = {"load_task": {"hash": "a"}, "place_object": {"hash": "b"}}
    assert scores_of_run(tmp_path, store, refs, None, "task1") == {"cpe_cm": 1.0}
    assert scores_of_run(tmp_path, store, refs, None, "task1") == {"cpe_cm": 1.0} and len(calls) == 1
    changed = {**refs, "place_object": {"hash": "c"}}  # a recomputed stage with another result
    assert scores_of_run(tmp_path, store, changed, None, "task1") == {"cpe_cm": 2.0}
    assert scores_of_run(tmp_path, store, changed, None, "task2")["cpe_cm"] == 3.0  # the task folder changed
    assert scores_of_run(tmp_path, store, changed, ("footprint", "x"), "task2")["cpe_cm"] == 4.0
    (store.run_dir / SCORES_FILE).write_text("{not json")  # a damaged memo is recomputed, not trusted
    assert scores_of_run(tmp_path, store, changed, ("footprint", "x"), "task2")["cpe_cm"] == 5.0
    assert json.loads((store.run_dir / SCORES_FILE).read_text())["scores"] == {"cpe_cm": 5.0}
