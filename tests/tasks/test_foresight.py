"""foresight and estimate_depth: the ``file`` backends are chosen automatically when the task holds the file."""

import dataclasses

import numpy as np
import pytest

from tasks.config import EstimateDepthConfig, ForesightConfig
from tasks.estimate_depth import DepthEstimationFailed, choose_depth_backend
from tasks.foresight import ForesightFailed, build_prompt, choose_backend, foresight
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
    with pytest.raises(DepthEstimationFailed, match="no goal_depth"):
        choose_depth_backend(tiny_task(), EstimateDepthConfig())


@pytest.mark.parametrize("instruction", ["Could you put the red mug on the top shelf?",
                                         "place the red mug on the top shelf.", "Put the Red Mug on the top shelf!"])
def test_the_prompt_carries_the_instructions_place_without_its_end_mark(instruction):
    task = dataclasses.replace(tiny_task(), instruction=instruction, object_name="red mug")
    prompt = build_prompt(task, ForesightConfig())
    assert "from the first image on the top shelf in the second image," in prompt, prompt
