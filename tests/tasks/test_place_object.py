"""place_object: the gripper transform round trip, resting on the plane, centred over the footprint."""

import json

import numpy as np
import pytest

from artifacts.geometry import inv_T, make_T, rotation_about_axis, transform_points
from artifacts.grounding import Clouds, ContactFootprint
from tasks.config_grounding import PlaceObjectConfig
from tasks.place_object import grip_transform, place_object
from tests.tasks.synth import tiny_task
from tests.tasks.test_footprint import box_surface


def _setup(rng, grasp_yaw=0.0):
    P_obj = box_surface((2.0, 0.0), (0.08, 0.06, 0.12), 0.0, rng)
    T_world_base = make_T(rotation_about_axis(np.array([0, 0, 1.0]), 0.4), [1.0, -0.5, 1.6])
    T_ee, _ = grip_transform(tiny_task(T_world_base=T_world_base))
    # Grasped with the current hand orientation turned by grasp_yaw about z: the object stays upright.
    T_world_ee_grasp = make_T(rotation_about_axis(np.array([0, 0, 1.0]), grasp_yaw) @ T_ee[:3, :3], [1.95, 0.0, 0.06])
    task = tiny_task(T_world_base=T_world_base, T_world_ee_grasp=T_world_ee_grasp)
    P_gen = box_surface((0.3, 0.2), (0.1, 0.07, 0.15), 0.75, rng)  # editor's object: bigger, same place
    clouds = Clouds(P_obj=P_obj, P_obj_gen=P_gen, P_world=np.zeros((1, 3)), N_world=np.array([[0, 0, 1.0]]),
                    voxel_m=0.005, world_voxel_m=0.01)
    fp = ContactFootprint(P_contact=np.array([[0.3, 0.2, 0.75]]), normal=np.array([0, 0, 1.0]), height_m=0.75,
                          centre=np.array([0.31, 0.2, 0.75]), n_candidates=1, n_supported=1,
                          P_candidates=np.array([[0.3, 0.2, 0.75]]))
    return task, clouds, fp


def test_grip_transform_round_trip():
    rng = np.random.default_rng(0)
    task, clouds, fp = _setup(rng)
    out = place_object(fp, clouds, task, None, PlaceObjectConfig())
    T_ee, T_move = grip_transform(task)
    np.testing.assert_allclose(out.T_world_ee, T_ee)
    # Back from the gripper to where the object view saw it.
    back = transform_points(task.gripper.T_world_ee_grasp @ inv_T(out.T_world_ee), out.P_obj_grip)
    np.testing.assert_allclose(back, clouds.P_obj, atol=1e-9)
    np.testing.assert_allclose(out.T_world_obj_grip[:3, 3], out.P_obj_grip.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(out.T_world_obj_grip[:3, :3], T_move[:3, :3], atol=1e-12)
    # P_obj_goal is a rigid copy: same point order, same pairwise distances.
    moved = transform_points(out.T_world_obj_goal @ inv_T(out.T_world_obj_grip), out.P_obj_grip)
    np.testing.assert_allclose(moved, out.P_obj_goal, atol=1e-12)


@pytest.mark.parametrize("grasp_yaw", [0.0, 0.7])
def test_rests_on_plane_over_footprint_centre(grasp_yaw):
    rng = np.random.default_rng(0)
    task, clouds, fp = _setup(rng, grasp_yaw)
    out = place_object(fp, clouds, task, None, PlaceObjectConfig(refine="none"))
    assert out.P_obj_goal[:, 2].min() == pytest.approx(0.75, abs=0.002)
    # Orientation consistency: the goal keeps the gripped orientation.
    np.testing.assert_allclose(out.T_world_obj_goal[:3, :3], out.T_world_obj_grip[:3, :3], atol=1e-12)
    # The cloud is one-sided (top, -x, -y faces), so its centroid is biased; the true box centre, moved by
    # the planned motion, must lie over the footprint centre.
    _, T_move = grip_transform(task)
    c_true = transform_points(out.T_world_obj_goal @ inv_T(out.T_world_obj_grip) @ T_move, np.array([[2.0, 0, 0.06]]))
    np.testing.assert_allclose(c_true[0, :2], fp.centre[:2], atol=0.004)
    assert c_true[0, 2] == pytest.approx(0.75 + 0.06, abs=0.004)  # the lowest noisy point (1 mm noise) is ~3 sigma low
    assert out.yaw_correction_rad == 0.0 and out.grounding == "contact"


def test_centroid_grounding_and_yaw_alignment():
    rng = np.random.default_rng(0)
    task, clouds, fp = _setup(rng, grasp_yaw=0.3)
    out = place_object(fp, clouds, task, None, PlaceObjectConfig(yaw="align_to_generated"), grounding="centroid")
    # anchor "centroid": the real cloud's centroid goes over P_obj_gen's centroid.
    cfg = PlaceObjectConfig(yaw="align_to_generated", anchor="centroid", refine="none")
    out = place_object(fp, clouds, task, None, cfg, grounding="centroid")
    np.testing.assert_allclose(out.P_obj_goal[:, :2].mean(axis=0), clouds.P_obj_gen[:, :2].mean(axis=0), atol=1e-9)
    assert out.P_obj_goal[:, 2].min() == pytest.approx(0.75, abs=0.002)
    assert abs(out.yaw_correction_rad) > 0.05  # turned back towards the generated object's axes
    with pytest.raises(ValueError, match="grounding must be"):
        place_object(fp, clouds, task, None, PlaceObjectConfig(), grounding="bogus")


@pytest.mark.parametrize("refine", ["visible", "visible+silhouette"])
def test_toy_task_end_to_end_through_place_object(tmp_path, prefect_harness, refine):
    """The pipeline on the toy task (with a goal depth) places the box within 2 cm of the truth; with the
    default refinement and with the silhouette fit on top of it."""
    import yaml

    from artifacts.store import load_artifact
    from flows.place import place_flow
    from tasks.bench.toy import write_toy_task
    from tasks.config import load_config

    task_dir = write_toy_task(tmp_path / "toy_e2e", seed=0, goal_depth="metric")
    run = tmp_path / "run"
    cfg = load_config().model_dump(mode="json")
    cfg["place_object"]["refine"] = refine
    r = place_flow(str(task_dir), str(run), cfg, until="place_object")
    assert r["exit_code"] == 0, r.get("error")
    # The second case finds the upstream stages in the cache (same inputs): both are runs of them.
    assert {r["stages"][s]["status"] for s in ("segment", "align_depth", "footprint")} <= {"completed", "cached"}
    assert r["stages"]["place_object"]["status"] == "completed"
    pl = load_artifact(run / "place_object")
    task = load_artifact(run / "load_task")
    gt = np.array(yaml.safe_load((task_dir / "task.yaml").read_text())["ground_truth"]["T_world_obj_goal"])
    # The toy box's true centre in the object view, moved by the planned motion (view -> gripper -> goal).
    _, T_move = grip_transform(task)
    c = transform_points(pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip) @ T_move, np.array([[2.0, 0.0, 0.06]]))[0]
    # The toy's goal box is ~25 px wide and its far top edge only a few pixels, which biases the footprint
    # towards the camera by 1-1.7 cm here; the benchmark sweep measures accuracy, this catches breakage.
    assert np.linalg.norm(c - gt[:3, 3]) < 0.02
    assert np.linalg.norm(pl.visible_shift) > 0 and pl.silhouette_applied == (refine == "visible+silhouette")
    assert (run / "place_object").is_dir() and any((run / "footprint").glob("*.png"))
    # The self-checks passed, and result.json says how well (DESIGN: the reasons of a refusal are its error).
    result = json.loads((run / "result.json").read_text())
    assert 0 < result["placement_confidence"] <= 1 and result["self_checks"]["outline_iou"] > 0.3, result


def test_silhouette_shift_weighted_along_and_across_the_line_of_sight():
    """The mask is sharp across the camera's line of sight, weak along it: the two parts of the fit's shift
    get their own weights (the ray's vertical part does not count)."""
    from tasks.place_object import _weighted_along_and_across

    n = np.array([0.0, 0.0, 1.0])
    ray = np.array([2.0, 0.0, -1.0])  # looking along +x and down
    out = _weighted_along_and_across(np.array([0.02, 0.03, 0.0]), ray, n, w_along=0.0, w_across=0.5)
    np.testing.assert_allclose(out, [0.0, 0.015, 0.0], atol=1e-12)
    out = _weighted_along_and_across(np.array([0.02, 0.03, 0.0]), ray, n, w_along=1.0, w_across=1.0)
    np.testing.assert_allclose(out, [0.02, 0.03, 0.0], atol=1e-12)
    out = _weighted_along_and_across(np.array([0.02, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), n, 0.0, 0.5)
    np.testing.assert_allclose(out, [0.01, 0.0, 0.0], atol=1e-12)  # straight down: all of it is across


def test_refit_along_the_line_of_sight_undoes_the_drawn_size_error():
    """The editor drew the box 20 % smaller about its base centre. Its visible faces then sit nearer the
    centre than the real box's would, so the visible alignment at the real size lands too far along the
    line of sight. The silhouette fit finds the drawn size; the alignment redone at that size is right."""
    import cv2

    from artifacts.geometry import look_at
    from tasks.place_object import _refit_along
    from tasks.silhouette import fit_silhouette
    from tasks.visible_fit import visible_shift
    from tests.tasks.test_visible_fit import N_UP, K, _box, _seen

    rng = np.random.default_rng(0)
    T_world_cam = look_at(np.array([0.1, -1.0, 0.85]), np.array([0.3, 0.2, 0.8]))  # a shelf at eye height
    depth = np.zeros((480, 640), np.float32)
    true_xy = np.array([0.3, 0.2])
    drawn = _box(true_xy, size=(0.064, 0.048, 0.096), yaw=0.5)  # 0.8 x (0.08, 0.06, 0.12)
    P_gen = _seen(drawn, T_world_cam, depth, rng)
    P_cam = transform_points(inv_T(T_world_cam), drawn)
    uv = P_cam[:, :2] / P_cam[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
    mask = np.zeros((480, 640), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    start = _box(true_xy + [0.02, 0.03], yaw=0.5)
    placed = start + visible_shift(start, N_UP, P_gen, K, T_world_cam, depth)
    ray = np.r_[true_xy, 0.8] - T_world_cam[:3, 3]
    r = np.r_[ray[:2], 0.0] / np.linalg.norm(ray[:2])
    along = lambda C: float((C[0::2].mean(axis=0)[:2] - true_xy) @ r[:2])  # noqa: E731
    assert along(placed) > 0.004  # too far, by the drawn size error
    base = placed[0::2].mean(axis=0)
    fit = fit_silhouette(placed, base, N_UP, mask > 0, K, T_world_cam, depth, scales=(0.8, 0.9, 1.0, 1.1, 1.2))
    assert fit.scale == pytest.approx(0.8)
    shift = _refit_along(fit.shift, fit, base, placed, N_UP, ray, P_gen, K, T_world_cam, depth)
    assert abs(along(placed + shift)) < 0.002


def _turned_box_case(rng, drawn_yaw):
    """An elongated box (16 x 5 x 8 cm) held at yaw 0, which the editor drew turned by ``drawn_yaw``: the goal
    cloud and mask of the drawn box, and the real box after the visible alignment at yaw 0."""
    import cv2

    from artifacts.geometry import look_at
    from tasks.visible_fit import visible_shift
    from tests.tasks.test_visible_fit import N_UP, K, _box, _seen

    T_world_cam = look_at(np.array([0.1, -1.0, 1.3]), np.array([0.3, 0.2, 0.75]))  # a table seen from above
    depth = np.zeros((480, 640), np.float32)
    true_xy, size = np.array([0.3, 0.2]), (0.16, 0.05, 0.08)
    drawn = _box(true_xy, size=size, yaw=drawn_yaw)
    P_gen = _seen(drawn, T_world_cam, depth, rng)
    P_cam = transform_points(inv_T(T_world_cam), drawn)
    uv = P_cam[:, :2] / P_cam[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
    mask = np.zeros((480, 640), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    start = _box(true_xy, size=size, yaw=0.0)
    placed = start + visible_shift(start, N_UP, P_gen, K, T_world_cam, depth)
    return placed, P_gen, mask > 0, T_world_cam, depth, true_xy


def test_a_box_the_editor_drew_turned_is_placed_from_the_turn_the_fit_finds():
    """The silhouette fit searches the drawn turn over +-90 degrees (config default): it finds the editor's 60
    degrees, and the visible alignment redone with the box drawn so lands on the drawn box's centre. The
    former +-10 degree search stopped at 10 degrees and left the placement over a centimetre off."""
    from tasks.place_object import _refit_along, _weighted_along_and_across
    from tasks.silhouette import fit_silhouette
    from tests.tasks.test_visible_fit import N_UP, K

    rng = np.random.default_rng(0)
    placed, P_gen, mask, T_world_cam, depth, true_xy = _turned_box_case(rng, np.radians(60.0))
    cfg = PlaceObjectConfig()
    assert max(cfg.silhouette_yaws_deg) == 90.0 and min(cfg.silhouette_yaws_deg) == -90.0
    base = placed[0::2].mean(axis=0)
    ray = np.r_[true_xy, 0.75] - T_world_cam[:3, 3]

    def error(yaws) -> tuple[float, float]:
        fit = fit_silhouette(placed, base, N_UP, mask, K, T_world_cam, depth, scales=(1.0,), yaws_deg=yaws)
        shift = _weighted_along_and_across(fit.shift, ray, N_UP, 0.0, 1.0)
        shift = _refit_along(shift, fit, base, placed, N_UP, ray, P_gen, K, T_world_cam, depth)
        return float(np.linalg.norm((placed + shift)[0::2].mean(axis=0)[:2] - true_xy)), np.degrees(fit.yaw_rad)

    err, yaw = error(cfg.silhouette_yaws_deg)
    assert yaw == pytest.approx(60.0) and err < 0.004, (err, yaw)
    err_narrow, _ = error((-10.0, -6.0, -3.0, 0.0, 3.0, 6.0, 10.0))
    assert err_narrow > 2 * err + 0.005, (err_narrow, err)


def test_huber_mean_along_the_line_of_sight_leaves_the_across_part():
    from tasks.place_object import _huber_along
    from tests.tasks.test_visible_fit import N_UP

    ray, n = np.array([0.0, 2.0, -1.0]), N_UP  # the camera looks along +y (and down)
    shift, fit_shift = np.array([0.004, 0.03, 0.0]), np.array([-0.01, 0.0, 0.0])
    np.testing.assert_allclose(_huber_along(shift, fit_shift, ray, n, 0.02), [0.004, 0.015, 0.0])  # the average
    np.testing.assert_allclose(_huber_along(shift, fit_shift, ray, n, 0.01), [0.004, 0.02, 0.0])  # pulled 1 cm
    np.testing.assert_allclose(_huber_along(shift, fit_shift, np.array([0.0, 0.0, -1.0]), n, 0.01), shift)


def test_huber_fusion_halves_a_depth_scale_error_along_the_line_of_sight():
    """The aligned depth is 2 % too far (a monocular scale error; 2.4 cm at this distance): the visible
    alignment follows it. The goal mask is exact, so the silhouette fit is not fooled; the Huber mean of
    the two moves half the way back, or ``delta`` when they differ by more than twice that."""
    import cv2

    from artifacts.geometry import look_at
    from tasks.place_object import _huber_along
    from tasks.silhouette import fit_silhouette
    from tasks.visible_fit import visible_shift
    from tests.tasks.test_visible_fit import N_UP, K, _box, _seen

    rng = np.random.default_rng(0)
    T_world_cam = look_at(np.array([0.1, -0.9, 1.4]), np.array([0.3, 0.2, 0.8]))
    cam = T_world_cam[:3, 3]
    depth = np.zeros((480, 640), np.float32)
    true_xy = np.array([0.3, 0.2])
    box = _box(true_xy, yaw=0.5)
    P_gen = cam + 1.02 * (_seen(box, T_world_cam, depth, rng) - cam)
    P_cam = transform_points(inv_T(T_world_cam), box)
    uv = P_cam[:, :2] / P_cam[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
    mask = np.zeros((480, 640), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    start = _box(true_xy + [0.02, -0.01], yaw=0.5)
    placed = start + visible_shift(start, N_UP, P_gen, K, T_world_cam, depth)
    ray = np.r_[true_xy, 0.8] - cam
    r = np.r_[ray[:2], 0.0] / np.linalg.norm(ray[:2])
    along = lambda C: float((C[0::2].mean(axis=0)[:2] - true_xy) @ r[:2])  # noqa: E731
    e_vis = along(placed)
    assert e_vis > 0.012  # the depth error carried the visible alignment away from the camera
    fit = fit_silhouette(placed, placed[0::2].mean(axis=0), N_UP, mask > 0, K, T_world_cam, depth, scales=(1.0,))
    assert abs(along(placed + fit.shift)) < 0.004  # the silhouette is not fooled by the depth
    e_sil = along(placed + fit.shift)
    for delta in (0.02, 0.004):
        fused = along(placed + _huber_along(np.zeros(3), fit.shift, ray, N_UP, delta))
        assert fused == pytest.approx(e_vis + np.clip(0.5 * (e_sil - e_vis), -delta, delta), abs=1e-9)
    assert abs(along(placed + _huber_along(np.zeros(3), fit.shift, ray, N_UP, 0.02))) < 0.6 * e_vis


def test_visible_alignment_follows_the_core_cloud_without_the_blurred_outline():
    import dataclasses

    rng = np.random.default_rng(0)
    task, clouds, fp = _setup(rng)
    cfg = PlaceObjectConfig(refine="visible")
    whole = place_object(fp, clouds, task, None, cfg)
    core = dataclasses.replace(clouds, P_obj_gen_core=clouds.P_obj_gen + [0.01, 0.0, 0.0])
    moved = place_object(fp, core, task, None, cfg)
    np.testing.assert_allclose(moved.T_world_obj_goal[:3, 3] - whole.T_world_obj_goal[:3, 3], [0.01, 0, 0], atol=1e-3)


def test_place_object_reports_the_two_along_estimates_and_fuses_them(tmp_path):
    """On a toy task with its goal depth (stages run as plain functions): the placement with the Huber
    fusion differs from the one without only along the line of sight, by half the reported disagreement
    or the threshold."""
    from flows.pipeline import DEFAULT
    from tasks.bench.toy import write_toy_task
    from tasks.config import load_config

    cfg = load_config()
    out = DEFAULT.run_plain(write_toy_task(tmp_path / "toy", seed=0, goal_depth="metric"), cfg, until="footprint")
    task, clouds, fp, masks = out["load_task"], out["lift_clouds"], out["footprint"], out["segment"]
    delta = 0.015
    with_huber = lambda m: cfg.place_object.model_copy(update={"silhouette_along_huber_m": m})  # noqa: E731
    fused = place_object(fp, clouds, task, masks, with_huber(delta))
    plain = place_object(fp, clouds, task, masks, with_huber(0.0))
    assert fused.silhouette_applied and np.isfinite(fused.along_disagreement_m)
    assert fused.along_disagreement_m == pytest.approx(plain.along_disagreement_m)
    d = fused.T_world_obj_goal[:3, 3] - plain.T_world_obj_goal[:3, 3]
    ray = (plain.P_obj_goal - plain.silhouette_shift).mean(axis=0) - task.scene_view.T_world_cam[:3, 3]
    r = np.r_[ray[:2], 0.0] / np.linalg.norm(ray[:2])
    expected = float(np.clip(0.5 * plain.along_disagreement_m, -delta, delta))
    np.testing.assert_allclose(d, expected * r, atol=1e-5)  # the ray there: before the fit's shift


def _tilted_hold(rng, tilt: float):
    """The box seen standing upright, grasped with the EE pointing straight down, then held with the wrist
    pitched by ``tilt`` (the arm's start posture is not the nominal one): the held box leans by ``tilt``."""
    import dataclasses

    from artifacts.inputs import GripperState
    from tasks.robot import load_robot

    task, clouds, fp = _setup(rng)
    q = np.array(load_robot("tarot650").arm.nominal_joint_angles) + [0.0, 0.0, tilt]
    T_ee_nominal, _ = grip_transform(task)
    grasp = make_T(T_ee_nominal[:3, :3], [1.95, 0.0, 0.06])
    g = GripperState(T_world_base=task.gripper.T_world_base, joint_angles=q, T_world_ee_grasp=grasp)
    return dataclasses.replace(task, gripper=g), clouds, fp


def test_a_tilted_held_object_is_set_down_standing_as_the_object_view_saw_it():
    """Held leaning 0.15 rad, the box is set down upright (level): the true box's four bottom corners rest
    at one height, within 4 mm of the plane (the cloud has no bottom face); without ``level`` it keeps the
    lean and its corners are 1 cm apart in height. On a support tilted 0.1 rad the object's up axis goes
    onto that support's normal."""
    rng = np.random.default_rng(0)
    task, clouds, fp = _tilted_hold(rng, 0.15)
    _, T_move = grip_transform(task)
    assert np.degrees(np.arccos(T_move[2, 2])) == pytest.approx(np.degrees(0.15), abs=0.01)
    corners = np.array([[2.0 + sx * 0.04, sy * 0.03, 0.0] for sx in (-1, 1) for sy in (-1, 1)])  # true box bottom

    def bottom(cfg, fp=fp):
        out = place_object(fp, clouds, task, None, cfg)
        return out, transform_points(out.T_world_obj_goal @ inv_T(out.T_world_obj_grip) @ T_move, corners)

    out, c = bottom(PlaceObjectConfig(refine="none"))
    assert out.level_correction_rad == pytest.approx(0.15, abs=1e-9)
    np.testing.assert_allclose(out.T_world_obj_goal[:3, 2], [0, 0, 1], atol=1e-12)
    assert np.ptp(c[:, 2]) < 1e-9 and c[:, 2].min() == pytest.approx(0.75, abs=0.004)  # as in the test above
    out0, c0 = bottom(PlaceObjectConfig(refine="none", level=False))
    assert out0.level_correction_rad == 0.0 and np.ptp(c0[:, 2]) > 0.01
    np.testing.assert_allclose(out0.T_world_obj_goal[:3, :3], out0.T_world_obj_grip[:3, :3], atol=1e-12)
    n = np.array([np.sin(0.1), 0.0, np.cos(0.1)])
    tilted = ContactFootprint(P_contact=fp.P_contact, normal=n, height_m=float(n @ [0.3, 0.2, 0.75]),
                              centre=fp.centre, n_candidates=1, n_supported=1, P_candidates=fp.P_candidates)
    out_t, c_t = bottom(PlaceObjectConfig(refine="none"), tilted)
    np.testing.assert_allclose(out_t.T_world_obj_goal[:3, 2], n, atol=1e-12)
    assert np.ptp(c_t @ n) < 1e-9  # flat on the tilted support


def test_the_silhouette_fit_uses_the_mask_the_goal_cloud_was_lifted_from(tmp_path):
    """``Clouds.goal_mask`` (segment's mask less what the depth showed unchanged) overrides segment's."""
    import dataclasses

    from flows.pipeline import DEFAULT
    from tasks.bench.toy import write_toy_task
    from tasks.config import load_config

    cfg = load_config()
    out = DEFAULT.run_plain(write_toy_task(tmp_path / "toy", seed=0, goal_depth="metric"), cfg, until="footprint")
    task, clouds, fp, masks = out["load_task"], out["lift_clouds"], out["footprint"], out["segment"]
    shifted = np.roll(clouds.goal_mask, 6, axis=1)  # a mask 6 px to the right
    other = dataclasses.replace(masks, goal_mask=shifted)
    ref = place_object(fp, dataclasses.replace(clouds, goal_mask=None), task, other, cfg.place_object)
    got = place_object(fp, dataclasses.replace(clouds, goal_mask=shifted), task, masks, cfg.place_object)
    np.testing.assert_allclose(got.T_world_obj_goal, ref.T_world_obj_goal, atol=1e-12)
    own = place_object(fp, clouds, task, other, cfg.place_object)
    assert ref.silhouette_applied and np.linalg.norm(own.T_world_obj_goal[:3, 3] - ref.T_world_obj_goal[:3, 3]) > 1e-3


def test_an_object_whose_mass_is_off_its_rectangle_is_turned_about_its_mass_centre():
    """The editor drew an L-bracket turned by 90 degrees about its centroid, in place. Turned about the
    rectangle's centre (2.3 cm from the centroid) the silhouette fit must move it about 3 cm to match, and
    the real object's centroid with it; turned about the hull's volume centroid (0.6 cm from the
    centroid: the cloud is one-sided) it moves under 1.2 cm."""
    from artifacts.geometry import look_at
    from tasks.lift_clouds import lift_masked
    from tasks.place_object import fit_pivot, mass_centre
    from tasks.silhouette import fit_silhouette, hull_outline
    from tests.tasks.synth import CAM_OBJECT as CAM
    from tests.tasks.synth import K_BENCH as K
    from tests.tasks.synth import l_bracket_boxes
    from tests.tasks.synth import render_solids as render

    c_true = np.array([-0.057 * 2.4 / 6.0, 0.0])  # plate 3.6 cm^3 at x = 0, wall 2.4 cm^3 at x = -5.7 cm
    depth, mask = render(CAM, boxes=l_bracket_boxes())
    P = lift_masked(depth, K, CAM, mask)  # as the object view saw it, one-sided
    n = np.array([0, 0, 1.0])
    assert np.linalg.norm(mass_centre(P, n)[:2] - c_true) < 0.01
    pivot = fit_pivot(P, n, PlaceObjectConfig())
    centre = fit_pivot(P, n, PlaceObjectConfig(fit_pivot="rect_centre"))
    assert np.linalg.norm(centre[:2] - c_true) > 0.02 and np.linalg.norm(pivot[:2] - c_true) < 0.01
    scene_cam = look_at([0.2, -0.7, 0.6], [0.0, 0.0, 0.03])
    _, goal_mask = render(scene_cam, boxes=l_bracket_boxes(90.0, c_true))
    no_depth = np.zeros(goal_mask.shape, np.float32)
    shifts = {}
    for name, base in (("mass", pivot), ("rect_centre", centre)):
        fit = fit_silhouette(hull_outline(P, n), base, n, goal_mask, K, scene_cam, no_depth, search_m=0.06,
                             scales=(1.0,), yaws_deg=tuple(float(a) for a in range(-90, 91, 10)))
        assert abs(abs(np.degrees(fit.yaw_rad)) - 90.0) < 15.0, name
        shifts[name] = float(np.linalg.norm(fit.shift[:2]))
    assert shifts["mass"] < 0.012 and shifts["rect_centre"] > 0.025, shifts
    # A box's hull centroid lies near its rectangle's centre: the pivot stays there.
    box_depth, box_mask = render(CAM, boxes=[(-0.04, 0.04, -0.03, 0.03, 0.0, 0.12)])
    P_box = lift_masked(box_depth, K, CAM, box_mask)
    np.testing.assert_allclose(fit_pivot(P_box, n, PlaceObjectConfig()),
                               fit_pivot(P_box, n, PlaceObjectConfig(fit_pivot="rect_centre")))
