"""``flow_success``: the flow swept with the object's true geometry through the true MuJoCo scene."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.flow import ObjectFlow
from artifacts.geometry import make_T, transform_points
from artifacts.grounding import Placement
from tasks.bench.flow_score import flow_success
from tasks.bench.scoring import T_world_obj_grip_true, load_ground_truth


@pytest.fixture
def tabletop(small_bench):
    """(task folder, ground truth, a perfect pipeline's placement) of the small benchmark's first tabletop task."""
    out, index = small_bench
    d = out / next(t for t in index["tasks"] if t["class"] == "tabletop")["id"]
    gt = load_ground_truth(d)
    return d, gt, _placement(gt)


def _flow(Ts: np.ndarray) -> ObjectFlow:
    P = np.zeros((len(Ts), 1, 3))
    return ObjectFlow(P=P, Ts_world_obj=Ts, Ts_world_ee=Ts, t=np.arange(len(Ts), dtype=float), min_clearance_m=0.0,
                      smoothness_cost=0.0, n_iterations=0, solver="none", converged=True, flow_valid=True,
                      n_fixed_start=0, n_descent=2, p_seed=Ts[:, :3, 3], P_world_preview=np.zeros((0, 3)))


def _placement(gt) -> Placement:
    # A perfect pipeline: its object frame is the true one, its goal the true goal.
    T_grip = T_world_obj_grip_true(gt)
    P = transform_points(T_grip, np.zeros((1, 3)))
    return Placement(T_world_ee=gt.T_world_ee_start, P_obj_grip=P, T_world_obj_grip=T_grip,
                     T_world_obj_goal=gt.T_world_obj_goal, P_obj_goal=P, yaw_correction_rad=0.0,
                     P_contact=np.zeros((0, 3)), grounding="contact")


def _line(Ta, Tb, n):
    return np.stack([make_T(Ta[:3, :3], (1 - s) * Ta[:3, 3] + s * Tb[:3, 3]) for s in np.linspace(0, 1, n)])


def test_flow_from_above_is_ok(tabletop):
    d, gt, pl = tabletop
    T_goal = gt.T_world_obj_goal
    T_above = T_goal.copy()
    T_above[2, 3] += 0.5
    Ts = np.concatenate([_line(pl.T_world_obj_grip, make_T(T_goal[:3, :3], T_above[:3, 3]), 20)[:-1],
                         _line(make_T(T_goal[:3, :3], T_above[:3, 3]), T_goal, 20)])
    Ts[-1] = T_goal
    ok, why, n_bad = flow_success(d, _flow(Ts), pl)
    assert ok, why
    assert n_bad == 0


def test_flow_through_the_table_collides(tabletop):
    d, gt, pl = tabletop
    T_goal = gt.T_world_obj_goal
    T_below = T_goal.copy()
    T_below[2, 3] -= 0.3  # under the table top: the flow comes up through it
    Ts = np.concatenate([_line(pl.T_world_obj_grip, T_below, 20)[:-1], _line(T_below, T_goal, 20)])
    Ts[-1] = T_goal
    ok, why, n_bad = flow_success(d, _flow(Ts), pl)
    assert not ok and n_bad > 0 and "collides" in why


def test_set_down_a_few_millimetres_low_is_a_placement_but_sliding_in_is_not(tabletop):
    """The planned goal is 8 mm into the table (the true base lower than the pipeline thought): the
    object touches down a step before the end of the descent, which is the set-down. The same depth
    reached by sliding 10 cm along the table top is a collision."""
    d, gt, pl = tabletop
    T_low = gt.T_world_obj_goal.copy()
    T_low[2, 3] -= 0.008
    T_above = T_low.copy()
    T_above[2, 3] += 0.4
    T_start = make_T(T_low[:3, :3], pl.T_world_obj_grip[:3, 3])
    down = np.concatenate([_line(T_start, T_above, 20)[:-1], _line(T_above, T_low, 40)])
    ok, why, _ = flow_success(d, _flow(down), pl)
    assert ok, why
    T_side = T_low.copy()
    T_side[:2, 3] += [0.1, 0.0]
    T_side_above = T_side.copy()
    T_side_above[2, 3] += 0.4
    slide = np.concatenate([_line(T_start, T_side_above, 20)[:-1], _line(T_side_above, T_side, 40)[:-1],
                            _line(T_side, T_low, 20)])
    ok, why, n_bad = flow_success(d, _flow(slide), pl)
    assert not ok and n_bad > 0 and "collides" in why, why
