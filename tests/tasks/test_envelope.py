"""The AM collision envelope's samples and covers (tasks.envelope), and what they let through (carried_body)."""

from __future__ import annotations

import numpy as np
import pytest

from artifacts.geometry import inv_T, transform_points
from tasks.bench.perf_flow import box_surface
from tasks.carried import carried_body
from tasks.collision import SceneIndex
from tasks.envelope import ROTOR_HALF_THICKNESS_M, am_envelope_ee, capsule_samples, cylinder_samples
from tasks.robot import T_world_ee_from_joints, load_robot

CLEARANCE = 0.03


def _uncovered(X: np.ndarray, S: np.ndarray, cover: np.ndarray) -> np.ndarray:
    """(n,) bool: points X (n, 3) in no ball of centre S[i] and radius cover[i]."""
    out = np.ones(len(X), bool)
    for part in np.array_split(np.arange(len(X)), max(1, len(X) // 5000)):
        d = np.linalg.norm(X[part, None] - S[None], axis=-1) - cover[None]
        out[part] = d.min(1) > 0
    return out


def _in_cylinder(rng, n: int, radius: float, half_h: float) -> np.ndarray:
    """n random points of the solid cylinder (axis z), a third of them on its side and faces."""
    r = radius * np.sqrt(rng.random(n))
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(-half_h, half_h, n)
    r[: n // 3] = radius  # side
    z[n // 3: n // 2] = rng.choice([-half_h, half_h], n // 2 - n // 3)  # faces
    return np.c_[r * np.cos(a), r * np.sin(a), z]


@pytest.mark.parametrize("radius,half_h,spacing,rim", [(0.19, 0.015, 0.035, 0.0175), (0.12, 0.05, 0.035, 0.035),
                                                       (0.19, 0.015, 0.05, 0.025)])
def test_every_point_of_the_solid_lies_within_the_cover_of_a_sample(radius, half_h, spacing, rim):
    """The covering the margins rest on, checked at random points (off the dense grid the covers were
    measured on); and the side is the rings', whose covers are small."""
    S, cover = cylinder_samples(radius, half_h, spacing, rim)
    X = _in_cylinder(np.random.default_rng(0), 60000, radius, half_h)
    assert not _uncovered(X, S, cover).any()
    ring = np.isclose(np.linalg.norm(S[:, :2], axis=1), radius)
    assert ring.sum() >= 2 * 2 * np.pi * radius / rim  # at least two rings of the rim spacing
    assert cover[ring].max() < np.hypot(half_h / 2, rim / 2) + 0.005  # band half height, half arc, dense gap
    # The layers stay inside the rim by half a spacing, farther than their covers exceed the rings'.
    inner = ~ring
    assert np.all(radius - np.linalg.norm(S[inner, :2], axis=1) >= spacing / 2 - 1e-9)


def test_capsule_covers_are_exact():
    rng = np.random.default_rng(1)
    p0, p1, r = np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.05, -0.1]), 0.015
    S, cover = capsule_samples(p0, p1, r, 0.035)
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    t = rng.random(20000)
    v = rng.normal(size=(20000, 3))
    v -= (v @ u)[:, None] * u
    v *= (r * np.sqrt(rng.random(20000)) / np.linalg.norm(v, axis=1))[:, None]
    X = p0 + t[:, None] * (p1 - p0) + v
    assert not _uncovered(X, S, cover).any()
    # Tight: the covers are the exact bound sqrt(r^2 + (gap/2)^2), met at the surface between two samples.
    gap = np.linalg.norm(S[1] - S[0])
    assert cover == pytest.approx(np.hypot(r, gap / 2))


def _am_at(robot):
    """Object = EE frame rotated so the EE x axis points down (the nominal grasp): the base is then level.
    Returns the carried body (object frame = world) and the rotor centres (4, 3) in the world."""
    rng = np.random.default_rng(0)
    P_o, _ = box_surface((-0.04, -0.04, -0.05), (0.04, 0.04, 0.05), 0.005, rng)
    T_ee = np.eye(4)
    T_ee[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    body = carried_body(P_o, np.eye(4), T_ee, robot, 0.015, 128, 0.02, "full", CLEARANCE)
    T_world_base = T_ee @ inv_T(T_world_ee_from_joints(np.eye(4), np.array(robot.arm.nominal_joint_angles), robot))
    b = robot.base
    a = np.pi / 4 + np.arange(4) * np.pi / 2
    rotors = np.c_[b.rotor_arm_m * np.cos(a), b.rotor_arm_m * np.sin(a), np.full(4, b.rotor_height_m)]
    return body, T_world_base, transform_points(T_world_base, rotors)


def test_scene_points_closer_than_the_clearance_to_a_rotor_are_always_flagged():
    """Random scene points around the rotors, their exact distance to the rotor slabs known: every one
    closer than the clearance is within some envelope sample's margin (no gap between samples lets it by)."""
    robot = load_robot("tarot650")
    body, T_world_base, C = _am_at(robot)
    assert np.allclose(T_world_base[:3, 2], [0, 0, 1], atol=1e-4)  # level: the slabs are horizontal
    R, h = robot.base.rotor_radius_m, ROTOR_HALF_THICKNESS_M
    rng = np.random.default_rng(2)
    Q = C[rng.integers(0, 4, 40000)] + rng.uniform(-1, 1, (40000, 3)) * [R + 0.05, R + 0.05, h + 0.05]
    dr = np.maximum(np.linalg.norm(Q[:, None, :2] - C[None, :, :2], axis=-1) - R, 0)
    dz = np.maximum(np.abs(Q[:, None, 2] - C[None, :, 2]) - h, 0)
    d_true = np.hypot(dr, dz).min(1)
    close = d_true < CLEARANCE
    assert close.sum() > 5000
    E, m = body.P_obj[body.kind == 2], body.margins[body.kind == 2]
    flagged = ~_uncovered(Q[close], E, m)
    assert flagged.all()


def test_a_wall_may_come_within_the_clearance_plus_the_rim_cover_of_a_rotor():
    """A wall 4.5 cm beyond a rotor's outer rim is free (clearance 3 cm + the rings' 1.4 cm cover; the old
    one-size margin needed 7 cm), 2.5 cm beyond it is blocked."""
    robot = load_robot("tarot650")
    body, _, C = _am_at(robot)
    rim_y = C[:, 1].max() + robot.base.rotor_radius_m
    E, m = body.P_obj[body.kind == 2], body.margins[body.kind == 2]
    assert E[:, 1].max() == pytest.approx(rim_y, abs=1e-3)
    for gap, blocked in ((0.045, False), (0.025, True)):
        x, z = np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-0.5, 1.0, 151))
        wall = np.stack([x.ravel(), np.full(x.size, rim_y + gap), z.ravel()], axis=1)
        idx = SceneIndex(wall, np.tile([0, -1.0, 0], (len(wall), 1)), flag_radius_m=0.2, res_m=0.02)
        assert (idx.distances(E) < m).any() == blocked, gap


def test_envelope_in_the_ee_frame():
    """EE x points down at the nominal arm: the rotors sit behind the EE along -x, about 0.37 m up, and
    reach over 0.4 m sideways."""
    E, cover = am_envelope_ee(load_robot("tarot650"), 0.05)
    assert E.shape == (len(cover), 3) and np.all(cover > 0)
    assert E[:, 0].min() < -0.4 and np.abs(E[:, 1]).max() > 0.4


def _tilted_grip_body(tilt: float):
    """A box held with the wrist pitched by ``tilt`` (EE x axis ``tilt`` off straight down)."""
    from artifacts.geometry import make_T, rotation_about_axis

    rng = np.random.default_rng(0)
    robot = load_robot("tarot650")
    P_o, _ = box_surface((-0.04, -0.04, -0.05), (0.04, 0.04, 0.05), 0.005, rng)
    T_ee = np.eye(4)
    T_ee[:3, :3] = rotation_about_axis(np.array([0, 1.0, 0]), tilt) @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    T_ee[:3, 3] = [0.3, -0.2, 1.2]
    T_grip = make_T(T_ee[:3, :3] @ np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]]), [0.3, -0.2, 1.15])
    body = carried_body(P_o, T_grip, T_ee, robot, 0.015, 128, 0.02, "full", CLEARANCE)
    return body, T_grip, T_ee, robot


def test_the_am_envelope_stays_level_when_the_wrist_tilts_the_object():
    """Held with the wrist pitched 0.2 rad, the envelope is where the controller flies the body: level, at the
    nominal arm offset from the EE (its base reference), not turned with the wrist (which put the rotor tips
    over 10 cm off); straight down, both agree."""
    from artifacts.geometry import make_T, rotation_about_axis
    from tasks.sim.controllers import base_target_from_ee

    for tilt in (0.2, 0.0):
        body, T_grip, T_ee, robot = _tilted_grip_body(tilt)
        T_be = T_world_ee_from_joints(np.eye(4), np.array(robot.arm.nominal_joint_angles), robot)
        p, yaw = base_target_from_ee(T_ee, T_be)
        E_ee, _ = am_envelope_ee(robot, 0.035)
        E_base = transform_points(T_be, E_ee)
        level = transform_points(make_T(rotation_about_axis(np.array([0, 0, 1.0]), yaw), p), E_base)
        env = body.kind == 2
        np.testing.assert_allclose(body.world(T_grip)[env], level, atol=1e-9)
        turned = transform_points(T_ee, E_ee)  # the envelope rigid with the EE
        if tilt > 0:
            assert np.abs(turned - level).max() > 0.1
        else:
            np.testing.assert_allclose(turned, level, atol=1e-5)
        # Object and gripper stay rigid with the object.
        np.testing.assert_allclose(body.world(T_grip)[~env], transform_points(T_grip, body.P_obj[~env]), atol=1e-12)


def test_envelope_motion_is_bounded_by_the_reach_and_turns_with_the_object_yaw():
    """For pose changes by translation t and rotation angle a (yaw and tilt), every carried point moves at most
    t + a * reach (what the motion sampling and the dense re-check rely on); and under a yaw of the object
    the envelope point q moves as z x (q - p), the gradient the SCP's rows use."""
    from artifacts.geometry import make_T, rotation_about_axis

    body, T_grip, _, _ = _tilted_grip_body(0.2)
    rng = np.random.default_rng(3)
    z = np.array([0, 0, 1.0])
    for _ in range(200):
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        a, t = rng.uniform(0, 0.4), rng.uniform(-0.1, 0.1, 3)
        T2 = make_T(rotation_about_axis(ax, a) @ T_grip[:3, :3], T_grip[:3, 3] + t)
        move = np.linalg.norm(body.world(T2) - body.world(T_grip), axis=1)
        assert np.all(move <= np.linalg.norm(t) + a * body.reach + 1e-9)
    eps = 1e-6
    T2 = make_T(rotation_about_axis(z, eps) @ T_grip[:3, :3], T_grip[:3, 3])
    q = body.world(T_grip)
    dq = (body.world(T2) - q) / eps
    np.testing.assert_allclose(dq, np.cross(z, q - T_grip[:3, 3]), atol=1e-5)
