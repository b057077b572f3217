"""The command line through execution: ``run --execute sim`` then ``execute RUN_DIR --target sim`` on a
benchmark task (it has a true world to fly in), and a target that is no MAVLink connection refused with exit 2."""

import json

from flows.cli import main


def test_run_with_execution_then_execute_again(small_bench, tmp_path, prefect_harness, capsys):
    out, index = small_bench
    task = out / next(t for t in index["tasks"] if t["class"] == "tabletop")["id"]
    runs = tmp_path / "runs"
    code = main(["run", str(task), "--runs", str(runs), "--execute", "sim"])
    run_dir = runs / task.name
    result = json.loads((run_dir / "result.json").read_text())
    assert code == result["exit_code"] == 0, result.get("error")
    assert result["stages"]["execute"]["status"] == "completed"
    assert isinstance(result["placement_success"], bool) and result["placement_reason"]
    assert (run_dir / "execute" / "flight.mp4").is_file() and (run_dir / "execute" / "flight.mcap").is_file()
    capsys.readouterr()
    # Executing the stored flow again recomputes only the execute stage and says where the record is.
    assert main(["execute", str(run_dir), "--target", "sim"]) == 0
    printed = capsys.readouterr().out
    assert "flight record:" in printed and str(run_dir / "execute" / "flight.mp4") in printed
    again = json.loads((run_dir / "result.json").read_text())
    assert again["placement_reason"] == result["placement_reason"]
    assert again["stages"]["execute"]["status"] == "completed"
    assert {again["stages"][s]["status"] for s in ("segment", "seed_path", "refine_flow")} == {"cached"}
    # A target that is no MAVLink connection is bad input (exit 2) before anything is sent.
    assert main(["execute", str(run_dir), "--target", "warp://127.0.0.1:14540"]) == 2
    assert "not a MAVLink connection" in capsys.readouterr().err
