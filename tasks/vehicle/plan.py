"""The placement sequence a vehicle flies, as a pure function of time: the executor's phases, for the base.

Phases are those of ``tasks.sim.flight.fly_placement`` (settle, track, hold, release, retreat) plus the
hover after the release, with the same base/arm split: the base flies the EE reference at the offset of
the flow's arm posture (``ReferenceTrajectory``), the arm's IK (on the vehicle's reported pose) removes the
rest. The plan's clock ``tau`` is seconds since tracking started; the settle phase is ``tau < 0`` and is
left when the caller sees the vehicle settled (as the executor does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tasks.robot import posture_offsets
from tasks.sim.controllers import ReferenceTrajectory, base_target_from_ee, yaw_of
from tasks.sim.flight import FlightConfig, min_jerk, retreat_reference

__all__ = ["Setpoint", "VehiclePlan"]

SETTLE, TRACK, HOLD, RELEASE, RETREAT, AFTER = range(6)
PHASE_NAMES = ("settle", "track", "hold", "release", "retreat", "after_release")


@dataclass(frozen=True)
class Setpoint:
    """One base setpoint and the EE target the arm aims at, world frame."""

    phase: int
    """Index into ``PHASE_NAMES``."""
    T_world_ee: np.ndarray
    """(4, 4) EE target."""
    p_world: np.ndarray
    """(3,) base position, metres."""
    v_world: np.ndarray
    """(3,) base velocity feed-forward, m/s."""
    a_world: np.ndarray
    """(3,) base acceleration feed-forward, m/s^2."""
    yaw: float
    """Base heading (world, from +x counter-clockwise), radians."""
    yaw_rate: float = 0.0
    """Feed-forward of the heading's rate about world +z, rad/s (the executor's: only while tracking)."""
    q_warm: np.ndarray | None = None
    """(J,) where the arm's IK starts (the settle's joint blend to a planned posture), or None: from its last
    command."""


class VehiclePlan:
    """The whole placement sequence of a flow ``Ts_world_ee`` (T, 4, 4) timed by ``t`` (T,), from the AM's
    start (``T_world_base0`` (4, 4), arm at ``q0``, EE at ``T_world_ee0``), the base at the offset of the
    flow's arm posture ``joint_angles`` (T, J) (None: the nominal one)."""

    def __init__(self, t, Ts_world_ee, T_world_base0, T_world_ee0, robot, fc: FlightConfig, joint_angles=None,
                 q0=None):
        self.fc = fc
        # A planned posture other than the nominal one is reached in the settle on the joint blend from ``q0``.
        q_post, T_base_ee = posture_offsets(robot, joint_angles)
        self.q_blend = None if q_post is None or q0 is None else (np.asarray(q0, float), q_post)
        self.q_rest = np.asarray(robot.arm.nominal_joint_angles, float) if q_post is None else q_post
        """(J,) the flow's arm posture, which the arm IK is pulled towards (``ControllerConfig.ik_rest_weight``)."""
        self.ref = ReferenceTrajectory(np.asarray(t, float), np.asarray(Ts_world_ee, float), T_base_ee)
        self.T_ee0 = np.asarray(T_world_ee0, float)
        self.p_b0 = np.asarray(T_world_base0, float)[:3, 3].copy()
        self.yaw0 = yaw_of(np.asarray(T_world_base0, float)[:3, :3])
        self.p_b_nom, self.yaw_nom = base_target_from_ee(self.T_ee0, T_base_ee)
        d = self.ref.t1 - self.ref.t0
        self.t_hold = d
        self.t_release = d + fc.hold_s
        """``tau`` of the gripper's release."""
        self.t_retreat = self.t_release + fc.open_s
        self.back = retreat_reference(self.ref, fc, robot.limits)
        """The retreat, time from ``t_retreat`` (the executor's)."""
        self.t_end = self.t_release + max(fc.after_release_s, fc.open_s + self.back.t1)
        """``tau`` at which the sequence is over: ``after_release_s`` after the release, as the executor's."""

    def settle(self, elapsed: float) -> Setpoint:
        """The settle phase ``elapsed`` seconds after it began: the base eases to the posture's offset."""
        s = min_jerk(elapsed / max(self.fc.settle_min_s, 1e-6))
        z = np.zeros(3)
        q = None if self.q_blend is None else self.q_blend[0] + s * (self.q_blend[1] - self.q_blend[0])
        return Setpoint(SETTLE, self.T_ee0, (1 - s) * self.p_b0 + s * self.p_b_nom, z, z,
                        self.yaw0 + s * (self.yaw_nom - self.yaw0), q_warm=q)

    def sample(self, tau: float) -> Setpoint:
        """The setpoint ``tau`` seconds after tracking began (``tau >= 0``)."""
        fc, ref = self.fc, self.ref
        z = np.zeros(3)
        if tau < self.t_hold:
            T, p, v, a, yaw = ref.sample(ref.t0 + tau)
            return Setpoint(TRACK, T, p, v, a, yaw, ref.yaw_rate_at(ref.t0 + tau) if fc.yaw_rate_feedforward else 0.0)
        T, p, _, _, yaw = ref.sample(ref.t1)
        # Hover just clear of the support instead of pressing the object into it.
        up = np.array([0.0, 0.0, fc.release_clearance_m])
        T = T.copy()
        T[:3, 3] += up
        if tau < self.t_retreat:
            return Setpoint(HOLD if tau < self.t_release else RELEASE, T, p + up, z, z, yaw)
        T, p_d, v_d, a_d, yaw_d = self.back.sample(tau - self.t_retreat)
        return Setpoint(RETREAT if tau < self.t_retreat + self.back.t1 else AFTER, T, p_d, v_d, a_d, yaw_d)

    def base_path(self, dt: float = 0.05) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times (K,), base positions (K, 3), headings (K,)) of the whole sequence, settle included (its
        times negative), for the safety gate's geofence and limit checks."""
        ts, ps, ys = [], [], []
        for e in np.arange(0.0, self.fc.settle_min_s - 1e-9, dt):  # its end is tau = 0, sampled below
            sp = self.settle(e)
            ts.append(e - self.fc.settle_min_s)
            ps.append(sp.p_world)
            ys.append(sp.yaw)
        for tau in np.arange(0.0, self.t_end + 1e-9, dt):
            sp = self.sample(tau)
            ts.append(tau)
            ps.append(sp.p_world)
            ys.append(sp.yaw)
        return np.asarray(ts), np.asarray(ps), np.unwrap(np.asarray(ys))
