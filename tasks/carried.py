"""The collision points carried with the object: the object, the gripper and the AM envelope.

The (downsampled) object itself and the gripper are rigid with the object; the conservative envelope of
the AM (body, rotor discs, arm links at the flow's arm posture; tasks.envelope) follows the level base
the controller flies, not the wrist's tilt (``LevelBase``). Each point has its own clearance margin,
metres, against the scene index (tasks.collision).
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import inv_T, rotations_about_z, transform_points
from tasks.collision import SceneIndex, voxel_downsample
from tasks.envelope import ENVELOPE_SPACING_M, am_envelope_ee
from tasks.robot import RobotConfig, T_base_ee_at, level_base_poses

__all__ = ["HEADING_RATE", "LevelBase", "CarriedBody", "carried_body", "gripper_points_ee", "unobserved_fraction"]


HEADING_RATE = 1.5
"""The level base's heading turns at most this many times the object's rotation angle (it is the heading
of the base's x axis, which stays within 48 deg of horizontal while the EE points within 48 deg of down)."""


class LevelBase:
    """Where the AM's body is while the EE is at a pose: level, at the arm posture's offset, headed as the EE
    (the controller's base reference, tasks.sim.controllers.base_target_from_ee), so the body and rotors
    do not tilt with the wrist. ``T_obj_ee`` (4, 4) the grasp; ``T_base_ee`` (4, 4) the EE in the base frame at
    the flow's arm posture (nominal unless planned otherwise)."""

    def __init__(self, T_obj_ee: np.ndarray, T_base_ee: np.ndarray):
        self.T_obj_ee = np.asarray(T_obj_ee, np.float64)
        self.T_base_ee = np.asarray(T_base_ee, np.float64)

    def points_at_grip(self, T_world_obj: np.ndarray, P_base: np.ndarray) -> np.ndarray:
        """(K, 3) world: base-frame points ``P_base`` (K, 3) with the object at ``T_world_obj`` (4, 4)."""
        Rz, p = self.poses(np.asarray(T_world_obj, np.float64)[None])
        return P_base @ Rz[0].T + p[0]

    def poses(self, Ts_world_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (K, 3, 3) (about z only) and positions (K, 3) of the base at object poses (K, 4, 4)."""
        yaw, p = level_base_poses(Ts_world_obj @ self.T_obj_ee, self.T_base_ee)
        return rotations_about_z(yaw), p


class CarriedBody:
    """Points carried with the object: ``P_obj`` (M, 3) in the object frame, margins (M,) metres, and
    ``kind`` (M,) int8: 0 object, 1 gripper, 2 AM envelope (for error messages).

    The object and the gripper are rigid with the object. With ``level`` (a LevelBase) and ``P_base`` (the
    envelope's points in the base frame, in the order of the kind-2 rows) the envelope is not: it follows
    the level base (``points_at``). ``P_obj``'s envelope rows are then its place at the grip pose."""

    KINDS = ("object", "gripper", "AM body/rotor envelope")

    def __init__(self, P_obj: np.ndarray, margins: np.ndarray, kind: np.ndarray, level: LevelBase | None = None,
                 P_base: np.ndarray | None = None):
        self.P_obj = np.asarray(P_obj, np.float64)
        self.margins = np.asarray(margins, np.float64)
        self.kind = np.asarray(kind, np.int8)
        self.level, self.P_base = level, None if P_base is None else np.asarray(P_base, np.float64)
        self._env = np.flatnonzero(self.kind == 2)
        r = np.linalg.norm(self.P_obj, axis=1)
        if self.level is not None and len(self._env):
            # A pose change by translation t and rotation angle a moves the EE by at most t + a |r_ee| and turns
            # the base's heading by at most HEADING_RATE * a, so an envelope point moves at most
            # t + a (|r_ee| + HEADING_RATE |p - o_nom|).
            r_ee = float(np.linalg.norm(self.level.T_obj_ee[:3, 3]))
            arm = np.linalg.norm(self.P_base - self.level.T_base_ee[:3, 3], axis=1)
            r[self._env] = r_ee + HEADING_RATE * arm
        self.reach = r
        """(M,) per point: a pose change by translation t and rotation angle a moves it at most t + a * reach."""

    @property
    def reach_m(self) -> float:
        """The largest ``reach``, metres (the rotor tips', not the object's)."""
        return float(self.reach.max()) if len(self.reach) else 0.0

    def points_at(self, Ts_world_obj: np.ndarray) -> np.ndarray:
        """(K, M, 3) world points at object poses ``Ts_world_obj`` (K, 4, 4)."""
        Ts = np.asarray(Ts_world_obj, np.float64)
        P = self.P_obj @ np.swapaxes(Ts[:, :3, :3], 1, 2) + Ts[:, None, :3, 3]
        if self.level is not None and len(self._env):
            Rz, p = self.level.poses(Ts)
            P[:, self._env] = self.P_base @ np.swapaxes(Rz, 1, 2) + p[:, None]
        return P

    def world(self, T_world_obj: np.ndarray) -> np.ndarray:
        """(M, 3) world points at object pose ``T_world_obj`` (4, 4)."""
        return self.points_at(np.asarray(T_world_obj, np.float64)[None])[0]

    def violations(self, scene: SceneIndex, T_world_obj: np.ndarray, object_margin: float | None = None) -> np.ndarray:
        """(M,) margin minus distance (positive: too close).

        ``object_margin`` overrides the margin of the object's and the gripper's points: while the object is
        set down, the fingers holding it come as close to the support as the object's grasp height allows."""
        marg = self.margins.copy()
        if object_margin is not None:
            marg[self.kind <= 1] = np.minimum(marg[self.kind <= 1], object_margin)
        return marg - scene.distances(self.world(T_world_obj))

    def what_collides(self, scene: SceneIndex, T_world_obj: np.ndarray, object_margin: float | None = None) -> str:
        """Names of the parts too close to the scene at ``T_world_obj``, e.g. ``"object, gripper"``."""
        v = self.violations(scene, T_world_obj, object_margin)
        return ", ".join(self.KINDS[k] for k in sorted(set(self.kind[v > 0].tolist()))) or "nothing"


def _box_surface(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    """Points (K, 3) on the surface of the axis-aligned box [lo, hi], about ``spacing`` apart."""
    ax = [np.linspace(a, b, max(2, int(np.ceil((b - a) / spacing)) + 1)) for a, b in zip(lo, hi)]
    G = np.stack(np.meshgrid(*ax, indexing="ij"), -1).reshape(-1, 3)
    on = np.any(np.isclose(G, lo) | np.isclose(G, hi), axis=1)
    return G[on]


def gripper_points_ee(robot: RobotConfig, half_width_m: float, spacing: float) -> np.ndarray:
    """(K, 3) gripper points in the EE frame (x along the approach, pointing down at the nominal arm; fingers
    close along y): two finger plates at y = +-``half_width_m`` from the palm (x = -finger length) to the EE
    centre, and a palm block behind them."""
    L, w = robot.gripper.finger_length_m, half_width_m
    fingers = [_box_surface(np.array([-L, s * w - 0.005, -0.015]), np.array([0.0, s * w + 0.005, 0.015]), spacing)
               for s in (-1, 1)]
    half_open = max(w + 0.005, robot.gripper.max_opening_m / 2)
    palm = _box_surface(np.array([-L - 0.04, -half_open, -0.025]), np.array([-L, half_open, 0.025]), spacing)
    return np.concatenate(fingers + [palm])


def carried_body(P_obj_grip: np.ndarray, T_world_obj_grip: np.ndarray, T_world_ee: np.ndarray, robot: RobotConfig,
                 voxel_m: float, max_points: int, clearance_m: float, envelope: str, envelope_clearance_m: float,
                 envelope_spacing_m: float = ENVELOPE_SPACING_M, object_model: str = "box",
                 joint_angles=None) -> CarriedBody:
    """The collision points carried with the object, in the object frame.

    ``object_model``: ``box`` adds the surface of the object's bounding box (minimum-area rectangle in the
    horizontal plane x its height; it stands upright in the gripper) to its one-sided cloud: the side
    the object view did not see is still the object. ``cloud``: the cloud alone.

    ``envelope``: ``full`` (gripper + AM body, rotors, arm; the arm at ``joint_angles`` (J,), None: at its
    nominal posture, the base level at that posture's offset), ``gripper`` or ``none``. The gripper's margins
    add the largest gap between its samples (spacing / sqrt 2 on a square grid); the AM's add each sample's
    measured cover (tasks.envelope), so an obstacle between samples still keeps ``envelope_clearance_m``.
    """
    T_obj_world = inv_T(T_world_obj_grip)
    P_src = np.asarray(P_obj_grip, np.float64)
    if object_model == "box" and len(P_src) >= 3:
        from tasks.silhouette import box_outline
        from tasks.visible_fit import box_surface

        up = np.array([0.0, 0.0, 1.0])
        P_box, _ = box_surface(box_outline(P_src, up), up, step_m=voxel_m)
        # The box first: a cell keeps its first point, and the box's lies on the object's outside. With the
        # cloud first, a cell at a side face often kept a cloud point up to a cell inside it (seed-0 t056:
        # the block's nearest collision points 4 mm inside the face beside a tray wall, which the real
        # block then touched).
        P_src = np.concatenate([P_box, P_src])
    P_o = transform_points(T_obj_world, voxel_downsample(P_src, voxel_m, max_points))
    parts, marg, kind = [P_o], [np.full(len(P_o), clearance_m)], [np.zeros(len(P_o), np.int8)]
    T_obj_ee = T_obj_world @ np.asarray(T_world_ee, np.float64)
    if envelope in ("full", "gripper"):
        P_ee_obj = transform_points(inv_T(T_world_ee), P_obj_grip)
        half_w = float(np.percentile(np.abs(P_ee_obj[:, 1]), 98)) if len(P_ee_obj) else 0.02
        G = transform_points(T_obj_ee, gripper_points_ee(robot, half_w, envelope_spacing_m / 2))
        parts.append(G)
        marg.append(np.full(len(G), envelope_clearance_m + 0.71 * envelope_spacing_m / 2))
        kind.append(np.ones(len(G), np.int8))
    level = P_base = None
    if envelope == "full":
        E_ee, cover = am_envelope_ee(robot, envelope_spacing_m, joint_angles)
        level = LevelBase(T_obj_ee, T_base_ee_at(robot, joint_angles))
        P_base = transform_points(level.T_base_ee, E_ee)
        parts.append(transform_points(T_obj_world, level.points_at_grip(T_world_obj_grip, P_base)))
        marg.append(envelope_clearance_m + cover)
        kind.append(np.full(len(E_ee), 2, np.int8))
    return CarriedBody(np.concatenate(parts), np.concatenate(marg), np.concatenate(kind), level, P_base)


def unobserved_fraction(body: CarriedBody, Ts_world_obj: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                        depth: np.ndarray) -> float:
    """Fraction of the AM envelope's samples (``body.kind == 2``) at the poses ``Ts_world_obj`` (K, 4, 4) that
    lie outside the field of view of the camera (intrinsics ``K``, pose ``T_world_cam``) whose depth image
    (H, W) is ``depth``: space the scene view never observed, where the planner cannot see an obstacle (0
    when the body has no envelope)."""
    from artifacts.geometry import depth_at_points

    env = body.kind == 2
    if not env.any() or not len(Ts_world_obj):
        return 0.0
    P = body.points_at(Ts_world_obj)[:, env].reshape(-1, 3)
    inside, _, _ = depth_at_points(P, K, T_world_cam, depth)
    return float(1.0 - inside.mean())
