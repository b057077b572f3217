"""foresight and estimate_depth: the ``file`` backends are chosen automatically when the task holds the file."""

import dataclasses

import numpy as np
import pytest

from artifacts.grounding import GoalImage
from tasks.config import EstimateDepthConfig, ForesightConfig, RegisterGoalConfig
from tasks.estimate_depth import DepthEstimationFailed, choose_depth_backend, estimate_depth
from tasks.foresight import ForesightFailed, build_prompt, choose_backend, foresight
from tasks.register_goal import register_goal
from tests.tasks.synth import tiny_task


def test_goal_image_in_the_task_selects_the_file_backend_unless_the_config_names_another():
    goal = np.random.default_rng(0).integers(0, 256, (60, 80, 3), dtype=np.uint8)
    task = dataclasses.replace(tiny_task(), goal_image=goal)
    assert choose_backend(task, ForesightConfig()) == "file"
    out = foresight(task, ForesightConfig())
    assert out.backend == "file" and np.array_equal(out.rgb, goal)
    assert choose_backend(task, ForesightConfig(backend="sim")) == "sim"  # the config wins
    with pytest.raises(ForesightFailed, match="sim"):
        foresight(task, ForesightConfig(backend="sim"))  # ... and says what is missing for it
    with pytest.raises(ForesightFailed, match="no goal_image"):
        choose_backend(tiny_task(), ForesightConfig())


def test_goal_depth_in_the_task_selects_the_file_depth_backend_unless_the_config_names_another():
    task = dataclasses.replace(tiny_task(), goal_depth=np.ones((60, 80), np.float32), goal_depth_kind="metric")
    assert choose_depth_backend(task, EstimateDepthConfig()) == "file"
    assert choose_depth_backend(task, EstimateDepthConfig(backend="sim")) == "sim"
    # No depth source: no goal depth at all (tasks/support_from_mask.py), also for a goal point whatever is set.
    assert choose_depth_backend(tiny_task(), EstimateDepthConfig()) == "none"
    assert choose_depth_backend(dataclasses.replace(task, goal_point=np.array([3.0, 4.0])),
                                EstimateDepthConfig(backend="file")) == "none"
    with pytest.raises(DepthEstimationFailed, match="no goal_depth"):
        estimate_depth(None, GoalImage(rgb=np.zeros((60, 80, 3), np.uint8), backend="file", prompt="", attempt=0,
                                       qa_passed=True, qa_reason=""), tiny_task(), EstimateDepthConfig(backend="file"))


def test_a_goal_point_makes_no_goal_image_and_registers_as_the_scene_itself():
    task = dataclasses.replace(tiny_task(), goal_point=np.array([10.0, 20.0]))
    goal = foresight(task, ForesightConfig(backend="sim"))
    assert goal.backend == "goal_point" and goal.rgb is task.scene_view.rgb and "(10, 20)" in goal.qa_reason
    reg = register_goal(goal, task, RegisterGoalConfig())
    assert reg.model == "identity" and np.array_equal(reg.H_scene_goal, np.eye(3)) and reg.valid.all()


@pytest.mark.parametrize("instruction", ["Could you put the red mug on the top shelf?",
                                         "place the red mug on the top shelf.", "Put the Red Mug on the top shelf!"])
def test_the_prompt_carries_the_instructions_place_without_its_end_mark(instruction):
    task = dataclasses.replace(tiny_task(), instruction=instruction, object_name="red mug")
    prompt = build_prompt(task, ForesightConfig())
    assert "from the first image on the top shelf in the second image," in prompt, prompt
