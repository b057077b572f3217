"""judge_placement: each failure reason from a small synthetic flight record (no physics needed)."""

from types import SimpleNamespace

import numpy as np
import pytest

from artifacts.geometry import make_T
from tasks.sim.verdict import Goal, judge_placement

GOAL = Goal(make_T(t=[0.0, 0.0, 0.75]), np.array([0.0, 0.0, 0.05]))


def _record(**over):
    """An object carried down onto the table at the goal, released at 2 s, at rest at 4 s: a success."""
    t = np.linspace(0.0, 4.0, 41)
    z = np.where(t < 2.0, 0.95 - 0.1 * t, 0.75)
    obj = np.column_stack([np.zeros((41, 2)), z, np.tile([1.0, 0.0, 0.0, 0.0], (41, 1))])
    rec = dict(diverged=False, t=t, obj_pose=obj, t_release=2.0, final_contacts=["table/0"],
               contact_t=[1.9], contact_pairs=["object/0|table/0"], max_slip_m=0.001, obj_speed_final_mps=0.0)
    rec.update(over)
    return SimpleNamespace(**rec)


def test_the_record_itself_is_a_success():
    assert judge_placement(_record(), GOAL) == (True, "ok")


@pytest.mark.parametrize("over, reason", [
    (dict(diverged=True), "controller_diverged"),
    (dict(contact_t=[1.0], contact_pairs=["am/rotor0|wall_back"]), "collision:wall_back"),
    (dict(contact_t=[1.0], contact_pairs=["object/0|ref_0/0"]), "collision:ref_0/0"),
    (dict(max_slip_m=0.05), "dropped"),
    (dict(t_release=float("nan")), "dropped"),
    (dict(final_contacts=[], contact_t=[], contact_pairs=[]), "dropped"),  # rests on nothing
    (dict(obj_speed_final_mps=0.05), "unstable"),
])
def test_each_failure_has_its_reason(over, reason):
    assert judge_placement(_record(**over), GOAL) == (False, reason)


def test_fingers_on_the_final_support_are_no_collision_but_the_body_is():
    fingers = _record(contact_t=[1.9], contact_pairs=["am/am_finger_l|table/0"])
    assert judge_placement(fingers, GOAL) == (True, "ok")
    body = _record(contact_t=[1.9], contact_pairs=["am/body|table/0"])
    assert judge_placement(body, GOAL) == (False, "collision:table/0")


def test_tilted_and_off_target_rests():
    rec = _record()
    tilted = rec.obj_pose.copy()
    tilted[-1, 3:] = [np.cos(np.radians(10)), np.sin(np.radians(10)), 0.0, 0.0]  # 20 deg about x
    assert judge_placement(_record(obj_pose=tilted), GOAL) == (False, "unstable")
    moved = rec.obj_pose.copy()
    moved[:, 0] += 0.08
    assert judge_placement(_record(obj_pose=moved), GOAL) == (False, "off_target:8.0")
