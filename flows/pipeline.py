"""The stage graph of one placement task (DESIGN.md section 2). Later stages append here."""

from __future__ import annotations

from flows.stage_names import STAGE_ORDER
from flows.stages import SOURCE, Pipeline, Stage, register_pipeline
from tasks.align_depth import align_depth
from tasks.estimate_depth import estimate_depth
from tasks.execute import execute
from tasks.footprint import footprint
from tasks.foresight import foresight
from tasks.lift_clouds import lift_clouds
from tasks.load_task import load_task
from tasks.place_object import place_object
from tasks.refine_flow import refine_flow
from tasks.register_goal import register_goal
from tasks.seed_path import seed_path
from tasks.segment import segment

__all__ = ["DEFAULT", "STAGE_ORDER"]

DEFAULT = register_pipeline(Pipeline("default", (
    Stage("load_task", load_task, inputs=(SOURCE,), config=("load_task",), version="2"),
    # foresight registers and segments each candidate to check it (tasks/foresight.py), so those sections
    # are part of its key.
    Stage("foresight", foresight, inputs=("load_task",), config=("foresight", "register_goal", "segment", "goal_check"),
          version="5"),
    Stage("register_goal", register_goal, inputs=("foresight", "load_task"), config=("register_goal",), version="2"),
    Stage("segment", segment, inputs=("register_goal", "load_task"), config=("segment",), version="15"),
    Stage("estimate_depth", estimate_depth, inputs=("register_goal", "foresight", "load_task"),
          config=("estimate_depth",), version="3"),
    Stage("align_depth", align_depth, inputs=("estimate_depth", "segment", "load_task"), config=("align_depth",),
          version="3"),
    Stage("lift_clouds", lift_clouds, inputs=("align_depth", "segment", "load_task"), config=("lift_clouds",),
          version="12"),
    Stage("footprint", footprint, inputs=("lift_clouds", "load_task"), config=("footprint",), version="14"),
    Stage("place_object", place_object, inputs=("footprint", "lift_clouds", "load_task", "segment"),
          config=("place_object", "grounding"), version="24"),
    Stage("seed_path", seed_path, inputs=("place_object", "lift_clouds", "load_task"), config=("seed_path",),
          version="16"),
    Stage("refine_flow", refine_flow, inputs=("seed_path", "place_object", "lift_clouds", "load_task"),
          config=("refine_flow",), version="16"),
    # The simulator is "reality": it reads the task folder's true world (sim/world.json), never the truth
    # the scorers read, so it takes the folder itself as an input. The clouds and the goal image go into the
    # flight record only.
    Stage("execute", execute, inputs=("refine_flow", "load_task", SOURCE, "lift_clouds", "foresight"),
          config=("execute",), version="9"),
)))
