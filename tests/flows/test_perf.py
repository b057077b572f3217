"""``aeroplace bench perf --runs``: a sweep's orchestration overhead from its run folders (figures, not judged)."""

import json

import pytest

from flows.cli import main
from flows.perf import runs_overhead


def _result(path, stages):
    path.mkdir(parents=True)
    (path / "result.json").write_text(json.dumps({"stages": stages}))


def test_overhead_is_the_sweeps_seconds_over_the_stage_work(tmp_path, capsys):
    _result(tmp_path / "t0", {"load_task": {"status": "completed", "seconds": 1.2, "compute_s": 1.0},
                              "foresight": {"status": "cached", "seconds": 0.1},
                              "execute": {"status": "not_run", "seconds": 0.0}})
    _result(tmp_path / "t1", {"load_task": {"status": "completed", "seconds": 3.3, "compute_s": 3.0},
                              "foresight": {"status": "completed", "seconds": 2.5, "compute_s": 2.0},
                              "register_goal": {"status": "failed", "seconds": 0.7}})
    r = runs_overhead(tmp_path)
    lt, fs = r["stages"]["load_task"], r["stages"]["foresight"]
    assert (lt["n"], lt["cached"]) == (2, 0) and lt["overhead"] == pytest.approx(0.5 / 4.0)
    assert (fs["n"], fs["cached"], fs["cached_s"]) == (1, 1, 0.1) and fs["overhead"] == pytest.approx(0.25)
    rg = r["stages"]["register_goal"]
    assert (rg["failed"], rg["failed_s"], rg["n"], rg["overhead"]) == (1, 0.7, 0, None)  # no work figure to compare
    assert r["stages"]["execute"]["overhead"] is None  # never ran: no ratio
    assert r["total"]["overhead"] == pytest.approx((7.0 - 6.0) / 6.0)
    assert main(["bench", "perf", "--runs", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "load_task" in out and "12.5 %" in out and out.strip().splitlines()[-1].startswith("total")


def test_a_missing_runs_folder_is_a_usage_error(tmp_path, capsys):
    assert main(["bench", "perf", "--runs", str(tmp_path / "nope")]) == 2
    assert "no such runs folder" in capsys.readouterr().err
    assert main(["bench", "perf", "--runs", str(tmp_path)]) == 2
