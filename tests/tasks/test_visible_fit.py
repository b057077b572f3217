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


def _tray_boxes():
    """A 16 x 12 x 5 cm tray (0.6 cm floor and walls) centred on the origin of the floor z = 0, as boxes."""
    w, h, t = (0.08, 0.06), 0.05, 0.006
    return [(-w[0], w[0], -w[1], w[1], 0.0, t),
            (-w[0], -w[0] + t, -w[1], w[1], t, h), (w[0] - t, w[0], -w[1], w[1], t, h),
            (-w[0] + t, w[0] - t, -w[1], -w[1] + t, t, h), (-w[0] + t, w[0] - t, w[1] - t, w[1], t, h)]


def test_a_trays_visible_surface_is_its_open_shell():
    """A tray placed at its true pose, seen from above by a scene camera: its closed box has a lid at the rim,
    which the camera does not see; it sees the tray's floor and far inner wall. Aligning the box's visible
    part with the cloud moves the tray off; the open shell (``open_top``: the object view saw into the tray)
    stays close. Two scene views; a solid block of the tray's size stays closed."""
    import open3d as o3d

    from tasks.lift_clouds import lift_masked
    from tasks.visible_fit import open_top
    from tests.tasks.synth import CAM_OBJECT as CAM
    from tests.tasks.synth import K_BENCH as K_SIM
    from tests.tasks.synth import render_solids as render

    def lift(depth, K, cam, mask):  # as lift_clouds does: a 5 mm voxel grid
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(lift_masked(depth, K, cam, mask)))
        return np.asarray(pcd.voxel_down_sample(0.005).points)

    depth, mask = render(CAM, boxes=_tray_boxes())
    P = lift(depth, K_SIM, CAM, mask)  # the object view, from above one side
    goal = np.eye(4)  # the tray stays where the object view saw it: any shift is the model's error
    corners = box_outline(P, N_UP)
    shell = open_top(*box_surface(corners, N_UP), N_UP, goal, K_SIM, CAM, depth, mask, 0.015)
    assert shell is not None and np.mean(shell[0] @ N_UP < 0.005) > 0.3  # the floor, at the base
    d_solid, m_solid = render(CAM, boxes=[(-0.08, 0.08, -0.06, 0.06, 0.0, 0.05)])
    P_solid = lift(d_solid, K_SIM, CAM, m_solid)
    closed = box_surface(box_outline(P_solid, N_UP), N_UP)
    assert open_top(*closed, N_UP, goal, K_SIM, CAM, d_solid, m_solid, 0.015) is None
    off = {"closed": [], "open": []}
    for eye in ([0.2, -0.7, 0.6], [-0.5, -0.4, 0.7]):
        scene = look_at(eye, [0.0, 0.0, 0.02])
        scene_depth, scene_mask = render(scene, boxes=_tray_boxes())
        P_gen = lift(scene_depth, K_SIM, scene, scene_mask)
        floor = np.zeros(scene_depth.shape, np.float32)
        off["closed"].append(np.linalg.norm(visible_shift(corners, N_UP, P_gen, K_SIM, scene, floor)))
        off["open"].append(np.linalg.norm(visible_shift(corners, N_UP, P_gen, K_SIM, scene, floor, surface=shell,
                                                        self_occluding=True)))
    assert max(off["open"]) < 0.5 * min(off["closed"]) and max(off["open"]) < 0.008, off


def test_place_object_draws_a_tray_as_its_open_shell_and_a_box_closed():
    import dataclasses

    from artifacts.geometry import make_T, rotation_about_axis
    from artifacts.grounding import Clouds, ContactFootprint, Masks
    from tasks.config_grounding import PlaceObjectConfig
    from tasks.lift_clouds import lift_masked
    from tasks.place_object import grip_transform, place_object
    from tests.tasks.synth import CAM_OBJECT as CAM
    from tests.tasks.synth import K_BENCH as K_SIM
    from tests.tasks.synth import render_solids as render
    from tests.tasks.synth import tiny_task

    T_world_base = make_T(rotation_about_axis(N_UP, 0.4), [1.0, -0.5, 1.6])
    T_ee, _ = grip_transform(tiny_task(T_world_base=T_world_base))
    for boxes, drawn in ((_tray_boxes(), "box+open"), ([(-0.08, 0.08, -0.06, 0.06, 0.0, 0.05)], "box")):
        depth, mask = render(CAM, boxes=boxes)
        task = tiny_task(T_world_base=T_world_base, T_world_ee_grasp=make_T(T_ee[:3, :3], [0.0, 0.0, 0.1]),
                         K=K_SIM, obj_depth=depth, obj_mask=mask, h=480, w=640)
        task = dataclasses.replace(task, object_view=dataclasses.replace(task.object_view, T_world_cam=CAM))
        P = lift_masked(depth, K_SIM, CAM, mask)[::7]
        clouds = Clouds(P_obj=P, P_obj_gen=P + [0.3, 0.2, 0.75], P_world=np.zeros((1, 3)), N_world=N_UP[None],
                        voxel_m=0.005, world_voxel_m=0.01)
        fp = ContactFootprint(P_contact=np.array([[0.3, 0.2, 0.75]]), normal=N_UP, height_m=0.75,
                              centre=np.array([0.3, 0.2, 0.75]), n_candidates=1, n_supported=1,
                              P_candidates=np.array([[0.3, 0.2, 0.75]]))
        grey = np.zeros((480, 640, 3), np.uint8)
        masks = Masks(obj_mask=mask, goal_mask=np.zeros((480, 640), bool), obj_confidence=1.0, goal_confidence=1.0,
                      method="synthetic", obj_rgb=grey, goal_rgb=grey)
        out = place_object(fp, clouds, task, masks, PlaceObjectConfig(refine="visible"))
        assert out.visible_surface == drawn, (drawn, out.visible_surface)
        off = place_object(fp, clouds, task, masks, PlaceObjectConfig(refine="visible", open_margin_m=0.0))
        assert off.visible_surface == "box"
