"""feasibility: the AM's own model at the true goal; clear on a table, blocked when the margin is huge."""

import json

from tasks.bench.feasibility import check_task, main


def test_tabletop_goal_is_feasible_and_a_huge_margin_blocks_it(small_bench):
    out, _ = small_bench
    table = next(p for p in sorted(out.iterdir()) if p.name.endswith("_tabletop"))
    f = check_task(table)
    assert f.feasible and f.turn_deg is not None
    blocked = check_task(table, clearance_m=0.8)  # everything within 0.8 m of the AM counts
    assert not blocked.feasible and blocked.turn_deg is None
    assert "am/" in blocked.blocked_by and "table" in blocked.blocked_by


def test_main_writes_each_task_and_refuses_bad_usage(small_bench, tmp_path, capsys):
    out, _ = small_bench
    assert main([str(out), str(tmp_path / "f.json")]) == 0
    res = json.loads((tmp_path / "f.json").read_text())
    assert len(res) == 4 and all(set(v) == {"feasible", "turn_deg", "blocked_by"} for v in res.values())
    assert "all: " in capsys.readouterr().out
    assert main([str(tmp_path / "missing")]) == 2
