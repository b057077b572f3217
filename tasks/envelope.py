"""The aerial manipulator's collision envelope: sample points, each with the radius of solid it stands for.

The planner checks points against the scene cloud. Each solid part of the AM at its nominal arm posture
(four rotor slabs and the body as cylinders, the rotor arms and arm links as capsules) is replaced by
sample points, and sample i gets a covering radius ``cover[i]``: every point of the solid is assigned to
one sample and lies within that sample's cover. A scene point at least ``clearance + cover[i]`` from every
sample i is therefore at least ``clearance`` from the solid (triangle inequality). The covers are
measured, not bounded by hand: the solid is sampled densely and each dense point assigned to the nearest
of the samples meant for its part (a cylinder's side to its rim rings, the rest to its layers), with the
dense grid's own gap added on top.

Why per sample: one bound for all samples (the worst gap plus half the slab thickness: 4 cm on top of
the 3 cm clearance at 3.5 cm spacing) kept the rotors 7 cm from a wall, although the rim rings, which
are what meets a wall, stand for 1.4 cm of solid. Covers at the default 3.5 cm spacing (``python -m
tasks.envelope``): at most 1.40 cm for the rotor rims, 3.13 cm for the rotor layer (half the slab's
thickness lies above it), 3.18 cm for the body, 2.30 cm for the capsules.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from artifacts.geometry import inv_T, make_T, rotation_about_axis, transform_points
from tasks.robot import RobotConfig, T_base_ee_at

__all__ = ["ENVELOPE_SPACING_M", "ROTOR_HALF_THICKNESS_M", "LINK_RADIUS_M", "DENSE_STEP_M", "cylinder_samples",
           "capsule_samples", "am_envelope_ee"]

ENVELOPE_SPACING_M = 0.035
"""Default spacing of the AM envelope's sample points, metres (seed_path and refine_flow configs)."""
ROTOR_HALF_THICKNESS_M = 0.015
"""Half thickness of the rotor slab, metres: the spinning blades flap and pitch; the MuJoCo rotor is 4 mm."""
LINK_RADIUS_M = 0.015
"""Radius of the arm-link and rotor-arm capsules, metres (the MuJoCo links are 1.4 cm capsules, the
rotor arms 2.4 x 1.6 cm boxes: half diagonal 1.44 cm)."""
DENSE_STEP_M = 0.003
"""Step of the dense sampling that measures the covers, metres."""


def _dense_cylinder(radius: float, half_h: float, step: float) -> tuple[np.ndarray, float]:
    """Points (D, 3) of the solid cylinder (axis z, centred at the origin), its surface included exactly,
    on rings of arc step <= ``step``; and the gap: every point of the solid is within it of one of them."""
    rho = np.linspace(0.0, radius, max(2, int(np.ceil(radius / step)) + 1))
    z = np.linspace(-half_h, half_h, max(2, int(np.ceil(2 * half_h / step)) + 1))
    xy = [np.zeros((1, 2))]
    for r in rho[1:]:
        a = np.linspace(0, 2 * np.pi, max(6, int(np.ceil(2 * np.pi * r / step))), endpoint=False)
        xy.append(r * np.stack([np.cos(a), np.sin(a)], 1))
    xy = np.concatenate(xy)
    P = np.c_[np.repeat(xy, len(z), 0), np.tile(z, len(xy))]
    # A point between grid nodes is at most half a step from one along each of the three directions.
    gap = 0.5 * np.sqrt((rho[1] - rho[0]) ** 2 + step ** 2 + (z[1] - z[0]) ** 2)
    return P, float(gap)


def _covers(S: np.ndarray, D: np.ndarray, gap: float) -> np.ndarray:
    """(K,) for samples ``S`` (K, 3): the largest distance of the dense points ``D`` (D, 3) assigned to each
    (nearest sample), plus ``gap``."""
    import open3d as o3d

    nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(np.ascontiguousarray(S)))
    nns.knn_index()
    idx, d2 = nns.knn_search(o3d.core.Tensor(np.ascontiguousarray(D)), 1)
    cover = np.zeros(len(S))
    np.maximum.at(cover, idx.numpy()[:, 0].astype(np.int64), np.sqrt(d2.numpy()[:, 0]))
    return cover + gap


def _polar_layer(radius: float, z: float, spacing: float) -> np.ndarray:
    """(K, 3) a horizontal layer at height ``z``: the axis point and rings ``spacing`` apart out to half a
    spacing inside ``radius``, each with arc spacing at most ``spacing`` (the rim itself is the rings')."""
    out = [np.array([[0.0, 0.0, z]])]
    r_out = radius - spacing / 2
    if r_out > 0:
        for r in np.linspace(0.0, r_out, int(np.ceil(r_out / spacing)) + 1)[1:]:
            a = np.linspace(0, 2 * np.pi, max(6, int(np.ceil(2 * np.pi * r / spacing))), endpoint=False)
            out.append(np.c_[r * np.cos(a), r * np.sin(a), np.full(len(a), z)])
    return np.concatenate(out)


@lru_cache(maxsize=16)
def cylinder_samples(radius: float, half_h: float, spacing: float, rim_spacing: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Samples (K, 3) of a solid cylinder (axis z, centred at the origin) and their covers (K,), metres.

    Polar layers of ``spacing`` (one at mid-height when the cylinder is at most ``spacing`` thick, else
    from the bottom to the top face at most ``spacing`` apart) cover the inside and the faces; rings of arc
    spacing ``rim_spacing`` at the centres of side bands at most ``rim_spacing`` tall cover the side
    surface. The side is assigned to the rings alone, so they keep small covers, and the layers stop half a
    spacing inside the rim: a wall beside the cylinder meets the rings first and may come within
    clearance + about 1.4 cm of it (at the 3.5 cm default), not clearance + the layers' 3 cm."""
    layers = np.zeros(1) if 2 * half_h <= spacing else np.linspace(
        -half_h, half_h, int(np.ceil(2 * half_h / spacing)) + 1)
    inner = np.concatenate([_polar_layer(radius, z, spacing) for z in layers])
    nb = max(2, int(np.ceil(2 * half_h / rim_spacing)))
    a = np.linspace(0, 2 * np.pi, max(8, int(np.ceil(2 * np.pi * radius / rim_spacing))), endpoint=False)
    ring = radius * np.stack([np.cos(a), np.sin(a)], 1)
    rim = np.concatenate([np.c_[ring, np.full(len(ring), -half_h + (k + 0.5) * 2 * half_h / nb)]
                          for k in range(nb)])
    D, gap = _dense_cylinder(radius, half_h, DENSE_STEP_M)
    side = np.linalg.norm(D[:, :2], axis=1) >= radius - DENSE_STEP_M / 2
    S = np.concatenate([inner, rim])
    cover = np.concatenate([_covers(inner, D[~side], gap), _covers(rim, D[side], gap)])
    S.setflags(write=False)
    cover.setflags(write=False)
    return S, cover


def capsule_samples(p0: np.ndarray, p1: np.ndarray, radius: float, spacing: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Samples (K, 3) along the axis p0 -> p1 of a capsule of ``radius``, at most ``spacing`` apart, and
    their covers (K,): a surface point is within the radius of the axis and half a gap along it of a
    sample, so sqrt(radius^2 + (gap / 2)^2) (exact for a capsule, no dense sampling needed)."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    L = float(np.linalg.norm(p1 - p0))
    n = max(2, int(np.ceil(L / spacing)) + 1)
    S = p0 + np.linspace(0, 1, n)[:, None] * (p1 - p0)
    return S, np.full(n, np.hypot(radius, L / (n - 1) / 2))


def am_envelope_ee(robot: RobotConfig, spacing: float, joint_angles=None) -> tuple[np.ndarray, np.ndarray]:
    """The AM with its arm at ``joint_angles`` (J,) (None: the nominal posture), EE frame: samples (K, 3) and
    their covers (K,), metres.

    Rotor slabs (X layout, ``ROTOR_HALF_THICKNESS_M``), the body cylinder, the rotor arms and the arm links
    (capsules of ``LINK_RADIUS_M``; the last link stops at the palm, which the gripper model covers)."""
    b = robot.base
    q_arm = robot.arm.nominal_joint_angles if joint_angles is None else np.asarray(joint_angles, float)
    T_base_ee = T_base_ee_at(robot, q_arm)
    S_rot, c_rot = cylinder_samples(b.rotor_radius_m, ROTOR_HALF_THICKNESS_M, spacing, spacing / 2)
    S_body, c_body = cylinder_samples(b.body_radius_m, b.body_height_m / 2, spacing, spacing)
    parts, covers = [S_body], [c_body]
    for k in range(4):  # X layout: rotors at 45 deg off the body axes
        a = np.pi / 4 + k * np.pi / 2
        p = np.array([b.rotor_arm_m * np.cos(a), b.rotor_arm_m * np.sin(a), b.rotor_height_m])
        parts.append(S_rot + p)
        covers.append(c_rot)
        # The rotor arm, from the body axis to the rotor, half way up (as in the MuJoCo model).
        S, c = capsule_samples(np.array([0.0, 0.0, p[2] / 2]), np.r_[p[:2], p[2] / 2], LINK_RADIUS_M, spacing)
        parts.append(S)
        covers.append(c)
    # Arm links: joint origins at the posture's angles.
    T = make_T(t=robot.arm.T_base_mount_xyz)
    pts = [T[:3, 3]]
    for q, j in zip(q_arm, robot.arm.joints):
        T = T @ make_T(t=j.origin_xyz) @ make_T(R=rotation_about_axis(np.array(j.axis), q))
        pts.append(T[:3, 3])
    for p0, p1 in zip(pts[:-1], pts[1:]):
        S, c = capsule_samples(p0, p1, LINK_RADIUS_M, spacing)
        parts.append(S)
        covers.append(c)
    return transform_points(inv_T(T_base_ee), np.concatenate(parts)), np.concatenate(covers)


if __name__ == "__main__":  # the covers quoted in the module docstring
    import sys

    from tasks.robot import load_robot

    s = float(sys.argv[1]) if len(sys.argv) > 1 else 0.035
    rb = load_robot("tarot650").base
    S, c = cylinder_samples(rb.rotor_radius_m, ROTOR_HALF_THICKNESS_M, s, s / 2)
    rim = np.isclose(np.linalg.norm(S[:, :2], axis=1), rb.rotor_radius_m)
    print(f"spacing {s} m: rotor rim cover max {c[rim].max():.4f} m, rotor grid {c[~rim].max():.4f} m "
          f"({len(S)} samples per rotor)")
    S, c = cylinder_samples(rb.body_radius_m, rb.body_height_m / 2, s, s)
    print(f"body cover max {c.max():.4f} m ({len(S)} samples); capsule {np.hypot(LINK_RADIUS_M, s / 2):.4f} m "
          f"at most")
    E, cv = am_envelope_ee(load_robot("tarot650"), s)
    print(f"envelope: {len(E)} samples, cover min / median / max {cv.min():.4f} / {np.median(cv):.4f} / "
          f"{cv.max():.4f} m")
