"""segment, object view: the object found from depth above its support planes when no mask is given (holes,
stands, flying pixels, clutter, a box behind it)."""

import numpy as np
import pytest

from artifacts.geometry import make_T
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.segment import segment
from tests.tasks.segment_scenes import BLUE, RED, H, W, background, mask_iou, object_view_task, scenes
from tests.tasks.synth import tiny_task


def test_depth_based_object_mask_without_user_mask():
    """The object view: a box standing on a floor seen from above, no user mask."""
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    depth = np.full((H, W), 1.0, np.float32)  # the floor, 1 m below a camera looking straight down
    box = np.zeros((H, W), bool)
    box[45:75, 65:95] = True
    depth[box] = 0.9  # a box 10 cm tall near the image centre
    depth[5:15, 5:15] = 0.95  # clutter far from the centre
    obj = background(rng)
    obj[box] = RED
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0])  # looking down: camera z = world -z
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_depth=depth, K=K, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(rgb=obj, depth=depth,
                                                                                T_world_cam=T_world_cam)})
    m = segment(reg, task, SegmentConfig())
    iou = (m.obj_mask & box).sum() / (m.obj_mask | box).sum()
    assert iou > 0.8 and not m.obj_mask[5:15, 5:15].any() and m.obj_confidence > 0.5


def test_nothing_above_plane_fails():
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0])
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(
        rgb=obj, depth=np.ones((H, W), np.float32), T_world_cam=T_world_cam)})
    with pytest.raises(SegmentationFailed, match="above any of the 1 support planes"):
        segment(reg, task, SegmentConfig())


def test_object_on_a_stand_above_a_dominant_floor_with_specular_dropouts():
    """The floor fills most of the view, the stand top is a smaller plane 0.5 m up, and a third of the
    object's depth pixels are missing (specular): the mask is the object, not the stand."""
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    depth = np.full((H, W), 2.0, np.float32)  # floor 2 m below a camera looking straight down
    stand = np.zeros((H, W), bool)
    stand[30:90, 40:120] = True
    depth[stand] = 1.5  # stand top 0.5 m above the floor (0.5 m wide: furniture, not an object)
    box = np.zeros((H, W), bool)
    box[50:70, 70:90] = True
    depth[box] = 1.4  # a 10 cm box on the stand
    depth[box & (rng.random((H, W)) < 0.3)] = 0.0  # specular dropouts
    obj = background(rng)
    obj[box] = RED
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 2.0])
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_depth=depth, K=K, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(rgb=obj, depth=depth,
                                                                                T_world_cam=T_world_cam)})
    m = segment(reg, task, SegmentConfig(grabcut_iterations=0))
    iou = (m.obj_mask & box).sum() / (m.obj_mask | box).sum()
    assert iou > 0.8, iou


def test_support_plane_refits_undo_the_three_point_tilt():
    """A wide, noisy stand top: the best three-point sample is tilted by tenths of a degree; the repeated
    least-squares refits on the inliers bring the normal back to within a few hundredths."""
    from tasks.segment import fit_support_plane

    tilts = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        P = np.column_stack([rng.uniform(-0.5, 0.5, 5000), rng.uniform(-0.5, 0.5, 5000), rng.normal(0, 0.006, 5000)])
        n, d = fit_support_plane(P, SegmentConfig(plane_iterations=10), np.random.default_rng(0))
        tilts.append(np.degrees(np.arccos(n[2])))
        assert abs(d) < 0.002
    assert max(tilts) < 0.1, tilts


def test_thin_plate_of_an_l_bracket_joins_the_upright():
    """An L-bracket seen from above: a 10 cm upright and a 4 mm plate, on a floor whose measured depth is
    tilted by 1.2 cm across the view (a slightly wrong camera pose): the plate is under the global
    height threshold but stands out against the support refitted around the object."""
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    K = np.array([[200.0, 0, W / 2], [0, 200.0, H / 2], [0, 0, 1]])  # 5 mm a pixel: a 15 cm bracket
    tilt = np.linspace(-0.006, 0.006, W, dtype=np.float32)[None, :]
    depth = np.full((H, W), 1.0, np.float32) + tilt + rng.normal(0, 0.0005, (H, W)).astype(np.float32)
    upright, plate = np.zeros((H, W), bool), np.zeros((H, W), bool)
    upright[45:75, 60:68] = True
    plate[45:75, 68:100] = True
    depth[upright] = 0.9
    depth[plate] -= 0.004
    obj = background(rng)
    obj[upright | plate] = RED
    T_world_cam = make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0])
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_depth=depth, K=K, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(rgb=obj, depth=depth,
                                                                                T_world_cam=T_world_cam)})
    m = segment(reg, task, SegmentConfig(grabcut_iterations=0))
    truth = upright | plate
    iou = (m.obj_mask & truth).sum() / (m.obj_mask | truth).sum()
    assert iou > 0.85 and m.obj_mask[plate].mean() > 0.85, (iou, m.obj_mask[plate].mean())


def test_the_part_of_the_object_a_real_sensor_left_without_depth_is_taken_by_colour():
    """A box on a stand seen from above; the sensor measured nothing on its lower half (a dark face): the
    depth finds the upper half, grabCut may grow over the pixels without depth, never over measured support."""
    rng = np.random.default_rng(0)
    depth = np.full((H, W), 1.0, np.float32)
    box = np.zeros((H, W), bool)
    box[45:75, 65:95] = True
    depth[box] = 0.9
    depth[60:75, 65:95] = 0.0  # the lower half: no depth
    obj = background(rng)
    obj[box] = RED
    reg, task = object_view_task(depth, obj, rng, make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 1.0]))
    m = segment(reg, task, SegmentConfig())
    assert mask_iou(m.obj_mask, box) > 0.85, mask_iou(m.obj_mask, box)
    assert not m.obj_mask[78:, :].any()  # the measured support under the box stays out
    depth_only = segment(reg, task, SegmentConfig(grabcut_iterations=0))
    assert mask_iou(depth_only.obj_mask, box) < 0.7  # without the colour growth only the measured half


def test_a_piece_cut_off_by_a_hole_nearer_the_centre_does_not_win_over_the_object():
    """A hole across the object leaves a small piece nearer the image centre than the object's bulk: the
    component nearest the centre for its size is the bulk."""
    from tasks.segment_object import _nearest_centre_component

    mask = np.zeros((H, W), bool)
    mask[10:58, 40:100] = True  # the bulk, centred 31 px above the image centre
    mask[62:68, 76:84] = True  # a piece 5 px below the centre
    comp = _nearest_centre_component(mask, 20)
    assert comp[20, 60] and not comp[64, 80]


def _side_view():
    """Depth (H, W) of an upright box (10 x 10 x 25 cm) on a floor and a second one 0.3 m behind it and
    0.2 m to its right, seen by a camera 0.6 m in front of the first and 0.35 m up, pitched 20 deg down.
    Returns (depth, first box's mask, second box's mask, T_world_cam, K)."""
    K = np.array([[120.0, 0, W / 2], [0, 120.0, H / 2], [0, 0, 1]])
    pitch = np.radians(20.0)
    z_ax = np.array([0.0, np.cos(pitch), -np.sin(pitch)])  # camera axes in the world: forward along +y, down
    x_ax = np.array([1.0, 0.0, 0.0])
    R = np.column_stack([x_ax, np.cross(z_ax, x_ax), z_ax])
    o = np.array([0.0, -0.6, 0.35])
    v, u = np.mgrid[0:H, 0:W]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((H, W))], -1) @ R.T
    t = np.full((H, W), np.inf)
    label = np.zeros((H, W), int)
    with np.errstate(divide="ignore", invalid="ignore"):
        hits = [(-o[2] / rays[..., 2], 1)]  # the floor
        for lab, c in ((2, [0.0, 0.0]), (3, [0.2, 0.3])):
            lo, hi = np.array([c[0] - 0.05, c[1] - 0.05, 0.0]), np.array([c[0] + 0.05, c[1] + 0.05, 0.25])
            t1, t2 = (lo - o) / rays, (hi - o) / rays
            t_in, t_out = np.minimum(t1, t2).max(-1), np.maximum(t1, t2).min(-1)
            hits.append((np.where(t_in <= t_out, t_in, np.inf), lab))
    for tt, lab in hits:
        hit = (tt > 0) & (tt < t)
        t[hit], label[hit] = tt[hit], lab
    return (t * (rays @ z_ax)).astype(np.float32), label == 2, label == 3, make_T(R, o), K


def test_an_upright_object_cut_in_two_by_a_depth_hole_is_taken_whole_and_the_box_behind_it_is_not():
    """A hole across the box's middle reaches the box behind it: the lower band joins the upper band (they
    stand on the same footprint), the box behind, seen through the same hole, stays out (0.36 m off)."""
    from tasks.segment_object import segment_object_view

    rng = np.random.default_rng(0)
    depth, box, other, T_world_cam, K = _side_view()
    rows, cols = np.flatnonzero(box.any(axis=1)), np.flatnonzero(box.any(axis=0))
    o_cols = np.flatnonzero(other.any(axis=0))
    mid = (rows[0] + rows[-1]) // 2
    depth[mid - 8:mid + 8, cols[0] - 5:o_cols[0] + 4] = 0.0  # a patch the sensor left empty, from box to box
    obj = background(rng)
    obj[box] = RED
    obj[other] = BLUE
    task = tiny_task(scene_rgb=obj, obj_rgb=obj, obj_depth=depth, K=K, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(rgb=obj, depth=depth,
                                                                                T_world_cam=T_world_cam)})
    upper, lower = box & (np.arange(H)[:, None] < mid - 10), box & (np.arange(H)[:, None] > mid + 10)
    assert upper.sum() > 100 and lower.sum() > 100 and (other & (depth == 0)).any()
    m, _, _ = segment_object_view(task, SegmentConfig(grabcut_iterations=0))
    assert (m & upper).sum() > 0.8 * upper.sum() and (m & lower).sum() > 0.8 * lower.sum()
    assert not (m & other).any()
    m, _, _ = segment_object_view(task, SegmentConfig())
    assert mask_iou(m, box) > 0.85 and not (m & other).any(), mask_iou(m, box)


def test_support_planes_after_the_first_are_parallel_to_it():
    """A floor, a stand top 0.6 m up, and a band of leftover points on a plane tilted 8 deg (what a stand's
    edge and the scatter of its far end leave): the tilted band is not a support."""
    from tasks.segment_object import horizontal_planes

    rng = np.random.default_rng(0)
    floor = np.column_stack([rng.uniform(-1, 1, (20000, 2)), rng.normal(0, 0.002, 20000)])
    stand = np.column_stack([rng.uniform(-0.3, 0.3, (6000, 2)), 0.6 + rng.normal(0, 0.002, 6000)])
    xy = rng.uniform(-0.4, 0.4, (3000, 2))
    band = np.column_stack([xy, 1.0 + np.tan(np.radians(8.0)) * xy[:, 0] + rng.normal(0, 0.002, 3000)])
    P = np.vstack([floor, stand, band])
    planes = horizontal_planes(P, SegmentConfig(), np.random.default_rng(0))
    assert len(planes) == 2 and all(n[2] > np.cos(np.radians(0.5)) for n, _ in planes)
    assert sorted(round(d, 2) for _, d in planes) == [0.0, 0.6]
    tilted = horizontal_planes(P, SegmentConfig(plane_parallel_deg=90.0), np.random.default_rng(0))
    assert len(tilted) == 3  # without the rule the band is taken for a third support


def test_the_object_nearest_the_centre_wins_over_a_larger_one_at_the_edge_of_the_view():
    """Two object-sized things on two stands: the small box at the image centre is the object, not the larger
    one standing at the image's edge on another stand."""
    from tasks.segment_object import segment_object_view

    rng = np.random.default_rng(0)
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    depth = np.full((H, W), 2.0, np.float32)  # floor 2 m below a camera looking straight down
    depth[30:90, 40:120] = 1.5  # the stand under the object
    depth[:, 128:] = 1.4  # another stand at the image's edge, 0.1 m higher
    centre, edge = np.zeros((H, W), bool), np.zeros((H, W), bool)
    centre[54:66, 74:86] = True
    edge[50:66, 138:154] = True
    depth[centre], depth[edge] = 1.42, 1.3  # an 8 cm box on the first, a 10 cm one on the second
    obj = background(rng)
    obj[centre | edge] = RED
    task = tiny_task(scene_rgb=obj, obj_rgb=obj, obj_depth=depth, K=K, scene_depth=np.ones((H, W), np.float32))
    task = type(task)(**{**task.__dict__, "object_view": type(task.object_view)(
        rgb=obj, depth=depth, T_world_cam=make_T(np.diag([1.0, -1.0, -1.0]), [0, 0, 2.0]))})
    m, _, _ = segment_object_view(task, SegmentConfig(grabcut_iterations=0))
    assert edge.sum() > centre.sum() and mask_iou(m, centre) > 0.8 and not (m & edge).any()
