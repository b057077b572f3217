"""register_goal: a known map recovered; an unrelated image refused; matches on the changed region dropped."""

import cv2
import numpy as np
import pytest

from artifacts.grounding import GoalImage
from tasks.config import RegisterGoalConfig
from tasks.errors import RegistrationFailed
from tasks.register_goal import changed_at, register_goal
from tests.tasks.synth import tiny_task


def _texture(h: int, w: int, seed: int) -> np.ndarray:
    """A blotchy RGB texture with plenty of SIFT features."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (h // 8, w // 8, 3), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC), (3, 3), 0)


def _goal(scene: np.ndarray, H_goal_scene: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    return cv2.warpPerspective(scene, H_goal_scene, size, flags=cv2.INTER_LINEAR)


def _image(rgb: np.ndarray) -> GoalImage:
    return GoalImage(rgb=rgb, backend="file", prompt="", attempt=0, qa_passed=True, qa_reason="test")


H_GS = np.array([[1.05, 0.0, -12.0], [0.0, 1.02, -7.0], [0.0, 0.0, 1.0]])  # editor: crop and resize


def test_known_map_is_recovered_and_an_unrelated_image_refused():
    scene = _texture(240, 320, 0)
    task = tiny_task(scene_rgb=scene, scene_depth=np.ones((240, 320), np.float32))
    reg = register_goal(_image(_goal(scene, H_GS, (330, 240))), task, RegisterGoalConfig())
    H = reg.H_scene_goal / reg.H_scene_goal[2, 2]
    np.testing.assert_allclose(H, np.linalg.inv(H_GS), atol=0.01 * np.abs(np.linalg.inv(H_GS)).max())
    assert reg.n_inliers >= 25 and reg.reproj_error_px < 1.0
    with pytest.raises(RegistrationFailed, match="same scene|inliers"):
        register_goal(_image(_texture(240, 320, 1)), task, RegisterGoalConfig())


def test_matches_on_what_the_editor_changed_are_dropped_before_the_final_fit():
    """The 'placed object' is a patch of the scene's own texture pasted 2 px off and relit (SIFT does not
    mind the light), so its features match the scene within RANSAC's 3 px: the first fit keeps them.
    Where the warped goal differs from the scene they are dropped; the fit rests on the unchanged scene."""
    scene = _texture(240, 320, 0)
    task = tiny_task(scene_rgb=scene, scene_depth=np.ones((240, 320), np.float32))
    edited = scene.copy()
    edited[60:180, 100:260] = (0.4 * scene[62:182, 102:262] + 150).astype(np.uint8)  # a look-alike, 2 px off
    goal = _goal(edited, H_GS, (330, 240))
    cfg = RegisterGoalConfig()
    # The second pass's test itself: inside the pasted patch the warped goal differs, outside it does not.
    uv = np.stack(np.meshgrid(np.arange(5.0, 320, 10), np.arange(5.0, 240, 10)), -1).reshape(-1, 2)
    inside = (uv[:, 0] >= 105) & (uv[:, 0] < 255) & (uv[:, 1] >= 65) & (uv[:, 1] < 175)
    outside = (uv[:, 0] < 90) | (uv[:, 0] > 270) | (uv[:, 1] < 50) | (uv[:, 1] > 190)
    flagged = changed_at(goal, scene, np.linalg.inv(H_GS), uv, cfg)
    assert flagged[inside].mean() > 0.8 and not flagged[outside].any()
    without = register_goal(_image(goal), task, cfg.model_copy(update={"changed_grey": 0.0}))
    with_pass = register_goal(_image(goal), task, cfg)
    assert with_pass.n_inliers < without.n_inliers  # the look-alike's matches were inliers, now dropped
    grid = np.stack(np.meshgrid(np.linspace(0, 319, 9), np.linspace(0, 239, 7)), -1).reshape(-1, 2)

    def grid_error(H: np.ndarray) -> float:
        q = np.c_[grid, np.ones(len(grid))] @ H_GS.T @ H.T  # scene -> goal -> back to the scene
        return float(np.abs(q[:, :2] / q[:, 2:] - grid).max())

    assert grid_error(with_pass.H_scene_goal) < 0.5
    assert grid_error(with_pass.H_scene_goal) <= grid_error(without.H_scene_goal)
