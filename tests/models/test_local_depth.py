"""Depth Anything (``estimate_depth.backend: depth_anything``) on a tiny randomly initialised model loaded from
its folder (nothing downloaded), and a task's own relative ``goal_depth`` file, which may hold any finite value
(``load_task``)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from local_models_support import H, W, _depth_anything, _rgb

from tasks.config import EstimateDepthConfig, ForesightConfig, LoadTaskConfig
from tasks.errors import TaskFormatError

# -- Depth Anything ------------------------------------------------------------------------------------------


def test_depth_anything_relative_is_inverse_depth_on_the_goal_images_grid(da_relative):
    from tasks.models.depth import estimate_depth_anything

    depth, kind = estimate_depth_anything(_rgb(), EstimateDepthConfig(weights=da_relative, device="cpu"))
    assert kind == "relative_inverse"
    assert depth.shape == (H, W) and depth.dtype == np.float32 and np.isfinite(depth).all() and (depth > 0).any()


def test_depth_anything_metric_scales_by_the_focal_length_and_builds_a_missing_processor(tmp_path):
    from tasks.models.depth import estimate_depth_anything

    folder = _depth_anything(tmp_path / "da-metric", kind="metric", processor=False)
    assert not (tmp_path / "da-metric" / "preprocessor_config.json").exists()
    cfg = EstimateDepthConfig(weights=folder, variant="metric", device="cpu")
    plain, kind = estimate_depth_anything(_rgb(1, 40, 70), cfg)
    assert kind == "metric" and plain.shape == (40, 70) and np.isfinite(plain).all() and (plain > 0).all()
    scaled, _ = estimate_depth_anything(_rgb(1, 40, 70), cfg.model_copy(update={"reference_focal_px": 300.0}),
                                        f_px=600.0)
    np.testing.assert_allclose(scaled, 2 * plain, rtol=1e-5)
    with pytest.raises(Exception, match="is a metric model but estimate_depth.variant is 'relative'"):
        estimate_depth_anything(_rgb(), cfg.model_copy(update={"variant": "relative"}))


def test_estimate_depth_stage_runs_depth_anything_on_any_goal_image_and_warps_it(da_relative, toy_registered):
    from artifacts.grounding import EstimatedDepth
    from tasks.estimate_depth import estimate_depth

    task, goal, reg = toy_registered
    goal = type(goal)(**{**goal.__dict__, "backend": "gemini"})  # whatever editor made it
    cfg = EstimateDepthConfig(backend="depth_anything", weights=da_relative, device="cpu")
    out = estimate_depth(reg, goal, task, cfg)
    assert isinstance(out, EstimatedDepth) and out.backend == "depth_anything" and out.kind == "relative_inverse"
    assert out.depth_est.shape == (task.height, task.width) == out.valid.shape
    assert out.valid.mean() > 0.5 and not (out.valid & ~reg.valid).any()
    assert np.isfinite(out.depth_est).all() and (out.depth_est[out.valid] != 0).all()
    # auto picks it when the task has no goal_depth nor sim candidates and weights are given
    auto = estimate_depth(reg, goal, task, EstimateDepthConfig(weights=da_relative, device="cpu"))
    np.testing.assert_array_equal(auto.depth_est, out.depth_est)


def test_the_goal_images_focal_length_follows_the_registrations_scale():
    from artifacts.grounding import GoalRegistration
    from tasks.estimate_depth import goal_focal_px
    from tests.tasks.synth import tiny_task

    task = tiny_task()  # f = 60 px
    H = np.array([[2.0, 0, 3], [0, 2.0, 1], [0, 0, 1]])  # the goal image at half the scene's resolution
    reg = GoalRegistration(H_scene_goal=H, model="similarity", rgb=np.zeros((60, 80, 3), np.uint8),
                           valid=np.ones((60, 80), bool), n_matches=0, n_inliers=0, reproj_error_px=0.0)
    assert goal_focal_px(reg, task, (30, 40)) == pytest.approx(30.0)


@pytest.mark.parametrize("weights, message", [(None, "estimate_depth.weights is not set"),
                                              ("missing", "does not exist"), ("file", "is not a folder"),
                                              ("empty", "holds no config.json")])
def test_a_missing_depth_weights_folder_is_one_clear_line(weights, message, tmp_path, toy_registered):
    from tasks.estimate_depth import DepthEstimationFailed, estimate_depth

    (tmp_path / "file").write_text("x")
    (tmp_path / "empty").mkdir()
    task, goal, reg = toy_registered
    path = None if weights is None else str(tmp_path / weights)
    with pytest.raises(DepthEstimationFailed, match=message) as e:
        estimate_depth(reg, goal, task, EstimateDepthConfig(backend="depth_anything", weights=path))
    assert "\n" not in str(e.value)


# -- load_task: a relative goal_depth ------------------------------------------------------------------------


def _with_goal_depth(task, values, kind):
    """Give the task folder a goal_depth.npy (``values(h, w)`` on the goal image's grid) of ``kind``; returns
    a function that loads the task."""
    import cv2

    from tasks.load_task import load_task

    spec = yaml.safe_load((task / "task.yaml").read_text())
    h, w = cv2.imread(str(task / spec["goal_image"])).shape[:2]
    np.save(task / "goal_depth.npy", values(h, w))
    spec.update(goal_depth="goal_depth.npy", goal_depth_kind=kind)
    (task / "task.yaml").write_text(yaml.safe_dump(spec))
    return lambda: load_task(task, LoadTaskConfig())


def _ramp(lo, hi):
    return lambda h, w: np.linspace(lo, hi, h * w, dtype=np.float32).reshape(h, w)


@pytest.mark.parametrize("kind", ["relative", "relative_inverse"])
def test_a_relative_goal_depth_may_hold_any_finite_value_negative_ones_and_zero_included(task_copy, kind):
    loaded = _with_goal_depth(task_copy, _ramp(-3.0, 2.0), kind)()
    assert loaded.goal_depth_kind == kind
    assert loaded.goal_depth.min() == pytest.approx(-3.0) and loaded.goal_depth.max() == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_relative_goal_depth_with_a_non_finite_value_is_refused(task_copy, bad):
    def values(h, w):
        d = _ramp(-1.0, 1.0)(h, w)
        d[3, 4] = bad
        return d

    with pytest.raises(TaskFormatError, match="goal_depth.*1 non-finite values"):
        _with_goal_depth(task_copy, values, "relative_inverse")()


def test_a_metric_goal_depth_stays_positive_only(task_copy):
    with pytest.raises(TaskFormatError, match="negative depth values"):
        _with_goal_depth(task_copy, _ramp(-1.0, 2.0), "metric")()


def test_estimate_depth_keeps_a_relative_file_depths_zeros_and_negatives(task_copy, toy_task_dir):
    from tasks.config import RegisterGoalConfig
    from tasks.estimate_depth import estimate_depth
    from tasks.foresight import foresight
    from tasks.register_goal import register_goal

    task = _with_goal_depth(task_copy, _ramp(-1.0, 1.0), "relative")()
    goal = foresight(task, ForesightConfig())
    reg = register_goal(goal, task, RegisterGoalConfig())
    out = estimate_depth(reg, goal, task, EstimateDepthConfig())
    assert out.backend == "file" and (out.depth_est[out.valid] < 0).any()
    assert (out.valid == reg.valid).mean() > 0.99  # every covered pixel has an estimate, whatever its sign
