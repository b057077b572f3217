"""align_depth: a known affine is recovered under 30% outliers, in inverse and depth space."""

import numpy as np
import pytest

from artifacts.grounding import EstimatedDepth, Masks
from tasks.align_depth import DepthAlignmentFailed, align_depth, depth_from_affine
from tasks.config import AlignDepthConfig
from tests.tasks.synth import tiny_task


def _case(kind, s_true, b_true, rng, outliers=0.3):
    h, w = 60, 80
    v, u = np.mgrid[0:h, 0:w]
    d = (1.0 + 0.02 * v + 0.01 * u).astype(np.float32)  # a tilted plane, 1..2 m
    if kind == "relative_inverse":
        est = ((1.0 / d) - b_true) / s_true  # so that s * est + b = 1 / d
    else:
        est = (d - b_true) / s_true
    bad = rng.random((h, w)) < outliers
    est = np.where(bad, est * rng.uniform(0.3, 3.0, (h, w)), est).astype(np.float32)
    goal = np.zeros((h, w), bool)
    goal[25:35, 35:45] = True
    task = tiny_task(scene_depth=d)
    masks = Masks(obj_mask=goal, goal_mask=goal, obj_confidence=1.0, goal_confidence=1.0, method="test",
                  obj_rgb=np.zeros((h, w, 3), np.uint8), goal_rgb=np.zeros((h, w, 3), np.uint8))
    est_art = EstimatedDepth(depth_est=est, valid=np.ones((h, w), bool), kind=kind, backend="test")
    return est_art, masks, task, d, bad


@pytest.mark.parametrize("kind,s,b,space", [("relative_inverse", 2.5, 0.1, "inverse"), ("relative", 0.5, 0.3, "depth"),
                                            ("metric", 1.0, 0.0, "depth")])
def test_known_affine_recovered_under_outliers(kind, s, b, space):
    rng = np.random.default_rng(0)
    est, masks, task, d, bad = _case(kind, s, b, rng)
    out = align_depth(est, masks, task, AlignDepthConfig())
    assert out.space == space
    assert out.scale == pytest.approx(s, rel=1e-3) and out.shift == pytest.approx(b, abs=1e-3)
    np.testing.assert_allclose(out.depth_gen[~bad], d[~bad], atol=1e-3)
    assert 0.6 < out.inlier_fraction < 0.8 and out.residual_median_m < 1e-3
    assert out.residual_p90_m > out.residual_median_m


def test_depth_from_affine_guards_non_positive():
    assert np.all(depth_from_affine(np.array([-1.0, 0.0, 1.0]), 1.0, 0.0, "inverse") == [0.0, 0.0, 1.0])
    assert np.all(depth_from_affine(np.array([-1.0, 2.0]), 1.0, 0.0, "depth") == [0.0, 2.0])


def test_too_few_fit_pixels_fails():
    rng = np.random.default_rng(0)
    est, masks, task, _, _ = _case("relative", 0.5, 0.3, rng)
    est = EstimatedDepth(depth_est=est.depth_est, valid=masks.goal_mask, kind="relative", backend="test")
    with pytest.raises(DepthAlignmentFailed, match="pixels outside the placed object"):
        align_depth(est, masks, task, AlignDepthConfig())


def test_local_warp_around_the_object_is_removed():
    """A smooth warp that bulges depth by up to 4% around the object survives the global fit; the
    ring of unchanged pixels around the object measures it and the object's depth comes back metric."""
    h, w = 120, 160
    v, u = np.mgrid[0:h, 0:w]
    d = (1.2 + 0.01 * u + 0.004 * v).astype(np.float32)  # a tilted wall, 1.2-3.3 m (the scene before placement)
    goal = np.zeros((h, w), bool)
    goal[55:65, 75:85] = True
    d_goal = d.copy()
    d_goal[goal] = 1.8  # the placed object, in front of the wall
    warp = 1.0 + 0.04 * np.exp(-((u - 80) ** 2 + (v - 60) ** 2) / (2 * 45.0**2))  # smooth, low-frequency
    est = (d_goal * warp).astype(np.float32)  # metric model with a warp
    task = tiny_task(scene_depth=d)
    masks = Masks(obj_mask=goal, goal_mask=goal, obj_confidence=1.0, goal_confidence=1.0, method="test",
                  obj_rgb=np.zeros((h, w, 3), np.uint8), goal_rgb=np.zeros((h, w, 3), np.uint8))
    est_art = EstimatedDepth(depth_est=est, valid=np.ones((h, w), bool), kind="metric", backend="test")
    off = align_depth(est_art, masks, task, AlignDepthConfig(local_ring_px=0))
    on = align_depth(est_art, masks, task, AlignDepthConfig(local_ring_px=20))
    err_off = np.abs(off.depth_gen[goal] - 1.8).mean()
    err_on = np.abs(on.depth_gen[goal] - 1.8).mean()
    assert off.local_scale == 1.0 and on.local_scale < 0.995
    assert err_off > 0.03 and err_on < 0.6 * err_off, (err_off, err_on)  # measured: 3.7 cm -> 1.75 cm
