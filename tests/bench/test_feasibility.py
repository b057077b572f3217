"""feasibility: the AM's own model at the true goal; clear on a table, blocked when the margin is huge."""

import json

from tasks.bench.feasibility import check_task, main


def test_tabletop_goal_is_feasible_and_a_huge_margin_blocks_it(small_bench):
    out, _ = small_bench
    table = next(p for p in sorted(out.iterdir()) if p.name.endswith("_tabletop"))
    f = check_task(table)
    assert f.feasible and f.turn_deg is not None
    blocked = check_task(table, clearance_m=0.8)  # everything within 0.8 m of the AM counts
    assert not blocked.feasible and blocked.turn_deg is None
    assert "am/" in blocked.blocked_by and "table" in blocked.blocked_by


def test_main_writes_each_task_and_refuses_bad_usage(small_bench, tmp_path, capsys):
    out, _ = small_bench
    assert main([str(out), str(tmp_path / "f.json")]) == 0
    res = json.loads((tmp_path / "f.json").read_text())
    assert len(res) == 4 and all(set(v) == {"feasible", "turn_deg", "blocked_by"} for v in res.values())
    assert "all: " in capsys.readouterr().out
    assert main([str(tmp_path / "missing")]) == 2


def test_generated_shelf_goal_is_one_the_am_can_serve(small_bench):
    from tasks.bench.tasks_gen import SHELF_REACH_CLEARANCE_M

    out, _ = small_bench
    shelf = next(p for p in sorted(out.iterdir()) if p.name.endswith("_shelf"))
    assert check_task(shelf, frame_clearance_m=SHELF_REACH_CLEARANCE_M).feasible


def test_rotors_do_not_fit_under_a_board_but_serve_the_top_of_the_unit():
    """The generator's reach check refuses every goal on the bottom board and accepts one on the top."""
    import numpy as np

    from tasks.bench.feasibility import AMClearance
    from tasks.bench.regions import tabletop_shape
    from tasks.bench.tasks_gen import SHELF_REACH_CLEARANCE_M, _sample_goal, _top_grasp
    from tasks.robot import load_robot
    from tasks.sim.objects import get_object
    from tasks.sim.scenes import N_TABLE_SCENES, make_scene

    sc = make_scene(0, N_TABLE_SCENES)
    obj, robot = get_object("yellow_can"), load_robot("tarot650")
    spec = {"version": 1, "scene": sc, "object": {"id": obj.id}}
    T_ee, _, _ = _top_grasp(np.random.default_rng(0), obj, np.eye(4), robot)
    am = AMClearance(spec, robot, T_ee, obj.true_centroid_obj(), frame_clearance_m=SHELF_REACH_CLEARANCE_M)
    refused = []

    def reachable(T):
        ok = am.check(T).feasible
        refused.append(not ok)
        return ok

    sup = sc["supports"]
    levels = sorted((k for k, v in sup.items() if v["kind"] == "shelf"), key=lambda k: sup[k]["z"])
    for name, expect in ((levels[0], False), (levels[-1], True)):
        s = sup[name]
        refused.clear()
        T = _sample_goal(np.random.default_rng(1), spec, sc, obj, name, tabletop_shape(s["rect"], "whole", 0.02),
                         reachable=reachable, max_unreachable=4)
        assert (T is not None) == expect, name
        if not expect:
            assert refused == [True] * 4  # given up after four refusals
        else:
            assert abs(T[2, 3] - s["z"]) < 1e-9


def test_the_reach_robot_serves_an_inner_board_from_in_front_of_the_unit():
    """With tarot650_reach (arm forward, rotors behind the gripper) the generator's reach check accepts a
    goal on an inner board, where tarot650's rotors cannot go; its rotors stay in front of the unit."""
    import numpy as np

    from tasks.bench.feasibility import AMClearance
    from tasks.bench.regions import tabletop_shape
    from tasks.bench.tasks_gen import SHELF_REACH_CLEARANCE_M, _sample_goal, _top_grasp
    from tasks.robot import load_robot
    from tasks.sim.objects import get_object
    from tasks.sim.scenes import N_TABLE_SCENES, make_scene

    sc = make_scene(0, N_TABLE_SCENES + 2)  # four levels, boards 0.34 m apart
    sup = sc["supports"]
    inner = sorted((k for k, v in sup.items() if v["kind"] == "shelf"), key=lambda k: sup[k]["z"])[1]
    obj = get_object("blue_box")
    spec = {"version": 1, "scene": sc, "object": {"id": obj.id}}
    found = {}
    for name in ("tarot650", "tarot650_reach"):
        robot = load_robot(name)
        T_ee, _, _ = _top_grasp(np.random.default_rng(0), obj, np.eye(4), robot)
        am = AMClearance(spec, robot, T_ee, obj.true_centroid_obj(), frame_clearance_m=SHELF_REACH_CLEARANCE_M)
        found[name] = _sample_goal(np.random.default_rng(1), spec, sc, obj, inner,
                                   tabletop_shape(sup[inner]["rect"], "whole", 0.02),
                                   reachable=lambda T, am=am: am.check(T).feasible, max_unreachable=8)
    assert found["tarot650"] is None
    T = found["tarot650_reach"]
    assert T is not None and abs(T[2, 3] - sup[inner]["z"]) < 1e-9


def test_a_low_level_is_served_with_the_planners_lowered_pre_goal():
    """A 12 cm can on the bottom board of a unit with 0.29 m between boards: 10 cm above the goal the reach
    arm's forearm (9 cm over the gripper) meets the board above, 3 cm above it clears. The planner lowers its
    pre-goal that far (``seed_path.descent_heights``), so the check does too; a fixed 10 cm descent refuses."""
    import numpy as np

    from tasks.bench.feasibility import AMClearance
    from tasks.bench.regions import tabletop_shape
    from tasks.bench.tasks_gen import SHELF_REACH_CLEARANCE_M, _sample_goal, _top_grasp
    from tasks.robot import load_robot
    from tasks.sim.objects import get_object
    from tasks.sim.scenes import N_TABLE_SCENES, make_scene

    sc = make_scene(0, N_TABLE_SCENES + 6)
    sup = sc["supports"]
    assert 0.27 < sup["shelf_0"]["clearance"] < 0.30
    obj, robot = get_object("yellow_can"), load_robot("tarot650_reach")
    spec = {"version": 1, "scene": sc, "object": {"id": obj.id}}
    T_ee, _, _ = _top_grasp(np.random.default_rng(0), obj, np.eye(4), robot)
    kw = dict(frame_clearance_m=SHELF_REACH_CLEARANCE_M)
    lowered = AMClearance(spec, robot, T_ee, obj.true_centroid_obj(), **kw)
    fixed = AMClearance(spec, robot, T_ee, obj.true_centroid_obj(), descent_m=0.10, **kw)
    shape = tabletop_shape(sup["shelf_0"]["rect"], "whole", 0.02)
    T = _sample_goal(np.random.default_rng(1), spec, sc, obj, "shelf_0", shape,
                     reachable=lambda T: lowered.check(T).feasible)
    assert T is not None
    assert lowered.check(T).feasible and not fixed.check(T).feasible
    assert "am/link2|shelf/1" in fixed.blocked(T)  # the forearm meets the board above
