"""The error budget: the placement re-run with the true goal mask and depth rendered at the depicted pose."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.geometry import inv_T, transform_points
from tasks.bench.error_budget import VARIANTS, TrueGoal, budget_task, main, render_true_goal, summarise
from tasks.bench.scoring import T_world_obj_grip_true, grounding_error_cm, load_ground_truth, load_record
from tasks.lift_clouds import lift_masked
from tasks.sim.objects import get_object, sample_surface_points


@pytest.fixture(scope="module")
def placed(small_bench):
    """(task folder, stage outputs up to place_object, config) of the small benchmark's first task whose
    first goal image is good."""
    from flows.pipeline import DEFAULT
    from tasks.config import load_config

    out, index = small_bench
    d = next(out / t["id"] for t in index["tasks"]
             if load_record(out / t["id"])["candidates"][0]["outcome"] == "success")
    cfg = load_config()
    arts = DEFAULT.run_plain(d, cfg, until="place_object")
    assert load_record(d)["candidates"][arts["foresight"].attempt]["outcome"] == "success"
    return d, arts, cfg


def test_true_goal_render_is_the_depicted_object_on_the_scene_pixel_grid(placed):
    d, arts, _ = placed
    task, cand = arts["load_task"], arts["foresight"].attempt
    truth = render_true_goal(d, cand, task.width, task.height)
    goal = arts["segment"].goal_mask
    iou = (truth.mask & goal).sum() / (truth.mask | goal).sum()
    assert iou > 0.5, iou  # the pipeline's mask of a good goal image sits on the rendered truth
    rec = load_record(d)["candidates"][cand]
    gt = load_ground_truth(d)
    S = sample_surface_points(get_object(gt.object), 3000, np.random.default_rng(0)) * rec["scale"]
    S = transform_points(np.asarray(rec["T_world_obj_depicted"]), S)
    P = lift_masked(truth.depth, task.K, task.scene_view.T_world_cam, truth.mask)
    dist = np.linalg.norm(P[:, None, :] - S[None, ::3, :], axis=2).min(axis=1)
    assert np.median(dist) < 0.004, np.median(dist)  # the true depth lies on the drawn object's surface


def test_pipeline_variant_reproduces_the_scored_grounding_error(placed):
    d, arts, cfg = placed
    row = budget_task(d, arts, cfg, arts["foresight"].attempt)
    assert set(row) == set(VARIANTS)
    pl, gt, rec = arts["place_object"], load_ground_truth(d), load_record(d)
    T_motion = pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip)
    scored = grounding_error_cm(T_motion, gt, rec, arts["foresight"].attempt)
    assert row["pipeline"]["error_cm"] == pytest.approx(scored, abs=1e-9)
    # The split along / across the line of sight is of the error's horizontal part.
    T = T_motion @ T_world_obj_grip_true(gt)
    T_dep = np.asarray(rec["candidates"][arts["foresight"].attempt]["T_world_obj_depicted"])
    e_xy = 100 * ((T[:3, :3] - T_dep[:3, :3]) @ gt.true_centroid_obj + T[:3, 3] - T_dep[:3, 3])[:2]
    e = row["pipeline"]
    assert np.hypot(e["along_cm"], e["across_cm"]) == pytest.approx(np.linalg.norm(e_xy), abs=1e-9)
    for v in VARIANTS[1:]:  # every variant re-ran the placement on a good goal image
        assert "error_cm" in row[v] and np.isfinite(row[v]["error_cm"]), row[v]
    text = summarise([{"task_id": "t", "class": "tabletop", **row}])
    assert all(v in text for v in VARIANTS) and "overall" in text


def test_a_variant_whose_stage_fails_is_reported_not_raised(placed):
    d, arts, cfg = placed
    task = arts["load_task"]
    shape = (task.height, task.width)
    empty = TrueGoal(depth=np.zeros(shape, np.float32), mask=np.zeros(shape, bool))
    row = budget_task(d, arts, cfg, arts["foresight"].attempt, truth=empty)
    assert "error_cm" in row["pipeline"]
    for v in ("true_mask", "true_depth", "true_both"):
        assert row[v]["failed"].startswith("lift_clouds: SegmentationFailed"), row[v]
    assert "clean_object" not in row and "clean_sensor" not in row  # no clean views were rendered


def test_clean_views_are_the_stored_views_without_the_sensor_model(placed):
    import cv2

    d, arts, _ = placed
    task = arts["load_task"]
    truth = render_true_goal(d, arts["foresight"].attempt, task.width, task.height)
    obj_mask = cv2.imread(str(d / "sim" / "obj_mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert (truth.obj_depth[obj_mask] > 0).all()  # a perfect sensor: no hole on the object
    for clean, stored in ((truth.obj_depth, task.object_view.depth), (truth.scene_depth, task.scene_view.depth)):
        both = (clean > 0) & (stored > 0)
        assert both.mean() > 0.5
        assert np.median(np.abs(clean[both] - stored[both])) < 0.01  # the same view, less the noise


def test_command_line_refuses_a_folder_without_runs(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "no run with a successful goal image" in capsys.readouterr().err
    assert main([str(tmp_path / "missing")]) == 2
