"""estimate_depth: backend choice and the nearest-neighbour warp onto the scene grid."""

import numpy as np
import pytest

from artifacts.grounding import GoalImage, GoalRegistration
from artifacts.inputs import SimCandidate
from tasks.config import EstimateDepthConfig
from tasks.estimate_depth import DepthEstimationFailed, estimate_depth
from tests.tasks.synth import tiny_task


def _goal(backend, attempt=0, shape=(60, 80)):
    return GoalImage(rgb=np.zeros(shape + (3,), np.uint8), backend=backend, prompt="", attempt=attempt, qa_passed=True,
                     qa_reason="ok")


def _reg(H, shape=(60, 80)):
    return GoalRegistration(H_scene_goal=H, model="homography", rgb=np.zeros(shape + (3,), np.uint8),
                            valid=np.ones(shape, bool), n_matches=0, n_inliers=0, reproj_error_px=0.0)


def test_file_backend_warps_with_registration():
    rng = np.random.default_rng(0)
    est = rng.uniform(0.2, 1.0, (60, 80)).astype(np.float32)
    task = tiny_task()
    task = type(task)(**{**task.__dict__, "goal_image": np.zeros((60, 80, 3), np.uint8), "goal_depth": est,
                         "goal_depth_kind": "relative_inverse"})
    H = np.array([[1.0, 0, 5], [0, 1.0, 3], [0, 0, 1]])  # goal pixel (u, v) shows scene pixel (u + 5, v + 3)
    out = estimate_depth(_reg(H), _goal("file"), task, EstimateDepthConfig())
    assert out.backend == "file" and out.kind == "relative_inverse"
    np.testing.assert_array_equal(out.depth_est[3:, 5:], est[:-3, :-5])
    assert not out.valid[:3].any() and not out.valid[:, :5].any() and out.valid[3:, 5:].all()


def test_sim_backend_takes_the_goal_attempts_candidate():
    cands = [SimCandidate(image=np.zeros((60, 80, 3), np.uint8), depth_est=np.full((60, 80), v, np.float32),
                          depth_kind=k) for v, k in ((1.0, "relative"), (2.0, "metric"))]
    task = type(tiny_task())(**{**tiny_task().__dict__, "sim_candidates": cands})
    out = estimate_depth(_reg(np.eye(3)), _goal("sim", attempt=1), task, EstimateDepthConfig())
    assert out.backend == "sim" and out.kind == "metric" and np.all(out.depth_est == 2.0)


def test_no_depth_source_gives_the_empty_none_estimate_and_a_named_file_backend_fails():
    out = estimate_depth(_reg(np.eye(3)), _goal("file"), tiny_task(), EstimateDepthConfig())
    assert out.backend == "none" and out.kind == "none" and not out.valid.any()
    with pytest.raises(DepthEstimationFailed, match="no goal_depth"):
        estimate_depth(_reg(np.eye(3)), _goal("file"), tiny_task(), EstimateDepthConfig(backend="file"))
