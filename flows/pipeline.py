"""The stage graph of one placement task (DESIGN.md section 2). Later stages append here."""

from __future__ import annotations

from flows.stages import SOURCE, Pipeline, Stage, register_pipeline
from tasks.foresight import foresight
from tasks.load_task import load_task
from tasks.register_goal import register_goal

__all__ = ["DEFAULT", "STAGE_ORDER"]

# Every stage of the method in order; the ones not yet in DEFAULT report "not_run".
STAGE_ORDER = ("load_task", "foresight", "register_goal", "segment", "estimate_depth", "align_depth",
               "lift_clouds", "footprint", "place_object", "seed_path", "refine_flow", "execute")

DEFAULT = register_pipeline(Pipeline("default", (
    Stage("load_task", load_task, inputs=(SOURCE,), config=("load_task",), version="1"),
    Stage("foresight", foresight, inputs=("load_task",), config=("foresight",), version="1"),
    Stage("register_goal", register_goal, inputs=("foresight", "load_task"), config=("register_goal",), version="1"),
)))
