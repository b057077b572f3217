import numpy as np
import pytest

from artifacts.geometry import (
    T_cv_from_mjcam,
    T_ned_from_enu,
    check_rigid,
    enu_from_ned,
    inv_T,
    make_T,
    matrix_from_quat_wxyz,
    near_in_xy,
    ned_from_enu,
    pixels_from_points,
    plane_basis,
    points_from_depth,
    quat_wxyz_from_matrix,
    rotation_about_axis,
    transform_points,
)


def _random_T(rng):
    q = rng.normal(size=4)
    return make_T(matrix_from_quat_wxyz(q), rng.normal(size=3))


def test_inverse_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = _random_T(rng)
        np.testing.assert_allclose(T @ inv_T(T), np.eye(4), atol=1e-12)
    Ts = np.stack([_random_T(rng) for _ in range(5)])
    np.testing.assert_allclose(np.einsum("nij,njk->nik", Ts, inv_T(Ts)), np.broadcast_to(np.eye(4), (5, 4, 4)),
                               atol=1e-12)


def test_quaternion_round_trip_and_known_value():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(quat_wxyz_from_matrix(matrix_from_quat_wxyz(q)), q, atol=1e-10)
    # 90 degrees about z, wxyz order
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(matrix_from_quat_wxyz(q) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rotation_about_axis([0, 0, 1], np.pi / 2), matrix_from_quat_wxyz(q), atol=1e-12)


def test_depth_back_projection_round_trip():
    rng = np.random.default_rng(0)
    K = np.array([[500.0, 0, 160], [0, 480.0, 120], [0, 0, 1]])
    depth = rng.uniform(0.5, 3.0, (240, 320)).astype(np.float32)
    depth[0, :] = 0
    depth[1, :] = np.nan
    P, uv = points_from_depth(depth, K)
    assert len(P) == 238 * 320
    uv2, z = pixels_from_points(P, K)
    np.testing.assert_allclose(uv2, uv, atol=1e-6)
    np.testing.assert_allclose(z, depth[uv[:, 1], uv[:, 0]], rtol=1e-6)
    mask = np.zeros_like(depth, bool)
    mask[100:110, 50:60] = True
    P_m, _ = points_from_depth(depth, K, mask)
    assert len(P_m) == 100
    with pytest.raises(ValueError, match="mask shape"):
        points_from_depth(depth, K, mask[:10])


def test_world_transform_of_points():
    rng = np.random.default_rng(0)
    T = _random_T(rng)
    P = rng.normal(size=(10, 3))
    np.testing.assert_allclose(transform_points(inv_T(T), transform_points(T, P)), P, atol=1e-12)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        transform_points(T, P[:, :2])


def test_mujoco_camera_to_opencv():
    # A MuJoCo camera at the origin with identity orientation looks along world -z, image-up = +y.
    T_cv = T_cv_from_mjcam(np.eye(4))
    np.testing.assert_allclose(T_cv[:3, :3] @ [0, 0, 1], [0, 0, -1])  # OpenCV forward = MuJoCo -z
    np.testing.assert_allclose(T_cv[:3, :3] @ [0, 1, 0], [0, -1, 0])  # OpenCV down = MuJoCo -y
    assert check_rigid(T_cv) is not None
    np.testing.assert_allclose(T_cv_from_mjcam(T_cv), np.eye(4))  # its own inverse


def test_ned_enu():
    p = np.array([1.0, 2.0, 3.0])  # east 1, north 2, up 3
    np.testing.assert_allclose(ned_from_enu(p), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(enu_from_ned(ned_from_enu(p)), p)
    # A body yawed to face north in ENU (FLU x along +y) faces yaw 0 (north) in NED/FRD.
    T = make_T(rotation_about_axis([0, 0, 1], np.pi / 2), p)
    T_ned = T_ned_from_enu(T)
    np.testing.assert_allclose(T_ned[:3, :3] @ [1, 0, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(T_ned[:3, :3] @ [0, 0, 1], [0, 0, 1], atol=1e-12)  # FRD down = NED down
    np.testing.assert_allclose(T_ned[:3, 3], [2.0, 1.0, -3.0])


@pytest.mark.parametrize("bad, why", [
    (np.diag([1.0, 1.0, -1.0, 1.0]), "determinant"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
    (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "bottom row"),
    (np.eye(3), "shape"),
])
def test_check_rigid_rejects(bad, why):
    with pytest.raises(ValueError, match=why):
        check_rigid(bad, "T_world_cam")


def test_plane_basis_is_orthonormal_and_right_handed():
    rng = np.random.default_rng(0)
    for n in [np.array([0, 0, 1.0]), np.array([1.0, 0, 0])] + list(rng.normal(size=(5, 3))):
        n = n / np.linalg.norm(n)
        e1, e2 = plane_basis(n)
        np.testing.assert_allclose([e1 @ e1, e2 @ e2, e1 @ e2, e1 @ n, e2 @ n], [1, 1, 0, 0, 0], atol=1e-12)
        np.testing.assert_allclose(np.cross(e1, e2), n, atol=1e-12)


def test_near_in_xy_takes_the_cells_of_the_reference_and_their_neighbours_at_any_height():
    P_ref = np.array([[0.005, 0.005, 0.0], [-0.015, 0.005, 0.0]])  # cells (0, 0) and (-2, 0) of 1 cm
    P = np.array([[0.015, 0.015, 0.5],   # cell (1, 1): a neighbour, 50 cm above
                  [0.025, 0.005, 0.0],   # cell (2, 0): two cells off
                  [-0.025, -0.005, -1.0],  # cell (-3, -1): a neighbour of (-2, 0)
                  [-0.005, 0.035, 0.0]])  # cell (-1, 3)
    assert near_in_xy(P_ref, P, 0.01).tolist() == [True, False, True, False]
