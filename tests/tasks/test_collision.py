"""Scene distance index and support patch (tasks.collision); carried collision body (tasks.carried)."""

from __future__ import annotations

import numpy as np
import pytest

from tasks.bench.perf_flow import box_surface
from tasks.carried import carried_body
from tasks.collision import SceneIndex, support_patch_mask, voxel_downsample
from tasks.robot import load_robot


def test_distances_exact_near_and_far_flagged_correctly():
    rng = np.random.default_rng(0)
    P, N = box_surface((0, 0, 0), (0.5, 0.5, 0.1), 0.01, rng)
    idx = SceneIndex(P, N, flag_radius_m=0.05, res_m=0.02)
    Q = rng.uniform(-0.3, 0.8, (2000, 3))
    brute = np.sqrt(((Q[:, None] - P[None]) ** 2).sum(-1)).min(1)
    d = idx.distances(Q)
    near = brute <= 0.05
    assert np.allclose(d[near], brute[near])  # everything within the flag radius is exact
    assert np.all(d[~near] > 0.05)  # the rest is reported farther (exact or inf), never closer
    dd, G = idx.distances_gradients(Q[near])
    assert np.allclose(np.linalg.norm(G, axis=1), 1.0)


def test_voxel_downsample_subsets():
    rng = np.random.default_rng(0)
    P = rng.random((5000, 3)) * 0.1
    Q = voxel_downsample(P, 0.02, max_points=50)
    assert len(Q) == 50 and np.isin(Q, P).all()


def test_carried_body_margins_and_support_patch():
    rng = np.random.default_rng(0)
    P_o, _ = box_surface((-0.04, -0.04, -0.05), (0.04, 0.04, 0.05), 0.005, rng)
    T_grip = np.eye(4)
    T_ee = np.eye(4)
    T_ee[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    T_ee[2, 3] = 0.02
    body = carried_body(P_o, T_grip, T_ee, load_robot("tarot650"), 0.015, 128, 0.02, "full", 0.03)
    assert (body.kind == 0).sum() <= 128 and set(np.unique(body.kind)) == {0, 1, 2}
    assert np.all(body.margins[body.kind == 0] == 0.02) and np.all(body.margins[body.kind > 0] > 0.03)
    table, _ = box_surface((-0.5, -0.5, -0.1), (0.5, 0.5, 0.0), 0.01, rng)
    goal = P_o + [0, 0, 0.05]
    m = support_patch_mask(table, goal, np.array([0, 0, 1.0]), 0.0, 0.03)
    assert m.any() and np.all(np.abs(table[m, :2]).max(1) <= 0.04 + 0.03 + 1e-9)
    assert not m[np.abs(table[:, :2]).max(1) > 0.08].any()


def test_voxel_downsample_keeps_the_first_point_of_each_cell():
    """The 1-D cell key picks exactly the points a row-wise unique over integer cells picks."""
    from tasks.collision import voxel_downsample

    rng = np.random.default_rng(0)
    P = rng.uniform(-2.0, 3.0, (5000, 3))
    _, first = np.unique(np.floor(P / 0.1).astype(np.int64), axis=0, return_index=True)
    np.testing.assert_array_equal(voxel_downsample(P, 0.1), P[np.sort(first)])
    assert len(voxel_downsample(P, 0.1, max_points=50)) == 50


def test_region_index_answers_as_the_whole_scene():
    rng = np.random.default_rng(0)
    P, N = box_surface((0, 0, 0), (1.5, 1.0, 0.1), 0.02, rng)
    Q = rng.uniform(-0.3, 1.8, (3000, 3))
    Q[:, 2] = rng.uniform(-0.2, 0.4, 3000)
    whole = SceneIndex(P, N, flag_radius_m=0.08, res_m=0.02)
    region = SceneIndex(P, N, flag_radius_m=0.08, res_m=0.02, region=(np.array([0.2, 0.2, -0.1]),
                                                                       np.array([0.6, 0.5, 0.3])))
    assert len(region._core_ids) < len(P) / 4  # the region holds a small part of the scene
    inside = np.all((Q >= region.region[0]) & (Q <= region.region[1]), axis=1)
    d_in = region.distances(Q[inside])
    assert region._full is None  # queries inside the region never build the whole scene's index
    brute = np.concatenate([np.sqrt(((q[:, None] - P[None]) ** 2).sum(-1)).min(1) for q in np.array_split(Q, 30)])
    near = brute[inside] <= 0.08
    assert region.near_mask(Q[inside])[near].all()  # conservative: nothing within the flag radius is missed
    assert np.allclose(d_in[near], brute[inside][near]) and np.all(d_in[~near] > 0.08)
    assert region.min_distance(Q[inside]) == whole.min_distance(Q[inside]) == brute[inside].min()
    # Outside the region (and exact nearest beyond the pad) the whole scene's index answers.
    d, i = region.nearest(Q)
    assert np.allclose(d, brute) and np.array_equal(d, whole.nearest(Q)[0])
    dg, G = region.distances_gradients(Q)
    dw, Gw = whole.distances_gradients(Q)
    m = brute <= 0.08
    assert np.allclose(dg[m], dw[m]) and np.allclose(G[m], Gw[m]) and np.all(dg[~m] > 0.08)


def test_box_object_model_covers_the_side_the_object_view_did_not_see():
    """Only the top and the -y face were seen: the cloud alone ends at y = -0.03 behind, the box model
    reaches the hidden +y face, so a wall there is kept at the clearance too."""
    rng = np.random.default_rng(0)
    P, _ = box_surface((-0.04, -0.03, -0.05), (0.04, 0.03, 0.05), 0.005, rng)
    seen = P[(P[:, 2] > 0.05 - 1e-9) | (P[:, 1] < -0.03 + 1e-9)]
    args = (np.eye(4), np.eye(4), load_robot("tarot650"), 0.01, 256, 0.02, "none", 0.03)
    cloud = carried_body(seen, *args, object_model="cloud")
    box = carried_body(seen, *args, object_model="box")
    side = lambda b: b.P_obj[b.P_obj[:, 2] < 0.045]  # noqa: E731  (below the top face)
    assert side(cloud)[:, 1].max() < -0.025  # of the sides only the seen -y face
    assert side(box)[:, 1].max() > 0.025
    assert np.abs(box.P_obj).max(axis=0) == pytest.approx([0.04, 0.03, 0.05], abs=0.006)


def test_unobserved_fraction_counts_the_envelope_outside_the_scene_view():
    """A camera 3 m back sees the AM whole; pointed down at the floor in front of it, it sees none of it."""
    from artifacts.geometry import look_at, make_T
    from tasks.carried import unobserved_fraction

    rng = np.random.default_rng(0)
    robot = load_robot("tarot650")
    P_o, _ = box_surface((-0.04, -0.04, -0.05), (0.04, 0.04, 0.05), 0.005, rng)
    T_ee = np.eye(4)
    T_ee[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    body = carried_body(P_o, np.eye(4), T_ee, robot, 0.015, 128, 0.02, "full", 0.03)
    K = np.array([[460.0, 0, 320], [0, 460.0, 240], [0, 0, 1]])
    Ts = np.stack([make_T(t=[0, 0, z]) for z in (0.0, 0.05, 0.1)])
    whole = look_at(np.array([0.0, -3.0, 0.4]), np.array([0.0, 0.0, 0.3]))
    floor = look_at(np.array([0.0, -3.0, 0.4]), np.array([0.0, -2.0, -1.0]))
    assert unobserved_fraction(body, Ts, K, whole, np.zeros((480, 640))) == 0.0
    assert unobserved_fraction(body, Ts, K, floor, np.zeros((480, 640))) == 1.0
    no_env = carried_body(P_o, np.eye(4), T_ee, robot, 0.015, 128, 0.02, "gripper", 0.03)
    assert unobserved_fraction(no_env, Ts, K, floor, np.zeros((480, 640))) == 0.0


def test_support_patch_follows_the_supports_own_depth_noise_but_keeps_an_obstacle():
    """A board seen with 8 mm depth noise: its points scatter up to 3 cm, and with the fixed 1.5 cm tolerance
    some of those under the goal stay obstacles; the tolerance set by the board's own scatter (median + 3.5
    robust sigmas) takes in all that face up. A 2.5 cm block on a clean board under a fifth of the patch is
    still an obstacle (the robust scatter ignores it), and so is a low wall whose points face sideways."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.2, 0.2, (20000, 2))
    goal, _ = box_surface((-0.04, -0.04, 0.0), (0.04, 0.04, 0.1), 0.005, rng)
    up = np.array([0, 0, 1.0])
    under = np.all(np.abs(xy) <= 0.04 + 0.03, axis=1)  # in the plane within grow_m of the footprint (box corners)
    noisy = np.c_[xy, np.clip(rng.normal(0, 0.008, len(xy)), -0.025, 0.025)]
    N_up = np.tile(up, (len(xy), 1))
    fixed = support_patch_mask(noisy, goal, up, 0.0, 0.03, noise_k=0.0, N_world=N_up)
    adaptive = support_patch_mask(noisy, goal, up, 0.0, 0.03, N_world=N_up)
    core = np.all(np.abs(xy) <= 0.06, axis=1)  # well inside the grown footprint
    assert (~fixed[core]).sum() > 30 and adaptive[core].all()
    assert not adaptive[~under].any()  # the rest of the board is still an obstacle
    clean = np.c_[xy, rng.normal(0, 0.001, len(xy))]
    block = core & (xy[:, 0] > 0.03)  # a fifth of the patch or less
    clean[block, 2] = 0.025
    m = support_patch_mask(clean, goal, up, 0.0, 0.03, N_world=N_up)
    assert not m[block].any() and m[core & ~block].all()
    # A low wall beside the goal on the noisy board (its points face sideways) stays an obstacle.
    wall = core & (np.abs(xy[:, 0] - 0.05) < 0.004)
    N_wall = N_up.copy()
    N_wall[wall] = [-1.0, 0.0, 0.0]
    noisy[wall, 2] = rng.uniform(0.016, 0.025, wall.sum())
    m = support_patch_mask(noisy, goal, up, 0.0, 0.03, N_world=N_wall)
    assert not m[wall].any()
    assert not support_patch_mask(noisy, goal, up, 0.0, 0.03)[wall].any()  # without normals: the fixed tolerance


def test_box_object_model_points_lie_on_the_box_faces():
    """A cell of the collision grid keeps its first point: the box's, on the object's outside, wherever the
    box passes through the cell. Kept from the cloud first, a cell took a cloud point, which lies up to a few
    millimetres inside (noise, voxel centroids) or a cell away on another face, so a wall beside the object
    read further than it was (seed-0 t056: the block then touched the tray wall)."""
    from tasks.silhouette import box_outline
    from tasks.visible_fit import box_surface as faces

    rng = np.random.default_rng(1)
    P, N = box_surface((-0.05, -0.025, 0.0), (0.05, 0.025, 0.04), 0.0025, rng)
    seen = (P[:, 2] > 0.04 - 1e-9) | (P[:, 1] < -0.025 + 1e-9)  # the top and the -y face
    P = P[seen] - N[seen] * rng.uniform(0.0, 0.003, (seen.sum(), 1))  # inside the faces by up to 3 mm
    body = carried_body(P, np.eye(4), np.eye(4), load_robot("tarot650"), 0.015, 256, 0.02, "none", 0.03,
                        object_model="box")
    up = np.array([0.0, 0.0, 1.0])
    S, _ = faces(box_outline(P, up), up, step_m=0.015)
    cells = {tuple(c) for c in np.floor(S / 0.015).astype(int)}  # voxel_downsample's grid
    d = np.linalg.norm(body.P_obj[:, None] - S[None], axis=2).min(axis=1)
    assert np.count_nonzero(d < 1e-9) == len(cells)  # one box sample per cell the box passes through
