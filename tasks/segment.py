"""``segment``: the object's mask in the object view and the placed object's mask in the goal image.

Object view (tasks/segment_object.py): a user mask is taken as is; otherwise the object is what stands
above the dominant support plane, refined by colour. Goal image (tasks/segment_goal.py, registered
onto the scene grid): the changed pixels that look like the object, the best candidate grown into the
whole outline. ``segment.backend: sam`` then refines both with SAM (tasks/models/masks.py, local weights
``segment.sam_weights``), each prompted from its weight-free mask (a user's object mask is kept as is);
``Masks.method`` records it (``...+sam``). A task with a goal point has no goal image: its goal mask is empty.
"""

from __future__ import annotations

import numpy as np

from artifacts.grounding import GoalRegistration, Masks
from artifacts.inputs import TaskInputs
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.segment_goal import change_mask, colour_palette, expected_area_m2, segment_goal
from tasks.segment_object import fit_support_plane, segment_object_view

__all__ = ["segment", "segment_object_view", "segment_goal", "fit_support_plane", "colour_palette", "change_mask"]


def segment(reg: GoalRegistration, task: TaskInputs, cfg: SegmentConfig) -> Masks:
    """Object mask in the object view and placed-object mask in the registered goal image."""
    obj_mask, obj_conf, obj_method = segment_object_view(task, cfg)
    if task.goal_point is not None:  # nothing was drawn: the goal mask stays empty (tasks/support_from_mask.py)
        return Masks(obj_mask=obj_mask, goal_mask=np.zeros(obj_mask.shape, bool), obj_confidence=float(obj_conf),
                     goal_confidence=float("nan"), method=f"{obj_method}+goal-point",
                     obj_rgb=task.object_view.rgb, goal_rgb=reg.rgb)
    f_px = float(np.sqrt(task.K[0, 0] * task.K[1, 1]))
    goal_mask, goal_conf = segment_goal(reg, task.object_view.rgb, obj_mask, task.scene_view.rgb, cfg,
                                        area_m2=expected_area_m2(task, obj_mask),
                                        scene_depth=task.scene_view.depth, f_px=f_px)
    method = f"{obj_method}+appearance-change"
    if cfg.backend == "sam":
        from tasks.models.masks import sam_mask

        if obj_method != "user":
            obj_mask, obj_conf = sam_mask(task.object_view.rgb, obj_mask, cfg, text=task.object_name,
                                          what="object-view mask")
        goal_mask, goal_conf = sam_mask(reg.rgb, goal_mask, cfg, text=task.object_name, what="goal mask")
        goal_mask = goal_mask & reg.valid
        if not goal_mask.any():
            raise SegmentationFailed("SAM's goal mask lies outside the registered goal image")
        method += "+sam"
    return Masks(obj_mask=obj_mask, goal_mask=goal_mask, obj_confidence=float(obj_conf),
                 goal_confidence=float(goal_conf), method=method,
                 obj_rgb=task.object_view.rgb, goal_rgb=reg.rgb)
