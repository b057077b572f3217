"""Silhouette fit: a box placed 5 cm off slides back under its goal mask, also when partly hidden."""

import cv2
import numpy as np

from artifacts.geometry import inv_T, make_T, transform_points
from tasks.silhouette import box_outline, fit_silhouette, hull_outline, silhouette_iou
from tests.tasks.test_footprint import box_surface

H, W = 240, 320
K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
PLANE_Z = 0.75
TRUE_XY = np.array([0.02, -0.01])


def _camera(eye=(0.0, -1.2, 1.6), target=(0.0, 0.0, PLANE_Z)):
    """T_world_cam (OpenCV axes: z forward, x right, y down) looking from ``eye`` at ``target``."""
    eye, target = np.asarray(eye), np.asarray(target)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    return make_T(np.stack([x, np.cross(z, x), z], axis=1), eye)


def _mask_of(P_world, T_world_cam):
    P = transform_points(inv_T(T_world_cam), P_world)
    uv = P[:, :2] / P[:, 2:3] * K[[0, 1], [0, 1]] + K[:2, 2]
    m = np.zeros((H, W), np.uint8)
    cv2.fillConvexPoly(m, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return m > 0


def _case(scale=1.1):
    rng = np.random.default_rng(0)
    T_world_cam = _camera()
    size = np.array([0.08, 0.06, 0.12])
    # What the editor drew: the whole box, 10 % larger, standing on the plane at TRUE_XY.
    drawn = box_surface((0, 0), size * scale, 0.0, rng, faces=("top", "-x", "-y")) * 1.0
    drawn = np.concatenate([drawn, drawn * [-1, -1, 1]]) + [*TRUE_XY, PLANE_Z]
    mask = _mask_of(drawn, T_world_cam)
    # The real object as placed from a wrong footprint: 5 cm and 3 cm off, one-sided cloud.
    P_goal = box_surface((0.05 + TRUE_XY[0], 0.03 + TRUE_XY[1]), size, PLANE_Z, rng)
    base = np.array([0.05 + TRUE_XY[0], 0.03 + TRUE_XY[1], PLANE_Z])
    return P_goal, base, mask, T_world_cam


def test_fit_recovers_the_depicted_position_despite_size_error():
    P_goal, base, mask, T_world_cam = _case()
    depth = np.zeros((H, W), np.float32)
    fit = fit_silhouette(P_goal, base, np.array([0, 0, 1.0]), mask, K, T_world_cam, depth)
    placed = base + fit.shift
    assert np.linalg.norm(placed[:2] - TRUE_XY) < 0.004
    assert abs(fit.shift[2]) < 1e-9  # in the plane: still resting on it
    assert fit.iou > 0.8 > fit.iou_start
    assert abs(fit.scale - 1.1) <= 0.1


def test_fit_ignores_pixels_hidden_by_a_nearer_scene_surface():
    P_goal, base, mask, T_world_cam = _case(scale=1.0)
    # A wall in front hides the lower 40 % of the object's rows in the goal image (and the goal mask).
    ys = np.nonzero(mask.any(axis=1))[0]
    cut = int(ys.min() + 0.6 * (ys.max() - ys.min()))
    depth = np.zeros((H, W), np.float32)
    depth[cut:] = 0.5
    hidden_mask = mask.copy()
    hidden_mask[cut:] = False
    fit = fit_silhouette(P_goal, base, np.array([0, 0, 1.0]), hidden_mask, K, T_world_cam, depth)
    assert np.linalg.norm(base[:2] + fit.shift[:2] - TRUE_XY) < 0.006
    # Without the depth the fit would have to shrink the outline into the visible part: a worse IoU.
    blind = fit_silhouette(P_goal, base, np.array([0, 0, 1.0]), hidden_mask, K, T_world_cam, np.zeros_like(depth))
    assert fit.iou > blind.iou


def test_iou_is_one_for_the_own_outline():
    P_goal, base, mask, T_world_cam = _case(scale=1.0)
    own = _mask_of(P_goal, T_world_cam)
    assert silhouette_iou(P_goal, own, K, T_world_cam, np.zeros((H, W), np.float32)) > 0.97


def test_box_outline_of_a_one_sided_cloud_spans_the_whole_box():
    rng = np.random.default_rng(1)
    P = box_surface((0.3, -0.2), (0.08, 0.06, 0.12), PLANE_Z, rng, step=0.004)  # top, -x and -y faces only
    C = box_outline(P, np.array([0, 0, 1.0]))
    assert C.shape == (8, 3)
    np.testing.assert_allclose(np.sort(np.unique(np.round(C[:, 2], 2))), [PLANE_Z, PLANE_Z + 0.12], atol=0.005)
    ext = np.ptp(C[:, :2], axis=0)
    np.testing.assert_allclose(sorted(ext), [0.06, 0.08], atol=0.006)
    np.testing.assert_allclose(C[:, :2].mean(axis=0), [0.3, -0.2], atol=0.003)


def _cylinder(centre_xy, r, h, z0, rng, front_only=False, step=0.004):
    """Surface points (N, 3) of an upright cylinder: its top disc and its side (only the -y half when
    ``front_only``: what one camera in front sees)."""
    k = int(np.pi * r * r / step ** 2)
    rho, phi = r * np.sqrt(rng.random(k)), rng.random(k) * 2 * np.pi
    top = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.full(k, h)], axis=1)
    m = int(2 * np.pi * r * h / step ** 2)
    phi = rng.random(m) * (np.pi if front_only else 2 * np.pi) + (np.pi if front_only else 0.0)
    side = np.stack([r * np.cos(phi), r * np.sin(phi), rng.random(m) * h], axis=1)
    return np.concatenate([top, side]) + [*centre_xy, z0]


def test_hull_outline_of_a_one_sided_cylinder_cloud_is_the_whole_cylinder():
    rng = np.random.default_rng(2)
    P = _cylinder((0.3, -0.2), 0.04, 0.1, PLANE_Z, rng, front_only=True)
    V = hull_outline(P, np.array([0, 0, 1.0]), inflate_m=0.002)
    d = V[:, :2] - [0.3, -0.2]
    ang = np.arctan2(d[:, 1], d[:, 0])
    for a in np.linspace(-np.pi, np.pi, 12, endpoint=False):  # reaches the rim all round, back included
        near = np.abs(np.angle(np.exp(1j * (ang - a)))) < 0.3
        assert near.any() and np.linalg.norm(d[near], axis=1).max() > 0.039
    assert np.linalg.norm(d, axis=1).max() < 0.04 + 0.003  # and no further (a box's corners would be at 5.7 cm)
    np.testing.assert_allclose([V[:, 2].min(), V[:, 2].max()], [PLANE_Z, PLANE_Z + 0.1], atol=0.003)


def test_fit_with_the_hull_outline_matches_a_cylinder_better_than_its_box():
    rng = np.random.default_rng(3)
    T_world_cam = _camera()
    drawn = _cylinder(TRUE_XY, 0.04 * 1.1, 0.1 * 1.1, PLANE_Z, rng)
    mask = _mask_of(drawn, T_world_cam)
    off = TRUE_XY + [0.04, -0.03]
    P_goal = _cylinder(off, 0.04, 0.1, PLANE_Z, rng, front_only=True)
    base, n, depth = np.array([*off, PLANE_Z]), np.array([0, 0, 1.0]), np.zeros((H, W), np.float32)
    fit_h = fit_silhouette(hull_outline(P_goal, n), base, n, mask, K, T_world_cam, depth)
    fit_b = fit_silhouette(box_outline(P_goal, n), base, n, mask, K, T_world_cam, depth)
    err = base[:2] + fit_h.shift[:2] - TRUE_XY
    # Across the line of sight (x) the mask is sharp; along it (y) the drawn size error is confounded with
    # the distance (why place_object weights the fit's along component 0).
    assert abs(err[0]) < 0.003 and abs(err[1]) < 0.01, err
    assert fit_h.iou > 0.9 and fit_h.iou > fit_b.iou + 0.05, (fit_h.iou, fit_b.iou)


def test_convex_hull_joggles_a_set_qhull_refuses_for_precision_but_not_a_flat_one(monkeypatch):
    """A cloud dropped onto its base has many coplanar points, and qhull can refuse it for precision
    (seen on the hard benchmark); the hull is then taken of the joggled input. A flat set still raises."""
    import open3d as o3d
    import pytest

    from tasks.silhouette import convex_hull

    real, calls = o3d.geometry.PointCloud, []

    class Fussy:  # qhull refusing the plain input, as it did there
        def __init__(self, points):
            self.cloud = real(points)

        def compute_convex_hull(self, joggle_inputs=False):
            calls.append(joggle_inputs)
            if not joggle_inputs:
                raise RuntimeError("QH7087 Qhull precision warning")
            return self.cloud.compute_convex_hull(joggle_inputs=True)

    monkeypatch.setattr(o3d.geometry, "PointCloud", Fussy)
    corners = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.06) for z in (0, 0.04)], float)
    inner = np.random.default_rng(0).uniform([0.01, 0.01, 0.0], [0.09, 0.05, 0.0], (200, 3))  # on the base
    V, F = convex_hull(np.concatenate([corners, inner]))
    assert calls == [False, True]
    # Joggled, base points become vertices a hair off the base: the same solid to 1e-9 m.
    np.testing.assert_allclose([V.min(axis=0), V.max(axis=0)], [corners.min(axis=0), corners.max(axis=0)], atol=1e-9)
    T = V[F] - V.mean(axis=0)
    volume = abs(np.einsum("ij,ij->i", T[:, 0], np.cross(T[:, 1], T[:, 2])).sum()) / 6
    assert volume == pytest.approx(0.1 * 0.06 * 0.04, rel=1e-6)
    calls.clear()
    with pytest.raises(RuntimeError, match="flat or collinear"):
        convex_hull(inner)
    assert calls == []
