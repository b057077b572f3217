"""lift_clouds: world frame, outliers removed, voxel density, normals towards the camera."""

import dataclasses

import numpy as np
import pytest

from artifacts.geometry import inv_T, look_at, make_T, pixels_from_points, transform_points
from artifacts.grounding import AlignedDepth, Masks
from tasks.config_grounding import LiftCloudsConfig
from tasks.errors import SegmentationFailed
from tasks.lift_clouds import lift_clouds
from tests.tasks.synth import render_solids, tiny_task

H, W = 90, 120


def _inputs(rng):
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0])  # 1 m above the floor, looking down
    floor = np.full((H, W), 1.0, np.float32)
    box = np.zeros((H, W), bool)
    box[30:60, 45:75] = True
    depth = floor.copy()
    depth[box] = 0.9
    depth[35, 50] = 0.5  # a flying pixel inside the mask, 40 cm off the object
    task = _posed(tiny_task(scene_depth=floor + rng.normal(0, 0.001, floor.shape).astype(np.float32),
                            obj_depth=depth, K=K), T_world_cam)
    masks = Masks(obj_mask=box, goal_mask=box, obj_confidence=1.0, goal_confidence=1.0, method="test",
                  obj_rgb=np.zeros((H, W, 3), np.uint8), goal_rgb=np.zeros((H, W, 3), np.uint8))
    return _aligned(depth), masks, task


def _posed(task, T_world_cam):
    """``task`` with both views seen from ``T_world_cam``."""
    views = {name: type(getattr(task, name))(rgb=getattr(task, name).rgb, depth=getattr(task, name).depth,
                                             T_world_cam=T_world_cam) for name in ("object_view", "scene_view")}
    return type(task)(**{**task.__dict__, **views})


def _aligned(depth):
    """An exact alignment of goal depth ``depth`` (H, W)."""
    return AlignedDepth(depth_gen=depth, scale=1.0, shift=0.0, space="depth", inlier_fraction=1.0,
                        residual_median_m=0.0, residual_p90_m=0.0, n_fit_pixels=1, residual_m=np.zeros(depth.shape))


def test_clouds_in_world_without_outliers():
    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    for P in (c.P_obj, c.P_obj_gen):
        assert np.allclose(P[:, 2], 0.1, atol=1e-3)  # the box top, 10 cm above the floor; the flying pixel is gone
        assert np.all(np.abs(P[:, :2]) < 0.16)
    assert np.allclose(c.P_world[:, 2], 0.0, atol=0.005)
    assert np.all(c.N_world[:, 2] > 0.95)  # towards the camera above
    # Voxel grid: no two points closer than about a voxel.
    d = np.linalg.norm(c.P_obj[:, None] - c.P_obj[None], axis=-1) + np.eye(len(c.P_obj))
    assert d.min() > 0.5 * c.voxel_m
    assert set(c.previews()) == {"clouds", "P_obj", "lifted_goal_mask"}


def test_empty_object_mask_fails():
    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    masks = Masks(obj_mask=np.zeros((H, W), bool), goal_mask=masks.goal_mask, obj_confidence=1.0, goal_confidence=1.0,
                  method="test", obj_rgb=masks.obj_rgb, goal_rgb=masks.goal_rgb)
    with pytest.raises(SegmentationFailed, match="object mask holds 0 clean depth points"):
        lift_clouds(aligned, masks, task, LiftCloudsConfig())


def test_goal_depth_blurred_across_the_outline_is_left_out_of_the_core():
    """A monocular depth blurs the box top into the floor 10 cm below at the outline: P_obj_gen_core (the
    goal mask eroded by gen_core_erode_px) keeps those mixed pixels out; P_obj_gen keeps the outline."""
    import cv2

    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    sharp = np.where(masks.goal_mask, 0.9, 1.0).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": cv2.GaussianBlur(sharp, (0, 0), 1.5)})
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    depth_error = {k: float(np.mean(1.0 - P[:, 2]) - 0.9) for k, P in (("whole", c.P_obj_gen),
                                                                        ("core", c.P_obj_gen_core))}
    assert LiftCloudsConfig().gen_core_erode_px == 2 and LiftCloudsConfig().gen_erode_px == 0
    assert depth_error["whole"] > 0.002 and depth_error["core"] < 0.3 * depth_error["whole"], depth_error
    assert np.ptp(c.P_obj_gen[:, 0]) > np.ptp(c.P_obj_gen_core[:, 0]) + 0.02  # the outline: 2 px = 2 cm each side


def _shaded_goal(rng, shade_rows=slice(60, 75), residual_median_m=0.0):
    """The box's goal mask spread over a thick band of floor below it (a cast shadow the colour test took):
    the goal depth there is the floor's, as in the scene, while the box top stands 2.5 cm above it (near
    enough for the outlier filters to keep floor and box as one cloud). A 2-px band of floor along the box's
    left edge is in the mask too (thin: like an object's base, where it meets the support)."""
    aligned, masks, task = _inputs(rng)
    shade = np.zeros((H, W), bool)
    shade[shade_rows, 45:75] = True
    thin = np.zeros((H, W), bool)
    thin[30:60, 43:45] = True
    goal_mask = masks.goal_mask | shade | thin
    depth = np.where(masks.goal_mask, 0.975, task.scene_view.depth).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": depth, "residual_median_m": residual_median_m})
    return aligned, Masks(**{**masks.__dict__, "goal_mask": goal_mask}), task, masks.goal_mask, shade


def test_goal_mask_parts_where_the_depth_shows_the_scene_unchanged_are_dropped():
    rng = np.random.default_rng(0)
    aligned, masks, task, box, shade = _shaded_goal(rng)
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    assert not (c.goal_mask & shade).any() and c.goal_mask[box].all()
    assert c.goal_mask[30:60, 43:45].all()  # the thin band stays
    assert np.all(c.P_obj_gen_core[:, 2] > 0.02)  # the core: the box top only
    assert np.mean(c.P_obj_gen[:, 2] > 0.02) > 0.85
    off = lift_clouds(aligned, masks, task, LiftCloudsConfig(unchanged_depth_m=0.0))  # the test guards this
    assert np.array_equal(off.goal_mask, masks.goal_mask) and np.mean(off.P_obj_gen[:, 2] < 0.01) > 0.2


def test_unchanged_depth_test_stands_down_when_the_depth_or_the_drop_is_not_credible():
    rng = np.random.default_rng(0)
    cfg = LiftCloudsConfig()
    noisy = _shaded_goal(rng, residual_median_m=cfg.unchanged_max_residual_m + 0.01)  # the depth is too far off
    assert np.array_equal(lift_clouds(*noisy[:3], cfg).goal_mask, noisy[1].goal_mask)
    big = _shaded_goal(rng, shade_rows=slice(60, 90))  # dropping 30 of 62 rows would leave under 60 %
    assert np.array_equal(lift_clouds(*big[:3], cfg).goal_mask, big[1].goal_mask)
    assert not (lift_clouds(*big[:3], cfg.model_copy(update={"unchanged_min_kept": 0.4})).goal_mask & big[4]).any()


def _ring_behind_a_can(rng, lid_goal_depth):
    """Seed-0 t019: the placed object (the box, 2.5 cm above the floor) stands behind a can whose lid (20 cm
    above the floor) the goal mask took in. The sensor lost every other pixel of the lid's scene depth (a
    glossy top), and the goal depth there is ``lid_goal_depth``: the lid's own (0.8) or blurred behind it."""
    aligned, masks, task = _inputs(rng)
    lid = np.zeros((H, W), bool)
    lid[60:72, 45:75] = True
    scene_depth = task.scene_view.depth.copy()
    scene_depth[lid] = 0.8
    holes = lid & (rng.random((H, W)) < 0.5)
    scene_depth[holes] = 0.0
    task = type(task)(**{**task.__dict__, "scene_view": type(task.scene_view)(
        rgb=task.scene_view.rgb, depth=scene_depth, T_world_cam=task.scene_view.T_world_cam)})
    depth = np.where(masks.goal_mask, 0.975, np.where(lid, lid_goal_depth, 1.0)).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": depth})
    return aligned, Masks(**{**masks.__dict__, "goal_mask": masks.goal_mask | lid}), task, masks.goal_mask, lid


def test_a_scene_surface_in_the_goal_mask_is_dropped_across_the_sensors_holes():
    cfg = LiftCloudsConfig()
    for lid_goal_depth in (0.8, 0.84):  # the lid's depth; 4 cm behind it (the goal cannot show the object there)
        aligned, masks, task, box, lid = _ring_behind_a_can(np.random.default_rng(0), lid_goal_depth)
        c = lift_clouds(aligned, masks, task, cfg)
        # A rim of the lid stays, where the hole's window holds more floor than lid; the outlier filters drop it.
        assert c.goal_mask[lid].mean() < 0.3 and c.goal_mask[box].all(), (lid_goal_depth, c.goal_mask[lid].mean())
        assert np.all(c.P_obj_gen[:, 2] < 0.05)  # the box top only, none of the lid 20 cm up
    # Without the hole filling the holes cut the lid into specks too thin to drop: the case this guards.
    aligned, masks, task, box, lid = _ring_behind_a_can(np.random.default_rng(0), 0.8)
    off = lift_clouds(aligned, masks, task, cfg.model_copy(update={"unchanged_fill_px": 0}))
    assert off.goal_mask[lid].mean() > 0.9


def test_fill_depth_holes_takes_the_median_of_the_valid_depth_around():
    from tasks.lift_clouds import fill_depth_holes

    d = np.full((20, 20), 2.0, np.float32)
    d[:, 10:] = 1.0
    d[5, 3] = d[5, 12] = 0.0
    d[5, 10] = np.nan
    d[15:, :] = 0.0  # a band wider than the window: the middle of it stays a hole
    where = np.ones(d.shape, bool)
    f = fill_depth_holes(d, 2, where)
    assert f[5, 3] == 2.0 and f[5, 12] == 1.0 and f[5, 10] == 1.0  # nearer 1 m than 2 m at the edge
    assert f[19, 5] == 0.0 and f[15, 5] == 2.0
    assert fill_depth_holes(d, 2, np.zeros(d.shape, bool))[5, 3] == 0.0  # only under ``where``


def test_a_part_of_the_object_the_mask_missed_is_grown_into_from_the_depth():
    """The goal mask holds the box's top only; beside it the goal depth shows a 10 px upright standing 10 cm
    in front of the floor (the colour test took it for a shadow), and 2 px bands as far in front above and
    below the box (the monocular depth blurred across its outline). The upright joins the mask, the thin
    bands do not."""
    rng = np.random.default_rng(0)
    aligned, masks, task = _inputs(rng)
    upright = np.zeros((H, W), bool)
    upright[30:60, 75:85] = True
    band = (np.pad(masks.goal_mask, 2)[:-4, 2:-2] | np.pad(masks.goal_mask, 2)[4:, 2:-2]) & ~masks.goal_mask & ~upright
    assert band.sum() > 100
    depth = np.where(masks.goal_mask | upright | band, 0.9, 1.0).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": depth})
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    assert c.goal_mask[upright].mean() > 0.9 and not (c.goal_mask & band).any() and c.goal_mask[masks.goal_mask].all()
    off = lift_clouds(aligned, masks, task, LiftCloudsConfig(grow_front_m=0.0))
    assert np.array_equal(off.goal_mask, masks.goal_mask)


def _seen(T_world_cam, K, boxes, i, shape):
    """(H, W) bool: the pixels where box ``i`` of ``boxes`` is the nearest surface (``render_solids``)."""
    depth, _ = render_solids(T_world_cam, boxes=boxes, K=K, shape=shape)
    own, hit = render_solids(T_world_cam, boxes=[boxes[i]], K=K, shape=shape)
    return hit & (np.abs(own - depth) < 1e-6)


def test_points_next_to_a_nearer_part_outside_the_mask_are_flagged():
    """Seed-0 t019 seen obliquely: the placed box stands behind a taller can. Its points within
    ``occluder_band_px`` of the can are flagged (the monocular depth there is pulled towards the can), the
    others are not; neither the floor in front of the box, nearer too but at its foot, nor a taller board
    behind it is an occluder."""
    K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
    T_world_cam = look_at([0.0, -0.8, 0.3], [0.0, 0.1, 0.03])  # low: the floor before the box is 3 cm nearer
    obj = (-0.07, 0.07, 0.06, 0.24, 0.0, 0.08)  # x0, x1, y0, y1, z0, z1
    board = (-0.12, 0.12, 0.3, 0.32, 0.0, 0.3)
    can = (-0.03, 0.03, -0.05, 0.0, 0.0, 0.1)
    cfg = LiftCloudsConfig()
    for boxes, expect_flags in (([obj, board, can], True), ([obj, board], False)):
        depth, _ = render_solids(T_world_cam, boxes=boxes, K=K, shape=(120, 160))
        box = _seen(T_world_cam, K, boxes, 0, (120, 160))
        assert box.sum() > 300
        task = _posed(tiny_task(scene_depth=np.where(box, 0, depth).astype(np.float32), obj_depth=depth, K=K),
                      T_world_cam)
        masks = Masks(obj_mask=box, goal_mask=box, obj_confidence=1.0, goal_confidence=1.0, method="test",
                      obj_rgb=np.zeros((120, 160, 3), np.uint8), goal_rgb=np.zeros((120, 160, 3), np.uint8))
        c = lift_clouds(_aligned(depth), masks, task, cfg.model_copy(update={"unchanged_depth_m": 0.0}))
        flags = c.gen_occluded
        assert flags.shape == (len(c.P_obj_gen),) and flags.any() == expect_flags, (boxes, flags.sum())
        if expect_flags:
            # The flagged points are those whose pixel lies within the band of the can's pixels.
            can_px = np.argwhere(_seen(T_world_cam, K, boxes, 2, (120, 160)))
            uv, _ = pixels_from_points(transform_points(inv_T(T_world_cam), c.P_obj_gen), K)
            dist = np.min(np.abs(uv[:, None, ::-1] - can_px[None]).max(-1), axis=1)
            assert np.all(dist[flags] <= cfg.occluder_band_px + 1) and np.all(dist[~flags] > cfg.occluder_band_px - 1)
            assert 0.1 < flags.mean() < 0.9
            off = lift_clouds(_aligned(depth), masks, task, cfg.model_copy(update={"unchanged_depth_m": 0.0,
                                                                                "occluder_band_px": 0}))
            assert not off.gen_occluded.any()


def test_flags_of_another_cloud_are_refused():
    """``Clouds.gen_occluded`` belongs to ``P_obj_gen`` point by point: a cloud swapped without its flags
    (the error budget's true-input variants) must not reach the footprint with the old ones."""
    aligned, masks, task = _inputs(np.random.default_rng(0))
    c = lift_clouds(aligned, masks, task, LiftCloudsConfig())
    with pytest.raises(ValueError, match="gen_occluded has shape"):
        dataclasses.replace(c, P_obj_gen=c.P_obj_gen[:-3])


def test_a_long_missed_part_is_grown_into_round_by_round():
    """Seed-1 t032: the goal mask holds a spray can's red cap only; its grey body, read as shadow, reaches
    40 px below, 10 cm in front of the floor. One round of ``grow_in_front`` takes the 15 px beside the
    mask, three take the body to its foot (whose lowest points are then the can's contact)."""
    aligned, masks, task = _inputs(np.random.default_rng(0))
    cap = np.zeros((H, W), bool)
    cap[10:20, 50:70] = True
    body = np.zeros((H, W), bool)
    body[20:62, 50:70] = True
    depth = np.where(cap | body, 0.9, 1.0).astype(np.float32)
    aligned = AlignedDepth(**{**aligned.__dict__, "depth_gen": depth})
    masks = Masks(**{**masks.__dict__, "goal_mask": cap})
    one = lift_clouds(aligned, masks, task, LiftCloudsConfig(grow_front_rounds=1)).goal_mask
    three = lift_clouds(aligned, masks, task, LiftCloudsConfig(grow_front_rounds=3)).goal_mask
    assert one[20:35, 50:70].all() and not one[36:62].any()
    assert three[body].all() and not (three & ~(cap | body)).any()


def _tilted_plane_depth(K, shape, n_cam, d):
    """(H, W) depth of the plane n_cam . X = d seen by a pinhole camera ``K`` (camera frame)."""
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return (d / (rays @ n_cam)).astype(np.float32)


def test_the_sensors_band_along_the_objects_outline_is_filled_from_its_own_plane():
    from tasks.lift_clouds import fill_mask_edge

    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    top = _tilted_plane_depth(K, (H, W), np.array([0.0, 0.5, 1.0]) / np.hypot(0.5, 1.0), 0.8)
    mask = np.zeros((H, W), bool)
    mask[30:60, 40:80] = True
    depth = np.where(mask, top, 2.0).astype(np.float32)  # the object's top face over a far floor
    depth[30:32, 40:80] = 0  # the sensor drops the band where the object's outline meets the floor
    depth[62:66, 40:80] = 0  # a hole outside the mask: not the object's
    filled = fill_mask_edge(depth, mask, 3)
    assert np.allclose(filled[30:32, 40:80], top[30:32, 40:80], rtol=1e-5)  # exact for a plane
    assert (filled[62:66, 40:80] == 0).all()
    assert np.array_equal(filled[~mask & (depth > 0)], depth[~mask & (depth > 0)])
    # The floor's depth right beside the band is never used: with it, the band would be pulled to 2 m.
    assert filled[30:32, 40:80].max() < 1.0


def test_a_hole_on_a_depth_edge_inside_the_mask_is_left_open():
    from tasks.lift_clouds import fill_mask_edge

    mask = np.zeros((H, W), bool)
    mask[20:70, 30:90] = True
    depth = np.where(mask, 0.8, 2.0).astype(np.float32)
    depth[20:70, 60:90] = 0.9  # a tray's rim (0.8 m) over its floor (0.9 m), both inside the mask
    depth[20:70, 59:61] = 0  # the sensor's band on that edge: which side it belongs to is unknown
    filled = fill_mask_edge(depth, mask, 3)
    assert (filled[20:70, 59:61] == 0).all()
    assert fill_mask_edge(depth, mask, 3, max_residual_m=0.1)[40, 59] > 0  # only the residual test holds it


def test_object_cloud_reaches_the_outline_the_sensor_dropped():
    rng = np.random.default_rng(5)
    aligned, masks, task = _inputs(rng)
    depth = task.object_view.depth.copy()
    depth[30:32, 45:75] = 0  # the band along the box's top edge
    task = dataclasses.replace(task, object_view=dataclasses.replace(task.object_view, depth=depth))
    y_edge = transform_points(task.object_view.T_world_cam, np.array([[0.0, (30 - H / 2) / 100.0 * 0.9, 0.9]]))[0, 1]
    for fill_px, reaches in ((0, False), (3, True)):
        P = lift_clouds(aligned, masks, task, LiftCloudsConfig(obj_fill_px=fill_px)).P_obj
        # The voxel grid keeps its points within half a voxel (2.5 mm) of the outline.
        assert (abs(P[:, 1].max() - y_edge) < 0.004) == reaches, fill_px


def test_the_boundary_the_outlier_filter_cut_is_taken_back_but_not_the_flying_pixels():
    """A blue box's object cloud from the realistic seed-0 benchmark (t010), voxelised, in the box's frame
    (10 x 7 x 6 cm, base at z = 0): the statistical filter takes its corners with the flying pixels."""
    import itertools
    from pathlib import Path

    from tasks.lift_clouds import clean_object_cloud

    V = np.loadtxt(Path(__file__).parent / "data" / "blue_box_voxels.txt")
    rng = np.random.default_rng(2)
    fly = np.c_[rng.uniform(-0.05, 0.05, 30), np.full(30, 0.035) + rng.uniform(0.02, 0.1, 30),
                rng.uniform(0.0, 0.06, 30)]  # trailing off the far face towards the background
    half = np.array([0.05, 0.035, 0.03])
    corners = np.array([[sx, sy, 1 + sz] for sx, sy, sz in itertools.product((-1, 1), repeat=3)]) * half

    def off_box(P):  # distance to the box's surface, metres
        q = np.abs(P - [0, 0, 0.03]) - half
        return np.abs(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0))

    gap = {}
    for readmit in (False, True):
        C = clean_object_cloud(V, 0.005, LiftCloudsConfig(), readmit=readmit)
        assert off_box(C).max() < 0.002, readmit
        d = np.linalg.norm(C[:, None] - corners[None], axis=2).min(axis=0)
        gap[readmit] = d[d < 0.03]  # the corners the camera saw (one is hidden)
    assert gap[True].sum() < gap[False].sum() - 0.01  # 40.4 -> 22.9 mm over the seven seen corners
    assert (gap[True] <= gap[False]).all()
    C = clean_object_cloud(np.concatenate([V, fly]), 0.005, LiftCloudsConfig(), readmit=True)
    assert off_box(C).max() < 0.002 and len(C) >= len(V) - 40  # the flying pixels stay out, the box stays in


def test_the_veil_between_an_object_and_its_background_is_dropped_on_the_far_side():
    """Flying pixels mix the two sides of a depth edge, a misregistration puts the background's depth under the
    object's outline: both lie far behind a nearer neighbour, along the camera ray. The object's own edge and a
    tilted face the sensor still sees stay."""
    from tasks.lift_clouds import drop_veil

    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    face = _tilted_plane_depth(K, (H, W), np.array([0.0, np.sin(np.radians(60)), np.cos(np.radians(60))]), 0.4)
    depth = np.full((H, W), 1.8, np.float32)  # the background
    depth[30:60, 40:80] = face[30:60, 40:80]  # a face tilted 60 degrees from the camera, 0.63-1.08 m
    depth[30:60, 80] = 1.2  # a flying pixel column beside the face's right edge
    depth[30:60, 81] = 1.4
    depth[45, 50] = 0  # a hole stays a hole
    out = drop_veil(depth, 100.0, 80.0)
    assert (out[30:60, 80:82] == 0).all()  # the veil, both columns
    assert np.array_equal(out[30:60, 40:80] > 0, depth[30:60, 40:80] > 0)  # the face, to its outline, kept
    assert np.allclose(out[30:60, 40:80], depth[30:60, 40:80])
    assert (out[:25] == 1.8).all()  # the background away from the edge is untouched
    # The background next to the face's edge is farther than its nearer neighbour by a step no surface shows:
    # dropped as well (it is outside any object mask; the rule does not know masks).
    assert (out[30:60, 39] == 0).all()
    assert np.array_equal(drop_veil(depth, 100.0, 0.0), depth)  # 0 disables


def test_an_upright_cut_off_its_plate_by_a_depth_hole_stays_in_the_object_cloud():
    """An L-bracket's object cloud with a 1.6 cm band of the upright missing (a sensor hole): the upright
    stands over the plate's footprint and stays, a detached trail of flying pixels beside the plate goes."""
    from tasks.lift_clouds import clean_object_cloud

    g = np.arange(0, 0.1, 0.004)
    plate = np.array([[x, y, 0.0] for x in g for y in np.arange(0, 0.05, 0.004)])
    upright = np.array([[0.002, y, z] for y in np.arange(0, 0.05, 0.004) for z in np.arange(0.02, 0.1, 0.004)])
    rng = np.random.default_rng(0)
    fly = np.c_[rng.uniform(0.0, 0.1, 40), rng.uniform(0.08, 0.11, 40), rng.uniform(0.0, 0.03, 40)]
    P = np.concatenate([plate, upright, fly])
    C = clean_object_cloud(P, 0.005, LiftCloudsConfig(), readmit=True)
    assert C[:, 2].max() > 0.09 and (C[:, 1] < 0.06).all()  # the upright in, the flying pixels out
    assert clean_object_cloud(P, 0.005, LiftCloudsConfig())[:, 2].max() < 0.01  # largest cluster only: the plate
