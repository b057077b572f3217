"""check_goal: a good goal image passes; objects added, removed or moved, a second copy, no object are rejected.

MuJoCo-free scenes: a textured table with two boxes under a plain wall with grid lines, seen at 1.5 m by a
300 px camera (half a centimetre per pixel); the goal image is registered exactly (identity map).
"""

import numpy as np
import pytest

from artifacts.grounding import GoalRegistration
from tasks.bench.foresight_check import print_summary, summarise
from tasks.config import GoalCheckConfig, SegmentConfig
from tasks.goal_check import check_goal, edge_maps
from tests.tasks.synth import tiny_task

H, W = 240, 320
K = np.array([[300.0, 0, W / 2], [0, 300.0, H / 2], [0, 0, 1]])
OBJ = (slice(100, 136), slice(150, 180))  # where the editor placed the object (rows, cols)
BLUE = (slice(70, 110), slice(40, 90))  # a blue box on the table
GREEN = (slice(80, 115), slice(235, 275))  # a green box on the table


def _box(h, w, base, rng, stripe=None):
    """(h, w, 3) float32: a box of colour ``base``, lit from above (lighter top), with a faint grain."""
    shade = np.linspace(1.15, 0.8, h, dtype=np.float32)[:, None, None]
    img = np.asarray(base, np.float32)[None, None] * shade * (1 + 0.02 * rng.standard_normal((h, w, 1)))
    if stripe is not None:
        img[h // 3: h // 3 + max(3, h // 6)] = np.asarray(stripe, np.float32)
    return img


def _scene(rng):
    """Wall with tile grout above a wooden table with coloured specks (the benchmark's procedural textures),
    with the two boxes on it, and without them."""
    import cv2

    wall = np.full((H, W, 3), (170, 175, 160), np.float32)
    wall[::40], wall[:, ::40] = (120, 120, 110), (120, 120, 110)  # tile grout: long straight edges
    grain = cv2.resize(rng.uniform(100, 150, (H // 24, W // 24)).astype(np.float32), (W, H),
                       interpolation=cv2.INTER_CUBIC)[..., None]
    table = grain * np.array([1.0, 0.85, 0.7], np.float32)
    for v, u in rng.integers(0, (H - 3, W - 3), (int(H * W / 150), 2)):  # specks: 3 x 3 dots of random colour
        table[v:v + 3, u:u + 3] = rng.uniform(40, 230, 3)
    bare = np.where((np.arange(H) < 60)[:, None, None], wall, table)
    img = bare.copy()
    img[BLUE] = _box(40, 50, (40, 70, 190), rng)
    img[GREEN] = _box(35, 40, (40, 160, 60), rng)
    return img, bare


def _object(rng):
    """A red box with a yellow stripe: the object view (on a grey floor) and the box itself."""
    box = _box(36, 30, (200, 40, 35), rng, stripe=(230, 200, 40))
    view = np.full((H, W, 3), 120.0, np.float32) * (1 + 0.05 * rng.standard_normal((H, W, 1)))
    mask = np.zeros((H, W), bool)
    mask[100:136, 150:180] = True
    view[mask] = box.reshape(-1, 3)
    return view, mask, box


def _u8(img):
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _paste(img, box, rows, cols, shadow=True):
    out = img.copy()
    if shadow:  # the editor's soft cast shadow: below and to the right of the object, darker, same chromaticity
        out[rows.stop - 4: rows.stop + 6, cols.start + 4: cols.stop + 8] *= 0.7
    out[rows, cols] = box
    return out


@pytest.fixture(scope="module")
def world():
    rng = np.random.default_rng(0)
    scene, bare = _scene(rng)
    view, obj_mask, box = _object(rng)
    task = tiny_task(scene_rgb=_u8(scene), scene_depth=np.full((H, W), 1.5, np.float32), obj_rgb=_u8(view),
                     obj_mask=obj_mask, obj_depth=np.full((H, W), 1.5, np.float32), K=K)
    good = _paste(scene, box, *OBJ)
    return scene, bare, box, task, good


def _check(task, goal, cfg=GoalCheckConfig()):
    noise = np.random.default_rng(1).normal(0, 1.5, goal.shape)  # the editor's re-encoding
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=_u8(goal + noise),
                           valid=np.ones((H, W), bool), n_matches=100, n_inliers=100, reproj_error_px=0.5)
    return check_goal(reg, task, cfg, SegmentConfig())


def test_a_good_goal_image_passes(world):
    _, _, _, task, good = world
    v = _check(task, good)
    assert v.ok, v.reason
    assert v.reason.startswith("ok: one placed object") and v.figures["structural_changes"] == 0


def test_a_global_colour_shift_and_a_recoloured_scene_box_still_pass(world):
    _, _, _, task, good = world
    goal = good.copy()
    goal[BLUE] *= np.array([2.2, 1.3, 0.45], np.float32)  # the blue box turned brown: colour changes, edges stay
    goal = goal * np.array([1.08, 0.95, 0.9], np.float32) + 6  # the editor's global relighting
    v = _check(task, goal)
    assert v.ok, v.reason


def test_an_added_object_is_rejected_naming_the_figures(world):
    _, _, _, task, good = world
    rng = np.random.default_rng(2)
    goal = _paste(good, _box(30, 44, (230, 230, 235), rng, stripe=(30, 30, 30)), slice(150, 180), slice(60, 104))
    v = _check(task, goal)
    assert not v.ok
    assert v.reason.startswith("scene changed outside the placed object"), v.reason
    assert "cm of new or lost edges" in v.reason and v.figures["largest_changed_edge_cm"] >= 60


def test_a_removed_object_is_rejected(world):
    scene, bare, _, task, good = world
    goal = good.copy()
    goal[GREEN] = bare[GREEN]  # painted out with the table
    v = _check(task, goal)
    assert not v.ok and v.reason.startswith("scene changed outside the placed object"), v.reason


def test_a_moved_object_is_rejected(world):
    scene, bare, _, task, good = world
    goal = good.copy()
    goal[GREEN] = bare[GREEN]  # uncovered table where it stood
    goal[80:115, 195:235] = scene[GREEN]  # ... and the box 40 px (20 cm) to the left
    v = _check(task, goal)
    assert not v.ok and "changed" in v.reason, v.reason
    assert v.figures["largest_changed_edge_cm"] >= GoalCheckConfig().min_changed_edge_cm


def test_two_copies_of_the_object_are_rejected(world):
    _, _, box, task, good = world
    goal = _paste(good, box, slice(150, 186), slice(60, 90))
    v = _check(task, goal)
    assert not v.ok and v.reason.startswith("more than one object"), v.reason
    assert "palette similarity" in v.reason


def test_no_placed_object_is_rejected(world):
    scene, _, _, task, _ = world
    goal = scene.copy()
    goal[BLUE] *= np.array([2.2, 1.3, 0.45], np.float32)  # only a recolour: nothing placed
    v = _check(task, goal)
    assert not v.ok and v.reason.startswith("no placed object"), v.reason


def test_a_goal_mask_on_a_recoloured_box_is_replaced_by_the_object_like_change(world):
    from artifacts.grounding import Masks

    _, _, _, task, good = world
    goal = good.copy()
    goal[BLUE] *= np.array([2.2, 1.3, 0.45], np.float32)
    wrong = np.zeros((H, W), bool)
    wrong[BLUE] = True  # the segment stage took the recoloured box
    reg = GoalRegistration(H_scene_goal=np.eye(3), model="homography", rgb=_u8(goal), valid=np.ones((H, W), bool),
                           n_matches=100, n_inliers=100, reproj_error_px=0.5)
    masks = Masks(obj_mask=task.object_view.mask, goal_mask=wrong, obj_confidence=1.0, goal_confidence=0.5,
                  method="user+appearance-change", obj_rgb=task.object_view.rgb, goal_rgb=reg.rgb)
    v = check_goal(reg, task, GoalCheckConfig(), SegmentConfig(), masks=masks)
    assert v.ok and v.figures["goal_mask_on_recolour"] == 1.0, v.reason
    assert "lies on a recoloured surface" in v.reason


def test_disabled_accepts_everything(world):
    scene, _, _, task, _ = world
    assert _check(task, scene, GoalCheckConfig(enabled=False)).ok


def test_edges_are_kept_under_a_recolour_and_a_shadow_but_not_under_a_new_object():
    scene = _u8(_scene(np.random.default_rng(0))[0])
    recoloured = scene.astype(np.float32)
    recoloured[BLUE] *= np.array([2.2, 1.3, 0.45], np.float32)
    recoloured[150:200, 100:200] *= 0.6  # a shadow on the textured table
    e = edge_maps(_u8(recoloured), scene, GoalCheckConfig().edge_contrast)
    for rows, cols in ((slice(65, 115), slice(35, 95)), (slice(155, 195), slice(105, 195))):  # box, shadow inside
        assert e.kept[rows, cols].sum() > 100 and e.changed[rows, cols].sum() < 0.05 * e.kept[rows, cols].sum()
    added = scene.copy()
    added[150:190, 100:150] = (220, 220, 230)
    e = edge_maps(added, scene, GoalCheckConfig().edge_contrast)
    assert e.changed[145:195, 95:155].sum() > e.kept[145:195, 95:155].sum()
    assert e.new[145:195, 95:155].sum() > 0.4 * e.changed[145:195, 95:155].sum()  # its outline: the rest, hidden specks


def test_the_bench_summary_counts_catches_and_wrong_rejections(capsys):
    def row(outcome, kind, ok, reason="ok", registered=True, iou=0.9):
        return {"outcome": outcome, "kind": kind, "ok": ok, "reason": reason, "registered": registered,
                "goal_mask_iou": iou}

    rows = [row("hallucination", "added", False, "scene changed outside the placed object: 1 region"),
            row("hallucination", "moved", True), row("hallucination", "removed", False, registered=False),
            row("success", "success", True), row("success", "success", False, "more than one object: x", iou=0.1),
            row("incorrect_placement", "wrong_region", True)]
    s = summarise(rows)
    assert s["by_kind"]["hallucination/added"]["rejected"] == 1
    assert s["by_kind"]["hallucination/removed"]["registration_failed"] == 1
    assert s["by_kind"]["success/success"] == {"n": 2, "registered": 2, "rejected": 1, "registration_failed": 0,
                                               "rejected_wrong_mask": 1}
    assert s["reasons"] == {"scene changed outside the placed object": 1, "more than one object": 1}
    print_summary("toy", s)
    out = capsys.readouterr().out
    assert "hallucinations caught              2/3 (66.7 %)" in out
    assert "good images wrongly rejected       1/2 (50.0 %)" in out


def _with_candidates(task, *images):
    import dataclasses

    from artifacts.inputs import SimCandidate

    cands = [SimCandidate(image=_u8(im), depth_est=np.ones((H, W), np.float32), depth_kind="relative")
             for im in images]
    return dataclasses.replace(task, sim_candidates=cands)


def _sections():
    from tasks.config import PipelineConfig

    c = PipelineConfig(foresight={"backend": "sim"})
    return c.foresight, c.register_goal, c.segment, c.goal_check


def test_foresight_rejects_a_hallucinated_candidate_and_takes_the_next_one(world):
    from tasks.foresight import foresight, rejection_kinds

    scene, bare, _, task, good = world
    moved = good.copy()
    moved[GREEN] = bare[GREEN]
    moved[80:115, 195:235] = scene[GREEN]
    out = foresight(_with_candidates(task, moved, good), *_sections())
    assert out.attempt == 1 and np.array_equal(out.rgb, _u8(good))
    assert len(out.rejected) == 1 and rejection_kinds(out.rejected[0]) == ["hallucination"], out.rejected
    assert "ok: one placed object" in out.qa_reason and out.check_figures["structural_changes"] == 0
    # Without the goal-check section (a direct caller), only QA runs: the first candidate is taken.
    assert foresight(_with_candidates(task, moved, good), _sections()[0]).attempt == 0


def test_foresight_fails_with_every_attempts_kind_and_reason_when_all_are_rejected(world):
    from flows.score import _foresight_verdicts
    from tasks.foresight import ForesightFailed, foresight

    scene, _, box, task, good = world
    nothing = scene.copy()
    nothing[BLUE] *= np.array([2.2, 1.3, 0.45], np.float32)  # a recolour, nothing placed
    twice = _paste(good, box, slice(150, 186), slice(60, 90))
    unrelated = np.random.default_rng(5).integers(0, 256, (H, W, 3)).astype(np.float32)  # not the scene
    with pytest.raises(ForesightFailed) as e:
        foresight(_with_candidates(task, nothing, twice, unrelated), *_sections())
    msg = str(e.value)
    assert "\n" not in msg and "every goal image was rejected (3 of 3 tried)" in msg, msg
    assert "attempt 0 (incorrect_placement): no placed object" in msg
    assert "attempt 1 (hallucination): more than one object" in msg
    assert "attempt 2 (unregistered): the scene cannot be registered" in msg
    verdicts = _foresight_verdicts(None, {}, ("foresight", msg))
    assert verdicts == {"foresight_verdict": "unregistered",
                        "foresight_rejected": {"hallucination": 1, "incorrect_placement": 1, "unregistered": 1}}
