import json
from dataclasses import replace

import numpy as np
import pytest

from artifacts import GoalImage, RunStore, TaskInputs, artifact_hash, load_artifact, save_artifact
from artifacts.record import npz_bytes, to_record
from tasks.load_task import load_task


@pytest.fixture(scope="module")
def inputs(toy_task_dir):
    return load_task(toy_task_dir)


def test_round_trip_nested_artifact(inputs, tmp_path):
    ref = save_artifact(inputs, tmp_path / "load_task", "load_task")
    back = load_artifact(tmp_path / "load_task")
    assert isinstance(back, TaskInputs)
    assert artifact_hash(back) == ref.hash == artifact_hash(inputs)
    np.testing.assert_array_equal(back.scene_view.depth, inputs.scene_view.depth)
    assert back.scene_view.depth.dtype == np.float32
    assert back.object_view.mask is None and back.sim_candidates == []
    assert back.gripper.joint_angles.tolist() == inputs.gripper.joint_angles.tolist()
    assert (tmp_path / "load_task" / "preview_scene_rgb.png").is_file()


def test_hash_depends_on_content_only(inputs):
    h = artifact_hash(inputs)
    assert artifact_hash(replace(inputs)) == h
    assert artifact_hash(replace(inputs, instruction=inputs.instruction + "!")) != h
    depth = inputs.scene_view.depth.copy()
    depth[0, 0] += 0.001
    assert artifact_hash(replace(inputs, scene_view=replace(inputs.scene_view, depth=depth))) != h


def test_npz_bytes_are_deterministic(inputs):
    arrays, _ = to_record(inputs)
    assert npz_bytes(arrays) == npz_bytes(dict(reversed(list(arrays.items()))))


def test_tampering_is_detected(inputs, tmp_path):
    save_artifact(inputs, tmp_path / "a", "load_task")
    meta = json.loads((tmp_path / "a" / "artifact.json").read_text())
    meta["fields"]["instruction"] = "something else"
    (tmp_path / "a" / "artifact.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="hash mismatch"):
        load_artifact(tmp_path / "a")


def test_failed_write_leaves_previous_artifact_intact(inputs, tmp_path):
    good = GoalImage(rgb=np.zeros((4, 4, 3), np.uint8), backend="file", prompt="", attempt=0, qa_passed=True,
                     qa_reason="ok")
    ref = save_artifact(good, tmp_path / "foresight", "foresight")
    bad = replace(good, rgb=np.empty((2,), dtype=object))
    with pytest.raises(ValueError, match="object arrays"):
        save_artifact(bad, tmp_path / "foresight", "foresight")
    assert artifact_hash(load_artifact(tmp_path / "foresight")) == ref.hash
    assert [p.name for p in tmp_path.iterdir()] == ["foresight"]  # no temporary folders left


def test_run_store_adopts_artifact_from_another_run(inputs, tmp_path):
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    ref = a.save("load_task", inputs)
    local = b.adopt(ref)
    assert local.path == str(b.stage_dir("load_task")) and local.hash == ref.hash
    assert b.ref("load_task") == local
    (a.stage_dir("load_task") / "artifact.json").unlink()
    with pytest.raises(FileNotFoundError):
        RunStore(tmp_path / "c").adopt(ref)


def test_no_pickle_in_stored_files(inputs, tmp_path):
    save_artifact(inputs, tmp_path / "x", "load_task")
    with np.load(tmp_path / "x" / "arrays.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
