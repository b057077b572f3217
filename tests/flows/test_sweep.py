"""Sweeps: every task runs, one failure does not stop the rest, the summary has the contract's keys."""

import json
from pathlib import Path

import yaml

from flows.cli import main
from flows.sweep import summarise
from tasks.bench.toy import write_toy_task

OVERALL_KEYS = {"foresight_success", "incorrect_placement", "hallucination", "placed_in_goal_region", "flow_success",
                "cpe_cm_mean", "cpe_cm_median", "cpe_cm_p95", "grounding_error_cm_mean", "placement_success",
                "failures"}


def test_sweep_survives_a_bad_task_and_writes_summary(tmp_path, prefect_harness, capsys):
    ds = tmp_path / "ds"
    for i in range(3):
        write_toy_task(ds / f"t{i}", seed=10 + i)
    spec = ds / "t1" / "task.yaml"
    spec.write_text(spec.read_text().replace("instruction: place the red box on the table", "instruction: ''"))
    out = tmp_path / "summary.json"
    assert main(["sweep", str(ds), "--summary", str(out), "--runs", str(tmp_path / "runs"), "--workers", "2",
                 "--until", "register_goal"]) == 0
    s = json.loads(out.read_text())
    assert s["n_tasks"] == 3 and set(s["overall"]) == OVERALL_KEYS
    assert s["overall"]["failures"] == {"load_task": 1}
    assert s["classes"]["tabletop"]["n"] == 2
    # The summary's timing section has the contract's shape (DESIGN.md section 6); its values are not judged.
    assert {"p50", "p95"} <= set(s["timing_s"]["register_goal"]) and isinstance(s["timing_s"]["wall"], float)
    assert json.loads((tmp_path / "runs" / "t2" / "result.json").read_text())["exit_code"] == 0
    # Not a terminal: one line per finished task, as it ends (flows/progress.py).
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("[")]
    assert len(lines) == 3 and {ln.split()[1] for ln in lines} == {"t0", "t1", "t2"}, lines
    assert any("t1 failed at load_task" in ln for ln in lines) and lines[-1].startswith("[3/3]")
    # --retry-failed reruns only the failed task.
    spec.write_text(spec.read_text().replace("instruction: ''", "instruction: place the red box on the table"))
    assert main(["sweep", str(ds), "--summary", str(out), "--runs", str(tmp_path / "runs"), "--retry-failed",
                 "--until", "register_goal"]) == 0
    assert json.loads(out.read_text())["overall"]["failures"] == {}
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("[")]
    assert len(lines) == 1 and lines[0].startswith("[1/1] t1 ok"), lines


def test_two_task_folders_of_one_name_are_refused_before_anything_runs(tmp_path, capsys):
    ds = tmp_path / "ds"
    for sub in ("a", "b"):
        write_toy_task(ds / sub / "t0", seed=1)
    out = tmp_path / "summary.json"
    assert main(["sweep", str(ds), "--summary", str(out), "--runs", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert "two task folders named 't0'" in err and str(ds / "a" / "t0") in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "runs").exists()


def test_summary_counts_failures_apart_from_cpe():
    results = [
        {"class": "shelf", "foresight_outcome": "success", "cpe_cm": 1.0, "stages": {}},
        {"class": "shelf", "foresight_outcome": "success", "cpe_cm": 3.0, "stages": {}},
        {"class": "shelf", "foresight_outcome": "hallucination", "failed_stage": "footprint", "stages": {}},
    ]
    s = summarise(results, 1.0)
    assert s["overall"]["cpe_cm_mean"] == 2.0 and s["overall"]["failures"] == {"footprint": 1}
    assert s["overall"]["foresight_success"] == 2 and s["overall"]["hallucination"] == 1
    assert s["classes"]["shelf"]["n"] == 3 and "tabletop" not in s["classes"]
    # A wrong goal image is a foresight failure and its CPE is left out even when the pipeline ran.
    s = summarise(results + [{"class": "shelf", "foresight_outcome": "incorrect_placement", "cpe_cm": 50.0,
                              "stages": {}}], 1.0)
    assert s["overall"]["cpe_cm_mean"] == 2.0 and s["overall"]["failures"] == {"footprint": 1, "foresight": 1}


def test_foresights_own_verdicts_count_where_the_benchmark_does_not_say():
    results = [  # a user's tasks: no benchmark outcome
        {"class": None, "foresight_outcome": None, "foresight_verdict": "ok", "cpe_cm": None,
         "foresight_rejected": {"hallucination": 2}, "stages": {}},
        {"class": None, "foresight_outcome": None, "foresight_verdict": "hallucination", "failed_stage": "foresight",
         "foresight_rejected": {"hallucination": 2, "unregistered": 1}, "stages": {}},
        {"class": None, "foresight_outcome": None, "foresight_verdict": "incorrect_placement",
         "failed_stage": "foresight", "foresight_rejected": {"incorrect_placement": 3}, "stages": {}},
        # the benchmark's truth wins over the verdict: the check passed a hallucination
        {"class": None, "foresight_outcome": "hallucination", "foresight_verdict": "ok", "stages": {}},
    ]
    o = summarise(results, 1.0)["overall"]
    assert (o["hallucination"], o["incorrect_placement"], o["foresight_success"]) == (2, 1, 0)
    assert o["failures"] == {"foresight": 3}


def test_deployment_file_points_at_a_real_flow():
    import importlib

    spec = yaml.safe_load((Path(__file__).parents[2] / "deployments" / "prefect.yaml").read_text())
    for d in spec["deployments"]:
        module, name = d["entrypoint"].split(":")
        fl = getattr(importlib.import_module(module.replace("/", ".").removesuffix(".py")), name)
        assert set(d["parameters"]) <= set(fl.parameters.properties)


def test_a_task_the_cache_holds_whole_is_not_sent_to_a_worker(tmp_path, prefect_harness, monkeypatch):
    import flows.sweep as sweep_mod

    ds = tmp_path / "ds"
    for i in range(2):
        write_toy_task(ds / f"t{i}", seed=20 + i)
    args = ["sweep", str(ds), "--summary", str(tmp_path / "s.json"), "--runs", str(tmp_path / "runs"),
            "--until", "register_goal", "--runner", "thread"]
    sent: list[str] = []
    submit = sweep_mod.place_one.submit
    monkeypatch.setattr(sweep_mod.place_one, "submit", lambda t, *a: sent.append(Path(t).name) or submit(t, *a))
    assert main(args) == 0 and sorted(sent) == ["t0", "t1"]
    first = json.loads((tmp_path / "runs" / "t1" / "result.json").read_text())
    sent.clear()
    assert main(args) == 0 and sent == []  # all cached: both read in the sweep's own process
    again = json.loads((tmp_path / "runs" / "t1" / "result.json").read_text())
    assert {s["status"] for s in again["stages"].values() if s["status"] != "not_run"} == {"cached"}
    assert {k: v for k, v in again.items() if k != "stages"} == {k: v for k, v in first.items() if k != "stages"}
    spec = ds / "t1" / "task.yaml"
    spec.write_text(spec.read_text().replace("place the red box on the table", "put the red box on the table"))
    assert main(args) == 0 and sent == ["t1"]  # its task folder changed: computed by a worker
