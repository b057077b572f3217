"""visible_fit: the one-sided clouds' bias towards the camera is cancelled, also behind an occluder."""

import numpy as np

from artifacts.geometry import look_at
from tasks.silhouette import box_outline
from tasks.visible_fit import box_surface, visible_samples, visible_shift
from tests.tasks.synth import board_depth

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
N_UP = np.array([0.0, 0.0, 1.0])


def _box(centre_xy, size=(0.08, 0.06, 0.12), z0=0.75, yaw=0.5):
    """Corners (8, 3) of a box standing at ``z0``, in ``box_outline``'s order."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    hx, hy = size[0] / 2, size[1] / 2
    rect = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ R.T + centre_xy
    return np.array([[*p, z] for p in rect for z in (z0, z0 + size[2])])


def _seen(corners, T_world_cam, depth, rng):
    """What the camera sees of the box: its visible surface samples with 1 mm noise (a P_obj_gen)."""
    P, N = box_surface(corners, N_UP, step_m=0.004)
    vis = visible_samples(P, N, K, T_world_cam, depth)
    return P[vis] + rng.normal(0, 0.001, (int(vis.sum()), 3))


def test_box_outline_order_round_trip():
    C = _box((0.3, 0.2))
    np.testing.assert_allclose(np.sort(box_outline(C, N_UP), axis=0), np.sort(C, axis=0), atol=1e-6)


def test_level_view_bias_towards_the_camera_is_cancelled():
    """A shelf at eye height: only the front faces are seen, so P_obj_gen's centroid is ~2 cm in front of
    the box's centre. The real box started there is moved back onto the truth."""
    rng = np.random.default_rng(0)
    T_world_cam = look_at(np.array([0.1, -1.2, 0.82]), np.array([0.3, 0.2, 0.8]))
    depth = np.zeros((480, 640), np.float32)
    true = _box((0.3, 0.2))
    P_gen = _seen(true, T_world_cam, depth, rng)
    start_xy = P_gen[:, :2].mean(axis=0)  # the naive placement: centre over the seen points
    assert np.linalg.norm(start_xy - [0.3, 0.2]) > 0.015
    start = true + np.r_[start_xy - [0.3, 0.2], 0.0]
    shift = visible_shift(start, N_UP, P_gen, K, T_world_cam, depth)
    assert abs(shift[2]) < 1e-9  # in the support plane only
    np.testing.assert_allclose((start + shift)[:, :2].mean(axis=0), [0.3, 0.2], atol=0.004)


def test_part_hidden_behind_a_nearer_surface_is_left_out():
    """A board in front hides the box's lower half; the samples it hides are not expected in P_obj_gen."""
    rng = np.random.default_rng(1)
    eye = np.array([0.3, -1.0, 1.2])
    T_world_cam = look_at(eye, np.array([0.3, 0.2, 0.78]))
    depth = board_depth(K, T_world_cam, y=0.05, z_top=0.86, x_centre=0.3, half_width=0.25)
    true = _box((0.3, 0.2), yaw=0.2)
    P_gen = _seen(true, T_world_cam, depth, rng)
    assert P_gen[:, 2].min() > 0.8  # the bottom really is hidden
    start = true + np.array([0.03, -0.04, 0.0])
    shift = visible_shift(start, N_UP, P_gen, K, T_world_cam, depth)
    np.testing.assert_allclose((start + shift)[:, :2].mean(axis=0), [0.3, 0.2], atol=0.002)  # 4.7 mm off if all counted


def test_hull_surface_samples_a_boxs_top_and_sides_evenly_and_not_its_base():
    from tasks.visible_fit import hull_surface

    corners = _box((0.0, 0.0), size=(0.1, 0.06, 0.04), z0=0.0, yaw=0.0)
    P, N = hull_surface(corners, N_UP, step_m=0.004)
    top, sides = 0.1 * 0.06, 2 * (0.1 + 0.06) * 0.04
    assert abs(len(P) / ((top + sides) / 0.004**2) - 1) < 0.02
    assert P[:, 2].min() > 1e-6  # nothing on the base
    on_top = np.abs(P[:, 2] - 0.04) < 1e-9
    assert abs(on_top.sum() / len(P) - top / (top + sides)) < 0.02  # the same density on every face
    np.testing.assert_allclose(N[on_top], np.tile(N_UP, (on_top.sum(), 1)), atol=1e-9)
    # Every sample on the box's surface, its normal pointing out.
    half = np.array([0.05, 0.03, 0.02])
    q = np.abs(P - [0, 0, 0.02])
    assert np.all(q <= half + 1e-9) and np.all(np.isclose(q, half, atol=1e-9).any(axis=1))
    assert np.all(np.einsum("ij,ij->i", N, P - [0, 0, 0.02]) > 0)


def test_an_l_brackets_visible_surface_is_drawn_from_its_hull_not_its_box():
    """An L-bracket placed at its true pose, seen by a scene camera: the visible part of its bounding box
    (a solid 12 x 5 x 8.6 cm block) has its centroid far from that of what the camera sees of the real
    bracket, so aligning the two moves the bracket off; its hull's visible part is far closer. Four turns."""
    from tasks.lift_clouds import lift_masked
    from tasks.place_object import _fill
    from tasks.silhouette import hull_outline
    from tasks.visible_fit import hull_surface
    from tests.tasks.synth import CAM_OBJECT as CAM
    from tests.tasks.synth import K_BENCH as K_SIM
    from tests.tasks.synth import l_bracket_boxes
    from tests.tasks.synth import render_solids as render

    scene = look_at([0.2, -0.7, 0.6], [0.0, 0.0, 0.03])
    off = {"box": [], "hull": []}
    for turn in (0.0, 90.0, 180.0, 270.0):
        depth, mask = render(CAM, boxes=l_bracket_boxes(turn))
        P = lift_masked(depth, K_SIM, CAM, mask)  # the object view's one-sided cloud
        scene_depth, scene_mask = render(scene, boxes=l_bracket_boxes(turn))
        P_gen = lift_masked(scene_depth, K_SIM, scene, scene_mask)
        floor = np.zeros(scene_depth.shape, np.float32)  # nothing nearer hides the bracket
        V, corners = hull_outline(P, N_UP), box_outline(P, N_UP)
        assert 0.45 < _fill(V, corners, N_UP) < 0.65
        off["box"].append(np.linalg.norm(visible_shift(corners, N_UP, P_gen, K_SIM, scene, floor)))
        off["hull"].append(np.linalg.norm(visible_shift(corners, N_UP, P_gen, K_SIM, scene, floor,
                                                        surface=hull_surface(V, N_UP))))
    assert np.mean(off["hull"]) < 0.6 * np.mean(off["box"]) and max(off["hull"]) < 0.02, off
