"""Tests of the simulated image editor's 2-D error model (tasks/bench/editor_image.py)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tasks.bench.editor_image import apply_image_errors, crop_resize_homography
from tasks.bench.profiles import EditorImageErrors, load_profile

W, H = 160, 120


def _prof(name: str, **update) -> EditorImageErrors:
    """The named profile's editor_image section with some fields replaced (validated)."""
    return EditorImageErrors.model_validate({**load_profile(name).editor_image.model_dump(), **update})


def _textured(rng: np.random.Generator) -> np.ndarray:
    """A smooth random colour image (H, W, 3) uint8: blurred noise, so resampling is well behaved."""
    img = cv2.GaussianBlur(rng.uniform(0, 255, (H, W, 3)).astype(np.float32), (0, 0), 3.0)
    img = (img - img.min()) / (img.max() - img.min()) * 200 + 25
    return img.astype(np.uint8)


def _box_mask(u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[v0:v1, u0:u1] = True
    return m


def _blob_centroids(gray: np.ndarray, thresh: float) -> np.ndarray:
    """(K, 2) centroids (u, v) of bright blobs, intensity-weighted above ``thresh``."""
    n, labels = cv2.connectedComponents((gray > thresh).astype(np.uint8))
    out = []
    for k in range(1, n):
        wgt = np.where(labels == k, gray - thresh, 0.0)
        vs, us = np.mgrid[: gray.shape[0], : gray.shape[1]]
        out.append([(wgt * us).sum() / wgt.sum(), (wgt * vs).sum() / wgt.sum()])
    return np.array(out)


def test_clean_is_identity():
    rng = np.random.default_rng(0)
    rgb = _textured(rng)
    out, H_gs, info = apply_image_errors(rgb, _box_mask(60, 40, 90, 80), rng, load_profile("clean").editor_image)
    assert out.dtype == np.uint8 and out.shape == rgb.shape
    np.testing.assert_array_equal(out, rgb)
    np.testing.assert_array_equal(H_gs, np.eye(3))
    assert not info["warped"] and info["jpeg_quality"] is None
    json.dumps(info)


def test_homography_is_scale_translation_mapping_edges():
    H_gs = crop_resize_homography(10.0, 5.0, 100.0, 50.0, 120, 40)
    assert H_gs[0, 1] == H_gs[1, 0] == 0 and np.allclose(H_gs[2], [0, 0, 1])
    # The window's left/top edge maps to the goal image's edge (-0.5 in pixel-centre coordinates).
    np.testing.assert_allclose(H_gs @ [9.5, 4.5, 1.0], [-0.5, -0.5, 1.0])
    np.testing.assert_allclose(H_gs @ [109.5, 54.5, 1.0], [119.5, 39.5, 1.0])


@pytest.mark.parametrize("profile", ["realistic", "hard"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_homography_maps_markers_to_where_they_appear(profile, seed):
    rng = np.random.default_rng(seed)
    rgb = np.full((H, W, 3), 60, np.uint8)
    markers = np.array([[30, 25], [125, 30], [50, 95], [120, 90]])
    for u, v in markers:
        rgb[v - 2 : v + 3, u - 2 : u + 3] = 240
    # No object: the test isolates geometry (the shadow is tested separately).
    out, H_gs, info = apply_image_errors(rgb, np.zeros((H, W), bool), rng, _prof(profile))
    gray = out[..., :3].astype(np.float64).mean(axis=2)
    found = _blob_centroids(gray, 0.5 * (np.median(gray) + gray.max()))
    expected = (H_gs @ np.c_[markers, np.ones(len(markers))].T).T[:, :2]
    assert len(found) == len(markers), info
    for e in expected:
        assert np.min(np.linalg.norm(found - e, axis=1)) < 1.0, (e, found)


def test_output_size_and_aspect_differ_and_rgba():
    rng = np.random.default_rng(0)
    prof = _prof("realistic")
    aspects = []
    for _ in range(5):
        out, H_gs, info = apply_image_errors(_textured(rng), np.zeros((H, W), bool), rng, prof)
        assert out.shape[:2] != (H, W)
        assert out.shape[:2] == (info["out_size_px"][1], info["out_size_px"][0])
        assert out.shape[2] == 4 and (out[..., 3] == 255).all()
        # Crop and resize really change the map (not only the size).
        assert not np.allclose(H_gs, np.eye(3))
        assert info["crop_left_px"] >= 0 and info["crop_right_px"] >= -1e-9
        json.dumps(info)
        aspects.append(out.shape[1] / out.shape[0])
    # The aspect changes independently of the size (e.g. 1810x1079 for a 1920x1080 scene).
    assert np.max(np.abs(np.array(aspects) / (W / H) - 1)) > 0.01


def test_rgb_output_without_rgba():
    rng = np.random.default_rng(0)
    out, _, _ = apply_image_errors(_textured(rng), np.zeros((H, W), bool), rng, _prof("realistic", rgba=False))
    assert out.ndim == 3 and out.shape[2] == 3


def test_jpeg_and_blur_change_pixels_keep_mean_colour():
    rng = np.random.default_rng(0)
    rgb = _textured(rng)
    rgb[::7, ::5] = 255  # fine detail that blur and JPEG visibly alter
    prof = _prof("clean", blur_sigma_max_px=1.5, jpeg_quality_range=(75, 80))
    out, H_gs, info = apply_image_errors(rgb, np.zeros((H, W), bool), rng, prof)
    np.testing.assert_array_equal(H_gs, np.eye(3))
    assert info["blur_sigma_px"] > 0 and 75 <= info["jpeg_quality"] <= 80
    diff = np.abs(out.astype(int) - rgb.astype(int))
    assert (diff > 2).mean() > 0.05
    np.testing.assert_allclose(out.reshape(-1, 3).mean(0), rgb.reshape(-1, 3).mean(0), atol=2.0)


def test_brightness_and_colour_gains_recorded():
    rng = np.random.default_rng(0)
    rgb = np.full((H, W, 3), 100, np.uint8)
    out, _, info = apply_image_errors(rgb, np.zeros((H, W), bool), rng,
                                      _prof("clean", brightness_jitter=0.2, colour_jitter=0.1))
    gain = info["brightness_gain"] * np.array(info["colour_gains"])
    np.testing.assert_allclose(out.reshape(-1, 3).mean(0), 100 * gain, atol=0.6)


def test_shadow_darkens_only_near_the_object():
    rng = np.random.default_rng(0)
    rgb = np.full((H, W, 3), 180, np.uint8)
    mask = _box_mask(70, 40, 90, 70)
    out, _, info = apply_image_errors(rgb, mask, rng, _prof("clean", shadow_strength=0.4))
    diff = rgb.astype(int) - out.astype(int)
    assert (diff >= 0).all()  # a shadow never brightens
    assert (diff[mask] == 0).all()  # the object itself keeps its colour
    # Far from the object (beyond the shadow's reach) nothing changes.
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    assert (diff[dist > info["shadow"]["reach_px"]] == 0).all()
    # It falls below the object: darker just below than just above.
    below, above = diff[71:76, 70:90].mean(), diff[34:39, 70:90].mean()
    assert below > 20 and below > 2 * above
    assert diff.max() <= 0.4 * 180 + 1


def test_bad_inputs_raise():
    prof = load_profile("clean").editor_image
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"rgb must be"):
        apply_image_errors(np.zeros((H, W), np.uint8), np.zeros((H, W), bool), rng, prof)
    with pytest.raises(ValueError, match=r"obj_mask must be"):
        apply_image_errors(np.zeros((H, W, 3), np.uint8), np.zeros((H, W + 1), bool), rng, prof)
