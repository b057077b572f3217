"""Previews a person judges in a second: legends name every colour, clouds carry depth shading and axes, the
placement is drawn as an outline on the camera image, and every stage's preview is an RGB uint8 image."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts import previews as pv
from artifacts.execution import ExecutionReport
from artifacts.flow import ObjectFlow, SeedPath
from artifacts.grounding import (
    AlignedDepth,
    Clouds,
    ContactFootprint,
    EstimatedDepth,
    GoalRegistration,
    Masks,
    Placement,
)

H, W = 60, 80
K = np.array([[80.0, 0, W / 2], [0, 80.0, H / 2], [0, 0, 1]])


def _has(img: np.ndarray, colour) -> bool:
    return bool(np.all(img == np.asarray(colour, np.uint8), axis=-1).any())


def _box(rng, centre, half=0.05, n=300):
    return np.asarray(centre) + rng.uniform(-half, half, (n, 3))


def test_legend_strip_holds_a_swatch_of_each_colour_and_wraps():
    items = [("scene", pv.GREY), ("goal object", pv.BLUE), ("footprint", pv.GREEN)]
    strip = pv.legend_strip(400, items)
    assert strip.dtype == np.uint8 and strip.ndim == 3 and strip.shape[1] == 400
    for _, c in items:
        assert _has(strip, c)
    narrow = pv.legend_strip(120, items)  # too narrow for one line: wrapped onto more
    assert narrow.shape[0] > strip.shape[0] and all(_has(narrow, c) for _, c in items)
    assert (pv.caption(200, "a long caption " * 10)[..., 0] < 100).any()  # text ink


def test_scatter_render_shades_by_depth_draws_axes_scale_and_legend():
    rng = np.random.default_rng(0)
    # Viewed from azimuth 0 (looking along -x), elevation 0: larger x is nearer the viewer.
    near, far = _box(rng, [1.0, -0.3, 0.0]), _box(rng, [-1.0, 0.3, 0.0])
    img = pv.scatter_render([(near, (200, 200, 200), "near"), (far, (200, 200, 200), "far")], (300, 200),
                            azimuth_deg=0.0, elevation_deg=0.0)
    assert img.dtype == np.uint8 and img.shape[1] == 300 and img.shape[0] > 200  # the legend strip below
    plot = img[:200]
    # Screen right is +y here: the near box is drawn on the left half, the far one on the right.
    left, right = plot[:, :150].reshape(-1, 3), plot[:, 150:].reshape(-1, 3)
    grey = lambda P: P[(P[:, 0] == P[:, 1]) & (P[:, 1] == P[:, 2]) & (P[:, 0] < 250) & (P[:, 0] > 60)]  # noqa: E731
    assert grey(left)[:, 0].mean() > grey(right)[:, 0].mean() + 40  # nearer is brighter
    assert _has(plot[150:, :60], pv.RED) and _has(plot[150:, :60], pv.BLUE)  # axes bottom left (x, z)
    assert (plot[180:, 200:, 0] < 60).any()  # the scale bar's ink bottom right
    assert _has(img[200:], (200, 200, 200))  # the legend swatch
    # Unlabelled layers and legend=False: the plot alone.
    assert pv.scatter_render([(near, pv.RED)], (300, 200), legend=False).shape == (200, 300, 3)
    assert pv.scatter_render([(np.zeros((0, 3)), pv.RED)], (50, 40)).shape == (40, 50, 3)


def test_outline_of_projected_points_lands_where_the_camera_sees_them():
    T_world_cam = np.eye(4)
    T_world_cam[:3, 3] = [0.1, -0.2, 0.0]
    P_cam = np.array([[0.0, 0.0, 1.0], [0.1, 0.05, 1.0], [-0.1, 0.05, 1.0], [0.0, -0.1, 2.0]])
    uv, z = pv.project_points(P_cam + T_world_cam[:3, 3], K, T_world_cam)
    assert np.allclose(z, P_cam[:, 2])
    assert np.allclose(uv, (P_cam @ K.T)[:, :2] / P_cam[:, 2:])
    square = np.array([[x, y, 1.0] for x in np.linspace(-0.1, 0.1, 5) for y in np.linspace(-0.1, 0.1, 5)])
    img = pv.hull_outline(np.zeros((H, W, 3), np.uint8), square + T_world_cam[:3, 3], K, T_world_cam, pv.ORANGE, 1)
    ys, xs = np.nonzero(img.any(axis=-1))  # drawn (anti-aliased) pixels on black
    assert abs(xs.min() - (W / 2 - 8)) <= 1 and abs(xs.max() - (W / 2 + 8)) <= 1
    assert abs(ys.min() - (H / 2 - 8)) <= 1 and abs(ys.max() - (H / 2 + 8)) <= 1
    assert not img[H // 2 - 5:H // 2 + 5, W // 2 - 5:W // 2 + 5].any()  # an outline, not a fill
    assert img[ys, xs, 0].max() > 200 and img[ys, xs, 2].max() < 60  # orange
    dashed = pv.hull_outline(np.zeros((H, W, 3), np.uint8), square, K, np.eye(4), pv.GREEN, 1, dashed=True)
    assert 0 < dashed.any(axis=-1).sum() < img.any(axis=-1).sum()
    m = np.zeros((H, W), bool)
    m[20:40, 30:50] = True
    out = pv.mask_outline(np.zeros((H, W, 3), np.uint8), m, pv.GREEN, 1, fill_alpha=0.0)
    assert out[20, 35:45, 1].min() > 100 and not out[30, 35:45].any()  # the edge drawn, the inside left alone


def test_histogram_and_colour_bars():
    img = pv.histogram([0.5, 1.5, 1.7, 30.0], np.arange(6), "n=4", "CPE (cm)", (260, 170))
    assert img.shape == (170, 260, 3) and img.dtype == np.uint8 and _has(img, pv.BLUE)
    d = np.linspace(0.5, 3.0, H * W, dtype=np.float32).reshape(H, W)
    d[0, :10] = 0
    bar = pv.depth_with_bar(d, "depth")
    assert bar.shape[0] > H and bar.shape[1] == W and (bar[:H][0, :10] == 0).all()


def _clouds(rng):
    P_world = np.concatenate([np.c_[rng.uniform(-0.5, 0.5, (2000, 2)), np.zeros(2000)],
                              np.c_[rng.uniform(-0.5, 0.5, 500), np.full(500, 0.5), rng.uniform(0, 0.6, 500)]])
    gen = _box(rng, [0.0, 0.0, 0.06], 0.04)
    return Clouds(P_obj=_box(rng, [0.3, 0.3, 0.06], 0.04), P_obj_gen=gen, P_world=P_world,
                  N_world=np.tile([0, 0, 1.0], (len(P_world), 1)), voxel_m=0.005, world_voxel_m=0.01,
                  goal_mask=np.zeros((H, W), bool), gen_occluded=np.arange(len(gen)) < 20, n_obj_base=30)


def test_grounding_previews_are_rgb_with_their_legend_colours():
    rng = np.random.default_rng(0)
    c = _clouds(rng)
    pr = c.previews()
    assert set(pr) == {"clouds", "P_obj", "lifted_goal_mask"}
    assert _has(pr["clouds"][-20:], pv.GREY) and _has(pr["clouds"][-20:], pv.BLUE)
    assert _has(pr["clouds"][-20:], pv.ORANGE)  # the points next to an occluder are named too
    assert _has(pr["P_obj"][-20:], pv.RED) and _has(pr["P_obj"][-20:], pv.PURPLE)  # measured / base completion
    contact = np.c_[rng.uniform(-0.03, 0.03, (50, 2)), np.zeros(50)]
    fp = ContactFootprint(P_contact=contact, normal=np.array([0, 0, 1.0]), height_m=0.0, centre=np.zeros(3),
                          n_candidates=60, n_supported=50, P_candidates=contact + [0, 0, 0.005])
    assert _has(fp.previews()["footprint"][-20:], pv.GREEN) and _has(fp.previews()["footprint"][-20:], pv.BLUE)
    pl = Placement(T_world_ee=np.eye(4), P_obj_grip=c.P_obj, T_world_obj_grip=np.eye(4), T_world_obj_goal=np.eye(4),
                   P_obj_goal=c.P_obj - [0.3, 0.3, 0.0], yaw_correction_rad=0.0, P_contact=contact,
                   grounding="contact", n_completed=40)
    img = pl.previews()["placement"]
    assert img.dtype == np.uint8 and img.shape[1] == 804  # the whole move and, from above, the placement
    for col in (pv.GREEN, pv.RED, pv.ORANGE, pv.PURPLE):
        assert _has(img[-20:], col)
    rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    m = np.zeros((H, W), bool)
    m[10:30, 10:30] = True
    masks = Masks(obj_mask=m, goal_mask=m, obj_confidence=0.9, goal_confidence=0.8, method="x", obj_rgb=rgb,
                  goal_rgb=rgb)
    assert set(masks.previews()) == {"obj_mask", "goal_mask"}
    assert _has(masks.previews()["goal_mask"][-16:], pv.BLUE) and _has(masks.previews()["obj_mask"][:H], pv.GREEN)
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=rgb, valid=m, n_matches=50, n_inliers=40,
                           reproj_error_px=0.5).previews()["registered"]
    assert reg.shape[0] > H and _has(reg[:H], pv.GREEN)
    d = np.linspace(1, 2, H * W, dtype=np.float32).reshape(H, W)
    for kind in ("relative_inverse", "metric"):
        est = EstimatedDepth(depth_est=d, valid=np.ones((H, W), bool), kind=kind, backend="sim").previews()
        assert est["depth_est"].shape[1] == W and est["depth_est"].shape[0] > H
    al = AlignedDepth(depth_gen=d, scale=1.0, shift=0.0, space="inverse", inlier_fraction=0.9, residual_median_m=0.01,
                      residual_p90_m=0.02, n_fit_pixels=100, residual_m=np.full((H, W), 0.02, np.float32)).previews()
    assert al["residual"].shape[0] > H and al["depth_gen"].dtype == np.uint8


def test_planning_and_execution_previews():
    rng = np.random.default_rng(0)
    c = _clouds(rng)
    path = np.linspace([0.3, 0.3, 0.3], [0.0, 0.0, 0.1], 20)
    Ts = np.repeat(np.eye(4)[None], 20, axis=0)
    Ts[:, :3, 3] = path
    sp = SeedPath(Ts_world_obj=Ts, planner="straight_line", planning_time_s=0.1, straight_line_valid=True,
                  min_clearance_m=0.05, n_escape=0, n_descent=3, descent_normal=np.array([0, 0, 1.0]),
                  P_world_preview=c.P_world)
    img = sp.previews()["seed_path"]
    assert img.dtype == np.uint8 and _has(img, pv.BLUE) and _has(img, pv.GREY)
    P = np.stack([c.P_obj + p - path[0] for p in path])
    fl = ObjectFlow(P=P, Ts_world_obj=Ts, Ts_world_ee=Ts, t=np.linspace(0, 3, 20), min_clearance_m=0.04,
                    smoothness_cost=1.0, n_iterations=2, solver="piqp", converged=True, flow_valid=True,
                    n_fixed_start=0, n_descent=3, p_seed=path, P_world_preview=c.P_world)
    img = fl.previews()["flow"]
    for col in (pv.RED, pv.BLUE, pv.PURPLE, pv.ORANGE):
        assert _has(img, col)
    K7 = np.c_[path, np.tile([1.0, 0, 0, 0], (20, 1))]
    ex = ExecutionReport(target="sim", success=True, reason="ok", t=np.linspace(0, 5, 20), base_pose=K7,
                         joints=np.zeros((20, 3)), ee_pose=K7, obj_pose=K7, ee_error_rms_m=0.01, ee_error_max_m=0.02,
                         release_error_m=0.005, mcap_path="", ee_target=K7, t_release=4.0,
                         keyframes=rng.integers(0, 255, (3, 40, 50, 3), dtype=np.uint8))
    pr = ex.previews()
    assert set(pr) == {"chase_start", "chase_release", "chase_end", "trajectory"}
    assert pr["chase_end"].shape[1] == 50 and pr["chase_end"].shape[0] > 40  # captioned
    assert _has(pr["trajectory"], pv.BLUE) and _has(pr["trajectory"], pv.RED)


@pytest.mark.parametrize("n", [1, 5000])
def test_single_marker_and_large_clouds_render(n):
    img = pv.scatter_render([(np.random.default_rng(0).normal(size=(n, 3)), pv.GREEN, "x")], (120, 90))
    assert _has(img[:90], pv.GREEN)
