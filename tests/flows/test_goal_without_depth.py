"""A user's task folder holding a goal image and no goal depth, or a clicked goal point, runs to the end."""

import json

import numpy as np
import yaml

from artifacts.geometry import inv_T, pixels_from_points, transform_points
from artifacts.store import RunStore
from flows.cli import main


def _placed_xy(run_dir) -> tuple[np.ndarray, object]:
    """The centre of the rectangle under the placed object (for the toy's box: its true centre), world xy, and
    the Placement."""
    import cv2

    pl = RunStore(run_dir).load("place_object")
    (cx, cy), _, _ = cv2.minAreaRect(pl.P_obj_goal[:, :2].astype(np.float32))
    return np.array([cx, cy]), pl


def test_a_task_with_only_a_goal_image_runs_aeroplace_run_to_the_end(task_copy, tmp_path, prefect_harness):
    spec = yaml.safe_load((task_copy / "task.yaml").read_text())
    assert "goal_image" in spec and "goal_depth" not in spec and not (task_copy / "sim").exists()
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs)]) == 0
    run_dir = runs / task_copy.name
    result = json.loads((run_dir / "result.json").read_text())
    assert {k: v["status"] for k, v in result["stages"].items()} == {
        **{k: "completed" for k in ("load_task", "foresight", "register_goal", "segment", "estimate_depth",
                                    "align_depth", "lift_clouds", "footprint", "place_object", "seed_path",
                                    "refine_flow")}, "execute": "not_run"}
    assert RunStore(run_dir).load("estimate_depth").backend == "none"
    xy, pl = _placed_xy(run_dir)
    assert pl.path == "mask"
    truth = np.array(spec["ground_truth"]["T_world_obj_goal"])[:2, 3]
    assert np.linalg.norm(xy - truth) < 0.015, (xy, truth)


def test_goal_point_on_the_command_line_places_without_a_goal_image(task_copy, tmp_path, prefect_harness):
    spec = yaml.safe_load((task_copy / "task.yaml").read_text())
    truth = np.array(spec["ground_truth"]["T_world_obj_goal"])[:3, 3]
    T_world_cam = np.array(spec["scene_view"]["T_world_cam"])
    K = np.array(spec["K"])
    on_table = np.r_[truth[:2] + [0.03, -0.02], 0.75]  # a point of the table top (the toy's table is at 0.75 m)
    uv, _ = pixels_from_points(transform_points(inv_T(T_world_cam), on_table[None]), K)
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), "--until", "place_object",
                 "--goal-point", f"{uv[0, 0]:.2f}", f"{uv[0, 1]:.2f}"]) == 0
    run_dir = runs / task_copy.name
    assert RunStore(run_dir).load("foresight").backend == "goal_point"
    xy, pl = _placed_xy(run_dir)
    assert pl.path == "goal_point" and abs(pl.support_height_m - 0.75) < 0.005
    assert np.linalg.norm(xy - on_table[:2]) < 0.01


def test_flying_a_user_task_in_the_simulator_says_it_needs_a_true_world(task_copy, tmp_path, prefect_harness, capsys):
    runs = tmp_path / "runs"
    assert main(["run", str(task_copy), "--runs", str(runs), "--execute", "sim"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: execute: ") and "sim/world.json not found" in err[0]
    assert (runs / task_copy.name / "refine_flow").is_dir()  # the run up to the flight is kept
