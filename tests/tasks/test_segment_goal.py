"""segment, goal side: appearance + change finds the placed object in the goal image and rejects recoloured
distractors, recoloured supports and cast shadows; user masks are taken as they are."""

import numpy as np
import pytest

from artifacts.grounding import GoalRegistration
from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed
from tasks.segment import segment
from tests.tasks.segment_scenes import GREEN, RED, H, W, background, mask_iou, registered_task, scenes
from tests.tasks.synth import tiny_task


def test_finds_box_and_rejects_recoloured_distractor():
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_mask=obj_mask, scene_depth=np.ones((H, W), np.float32))
    m = segment(reg, task, SegmentConfig())
    truth = np.zeros((H, W), bool)
    truth[60:90, 40:70] = True
    iou = (m.goal_mask & truth).sum() / (m.goal_mask | truth).sum()
    assert iou > 0.85 and not m.goal_mask[20:45, 110:140].any()
    assert m.obj_confidence == 1.0 and np.array_equal(m.obj_mask, obj_mask)  # the user mask, as is
    assert m.goal_confidence > 0.5 and m.method.startswith("user")
    assert set(m.previews()) == {"obj_mask", "goal_mask"}


def test_only_a_distractor_changed_fails():
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    goal = goal.copy()
    goal[60:90, 40:70] = scene[60:90, 40:70]  # no object placed: only the recoloured distractor changed
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=goal, valid=reg.valid, n_matches=100,
                           n_inliers=100, reproj_error_px=0.5)
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_mask=obj_mask, scene_depth=np.ones((H, W), np.float32))
    with pytest.raises(SegmentationFailed, match="no changed region .* looks like the object"):
        segment(reg, task, SegmentConfig())


def test_object_on_a_neighbour_recoloured_in_its_colour_is_trimmed_to_the_object():
    """Stacking: the editor turned the green box under the placed red box red as well. The changed,
    red-looking region is then several times the object's expected size; the recoloured surface (same
    goal/scene colour ratio everywhere, its texture kept) is trimmed away."""
    rng = np.random.default_rng(0)
    scene, goal, obj, obj_mask, reg = scenes(rng)
    scene = scene.copy()
    top = np.zeros((H, W), bool)
    top[75:115, 30:130] = True
    shade = np.where((np.arange(W)[None, :] // 20 + np.arange(H)[:, None] // 20) % 2 == 0, 1.0, 0.92)
    green = np.array(GREEN, np.float32) * shade[..., None]
    scene[top] = green[top].astype(np.uint8)
    goal = scene.copy()
    goal[top] = np.clip(green[top] * (np.array(RED, np.float32) / np.array(GREEN, np.float32)), 0, 255).astype(np.uint8)
    placed = np.zeros((H, W), bool)
    placed[54:77, 70:90] = True  # standing on the far edge of the box top, seen against the wall behind
    goal[placed] = RED
    obj_mask = np.zeros((H, W), bool)
    obj_mask[50:73, 70:90] = True  # the object view: as large as the placed box will look
    obj = background(rng)
    obj[obj_mask] = RED
    reg, task = registered_task(scene, goal, obj, obj_mask)
    m = segment(reg, task, SegmentConfig())
    iou = mask_iou(m.goal_mask, placed)
    assert iou > 0.7, iou
    # Without the size prior's trimming the mask would hold the box top too.
    assert m.goal_mask[100:115].sum() == 0


def _goal_task(scene, goal, obj_colour, obj_box, rng):
    obj = background(rng)
    obj_mask = np.zeros((H, W), bool)
    obj_mask[obj_box] = True
    # Sensor noise on the object: a perfectly uniform object gives k-means identical centres.
    noisy = np.asarray(obj_colour, np.float32) + rng.normal(0, 3, (int(obj_mask.sum()), 3))
    obj[obj_mask] = np.clip(noisy, 0, 255).astype(np.uint8)
    return registered_task(scene, goal, obj, obj_mask)


def test_cast_shadow_on_a_same_coloured_neighbour_is_not_the_object():
    """The editor's shadow of the placed purple box falls on a purple block beside it: darker, the
    block's chromaticity, and close to the object's palette; it is a shadow, not an object candidate
    (growth off: the mask is the candidate)."""
    rng = np.random.default_rng(0)
    purple = np.array((120, 50, 160), np.float32)
    scene = background(rng)
    scene[40:80, 80:110] = purple  # the neighbour, right of where the box is placed
    goal = scene.copy()
    placed = np.zeros((H, W), bool)
    placed[45:75, 50:80] = True
    goal[placed] = (purple * 0.85).astype(np.uint8)  # the placed box, a little darker than the block
    goal[40:80, 80:100] = (purple * 0.7).astype(np.uint8)  # its shadow over the block's near part
    reg, task = _goal_task(scene, goal, (purple * 0.85).astype(np.uint8), np.s_[40:70, 60:90], rng)
    m = segment(reg, task, SegmentConfig(grabcut_goal_iterations=0))
    iou = mask_iou(m.goal_mask, placed)
    assert iou > 0.85 and m.goal_mask[40:80, 82:100].mean() < 0.1, (iou, m.goal_mask[40:80, 82:100].mean())


def test_growth_does_not_spread_over_a_recoloured_neighbour():
    """A white bowl placed against a green can the editor turned orange: the changed orange can touches the
    object's candidate, but grabCut's foreground model starts from object-coloured pixels only."""
    rng = np.random.default_rng(0)
    scene = background(rng)
    scene[20:60, 70:90] = GREEN  # the can, standing behind the placement
    goal = scene.copy()
    goal[20:60, 70:90] = (230, 150, 40)  # recoloured by the editor
    placed = np.zeros((H, W), bool)
    placed[55:80, 55:100] = True  # the bowl, in front of the can's foot
    bowl = np.array((235, 235, 230)) + rng.normal(0, 3, (int(placed.sum()), 3))
    goal[placed] = np.clip(bowl, 0, 255).astype(np.uint8)
    reg, task = _goal_task(scene, goal, (235, 235, 230), np.s_[50:75, 55:100], rng)
    m = segment(reg, task, SegmentConfig())
    iou = mask_iou(m.goal_mask, placed)
    assert iou > 0.85 and m.goal_mask[20:55, 70:90].mean() < 0.1, (iou, m.goal_mask[20:55, 70:90].mean())


def test_palette_of_a_two_colour_object_has_two_colours():
    """k-means asks for 8 centres; a two-colour object must not get six duplicates with tiny shares (a goal
    pixel would tie between duplicates and count for a tiny share only)."""
    from tasks.segment import colour_palette

    rgb = np.zeros((H, W, 3), np.uint8)
    mask = np.zeros((H, W), bool)
    mask[40:80, 60:100] = True
    rgb[40:72, 60:100] = (150, 150, 165)
    rgb[72:80, 60:100] = (70, 70, 80)
    centres, share = colour_palette(rgb, mask, SegmentConfig())
    assert len(centres) == 2 and np.isclose(share.sum(), 1.0)
    assert share.max() > 0.75


def test_object_on_a_surface_recoloured_into_its_accent_colour_is_found():
    """The editor turned the green mat under the placed grey object dark grey, the colour of a small mark
    on the object. The changed, object-coloured region is the mat plus the object, 30 times the object's
    expected size, and its colours are mostly the mark's: judged whole, its palette similarity is below
    ``min_similarity`` and it would be rejected. The recoloured surface is trimmed away first."""
    rng = np.random.default_rng(0)
    scene = background(rng)
    mat = np.zeros((H, W), bool)
    mat[46:116, 4:156] = True
    shade = np.where((np.arange(W)[None, :] // 12 + np.arange(H)[:, None] // 12) % 2 == 0, 1.0, 0.9)
    green, grey, dark = (np.array(c, np.float32) for c in ((60, 150, 70), (150, 150, 165), (70, 70, 80)))
    scene[mat] = (green * shade[..., None])[mat].astype(np.uint8)
    goal = scene.copy()
    goal[mat] = (green * shade[..., None] * (dark / green))[mat].astype(np.uint8)
    placed = np.zeros((H, W), bool)
    placed[62:82, 70:86] = True
    goal[placed] = grey.astype(np.uint8)
    goal[70:72, 77:79] = dark.astype(np.uint8)  # the mark
    obj, obj_mask = background(rng), np.zeros((H, W), bool)
    obj_mask[40:60, 70:86] = True
    obj[obj_mask] = grey.astype(np.uint8)
    obj[48:50, 77:79] = dark.astype(np.uint8)
    reg, task = registered_task(scene, goal, obj, obj_mask)
    m = segment(reg, task, SegmentConfig())
    iou = mask_iou(m.goal_mask, placed)
    assert iou > 0.85, iou
    assert m.goal_confidence > 0.5


def test_object_matching_its_palette_only_in_a_small_part_is_taken_whole_from_the_change():
    """A spray can on a shelf: under the shelf's light its grey body is nearer the lilac wall's colour than
    the bright grey the object view shows, so only the red cap looks like the object (a candidate a tenth
    of the expected size). The change still outlines the whole can."""
    rng = np.random.default_rng(0)
    wall, body_goal, body_obj, cap = (np.array(c, np.uint8) for c in ((150, 145, 162), (182, 176, 196),
                                                                      (232, 232, 236), (200, 30, 30)))
    scene = np.clip(wall.astype(int) + rng.integers(-3, 4, (H, W, 1)), 0, 255).astype(np.uint8)
    goal = scene.copy()
    placed = np.zeros((H, W), bool)
    placed[40:90, 70:84] = True
    goal[placed] = body_goal
    goal[40:47, 70:84] = cap
    obj, obj_mask = background(rng), np.zeros((H, W), bool)
    obj_mask[30:80, 70:84] = True
    obj[obj_mask] = body_obj
    obj[30:37, 70:84] = cap
    reg, task = registered_task(scene, goal, obj, obj_mask)
    m = segment(reg, task, SegmentConfig())
    iou = mask_iou(m.goal_mask, placed)
    assert iou > 0.75, iou


def _speckle(rng, colour, shape):
    """(h, w, 3) uint8: ``colour`` with the per-pixel speckle of a printed or worn surface."""
    return np.clip(np.asarray(colour, np.float32) * rng.uniform(0.75, 1.15, shape + (1,)), 0, 255).astype(np.uint8)


def _stacked_on_a_recoloured_support(rng, kept_texture_ncc):
    """Stacking: a red box placed on a speckled green box the editor turned red too (its speckle kept), the
    recoloured top about as large as the object: too small for the size prior's trim."""
    scene = background(rng)
    top = np.s_[70:100, 40:120]
    scene[top] = _speckle(rng, GREEN, (30, 80))
    goal = scene.copy()
    gain = np.array(RED, np.float32) / np.array(GREEN, np.float32)
    goal[top] = np.clip(scene[top] * gain, 0, 255).astype(np.uint8)
    placed = np.zeros((H, W), bool)
    placed[45:80, 65:95] = True  # standing on the top's far half, seen against the wall behind
    goal[placed] = np.clip(np.array(RED) + rng.normal(0, 3, (int(placed.sum()), 3)), 0, 255).astype(np.uint8)
    reg, task = _goal_task(scene, goal, RED, np.s_[40:75, 65:95], rng)
    return segment(reg, task, SegmentConfig(kept_texture_ncc=kept_texture_ncc)).goal_mask, placed


def test_a_support_recoloured_in_the_object_colour_keeps_its_speckle_and_is_not_the_object():
    m, placed = _stacked_on_a_recoloured_support(np.random.default_rng(0), 0.85)
    assert mask_iou(m, placed) > 0.85, mask_iou(m, placed)
    assert m[82:100, 40:120].mean() < 0.02
    # Without the texture test the mask holds the recoloured top: the case this guards against.
    m_off, _ = _stacked_on_a_recoloured_support(np.random.default_rng(0), 1.0)
    assert m_off[82:100, 40:120].mean() > 0.5


def test_kept_texture_tells_a_recoloured_surface_from_an_object_over_it():
    from tasks.segment_goal import kept_texture

    rng = np.random.default_rng(1)
    scene = _speckle(rng, (150, 140, 120), (H, W))
    goal = np.clip(scene * np.array([0.6, 0.9, 1.3]), 0, 255).astype(np.uint8)  # recoloured, speckle kept
    goal[40:80, 40:80] = _speckle(rng, RED, (40, 40))  # an object with its own speckle over it
    kept = kept_texture(goal, scene, 0.85)
    assert kept[10:30, 100:150].mean() > 0.95 and kept[45:75, 45:75].mean() < 0.05
    assert not kept_texture(goal, scene, 1.0).any()
    flat = np.full((H, W, 3), 128, np.uint8)  # no texture in the scene: no evidence either way
    assert not kept_texture(flat, flat, 0.85).any()


def test_only_thick_kept_texture_at_the_outline_is_dropped():
    """A strip where an object edge lined up with a scene edge (5 px tall, at the mask's top) stays; a thick
    recoloured part at the outline goes; a thick kept part inside the outline stays (not a neighbour)."""
    from tasks.segment_goal import drop_outline_parts

    mask = np.zeros((H, W), bool)
    mask[30:90, 40:100] = True
    seed = np.zeros((H, W), bool)
    seed[40:70, 50:90] = True
    strip = np.zeros((H, W), bool)
    strip[30:35, 40:100] = True
    out = drop_outline_parts(mask, strip, seed, 4.5)
    assert np.array_equal(out, mask)
    assert not drop_outline_parts(mask, strip, seed, 2.0)[30:35].any()  # thinner rule: the strip would go
    blob = np.zeros((H, W), bool)
    blob[70:90, 40:100] = True  # 20 px thick, on the mask's lower outline
    out = drop_outline_parts(mask, blob | strip, seed, 4.5)
    assert not out[72:90].any() and out[30:35, 40:100].all() and out[40:70, 40:100].all()
    inner = np.zeros((H, W), bool)
    inner[45:65, 55:85] = True
    assert np.array_equal(drop_outline_parts(mask, inner, seed, 4.5), mask)


def _capped_can(rng, merge_near_px):
    """A green can with a red cap, placed against a grey wall; the 5 px rim between them has the wall's grey,
    so the change test cuts the object into two candidates (the cap and the body)."""
    scene = np.clip(128 + rng.normal(0, 2, (H, W, 1)), 0, 255).repeat(3, axis=2).astype(np.uint8)
    goal = scene.copy()
    cap, body = np.s_[40:50, 60:90], np.s_[55:90, 60:90]
    for part, colour in ((cap, RED), (body, GREEN)):
        goal[part] = np.clip(np.array(colour) + rng.normal(0, 3, goal[part].shape), 0, 255).astype(np.uint8)
    obj = scene.copy()
    obj_mask = np.zeros((H, W), bool)
    obj_mask[40:90, 60:90] = True
    obj[obj_mask] = goal[40:90, 60:90].reshape(-1, 3)  # the object view saw it whole, rim and all
    reg, task = registered_task(scene, goal, obj, obj_mask)
    return segment(reg, task, SegmentConfig(merge_near_px=merge_near_px)).goal_mask


def test_an_object_cut_in_two_by_a_band_of_the_scene_colour_is_taken_whole():
    m = _capped_can(np.random.default_rng(0), 6)  # the rim is 5 px tall
    assert m[40:50, 60:90].mean() > 0.8 and m[55:90, 60:90].mean() > 0.9
    m_off = _capped_can(np.random.default_rng(0), 0)
    assert m_off[55:90, 60:90].mean() > 0.9 and not m_off[40:50, 60:90].any()


def _box_beside_a_recoloured_strip(rng, kept_texture_ncc):
    """A green box on a speckled grey wall, and 5 px right of it a 6 px strip of the wall the editor turned
    green, its speckle kept: an object-like candidate within ``merge_near_px``, too thin for the outline
    test (``kept_texture_min_radius_px``) to drop."""
    scene = _speckle(rng, (128, 128, 128), (H, W))
    goal = scene.copy()
    goal[50:90, 60:90] = np.clip(np.array(GREEN) + rng.normal(0, 3, (40, 30, 3)), 0, 255).astype(np.uint8)
    goal[50:90, 95:101] = np.clip(scene[50:90, 95:101] * (np.array(GREEN) / 128.0), 0, 255).astype(np.uint8)
    reg, task = _goal_task(scene, goal, GREEN, np.s_[45:90, 60:90], rng)
    # The change test's closing joins gaps under 5 px and the candidates' opening takes one more: merge from 8 px.
    return segment(reg, task, SegmentConfig(kept_texture_ncc=kept_texture_ncc, merge_near_px=8)).goal_mask


def test_a_recoloured_strip_beside_the_object_is_not_merged_into_it():
    m = _box_beside_a_recoloured_strip(np.random.default_rng(0), 0.85)
    assert m[50:90, 60:90].mean() > 0.95 and m[50:90, 95:101].mean() < 0.05, m[50:90, 95:101].mean()
    # Without the kept-texture evidence the strip is merged: the case this guards against.
    assert _box_beside_a_recoloured_strip(np.random.default_rng(0), 1.0)[50:90, 95:101].mean() > 0.7


def _ring_beside_a_recoloured_box(rng, kept_texture_ncc):
    """Seed-1 t004: a purple ring placed on a speckled table, and nearer the camera a speckled orange box that
    the editor turned the ring's purple (its speckle kept). The box is three times the ring's size in pixels
    and, nearer, fits the size prior as well as the ring does: only its kept texture tells it from the object."""
    purple = (120, 50, 160)
    scene = _speckle(rng, (150, 150, 140), (H, W))
    box = np.s_[5:50, 75:155]
    scene[box] = _speckle(rng, (200, 120, 40), (45, 80))
    depth = np.ones((H, W), np.float32)
    depth[box] = 0.58  # (1 / 0.58)^2 = 3x the pixels of the same area at 1 m
    goal = scene.copy()
    goal[box] = np.clip(scene[box] * (np.array(purple, np.float32) / (200, 120, 40)), 0, 255).astype(np.uint8)
    placed = np.zeros((H, W), bool)
    placed[70:100, 20:60] = True
    goal[placed] = np.clip(np.array(purple) + rng.normal(0, 3, (int(placed.sum()), 3)), 0, 255).astype(np.uint8)
    obj, obj_mask = background(rng), np.zeros((H, W), bool)
    obj_mask[40:70, 60:100] = True  # seen at 1 m, as many pixels as the ring
    obj[obj_mask] = np.clip(np.array(purple) + rng.normal(0, 3, (int(obj_mask.sum()), 3)), 0, 255).astype(np.uint8)
    reg, _ = registered_task(scene, goal, obj, obj_mask)
    task = tiny_task(scene_rgb=scene, obj_rgb=obj, obj_mask=obj_mask, scene_depth=depth)
    return segment(reg, task, SegmentConfig(kept_texture_ncc=kept_texture_ncc)).goal_mask, placed, box


def test_a_recoloured_neighbour_larger_than_the_object_is_not_taken_for_it():
    m, placed, box = _ring_beside_a_recoloured_box(np.random.default_rng(0), 0.85)
    assert mask_iou(m, placed) > 0.85 and m[box].mean() < 0.02, (mask_iou(m, placed), m[box].mean())
    # Without the kept-texture evidence the larger recoloured box wins: the case this guards against.
    m_off, _, _ = _ring_beside_a_recoloured_box(np.random.default_rng(0), 1.0)
    assert m_off[box].mean() > 0.8 and not (m_off & placed).any()
