"""Tests of the simulated monocular depth model (tasks/bench/mono_depth.py)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tasks.bench.editor_image import apply_image_errors
from tasks.bench.mono_depth import simulate_mono_depth
from tasks.bench.profiles import PROFILES, MonoDepthErrors, load_profile

W, H = 160, 120
F = 120.0  # focal length, px


def _prof(name: str, **update) -> MonoDepthErrors:
    """The named profile's mono_depth section with some fields replaced (validated)."""
    return MonoDepthErrors.model_validate({**load_profile(name).mono_depth.model_dump(), **update})


def _plane_depth(w: int = W, h: int = H) -> np.ndarray:
    """(h, w) float32 z-depth of a tilted floor-like plane n . X = 1.5 m: inverse depth is affine in (u, v)."""
    vs, us = np.mgrid[:h, :w].astype(np.float64)
    n = np.array([0.1, 0.4, 1.0])
    inv = (n[0] * (us - w / 2) / F + n[1] * (vs - h / 2) / F + n[2]) / 1.5
    return (1.0 / inv).astype(np.float32)


def _scene_depth() -> np.ndarray:
    """The plane, a near box (a depth discontinuity) and sky (0) in the top rows."""
    d = _plane_depth()
    d[50:90, 60:100] = 0.8
    d[:12] = 0.0
    return d


def _fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares ``y = A x + C``."""
    A, C = np.linalg.lstsq(np.c_[x, np.ones_like(x)], y, rcond=None)[0]
    return float(A), float(C)


def _no_distortion(name: str = "realistic", **update) -> MonoDepthErrors:
    return _prof(name, **{"warp_fraction": 0.0, "noise_fraction": 0.0, "edge_blur_px": 0.0, **update})


def test_exact_affine_in_inverse_depth_without_distortion():
    rng = np.random.default_rng(0)
    d = _plane_depth()
    out, info = simulate_mono_depth(d, np.eye(3), (W, H), rng, _no_distortion())
    assert out.shape == (H, W) and out.dtype == np.float32
    A, C = _fit(1.0 / d.ravel().astype(np.float64), out.ravel().astype(np.float64))
    assert A == pytest.approx(info["A"], rel=1e-5) and C == pytest.approx(info["C"], rel=1e-4, abs=1e-6)
    # A and C are the drawn a, c expressed against the image's median inverse depth.
    assert info["A"] == pytest.approx(info["scale_a"] / np.median(1.0 / d), rel=1e-5)
    assert info["C"] == pytest.approx(info["scale_a"] * info["shift_c"])
    lo, hi = load_profile("realistic").mono_depth.scale_range
    assert lo <= info["scale_a"] <= hi
    json.dumps(info)


@pytest.mark.parametrize("kind", ["relative", "metric"])
def test_other_output_spaces_without_distortion(kind):
    rng = np.random.default_rng(0)
    d = _plane_depth()
    out, info = simulate_mono_depth(d, np.eye(3), (W, H), rng, _no_distortion(kind=kind))
    A, C = _fit(d.ravel().astype(np.float64), out.ravel().astype(np.float64))
    assert A == pytest.approx(info["A"], rel=1e-5) and C == pytest.approx(info["C"], abs=1e-5)
    if kind == "metric":
        np.testing.assert_allclose(out, d, rtol=1e-6)


def test_goal_grid_follows_the_editor_map():
    rng = np.random.default_rng(0)
    d = _plane_depth()
    _, H_gs, einfo = apply_image_errors(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), bool), rng,
                                        load_profile("realistic").editor_image)
    wg, hg = einfo["out_size_px"]
    out, info = simulate_mono_depth(d, H_gs, (wg, hg), rng, _no_distortion())
    assert out.shape == (hg, wg)
    # True inverse depth at each goal pixel, from the continuous map; nearest resampling is within
    # half a scene pixel, and inverse depth of a plane is affine in pixels, so the fit is near exact.
    vg, ug = np.mgrid[:hg, :wg].astype(np.float64)
    p = np.linalg.inv(H_gs) @ np.stack([ug.ravel(), vg.ravel(), np.ones(ug.size)])
    inv_true = 1.0 / _plane_depth(W, H).astype(np.float64)
    inv_at = cv2.remap(inv_true.astype(np.float32), p[0].reshape(hg, wg).astype(np.float32),
                       p[1].reshape(hg, wg).astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    A, C = _fit(inv_at.ravel().astype(np.float64), out.ravel().astype(np.float64))
    assert A == pytest.approx(info["A"], rel=0.01) and C == pytest.approx(info["C"], abs=0.01 * abs(info["A"]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_realistic_error_after_best_affine_fit_is_bounded_by_warp(seed):
    rng = np.random.default_rng(seed)
    prof = _prof("realistic")
    d = _scene_depth()
    out, _ = simulate_mono_depth(d, np.eye(3), (W, H), rng, prof)
    assert np.isfinite(out).all()
    # Away from depth edges and sky (where the blur deliberately smears), the output is an affine
    # of inverse depth up to the low-frequency warp and the noise.
    edges = cv2.Canny((d * 50).astype(np.uint8), 1, 1) > 0
    far_from_edge = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5) > 3 * prof.edge_blur_px + 2
    keep = far_from_edge & (d > 0)
    inv = 1.0 / d[keep].astype(np.float64)
    A, C = _fit(inv, out[keep].astype(np.float64))
    rel = np.abs((out[keep] - C) / A / inv - 1.0)
    bound = prof.warp_fraction + 3 * prof.noise_fraction + 0.01
    assert np.percentile(rel, 95) < bound and np.median(rel) < prof.warp_fraction, (np.percentile(rel, 95), bound)
    assert A > 0  # inverse depth: nearer is larger


def test_edges_are_smeared():
    rng = np.random.default_rng(0)
    d = _scene_depth()
    sharp, _ = simulate_mono_depth(d, np.eye(3), (W, H), np.random.default_rng(0), _no_distortion())
    soft, _ = simulate_mono_depth(d, np.eye(3), (W, H), rng, _no_distortion(edge_blur_px=2.0))
    # Across the box's left edge the blurred output takes intermediate values (no sharp step).
    row_sharp, row_soft = sharp[70, 55:65], soft[70, 55:65]
    assert np.abs(np.diff(row_soft)).max() < 0.6 * np.abs(np.diff(row_sharp)).max()


@pytest.mark.parametrize("name", PROFILES)
def test_far_pixels_finite_and_far(name):
    rng = np.random.default_rng(0)
    d = _scene_depth()
    prof = load_profile(name).mono_depth
    out, info = simulate_mono_depth(d, np.eye(3), (W, H), rng, prof)
    assert np.isfinite(out).all() and not np.isnan(out).any()
    sky, ground = out[:5], out[30:][d[30:] > 0]
    # The sky reads as farther than any geometry: smaller inverse depth.
    assert sky.max() < ground.min()
    assert (out > 0).all()
    json.dumps(info)


def test_no_geometry_at_all_is_finite():
    out, info = simulate_mono_depth(np.zeros((H, W), np.float32), np.eye(3), (W, H),
                                    np.random.default_rng(0), _prof("hard"))
    assert np.isfinite(out).all() and info["valid_fraction"] == 0.0


def test_bad_inputs_raise():
    rng, prof = np.random.default_rng(0), _prof("clean")
    with pytest.raises(ValueError, match=r"depth_true must be"):
        simulate_mono_depth(np.zeros((H, W, 1)), np.eye(3), (W, H), rng, prof)
    with pytest.raises(ValueError, match=r"H_goal_scene must be"):
        simulate_mono_depth(np.zeros((H, W)), np.eye(2), (W, H), rng, prof)
