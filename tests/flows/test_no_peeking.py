"""[W] no peeking: without ground_truth and sim/record.json every pipeline artifact is byte-identical."""

import shutil

import yaml

from flows.pipeline import DEFAULT
from flows.place import place_flow
from tasks.config import load_config


def test_artifacts_identical_without_ground_truth(small_bench, tmp_path, prefect_harness):
    out, index = small_bench
    task = tmp_path / "task"
    shutil.copytree(out / index["tasks"][0]["id"], task)
    cfg = load_config().model_dump(mode="json")
    # Through place_object: OMPL's sampler cannot be re-seeded within one process, so a planned (not
    # straight-line) seed path differs between two runs in the same process whatever they read.
    full = place_flow(str(task), str(tmp_path / "runs_full" / "t"), cfg, until="place_object",
                      refresh_from="load_task")
    spec = yaml.safe_load((task / "task.yaml").read_text())
    spec.pop("ground_truth")
    (task / "task.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    (task / "sim" / "record.json").unlink()
    # Recompute every stage (no cache), so identical bytes mean the stages never read the truth.
    bare = place_flow(str(task), str(tmp_path / "runs_bare" / "t"), cfg, until="place_object",
                      refresh_from="load_task")
    ran = [n for n, st in full["stages"].items() if st["status"] == "completed"]
    assert ran and [n for n, st in bare["stages"].items() if st["status"] == "completed"] == ran
    assert full["class"] is not None and bare["class"] is None  # the scorer did see the truth, the stages not
    for stage in ran:
        for name in ("artifact.json", "arrays.npz"):
            a = (tmp_path / "runs_full" / "t" / stage / name).read_bytes()
            b = (tmp_path / "runs_bare" / "t" / stage / name).read_bytes()
            assert a == b, f"{stage}/{name} differs"
    assert set(ran) <= set(DEFAULT.names())
