"""The object's lower part a real sensor left without depth, completed from its mask down to the stand."""

import numpy as np

from artifacts.geometry import points_from_depth, transform_points
from tasks.object_base import base_completion, stand_height
from tests.tasks.synth import CAM_OBJECT, K_BENCH, render_solids

BOX = (-0.03, 0.03, -0.025, 0.025, 0.0, 0.12)  # 6 x 5 x 12 cm on the stand top z = 0


def _view(lost_below_m: float):
    """Object-view depth and mask of BOX, the box's depth lost under ``lost_below_m`` (a dark lower part)."""
    depth, mask = render_solids(CAM_OBJECT, boxes=[BOX])
    P = transform_points(CAM_OBJECT, points_from_depth(depth, K_BENCH)[0])
    z = np.zeros(depth.shape)
    z[depth > 0] = P[:, 2]
    lost = mask & (z < lost_below_m)
    depth = np.where(lost, 0, depth).astype(np.float32)
    P_obj = transform_points(CAM_OBJECT, points_from_depth(np.where(mask, depth, 0).astype(np.float32), K_BENCH)[0])
    return depth, mask, P_obj


def test_the_stand_under_the_mask_is_found():
    depth, mask, _ = _view(0.0)
    assert abs(stand_height(mask, depth, K_BENCH, CAM_OBJECT)) < 0.002


def test_a_lower_part_without_depth_is_completed_down_to_the_stand():
    depth, mask, P_obj = _view(0.07)
    assert P_obj[:, 2].min() > 0.065  # the cloud hovers 7 cm above the stand
    B = base_completion(P_obj, mask, depth, K_BENCH, CAM_OBJECT, spacing_m=0.005)
    assert len(B) > 20 and B[:, 2].min() < 0.005 and B[:, 2].max() < 0.075
    # On the box's seen faces (-x... the camera's side), inside its footprint by at most a few millimetres.
    assert np.all(np.abs(B[:, 0]) < 0.035) and np.all(np.abs(B[:, 1]) < 0.03)


def test_a_cloud_that_reaches_the_stand_gets_nothing():
    depth, mask, P_obj = _view(0.0)
    assert len(base_completion(P_obj, mask, depth, K_BENCH, CAM_OBJECT, spacing_m=0.005)) == 0
