"""The flow timing benchmark refuses a folder it cannot time, with exit status 2 and the folder named."""

from tasks.bench.flow_timing import main


def test_flow_timing_names_a_missing_or_empty_runs_folder(tmp_path, capsys):
    assert main([str(tmp_path / "nope")]) == 2
    assert "nope: not a folder" in capsys.readouterr().err
    (tmp_path / "t000" / "seed_path").mkdir(parents=True)  # a run that stopped before refine_flow
    assert main([str(tmp_path)]) == 2
    assert "no task folder there reached refine_flow" in capsys.readouterr().err
