"""Scorers' side of the benchmark: ground truth, goal-region test, CPE and grounding error.

Only scorers read ``ground_truth`` (task.yaml) and ``sim/record.json``; no pipeline stage does.
Motions: ``T_world_motion`` (4, 4) is the rigid motion the pipeline planned for the object,
``T_world_obj_goal_planned @ inv(T_world_obj_grip_planned)``; it is applied to the object's *true*
gripped pose ``T_world_obj_grip_true = T_world_ee_start @ inv(T_world_ee_grasp) @ T_world_obj_view``
and the true centroid is compared (DESIGN.md section 7).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from artifacts.geometry import inv_T
from tasks.bench.regions import pose_in_region
from tasks.sim.objects import get_object, sample_surface_points

__all__ = ["GroundTruth", "load_ground_truth", "load_record", "in_goal_region", "cpe_cm", "grounding_error_cm",
           "T_world_obj_grip_true", "centroid_after", "depicted_centroid", "foresight_outcome"]


@dataclass(frozen=True)
class GroundTruth:
    """A task's ground truth (task.yaml ``ground_truth``), world frame, metres."""

    task_id: str
    """Task identifier."""
    cls: str
    """tabletop | relative | stacking | shelf."""
    object: str
    """Library id of the object (tasks.sim.objects)."""
    support: str
    """Name of the support surface in the scene (``table``, ``stack_top``, ``shelf_2``, ...)."""
    goal_region: dict
    """Checkable goal region (tasks.bench.regions)."""
    T_world_obj_goal: np.ndarray
    """(4, 4) ground-truth rest pose of the object at the goal."""
    T_world_obj_view: np.ndarray
    """(4, 4) true object pose in the object view (before grasping)."""
    T_world_ee_grasp: np.ndarray
    """(4, 4) end-effector pose at the grasp."""
    T_world_ee_start: np.ndarray
    """(4, 4) end-effector pose at the start of the placement."""
    true_centroid_obj: np.ndarray
    """(3,) true centroid in the object frame."""

    @property
    def c_goal_world(self) -> np.ndarray:
        """(3,) true centroid at the goal, world."""
        return self.T_world_obj_goal[:3, :3] @ self.true_centroid_obj + self.T_world_obj_goal[:3, 3]


def load_ground_truth(task_dir) -> GroundTruth:
    """Read ``ground_truth`` from ``task_dir/task.yaml``; ``KeyError`` if the task has none."""
    from tasks.config_io import safe_load

    spec = safe_load((Path(task_dir) / "task.yaml").read_text())
    gt = spec["ground_truth"]
    A = lambda k: np.asarray(gt[k], dtype=np.float64)  # noqa: E731
    return GroundTruth(task_id=str(spec.get("id", Path(task_dir).name)), cls=gt["class"], object=gt["object"],
                       support=gt["support"], goal_region=gt["goal_region"], T_world_obj_goal=A("T_world_obj_goal"),
                       T_world_obj_view=A("T_world_obj_view"), T_world_ee_grasp=A("T_world_ee_grasp"),
                       T_world_ee_start=A("T_world_ee_start"), true_centroid_obj=A("true_centroid_obj"))


def load_record(task_dir) -> dict:
    """``sim/record.json`` of a benchmark task (what the simulated editor injected per candidate)."""
    return json.loads((Path(task_dir) / "sim" / "record.json").read_text())


def _surface(obj_id: str) -> np.ndarray:
    return sample_surface_points(get_object(obj_id), 600, np.random.default_rng(0))


def in_goal_region(T_world_obj: np.ndarray, gt: GroundTruth) -> bool:
    """Whether the object at ``T_world_obj`` (4, 4) rests in the task's goal region on its support."""
    return pose_in_region(T_world_obj, gt.goal_region, gt.true_centroid_obj, _surface(gt.object))


def T_world_obj_grip_true(gt: GroundTruth) -> np.ndarray:
    """(4, 4) true object pose in the gripper at the start of the placement."""
    return gt.T_world_ee_start @ inv_T(gt.T_world_ee_grasp) @ gt.T_world_obj_view


def centroid_after(T_world_motion: np.ndarray, gt: GroundTruth) -> np.ndarray:
    """(3,) world: the true centroid of the gripped object after the planned motion ``T_world_motion``."""
    T = np.asarray(T_world_motion, float) @ T_world_obj_grip_true(gt)
    return T[:3, :3] @ gt.true_centroid_obj + T[:3, 3]


def depicted_centroid(gt: GroundTruth, record: dict, candidate: int) -> np.ndarray:
    """(3,) world: the true centroid at the rest pose goal image ``candidate`` depicts."""
    T_dep = np.asarray(record["candidates"][candidate]["T_world_obj_depicted"], float)
    return T_dep[:3, :3] @ gt.true_centroid_obj + T_dep[:3, 3]


def foresight_outcome(gt: GroundTruth, record: dict, candidate: int) -> str:
    """What goal image ``candidate`` shows (DESIGN.md section 7): ``success``, ``incorrect_placement`` or
    ``hallucination``.

    The record says what the simulated editor meant to draw; a ``success`` also carries the editor's
    placement jitter, which near the region's edge moves the depicted rest pose out of the goal region.
    That image shows the object where the instruction does not put it, so it is an incorrect placement
    (on the realistic seed-0 benchmark: 2 of the 87 images the editor meant as successes)."""
    c = record["candidates"][candidate]
    if c["outcome"] == "success" and not in_goal_region(np.asarray(c["T_world_obj_depicted"], float), gt):
        return "incorrect_placement"
    return str(c["outcome"])


def cpe_cm(T_world_motion: np.ndarray, gt: GroundTruth) -> float:
    """Centroid pose error, cm: the planned motion applied to the true gripped object vs the true goal."""
    return float(100.0 * np.linalg.norm(centroid_after(T_world_motion, gt) - gt.c_goal_world))


def grounding_error_cm(T_world_motion: np.ndarray, gt: GroundTruth, record: dict, candidate: int) -> float:
    """Like ``cpe_cm`` but against the rest pose candidate ``candidate``'s image depicts, cm."""
    return float(100.0 * np.linalg.norm(centroid_after(T_world_motion, gt) - depicted_centroid(gt, record, candidate)))
