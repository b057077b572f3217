"""Typed, hashed, pickle-free artifacts: one frozen dataclass per stage output."""

from artifacts.execution import ExecutionReport
from artifacts.flow import ObjectFlow, SeedPath
from artifacts.grounding import (
                                 AlignedDepth,
                                 Clouds,
                                 ContactFootprint,
                                 EstimatedDepth,
                                 GoalImage,
                                 GoalRegistration,
                                 Masks,
                                 Placement,
)
from artifacts.inputs import CameraView, GripperState, SimCandidate, TaskInputs
from artifacts.store import ARTIFACT_TYPES, ArtifactRef, RunStore, artifact_hash, load_artifact, save_artifact

__all__ = ["AlignedDepth", "ArtifactRef", "ARTIFACT_TYPES", "CameraView", "Clouds", "ContactFootprint",
           "EstimatedDepth", "ExecutionReport", "GoalImage", "GoalRegistration", "GripperState", "Masks",
           "ObjectFlow", "Placement", "RunStore", "SeedPath", "SimCandidate", "TaskInputs", "artifact_hash",
           "load_artifact", "save_artifact"]
