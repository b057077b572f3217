"""footprint: a box on a plane; no support raises NoSupportFound."""

import numpy as np
import pytest

from artifacts.grounding import Clouds
from tasks.config_grounding import FootprintConfig
from tasks.errors import GroundingInconsistent, NoSupportFound
from tasks.footprint import footprint


def box_surface(centre_xy, size, z0, rng, step=0.005, faces=("top", "-x", "-y")):
    """Points (N, 3) on the visible faces of an axis-aligned box standing at height z0."""
    (cx, cy), (sx, sy, sz) = centre_xy, size
    xs, ys, zs = (np.arange(-s / 2, s / 2 + 1e-9, step) for s in (sx, sy, sz))
    pts = []
    if "top" in faces:
        X, Y = np.meshgrid(xs, ys)
        pts.append(np.c_[X.ravel() + cx, Y.ravel() + cy, np.full(X.size, z0 + sz)])
    if "-x" in faces:
        Y, Z = np.meshgrid(ys, zs + sz / 2)
        pts.append(np.c_[np.full(Y.size, cx - sx / 2), Y.ravel() + cy, Z.ravel() + z0])
    if "-y" in faces:
        X, Z = np.meshgrid(xs, zs + sz / 2)
        pts.append(np.c_[X.ravel() + cx, np.full(X.size, cy - sy / 2), Z.ravel() + z0])
    P = np.concatenate(pts)
    return P + rng.normal(0, 0.001, P.shape)


def plane(z, rng, half=0.5, step=0.01):
    g = np.arange(-half, half + 1e-9, step)
    X, Y = np.meshgrid(g, g)
    P = np.c_[X.ravel(), Y.ravel(), np.full(X.size, z)]
    return P + rng.normal(0, 0.0005, P.shape)


def clouds(P_gen, P_world, P_obj=None):
    N = np.tile([0.0, 0.0, 1.0], (len(P_world), 1))
    return Clouds(P_obj=P_gen if P_obj is None else P_obj, P_obj_gen=P_gen, P_world=P_world, N_world=N,
                  voxel_m=0.005, world_voxel_m=0.01)


def test_box_on_plane():
    rng = np.random.default_rng(0)
    P_gen = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.5, rng)
    fp = footprint(clouds(P_gen, plane(0.5, rng)), None, FootprintConfig())
    np.testing.assert_allclose(fp.centre, [0.2, 0.1, 0.5], atol=0.005)
    assert fp.normal @ [0, 0, 1] > np.cos(np.radians(2))
    assert fp.height_m == pytest.approx(0.5, abs=0.002)
    assert fp.n_supported == fp.n_candidates > 0 and len(fp.P_contact) >= 20
    assert np.all(np.abs(fp.P_contact[:, :2] - [0.2, 0.1]) <= [0.04 + 3e-3, 0.03 + 3e-3])


def test_box_on_lower_of_two_levels():
    """A shelf above the box's contact height (out of the vertical tolerance) is not taken as its support."""
    rng = np.random.default_rng(0)
    P_gen = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.5, rng)
    two_levels = np.concatenate([plane(0.5, rng), plane(0.62, rng, half=0.1)])
    fp = footprint(clouds(P_gen, two_levels), None, FootprintConfig())
    assert fp.height_m == pytest.approx(0.5, abs=0.002)


def test_no_support_raises():
    rng = np.random.default_rng(0)
    P_gen = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.9, rng)  # floating 40 cm above the plane
    with pytest.raises(NoSupportFound, match="upward-facing support surface"):
        footprint(clouds(P_gen, plane(0.5, rng)), None, FootprintConfig())


def test_support_points_on_no_level_plane_raise_instead_of_a_nan_footprint():
    """Up-facing normals (what the scene cloud reports) on points that climb 45 degrees: the candidates
    match them, but no plane within the level tolerance holds three; the footprint must fail, not come
    out with an empty contact set and a NaN centre (hard seed-1 t032 did, then crashed place_object)."""
    rng = np.random.default_rng(0)
    g = np.arange(-0.1, 0.1 + 1e-9, 0.02)
    P_world = np.c_[g + 0.2, np.full(g.size, 0.1), 0.5 + g] + rng.normal(0, 0.0005, (g.size, 3))
    P_gen = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.5, rng)
    with pytest.raises(NoSupportFound, match="lie on no plane within 25 deg of level"):
        footprint(clouds(P_gen, P_world), None, FootprintConfig())


def test_goal_object_much_taller_or_flatter_than_the_real_one_is_inconsistent():
    """A goal mask on a flat recoloured patch (or an object-view mask on half the object) gives heights
    that disagree; placing by it would be wrong, so it is an error, not a placement."""
    rng = np.random.default_rng(0)
    P_gen = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.5, rng)
    flat_real = box_surface((0.0, 0.0), (0.08, 0.06, 0.02), 0.0, rng)  # 2 cm tall vs 10 cm in the goal
    c = Clouds(P_obj=flat_real, P_obj_gen=P_gen, P_world=plane(0.5, rng), N_world=np.tile([0, 0, 1.0], (10201, 1)),
               voxel_m=0.005, world_voxel_m=0.01)
    msg = r"stands 10\.. cm above its support but the real object is 2\.. cm"
    with pytest.raises(GroundingInconsistent, match=msg):
        footprint(c, None, FootprintConfig())
    real = box_surface((0.0, 0.0), (0.08, 0.06, 0.11), 0.0, rng)  # the editor drew it 10% smaller: fine
    fp = footprint(Clouds(P_obj=real, P_obj_gen=P_gen, P_world=c.P_world, N_world=c.N_world, voxel_m=0.005,
                          world_voxel_m=0.01), None, FootprintConfig())
    assert fp.height_m == pytest.approx(0.5, abs=0.002)


def test_l_bracket_seen_from_the_front_is_as_tall_as_the_real_one():
    """An L-bracket seen from the front above: its 12 x 10 cm plate fills most of the goal mask and its
    8 cm upright, seen edge-on, only a strip. Its height is its top, not the height most points have."""
    rng = np.random.default_rng(0)
    plate = box_surface((0.2, 0.1), (0.12, 0.10, 0.004), 0.5, rng, step=0.003)
    upright = box_surface((0.2, 0.15), (0.12, 0.004, 0.08), 0.5, rng, faces=("top", "-y"), step=0.006)[::3]
    P_gen = np.concatenate([plate, upright])
    assert np.percentile(P_gen[:, 2] - 0.5, 95) < 0.3 * 0.08  # the bulk is low
    real = np.concatenate([box_surface((0.0, 0.0), (0.12, 0.10, 0.004), 0.0, rng),
                           box_surface((0.0, 0.05), (0.12, 0.004, 0.08), 0.0, rng)])
    c = Clouds(P_obj=real, P_obj_gen=P_gen, P_world=plane(0.5, rng), N_world=np.tile([0, 0, 1.0], (10201, 1)),
               voxel_m=0.005, world_voxel_m=0.01)
    assert footprint(c, None, FootprintConfig()).height_m == pytest.approx(0.5, abs=0.002)


def test_a_reading_far_too_low_stands_only_for_an_object_that_is_mostly_low_from_above():
    """Seed-0 t068: the goal mask holds an L-bracket's plate only (its upright, shaded, read as a cast
    shadow): 0.4 cm of an 8 cm object. Seen from above the bracket is mostly that plate, so the reading
    stands; the same flat cloud against a box of the bracket's size is no view of it."""
    from tasks.footprint import low_top_share

    rng = np.random.default_rng(0)
    plate_only = box_surface((0.2, 0.1), (0.12, 0.10, 0.004), 0.5, rng, step=0.003)
    bracket = np.concatenate([box_surface((0.0, 0.0), (0.12, 0.10, 0.004), 0.0, rng),
                              box_surface((0.0, 0.05), (0.12, 0.004, 0.08), 0.0, rng)])
    block = box_surface((0.0, 0.0), (0.12, 0.10, 0.08), 0.0, rng)
    assert low_top_share(bracket, 0.014, 0.01) > 0.8 and low_top_share(block, 0.014, 0.01) < 0.2
    world = plane(0.5, rng)
    make = lambda real: Clouds(P_obj=real, P_obj_gen=plate_only, P_world=world,  # noqa: E731
                               N_world=np.tile([0, 0, 1.0], (len(world), 1)), voxel_m=0.005, world_voxel_m=0.01)
    fp = footprint(make(bracket), None, FootprintConfig())
    assert fp.height_m == pytest.approx(0.5, abs=0.002) and fp.height_ratio < 0.1
    with pytest.raises(GroundingInconsistent, match=r"ratio 0\.0\d"):
        footprint(make(block), None, FootprintConfig())
    with pytest.raises(GroundingInconsistent, match=r"ratio 0\.0\d"):
        footprint(make(bracket), None, FootprintConfig(low_top_tol_m=0.0))


def test_a_plane_tilted_through_a_handful_of_noisy_support_points_is_taken_level():
    """Hard t009: seven points of a box top, under a centimetre of sensor noise, fit a plane tilted 23
    degrees, which levelled the tray onto a slope. So few points cannot show a tilt: the level plane at
    their median height stands; a well-sampled tilted support keeps its tilt."""
    from tasks.footprint import fit_plane_robust

    rng = np.random.default_rng(2)
    few = np.c_[rng.uniform(-0.015, 0.015, (7, 2)), 0.5 + 0.008 * rng.standard_normal(7)]
    n, _, _ = fit_plane_robust(few, 0.006, 25.0, np.random.default_rng(0))
    assert np.degrees(np.arccos(n[2])) > 15  # what the fit alone makes of them
    n, h, inl = fit_plane_robust(few, 0.006, 25.0, np.random.default_rng(0), min_tilted_points=20)
    assert n[2] == 1.0 and h == pytest.approx(0.5, abs=0.004) and inl.sum() >= 5
    slope = np.radians(8.0)
    xy = rng.uniform(-0.1, 0.1, (400, 2))
    ramp = np.c_[xy, 0.5 + np.tan(slope) * xy[:, 0] + 0.001 * rng.standard_normal(400)]
    n, _, _ = fit_plane_robust(ramp, 0.006, 25.0, np.random.default_rng(0), min_tilted_points=20)
    assert np.degrees(np.arccos(n[2])) == pytest.approx(8.0, abs=0.5)


def test_goal_depth_off_in_scale_is_rescaled_along_the_camera_rays():
    """The generated object's depth is 15% too far: its lowest points sink 15 cm below the table, out of
    the search tolerance. Scaled back about the camera centre it stands on the table where it should."""
    import dataclasses

    from artifacts.geometry import make_T
    from tests.tasks.synth import tiny_task

    rng = np.random.default_rng(0)
    o = np.array([0.0, -1.5, 1.5])
    P_true = box_surface((0.2, 0.1), (0.08, 0.06, 0.1), 0.5, rng)
    P_gen = o + 1.15 * (P_true - o)
    task = tiny_task()
    task = dataclasses.replace(task, scene_view=dataclasses.replace(task.scene_view, T_world_cam=make_T(t=o)))
    with pytest.raises(NoSupportFound, match="also after rescaling"):
        footprint(clouds(P_gen, plane(0.5, rng)), None, FootprintConfig())
    fp = footprint(clouds(P_gen, plane(0.5, rng)), task, FootprintConfig())
    assert fp.depth_rescale == pytest.approx(1 / 1.15, abs=0.01)
    assert fp.height_m == pytest.approx(0.5, abs=0.002)
    np.testing.assert_allclose(fp.centre[:2], [0.2, 0.1], atol=0.01)


def _task_with_camera(eye, target, depth=None):
    import dataclasses

    from artifacts.geometry import look_at
    from tests.tasks.synth import tiny_task

    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    depth = np.zeros((480, 640), np.float32) if depth is None else depth
    task = tiny_task(scene_depth=depth, K=K)
    view = dataclasses.replace(task.scene_view, T_world_cam=look_at(np.asarray(eye, float), np.asarray(target, float)))
    return dataclasses.replace(task, scene_view=view)


def test_support_seen_edge_on_is_taken_from_the_object_itself():
    """A top shelf at eye height: the scene camera sees no up-facing points of it (only the floor far
    below), but the object's own lowest points give the height: level rays move depth errors sideways."""
    rng = np.random.default_rng(0)
    P_gen = box_surface((0.2, 0.6), (0.08, 0.06, 0.1), 1.1, rng, faces=("-y",))
    P_world = plane(0.0, rng)
    with pytest.raises(NoSupportFound):
        footprint(clouds(P_gen, P_world), _task_with_camera([0.2, -1.2, 1.8], [0.2, 0.6, 1.1]), FootprintConfig())
    fp = footprint(clouds(P_gen, P_world), _task_with_camera([0.2, -1.2, 1.12], [0.2, 0.6, 1.1]), FootprintConfig())
    assert fp.support_source == "goal_object" and fp.depth_rescale == 1.0
    assert fp.height_m == pytest.approx(1.1, abs=0.004)
    np.testing.assert_allclose(fp.normal, [0, 0, 1.0])


def test_object_standing_behind_an_occluder_gets_the_support_below():
    """Only the object's upper part shows over a box in front of it, so its lowest visible points float
    6 cm over the table (beyond the search tolerance). The scene depth shows the nearer surface there:
    the support is the table below, not a rescale of the depth onto something else."""
    rng = np.random.default_rng(0)
    task = _task_with_camera([0.2, -1.0, 1.3], [0.2, 0.2, 0.75])
    # Scene depth: the 12 cm tall front face of a box at y = 0.1, in front of the goal.
    import dataclasses

    from tests.tasks.synth import board_depth

    depth = board_depth(task.K, task.scene_view.T_world_cam, y=0.1, z_top=0.87, x_centre=0.2, half_width=0.1)
    task = dataclasses.replace(task, scene_view=dataclasses.replace(task.scene_view, depth=depth))
    P_gen = box_surface((0.2, 0.2), (0.08, 0.06, 0.12), 0.75, rng, faces=("top", "-y"))
    P_gen = P_gen[P_gen[:, 2] > 0.81]  # the part seen over the occluder
    table = plane(0.75, rng)
    table = table[np.abs(table[:, 1] - 0.16) > 0.08]  # the table behind the occluder is hidden too
    real = box_surface((0.0, 0.0), (0.08, 0.06, 0.12), 0.0, rng)
    fp = footprint(clouds(P_gen, table, real), task, FootprintConfig())
    assert fp.support_source == "scene_below_occluder"
    assert fp.height_m == pytest.approx(0.75, abs=0.003)
    np.testing.assert_allclose(fp.centre[:2], [0.2, 0.2], atol=0.03)
    no_occluder = dataclasses.replace(task, scene_view=dataclasses.replace(task.scene_view, depth=0 * depth))
    with pytest.raises(NoSupportFound):  # without the occluder's evidence a floating object has no support
        footprint(clouds(P_gen, table, real), no_occluder, FootprintConfig(max_depth_rescale=1.0))


def test_points_lifted_next_to_an_occluder_are_left_out_of_a_too_tall_reading():
    """Seed-0 t019: a 2 cm ring behind a can; the monocular depth next to the can's lid pulls the ring's
    points towards the lid and lifts them to 4.5 cm. Those points are flagged (``Clouds.gen_occluded``): a
    too-tall reading is measured again without them, while enough points remain; no other reading is."""
    rng = np.random.default_rng(0)
    ring = box_surface((0.2, 0.1), (0.1, 0.1, 0.02), 0.5, rng)
    lifted = ring[ring[:, 1] < 0.07] + [0.0, 0.0, 0.025]  # the part above the lid, in the blurred band
    P_gen = np.concatenate([ring[ring[:, 1] >= 0.07], lifted])
    flags = np.r_[np.zeros(int((ring[:, 1] >= 0.07).sum()), bool), np.ones(len(lifted), bool)]
    real = box_surface((0.0, 0.0), (0.1, 0.1, 0.02), 0.0, rng)
    world = plane(0.5, rng)
    N = np.tile([0.0, 0.0, 1.0], (len(world), 1))
    make = lambda P, occ: Clouds(P_obj=real, P_obj_gen=P, P_world=world, N_world=N, voxel_m=0.005,  # noqa: E731
                                 world_voxel_m=0.01, gen_occluded=occ)
    with pytest.raises(GroundingInconsistent, match=r"ratio 2\.\d"):
        footprint(make(P_gen, None), None, FootprintConfig())
    fp = footprint(make(P_gen, flags), None, FootprintConfig())
    assert fp.height_ratio == pytest.approx(1.0, abs=0.1) and fp.height_m == pytest.approx(0.5, abs=0.002)
    # Too few points would remain: the reading stands.
    with pytest.raises(GroundingInconsistent, match=r"ratio 2\.\d"):
        footprint(make(P_gen, flags), None, FootprintConfig(occluder_min_kept=0.95))
    # Only a too-tall reading is measured again (seed-0 t085): an L-bracket whose upright lies next to a
    # nearer part keeps its height, which the plate alone would not have.
    plate = box_surface((0.2, 0.1), (0.12, 0.10, 0.004), 0.5, rng, step=0.003)
    upright = box_surface((0.2, 0.15), (0.12, 0.004, 0.08), 0.5, rng, faces=("top", "-y"), step=0.006)[::3]
    bracket = np.concatenate([box_surface((0.0, 0.0), (0.12, 0.10, 0.004), 0.0, rng),
                              box_surface((0.0, 0.05), (0.12, 0.004, 0.08), 0.0, rng)])
    c = Clouds(P_obj=bracket, P_obj_gen=np.concatenate([plate, upright]), P_world=world, N_world=N, voxel_m=0.005,
               world_voxel_m=0.01, gen_occluded=np.r_[np.zeros(len(plate), bool), np.ones(len(upright), bool)])
    assert footprint(c, None, FootprintConfig()).height_ratio == pytest.approx(1.0, abs=0.15)
