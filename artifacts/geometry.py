"""Frames and units helpers.

Conventions (DESIGN.md section 4): ``T_a_b`` is a 4x4 homogeneous transform mapping points in
frame b into frame a (``p_a = T_a_b @ p_b``); point arrays are ``(N, 3)``; quaternions are
``wxyz``; the world is z-up metres; camera frames are OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "check_rigid",
    "is_rigid",
    "inv_T",
    "make_T",
    "look_at",
    "transform_points",
    "points_from_depth",
    "pixels_from_points",
    "matrix_from_quat_wxyz",
    "quat_wxyz_from_matrix",
    "R_cv_mjcam",
    "T_cv_from_mjcam",
    "T_ned_from_enu",
    "ned_from_enu",
    "enu_from_ned",
    "rotation_about_axis",
    "rotations_about_z",
    "rotation_angle",
    "plane_basis",
    "slerp_batch",
    "near_in_xy",
    "depth_at_points",
]

# MuJoCo (and OpenGL) cameras look along -z with y up; OpenCV looks along +z with y down.
# The two frames differ by a rotation of pi about the camera x axis: flip y and z.
R_cv_mjcam = np.diag([1.0, -1.0, -1.0])

# ENU (x east, y north, z up) to NED (x north, y east, z down): swap x/y, negate z.
_R_ned_enu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def is_rigid(T: np.ndarray, atol: float = 1e-4) -> str | None:
    """Return why ``T`` is not a rigid 4x4 transform, or ``None`` when it is."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        return f"shape {T.shape}, expected (4, 4)"
    if not np.all(np.isfinite(T)):
        return "contains NaN or inf"
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=atol):
        return f"bottom row {T[3].tolist()}, expected [0, 0, 0, 1]"
    R = T[:3, :3]
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > atol:
        return f"rotation is not orthonormal (max |R^T R - I| = {err:.3g})"
    det = np.linalg.det(R)
    if abs(det - 1.0) > atol:
        return f"rotation determinant {det:.4f}, expected 1"
    return None


def check_rigid(T: np.ndarray, name: str = "T", atol: float = 1e-4) -> np.ndarray:
    """Return ``T`` as float64 (4, 4); raise ``ValueError`` naming ``name`` if it is not rigid."""
    why = is_rigid(T, atol)
    if why is not None:
        raise ValueError(f"{name} is not a rigid transform: {why}")
    return np.asarray(T, dtype=np.float64)


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (4, 4) or a batch (..., 4, 4), using R^T (exact for rigid T)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def make_T(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """Build a (4, 4) transform from a (3, 3) rotation and a (3,) translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` (4, 4), OpenCV convention (z forward, y down), of a camera at ``eye`` (3,) looking at
    ``target`` (3,), world metres; ``up`` is the world's up (z)."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # points down in the image because x is right and z forward
    return make_T(np.stack([x, y, z], axis=1), eye)


def transform_points(T_a_b: np.ndarray, P_b: np.ndarray) -> np.ndarray:
    """Map points ``P_b`` (N, 3) in frame b into frame a with ``T_a_b`` (4, 4); returns (N, 3)."""
    P_b = np.asarray(P_b, dtype=np.float64)
    if P_b.ndim != 2 or P_b.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {P_b.shape}")
    return P_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def points_from_depth(
    depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image into the OpenCV camera frame.

    Args:
        depth: (H, W) metres; 0 or NaN is invalid.
        K: (3, 3) pinhole intrinsics.
        mask: optional (H, W) bool; only these pixels are lifted.
    Returns:
        P_cam: (N, 3) metres in the camera frame; uv: (N, 2) int pixel coordinates (u=col, v=row).
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        if mask.shape != depth.shape:
            raise ValueError(f"mask shape {mask.shape} != depth shape {depth.shape}")
        valid &= mask.astype(bool)
    v, u = np.nonzero(valid)
    z = depth[v, u]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x = (u - cx) / fx * z
    y = (v - cy) / fy * z
    return np.stack([x, y, z], axis=1), np.stack([u, v], axis=1)


def pixels_from_points(P_cam: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project camera-frame points (N, 3) to pixels; returns uv (N, 2) float and depth z (N,)."""
    P_cam = np.asarray(P_cam, dtype=np.float64)
    z = P_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * P_cam[:, 0] / z + K[0, 2]
        v = K[1, 1] * P_cam[:, 1] / z + K[1, 2]
    return np.stack([u, v], axis=1), z


def depth_at_points(P_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, depth: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where world points (N, 3) fall in a depth image (H, W) of the camera ``T_world_cam``: ``inside`` (N,)
    bool (in front of the camera and within the image), their own z-depth (N,) and the image's depth at
    their nearest pixel (N,; 0 outside the image, and where the image has no measurement). Any per-pixel
    image reads so (a mask or a band as float: its value at each point's pixel)."""
    T_cam_world = inv_T(np.asarray(T_world_cam, np.float64))
    uv, z = pixels_from_points(transform_points(T_cam_world, P_world), K)
    H, W = depth.shape
    inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W - 0.5) & (uv[:, 1] >= 0) & (uv[:, 1] < H - 0.5)
    d = np.zeros(len(z))
    d[inside] = depth[np.round(uv[inside, 1]).astype(int), np.round(uv[inside, 0]).astype(int)]
    return inside, z, d


def matrix_from_quat_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) from a quaternion (4,) in wxyz order (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q)
    if n < 1e-12:
        raise ValueError("zero quaternion")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Quaternion (4,) wxyz with w >= 0 from a rotation matrix (3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, dtype=np.float64)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rotation_about_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation (3, 3) by ``angle`` radians about the unit ``axis`` (3,)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx


def rotations_about_z(yaw: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations about world z by ``yaw`` (K,) radians."""
    yaw = np.asarray(yaw, np.float64).reshape(-1)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((len(yaw), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle (rad) of the rotation from ``Ra`` to ``Rb`` (3, 3)."""
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def plane_basis(n: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes (rows) of the plane with unit normal ``n`` (3,)."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(n, ref)
    a /= np.linalg.norm(a)
    return np.stack([np.cross(a, n), a])  # (e1, e2) with e1 x e2 = n


def T_cv_from_mjcam(T_world_mjcam: np.ndarray) -> np.ndarray:
    """``T_world_cam`` (OpenCV camera) from a MuJoCo camera pose ``T_world_mjcam`` (4, 4).

    This is the one place where the MuJoCo camera convention (-z forward, y up) is turned into
    OpenCV's (+z forward, y down): right-multiply by the pi rotation about x.
    """
    T = np.asarray(T_world_mjcam, dtype=np.float64).copy()
    T[:3, :3] = T[:3, :3] @ R_cv_mjcam  # R_cv_mjcam is its own inverse
    return T


def ned_from_enu(p_enu: np.ndarray) -> np.ndarray:
    """Convert points (..., 3) from the z-up world (ENU) into a MAVLink local NED frame."""
    return np.asarray(p_enu, dtype=np.float64) @ _R_ned_enu.T


def enu_from_ned(p_ned: np.ndarray) -> np.ndarray:
    """Convert points (..., 3) from a MAVLink local NED frame into the z-up world (ENU)."""
    return np.asarray(p_ned, dtype=np.float64) @ _R_ned_enu.T  # the map is its own inverse


def T_ned_from_enu(T_enu_body_flu: np.ndarray) -> np.ndarray:
    """Pose of a body in NED/FRD from its pose in ENU/FLU (4, 4); both the world and body flip.

    PX4 bodies are FRD (x forward, y right, z down) while our world bodies are FLU; the body
    flip is the pi rotation about x, the world flip swaps x/y and negates z.
    """
    R_frd_flu = np.diag([1.0, -1.0, -1.0])
    T = np.asarray(T_enu_body_flu, dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = _R_ned_enu @ T[:3, :3] @ R_frd_flu
    out[:3, 3] = _R_ned_enu @ T[:3, 3]
    return out


def slerp_batch(Ra: np.ndarray, Rb: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations a fraction ``s`` (K,) of the way from ``Ra`` to ``Rb`` (3, 3), along the geodesic."""
    q0, q1 = quat_wxyz_from_matrix(Ra), quat_wxyz_from_matrix(Rb)
    if q0 @ q1 < 0:
        q1 = -q1
    th = np.arccos(float(np.clip(q0 @ q1, -1.0, 1.0)))
    s = s[:, None]
    q = (1 - s) * q0 + s * q1 if th < 1e-6 else (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def near_in_xy(P_ref: np.ndarray, P: np.ndarray, cell_m: float) -> np.ndarray:
    """(N,) bool: which points ``P`` (N, 3) fall, in world xy, in a ``cell_m`` grid cell that a point of ``P_ref``
    (M, 3) occupies or in one of its 8 neighbours (they stand over, under or beside ``P_ref``)."""
    def key(c):
        return c[..., 0] * 1_000_003 + c[..., 1]

    ref = np.floor(np.asarray(P_ref, float)[:, :2] / cell_m).astype(np.int64)
    offsets = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], np.int64)
    near = np.unique(key(ref[:, None, :] + offsets[None]))
    return np.isin(key(np.floor(np.asarray(P, float)[:, :2] / cell_m).astype(np.int64)), near)
