"""Every bad input a user can give: exit 2 from the command line, one line naming file and field, no run folder."""

import json

import cv2
import numpy as np
import pytest
import yaml

from flows.cli import main
from tasks.errors import TaskFormatError
from tasks.load_task import load_task


def _edit(task, **changes):
    spec = yaml.safe_load((task / "task.yaml").read_text())
    for dotted, value in changes.items():
        node = spec
        *path, last = dotted.split("__")
        for p in path:
            node = node[p]
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    (task / "task.yaml").write_text(yaml.safe_dump(spec))


def _mm(d):
    return np.round(d * 1000).astype(np.uint16)


def _bad_rotation():
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, 1.0, -1.0])
    return T.tolist()


def _shear():
    T = np.eye(4)
    T[0, 1] = 0.3
    return T.tolist()


CASES = {
    "missing_file": (lambda t: (t / "scene_rgb.png").unlink(), "scene_view.rgb", "not found"),
    "unreadable_image": (lambda t: (t / "obj_rgb.png").write_bytes(b"not a png"), "object_view.rgb", "unreadable"),
    "size_mismatch": (lambda t: cv2.imwrite(str(t / "scene_depth.png"), np.full((100, 100), 1000, np.uint16)),
                      "scene_view.depth", "!= rgb size"),
    "grayscale": (lambda t: cv2.imwrite(str(t / "obj_rgb.png"), np.full((240, 320), 90, np.uint8)),
                  "object_view.rgb", "grayscale"),
    "depth_all_zero": (lambda t: cv2.imwrite(str(t / "obj_depth.png"), np.zeros((240, 320), np.uint16)),
                       "object_view.depth", "all zero"),
    "depth_8bit": (lambda t: cv2.imwrite(str(t / "obj_depth.png"), np.full((240, 320), 9, np.uint8)),
                   "object_view.depth", "16-bit"),
    "depth_nan_npy": (lambda t: (np.save(t / "d.npy", np.full((240, 320), np.nan, np.float32)),
                                 _edit(t, object_view__depth="d.npy")), "object_view.depth", "all zero or NaN"),
    "depth_negative_npy": (lambda t: (np.save(t / "d.npy", -np.ones((240, 320), np.float32)),
                                      _edit(t, object_view__depth="d.npy")), "object_view.depth", "negative"),
    "wrong_depth_scale": (lambda t: _edit(t, depth_scale=1.0), "depth_scale", "wrong depth_scale"),
    "bad_depth_scale_value": (lambda t: _edit(t, depth_scale=-0.001), "depth_scale", "positive"),
    "missing_depth_scale": (lambda t: _edit(t, depth_scale=None), "depth_scale", "missing"),
    "K_not_3x3": (lambda t: _edit(t, K=[[1, 0], [0, 1]]), "K", "shape"),
    "K_negative_focal": (lambda t: _edit(t, K=[[-200.0, 0, 160], [0, 200.0, 120], [0, 0, 1]]), "K", "positive"),
    "K_inconsistent": (lambda t: _edit(t, K=[[288.0, 0, 640], [0, 288.0, 480], [0, 0, 1]]), "K", "does not fit"),
    "T_not_rotation": (lambda t: _edit(t, scene_view__T_world_cam=_bad_rotation()), "scene_view.T_world_cam",
                       "determinant"),
    "T_sheared": (lambda t: _edit(t, gripper__T_world_ee_grasp=_shear()), "gripper.T_world_ee_grasp", "orthonormal"),
    "T_bottom_row": (lambda t: _edit(t, gripper__T_world_base=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                                                                [0, 0, 1, 1]]), "gripper.T_world_base", "bottom row"),
    "unknown_robot": (lambda t: _edit(t, robot="hexacopter9000"), "robot", "unknown robot"),
    "empty_instruction": (lambda t: _edit(t, instruction="   "), "instruction", "empty"),
    "joint_count": (lambda t: _edit(t, gripper__joint_angles=[0.1, 0.2]), "gripper.joint_angles", "expected 3"),
    "missing_field": (lambda t: _edit(t, scene_view__T_world_cam=None), "scene_view.T_world_cam", "missing"),
    "goal_point_outside": (lambda t: _edit(t, goal_point=[320, 10]), "goal_point", "outside the 320x240"),
    "goal_point_not_a_pixel": (lambda t: _edit(t, goal_point=[3]), "goal_point", r"must be a pixel \[u, v\]"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exit_2_names_file_and_field(case, task_copy, tmp_path, capsys, prefect_harness):
    breaker, field, words = CASES[case]
    breaker(task_copy)
    with pytest.raises(TaskFormatError, match=words) as exc:
        load_task(task_copy)
    msg = str(exc.value)
    assert f"field '{field}'" in msg and "\n" not in msg
    assert str(task_copy) in msg  # names the file
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: load_task: ") and f"'{field}'" in err[0]
    assert not (runs / task_copy.name).exists()  # nothing half-written


def test_rgba_is_converted_and_npy_depth_accepted(task_copy):
    rgb = cv2.imread(str(task_copy / "obj_rgb.png"))
    cv2.imwrite(str(task_copy / "obj_rgb.png"), np.dstack([rgb, np.full(rgb.shape[:2], 128, np.uint8)]))
    depth_m = cv2.imread(str(task_copy / "scene_depth.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000
    np.save(task_copy / "scene_depth.npy", depth_m)
    _edit(task_copy, scene_view__depth="scene_depth.npy")
    t = load_task(task_copy)
    assert t.object_view.rgb.shape == (240, 320, 3)
    np.testing.assert_array_equal(t.object_view.rgb, rgb[..., ::-1])
    np.testing.assert_allclose(t.scene_view.depth, depth_m)


def test_open3d_intrinsics_json(task_copy):
    spec = yaml.safe_load((task_copy / "task.yaml").read_text())
    K = np.array(spec["K"])
    (task_copy / "intrinsics.json").write_text(json.dumps(
        {"width": 320, "height": 240, "intrinsic_matrix": K.T.reshape(-1).tolist()}))  # column-major
    _edit(task_copy, K="intrinsics.json", width=None, height=None)
    t = load_task(task_copy)
    np.testing.assert_allclose(t.K, K)
    assert (t.width, t.height) == (320, 240)


def test_user_mask_is_loaded(task_copy):
    m = np.zeros((240, 320), np.uint8)
    m[100:140, 150:170] = 255
    cv2.imwrite(str(task_copy / "obj_mask.png"), m)
    _edit(task_copy, object_view__mask="obj_mask.png")
    t = load_task(task_copy)
    assert t.object_view.mask.sum() == 40 * 20


def test_ground_truth_is_not_read(task_copy):
    from artifacts import artifact_hash

    before = artifact_hash(load_task(task_copy))
    _edit(task_copy, ground_truth=None)
    assert artifact_hash(load_task(task_copy)) == before


def test_robot_config_is_part_of_the_input_hash(task_copy, tmp_path, monkeypatch):
    """Stages read kinematics and limits from configs/robot: editing that file must invalidate the caches."""
    import shutil

    import tasks.load_task as lt
    from artifacts import artifact_hash
    from tasks.robot import robot_config_path

    robot_file = tmp_path / "tarot650.yaml"
    shutil.copy(robot_config_path("tarot650"), robot_file)
    monkeypatch.setattr(lt, "robot_config_path", lambda name: robot_file)
    h_folder, h_inputs = lt.task_folder_hash(task_copy), artifact_hash(load_task(task_copy))
    robot_file.write_text(robot_file.read_text().replace("max_speed_mps: 0.4", "max_speed_mps: 0.3"))
    assert lt.task_folder_hash(task_copy) != h_folder
    assert artifact_hash(load_task(task_copy)) != h_inputs
