"""The stereo RGB-D sensor model (tasks/sim/sensor.py) on synthetic depth: no MuJoCo needed.

Scenes are z-depth maps (H, W) in metres seen through a pinhole ``K`` (f = 200 px): a frontal plane, a box
in front of it, a plane seen at a grazing angle.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tasks.bench.profiles import load_profile
from tasks.sim.render import apply_sensor
from tasks.sim.sensor import CAUSES, surface_angle_deg

H, W, F = 240, 320, 200.0
K = np.array([[F, 0, W / 2 - 0.5], [0, F, H / 2 - 0.5], [0, 0, 1.0]])
BOX = (slice(80, 160), slice(120, 200))  # rows, cols of the box face


def off(**kw):
    """The clean sensor (every effect off) with ``kw`` switched on."""
    return load_profile("clean").sensor.model_copy(update=kw)


def box_scene(z_bg=2.0, z_fg=1.0):
    d = np.full((H, W), z_bg, np.float32)
    d[BOX] = z_fg
    return d


def grazing_scene(deg=85.0):
    """Left half: a plane seen at ``deg`` from its normal by the ray through column 80; right half: frontal."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([(u - K[0, 2]) / F, (v - K[1, 2]) / F, np.ones((H, W))], -1)
    rc = np.array([(80 - K[0, 2]) / F, 0.0, 1.0])
    rc /= np.linalg.norm(rc)
    a = np.radians(deg)  # rotate the ray about the camera y axis by ``deg``: the plane's normal
    n = np.array([np.cos(a) * rc[0] + np.sin(a) * rc[2], 0.0, -np.sin(a) * rc[0] + np.cos(a) * rc[2]])
    z_slant = (n @ (1.5 * rc)) / (rays @ n)  # plane through the point 1.5 m along that ray
    d = np.where(u < W // 2, z_slant, 1.5)
    return np.where((d > 0.2) & (d < 10), d, 0).astype(np.float32)


def textured_rgb(seed=0):
    return np.random.default_rng(seed).integers(60, 200, (H, W, 3), dtype=np.uint8)


def run(depth, prof, seed=0, spec=None):
    spec = np.zeros((H, W), bool) if spec is None else spec
    return apply_sensor(textured_rgb(), depth, spec, prof, np.random.default_rng(seed), K=K)


def test_clean_profile_returns_depth_unchanged():
    d = box_scene()
    d[:5, :5] = 0  # no geometry stays 0
    rgb, out, info = run(d, load_profile("clean").sensor)
    assert np.array_equal(out, d) and out.dtype == np.float32
    assert np.array_equal(rgb, textured_rgb())
    assert info["invalid_fraction"] == pytest.approx(25 / d.size)
    assert all(info[f"{c}_fraction"] == 0 for c in CAUSES) and info["misregistration_px"] == [0.0, 0.0]


def test_grazing_faces_lose_depth_frontal_faces_do_not():
    d = grazing_scene(85.0)
    ang = surface_angle_deg(d, K)
    graze, front = (slice(20, 220), slice(72, 100)), (slice(None), slice(180, None))
    assert np.nanmin(ang[graze]) > 80 and np.nanmax(ang[front]) < 50
    _, out, info = run(d, off(grazing_start_deg=70, grazing_full_deg=80, grazing_prob=1.0,
                              patch_sigma_px=3.0, patch_morph_px=3))
    assert (out[graze] == 0).mean() > 0.9
    assert (out[front] == 0).mean() < 0.01
    assert info["grazing_fraction"] > 0.05


def _components(missing):
    n, _, stats, _ = cv2.connectedComponentsWithStats(missing.astype(np.uint8), connectivity=8)
    return stats[1:, cv2.CC_STAT_AREA]


def test_missing_pixels_come_in_patches():
    d = box_scene()
    _, out, info = run(d, off(random_invalid_prob=0.1, patch_sigma_px=4.0, patch_morph_px=3))
    sizes = _components(out == 0)
    assert 0.04 < info["random_fraction"] < 0.2
    assert np.median(sizes) > 20 and sizes.max() < 0.05 * d.size
    # Independent pixels (no field correlation, no morphology) would be scattered: the test tells them apart.
    _, out_iid, _ = run(d, off(random_invalid_prob=0.1))
    assert np.median(_components(out_iid == 0)) <= 2


@pytest.mark.parametrize("baseline", [0.05, -0.05])
def test_stereo_shadow_on_one_side(baseline):
    d = box_scene(2.0, 1.0)
    _, out, info = run(d, off(baseline_m=baseline))
    width = F * abs(baseline) * (1 / 1.0 - 1 / 2.0)  # 5 px
    rows = slice(BOX[0].start + 2, BOX[0].stop - 2)
    left = out[rows, BOX[1].start - 12:BOX[1].start]
    right = out[rows, BOX[1].stop:BOX[1].stop + 12]
    shadowed, lit = (left, right) if baseline > 0 else (right[:, ::-1], left[:, ::-1])
    n_missing = (shadowed == 0).sum(1)
    assert np.all(np.abs(n_missing - width) <= 1), n_missing
    assert np.all(shadowed[:, -int(width) + 1:] == 0)  # the band touches the box edge
    assert (lit == 0).sum() == 0
    # The image-border band with no stereo overlap, f |B| / z_bg = 5 px, on the same side as the shadows.
    border = out[:, :12] if baseline > 0 else out[:, ::-1][:, :12]
    other = out[:, ::-1][:, :12] if baseline > 0 else out[:, :12]
    assert np.all(np.abs((border == 0).sum(1) - F * abs(baseline) / 2.0) <= 1) and (other == 0).sum() == 0
    assert info["shadow_fraction"] == pytest.approx((out == 0).mean())


def test_flying_pixels_lie_between_foreground_and_background():
    d = box_scene(2.0, 1.0)
    _, out, info = run(d, off(flying_px=1, flying_prob=1.0))
    changed = out != d
    assert changed.sum() > 100 and info["flying_fraction"] == pytest.approx(changed.mean())
    assert np.all((out[changed] > 1.0) & (out[changed] < 2.0))
    near_edge = cv2.dilate((np.abs(cv2.Laplacian(d, cv2.CV_32F)) > 0).astype(np.uint8), np.ones((3, 3))) > 0
    assert not np.any(changed & ~near_edge)  # a 1 px band on each side of the jump, nothing elsewhere


def test_noise_std_grows_with_distance_squared():
    d = np.full((H, W), 1.0, np.float32)
    d[:, W // 2:] = 2.0
    _, out, _ = run(d, off(depth_noise_at_1m_m=0.002, correlated_noise_at_1m_m=0.001, correlated_noise_px=6.0))
    s1, s2 = np.std((out - d)[:, : W // 2 - 4]), np.std((out - d)[:, W // 2 + 4:])
    assert s1 == pytest.approx(np.hypot(0.002, 0.001), rel=0.15)
    assert 3.2 < s2 / s1 < 5.0


def test_misregistration_shifts_depth_against_rgb():
    d = box_scene(2.0, 1.0)
    _, out, info = run(d, off(misregistration_px=(1.5, 1.5)))
    dx, dy = info["misregistration_px"]
    assert np.hypot(dx, dy) == pytest.approx(1.5)
    near = lambda z: np.argwhere((z > 0) & (z < 1.5)).mean(0)  # noqa: E731  centroid (row, col) of the box
    np.testing.assert_allclose(near(out) - near(d), [dy, dx], atol=0.5)


def test_deterministic_for_a_seed_and_fractions_recorded():
    d = box_scene()
    prof = load_profile("realistic").sensor
    spec = np.zeros((H, W), bool)
    spec[BOX] = True
    a, b, c = run(d, prof, 3, spec), run(d, prof, 3, spec), run(d, prof, 4, spec)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
    assert not np.array_equal(a[1], c[1])
    info = a[2]
    assert info["invalid_fraction"] == pytest.approx((a[1] == 0).mean())
    assert info["shadow_fraction"] > 0 and info["specular_fraction"] > 0 and info["flying_fraction"] > 0
