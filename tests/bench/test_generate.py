"""The generated benchmark: loadable folders, physically valid goals, regions, depth, determinism."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml
from tests_support import SMALL  # noqa: E402  (shared with the session fixture in conftest)

from artifacts.geometry import inv_T, is_rigid
from artifacts.store import artifact_hash
from tasks.bench.generate import write_task
from tasks.bench.profiles import load_profile
from tasks.bench.scoring import (
    cpe_cm,
    foresight_outcome,
    grounding_error_cm,
    in_goal_region,
    load_ground_truth,
    load_record,
)
from tasks.bench.tasks_gen import CLASSES, plan_tasks
from tasks.load_task import load_task
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.world import build_world


def _dirs(bench):
    out, index = bench
    return [out / t["id"] for t in index["tasks"]]


def test_index_and_classes(small_bench):
    out, index = small_bench
    disk = json.loads((out / "dataset.json").read_text())
    assert [t["id"] for t in disk["tasks"]] == [t["id"] for t in index["tasks"]]
    assert sorted(t["class"] for t in index["tasks"]) == sorted(CLASSES)
    assert all(t["instruction"] and t["object_name"] in t["instruction"] for t in index["tasks"])


def test_folders_load(small_bench):
    prof = load_profile(SMALL["noise"])
    for d in _dirs(small_bench):
        ti = load_task(d)
        assert ti.object_view.rgb.shape == (SMALL["height"], SMALL["width"], 3)
        assert len(ti.sim_candidates) == prof.n_candidates
        assert (ti.scene_view.depth > 0).mean() > 0.5 and (ti.object_view.depth > 0).mean() > 0.5


def test_goal_collision_free_and_at_rest(small_bench):
    from tasks.bench.validate import check_goal

    for d in _dirs(small_bench):
        gt = load_ground_truth(d)
        c = check_goal(d)
        assert c.penetration_m < 1e-3, f"{d.name}: penetration {c.penetration_m:.4f} m"
        assert c.displacement_m < 0.005 and c.tilt_deg < 2.0, \
            f"{d.name}: moved {c.displacement_m * 1000:.1f} mm, tilted {c.tilt_deg:.2f} deg"
        assert c.in_region and c.ok()
        assert gt.T_world_obj_goal[2, 3] == pytest.approx(gt.goal_region["support_z"])


def test_goal_in_region_and_scores(small_bench):
    for d in _dirs(small_bench):
        gt = load_ground_truth(d)
        assert in_goal_region(gt.T_world_obj_goal, gt), d.name
        far = gt.T_world_obj_goal.copy()
        far[:3, 3] += [2.0, 0.0, 0.0]
        assert not in_goal_region(far, gt)
        lifted = gt.T_world_obj_goal.copy()
        lifted[2, 3] += 0.1
        assert not in_goal_region(lifted, gt)
        # The perfect motion (true gripped pose -> true goal) has zero CPE; 3 cm off gives 3 cm.
        T_grip = gt.T_world_ee_start @ inv_T(gt.T_world_ee_grasp) @ gt.T_world_obj_view
        motion = gt.T_world_obj_goal @ inv_T(T_grip)
        assert cpe_cm(motion, gt) == pytest.approx(0.0, abs=1e-6)
        off = motion.copy()
        off[1, 3] += 0.03
        assert cpe_cm(off, gt) == pytest.approx(3.0, abs=1e-6)
        rec = load_record(d)
        for k, c in enumerate(rec["candidates"]):
            assert c["outcome"] in ("success", "incorrect_placement", "hallucination")
            assert is_rigid(np.asarray(c["T_world_obj_depicted"])) is None
            if c["outcome"] != "incorrect_placement":
                jit = np.asarray(c["jitter_xy_m"])
                assert grounding_error_cm(motion, gt, rec, k) <= 100 * np.linalg.norm(jit) + 0.2 * 100 * 0.02 + 1e-6


def test_an_intended_success_drawn_outside_the_region_is_an_incorrect_placement(small_bench):
    seen = 0
    for d in _dirs(small_bench):
        gt, rec = load_ground_truth(d), load_record(d)
        for k, c in enumerate(rec["candidates"]):
            if c["outcome"] != "success":
                assert foresight_outcome(gt, rec, k) == c["outcome"]
                continue
            T = np.asarray(c["T_world_obj_depicted"])
            assert foresight_outcome(gt, rec, k) == ("success" if in_goal_region(T, gt) else "incorrect_placement")
            out = np.array(T)
            out[0, 3] += 2.0  # the jitter pushed it off the region (and off the support)
            moved = {"candidates": [dict(c, T_world_obj_depicted=out.tolist()) if j == k else cj
                                    for j, cj in enumerate(rec["candidates"])]}
            assert foresight_outcome(gt, moved, k) == "incorrect_placement"
            assert foresight_outcome(gt, {"candidates": [dict(c, T_world_obj_depicted=gt.T_world_obj_goal.tolist())]},
                                     0) == "success"
            seen += 1
    assert seen > 0


def test_gripper_state_consistent(small_bench):
    robot = load_robot("tarot650")
    for d in _dirs(small_bench):
        spec = yaml.safe_load((d / "task.yaml").read_text())
        g, gt = spec["gripper"], spec["ground_truth"]
        T_ee = T_world_ee_from_joints(np.asarray(g["T_world_base"]), np.asarray(g["joint_angles"]), robot)
        np.testing.assert_allclose(T_ee, gt["T_world_ee_start"], atol=1e-6)
        T_grasp = T_world_ee_from_joints(np.asarray(gt["T_world_base_grasp"]), np.asarray(gt["q_grasp"]), robot)
        np.testing.assert_allclose(T_grasp, g["T_world_ee_grasp"], atol=1e-6)
        for q, j in zip(gt["q_grasp"], robot.arm.joints):
            assert j.limits_rad[0] <= q <= j.limits_rad[1]
        goal = np.asarray(gt["T_world_obj_goal"])[:3, 3]
        base = np.asarray(g["T_world_base"])[:3, 3]
        assert 0.6 <= np.linalg.norm((base - goal)[:2]) <= 1.2 + 1e-9 and base[2] > goal[2]


def test_scene_depth_matches_raycast(small_bench):
    """Back-projected scene depth agrees with mj_ray through the same pixels, within the sensor noise."""
    import mujoco

    prof = load_profile(SMALL["noise"]).sensor
    rng = np.random.default_rng(0)
    for d in _dirs(small_bench)[:2]:
        ti = load_task(d)
        m = build_world(d, include_object=False)
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        v, u = np.nonzero(ti.scene_view.depth > 0)
        pick = rng.choice(len(u), 200, replace=False)
        K, T = ti.K, ti.scene_view.T_world_cam
        errs, sig = [], []
        gid = np.zeros(1, np.int32)
        for i in pick:
            ray_cam = np.array([(u[i] - K[0, 2]) / K[0, 0], (v[i] - K[1, 2]) / K[1, 1], 1.0])
            ray = T[:3, :3] @ ray_cam
            n = np.linalg.norm(ray)
            dist = mujoco.mj_ray(m, data, T[:3, 3], ray / n, None, 1, -1, gid)
            z_ray = dist / n  # the camera-z component of the hit
            z = ti.scene_view.depth[v[i], u[i]]
            errs.append(abs(z - z_ray))
            sig.append(prof.depth_noise_at_1m_m * z ** 2)
        errs, sig = np.asarray(errs), np.asarray(sig)
        # Within 4 sigma + 1 mm quantisation for nearly all pixels (silhouette pixels may hit the other side).
        assert np.mean(errs < 4 * sig + 0.0015) > 0.95, f"{d.name}: median err {np.median(errs) * 1000:.2f} mm"


def test_ground_truth_not_read_by_load_task(small_bench, tmp_path):
    src = _dirs(small_bench)[0]
    dst = tmp_path / src.name
    shutil.copytree(src, dst)
    spec = yaml.safe_load((dst / "task.yaml").read_text())
    del spec["ground_truth"]
    (dst / "task.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    (dst / "sim" / "record.json").unlink()
    assert artifact_hash(load_task(dst)) == artifact_hash(load_task(src))


def test_same_seed_byte_identical_other_seed_differs(small_bench, tmp_path):
    out, index = small_bench
    prof = load_profile(SMALL["noise"])
    plan = plan_tasks(SMALL["seed"], SMALL["n_tasks"])[0]
    e = write_task(tmp_path, SMALL["seed"], plan, prof, SMALL["width"], SMALL["height"])
    a, b = out / e["id"], tmp_path / e["id"]
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{f} differs for the same seed"
    other = plan_tasks(1, SMALL["n_tasks"])
    assert [(p["class"], p["object"], p["scene"]) for p in other] != [
        (p["class"], p["object"], p["scene"]) for p in plan_tasks(SMALL["seed"], SMALL["n_tasks"])]
    e1 = write_task(tmp_path / "s1", 1, other[0], prof, SMALL["width"], SMALL["height"])
    gt0, gt1 = load_ground_truth(a), load_ground_truth(tmp_path / "s1" / e1["id"])
    assert not np.allclose(gt0.T_world_obj_goal, gt1.T_world_obj_goal)
    assert (tmp_path / "s1" / e1["id"] / "scene_rgb.png").read_bytes() != (a / "scene_rgb.png").read_bytes()


def test_a_shelf_only_set_for_the_reach_robot_records_robot_and_classes(tmp_path):
    """``bench generate --robot tarot650_reach --classes shelf``: the plan's shelf task alone (same id as in the
    whole set), drawn for that robot (its grasp), with the robot and the classes in dataset.json."""
    from tasks.bench.generate import generate_benchmark

    out = tmp_path / "reach"
    generate_benchmark(out, seed=0, n_tasks=4, noise="clean", width=160, height=120, workers=1, contact_sheet=False,
                       robot="tarot650_reach", classes=["shelf"])
    disk = json.loads((out / "dataset.json").read_text())
    shelf_id = next(f"t{p['index']:03d}_shelf" for p in plan_tasks(0, 4) if p["class"] == "shelf")
    assert (disk["robot"], disk["classes"], disk["planned_tasks"], disk["n_tasks"]) == (
        "tarot650_reach", ["shelf"], 4, 1)
    assert [t["id"] for t in disk["tasks"]] == [shelf_id]
    spec = yaml.safe_load((out / shelf_id / "task.yaml").read_text())
    robot = load_robot("tarot650_reach")
    assert spec["robot"] == "tarot650_reach"
    gt = spec["ground_truth"]
    T_grasp = T_world_ee_from_joints(np.asarray(gt["T_world_base_grasp"]), np.asarray(gt["q_grasp"]), robot)
    np.testing.assert_allclose(T_grasp, spec["gripper"]["T_world_ee_grasp"], atol=1e-6)
    # The grasp posture is the reach robot's (arm forward), not tarot650's folded one.
    assert np.all(np.abs(np.asarray(gt["q_grasp"])[:2] - robot.arm.nominal_joint_angles[:2]) <= 0.25 + 1e-9)


def test_an_unknown_robot_or_one_that_cannot_hover_with_its_payload_is_refused(tmp_path, monkeypatch):
    from tasks.bench.generate import generate_benchmark
    from tasks.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown robot 'nope'"):
        generate_benchmark(tmp_path / "x", n_tasks=4, robot="nope", workers=1)
    weak = load_robot("tarot650_reach")
    weak = weak.model_copy(update={"base": weak.base.model_copy(update={"max_thrust_per_rotor_n": 18.0})})
    monkeypatch.setattr("tasks.robot.load_robot", lambda name: weak)
    with pytest.raises(ConfigError, match="a rotor needs"):
        generate_benchmark(tmp_path / "y", n_tasks=4, robot="tarot650_reach", workers=1)
    assert not (tmp_path / "y").exists()  # refused before anything was written


def test_the_held_object_starts_above_the_bodies_beside_it():
    """The reach arm holds the object 0.8 m ahead of the base. A shelf unit beside the object, which the base's
    neighbourhood misses, lifts the start until the object's lowest corner is ``HELD_START_ABOVE_M`` above its
    top; a body farther than ``HELD_START_GROW_M`` from the object leaves the start as drawn."""
    from artifacts.geometry import make_T
    from tasks.bench.tasks_gen import HELD_START_ABOVE_M, HELD_START_GROW_M, held_object_lift
    from tasks.sim.objects import get_object, object_ids

    obj = get_object(object_ids()[0])
    lo, hi = obj.bounds()
    T = make_T(np.eye(3), [0.0, 0.0, 0.37])  # the object's frame sits on its base
    unit = (-0.06, 0.70, hi[1] + 0.04, 0.61, 0.78)  # x0, x1, y0, y1, top: 4 cm beside the object's far side
    lift = held_object_lift([unit], T, obj)
    assert lift == pytest.approx(0.78 + HELD_START_ABOVE_M - (0.37 + lo[2]), abs=1e-9)
    far = (-0.06, 0.70, hi[1] + HELD_START_GROW_M + 0.01, 0.61, 0.78)
    assert held_object_lift([far], T, obj) == 0.0
    low = (-0.06, 0.70, hi[1] + 0.04, 0.61, 0.37 + lo[2] - HELD_START_ABOVE_M - 0.01)  # already below it
    assert held_object_lift([low], T, obj) == 0.0
