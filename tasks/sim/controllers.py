"""AM control: geometric SE(3) tracking of the base, damped-least-squares arm IK, base/arm coordination.

SE(3) controller (Lee, Leok, McClamroch 2010), written for MuJoCo's **z-up** world (the paper uses
z-down NED). Gravity is ``-g e3``; the rotors push along the body's ``+b3``. With position error
``e_x = x - x_d`` and velocity error ``e_v = v - v_d``::

    F_des = -k_x e_x - k_v e_v - k_i int(e_x) + m (g e3 + a_d)     (world; +g e3 cancels gravity)
    f     = F_des . R e3                                           (total thrust, N, along +b3)
    b3_d  = F_des / |F_des|,  b1_c = (cos yaw_d, sin yaw_d, 0)
    b2_d  = b3_d x b1_c / |.|,  b1_d = b2_d x b3_d,  R_d = [b1_d b2_d b3_d]
    e_R   = 1/2 vee(R_d^T R - R^T R_d),  e_W = W - R^T R_d W_d   (body frame; W_d = 0 here)
    M     = -k_R e_R - k_W e_W - k_iR int(e_R) + W x J W          (body frame, N m)

(In NED the paper has ``f = -F_des . R e3`` with ``-m g e3``; flipping z flips both signs.) The
integral terms absorb the unknown object mass and the arm's centre-of-mass offset.

Coordination: the base tracks the EE trajectory at the offset of the flow's arm posture (the nominal one
unless ``seed_path`` planned another), ``T_world_base_d = T_world_ee_d @ inv(T_base_ee)`` reduced to
position + yaw (a quadrotor cannot hold roll/pitch), and the arm's IK, run on the *estimated* base pose,
removes the residual (tracking error and the tilt the base needs to accelerate).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from artifacts.geometry import make_T, rotation_about_axis
from tasks.config_io import Section
from tasks.robot import arm_chain, level_base_poses

__all__ = ["ControllerConfig", "SE3Controller", "arm_ik", "base_target_from_ee", "yaw_of",
           "rot_log", "ReferenceTrajectory", "AttitudeLowPass", "tuned_for"]


class ControllerConfig(Section):
    kx: tuple[float, float, float] = (40.0, 40.0, 40.0)
    """Position gains per world axis, N/m."""
    kv: tuple[float, float, float] = (20.0, 20.0, 20.0)
    """Velocity gains per world axis, N s/m."""
    ki: float = Field(15.0, ge=0)
    """Position integral gain, N/(m s)."""
    ki_max_n: float = Field(6.0, ge=0)
    """Bound on the integral force, N."""
    kR: tuple[float, float, float] = (15.0, 15.0, 2.0)
    """Attitude gains about body x, y, z, N m/rad."""
    kW: tuple[float, float, float] = (2.4, 2.4, 0.8)
    """Angular-rate gains about body x, y, z, N m s/rad. Roll and pitch are stiff and damped for the
    loaded AM (arm and object add about as much pitch inertia as the base has): with kR 9, kW 1.3 the
    attitude loop and the arm's compensation of it rang at about 2 Hz, up to 17 degrees, and shook the
    held object loose."""
    kiR: float = Field(10.0, ge=0)
    """Attitude integral gain (arm centre-of-mass offset), N m/(rad s)."""
    kiR_max_nm: float = Field(3.0, ge=0)
    """Bound on the attitude integral torque, N m."""
    max_tilt_rad: float = Field(0.5, gt=0, lt=1.5)
    """Largest commanded tilt of the thrust axis, radians."""
    max_yaw_err_rad: float = Field(0.2, gt=0)
    """Yaw error seen by the attitude loop is clipped to this, radians (bounded yaw rate on a jump)."""
    ik_damping: float = Field(0.03, gt=0)
    """Damping of the least-squares IK step (m)."""
    ik_rot_weight: float = Field(0.15, ge=0)
    """Weight of the EE orientation error against position in the IK, m/rad."""
    ik_iters: int = Field(4, ge=1)
    """IK iterations per arm update (warm-started)."""
    arm_ki: float = Field(4.0, ge=0)
    """Integral gain on the arm's joint error (servo sag from gravity), 1/s."""
    ik_limit_margin_rad: float = Field(0.02, ge=0)
    """IK solutions stay this far inside the joint limits, radians."""
    ik_rest_weight: float = Field(0.0, ge=0)
    """Weight of the pull of the IK towards the flow's arm posture, m/rad; 0: none. A fully stretched arm (the
    reach robot's nominal posture) is singular along its own axis: taking up 2 cm of base error there needs a
    0.5 rad elbow bend that lifts the elbow 8 cm, into the board above a shelf level. Pulled towards its
    posture, the arm leaves most of such an along-axis error to the base and still takes out the rest."""
    ik_base_tau_s: float = Field(0.0, ge=0)
    """Time constant of the low-pass of the base attitude the arm IK works from, s; 0: the estimate itself.
    An arm that chases the base's fast attitude error pushes back on the base: with the 0.8 m reach arm its
    servos' reaction (up to 8 N m) outweighs the rotors' pitch authority, and the two loops rang until the
    object fell. Filtered, the arm takes out the slow base error and moves with the base in between."""


def tuned_for(robot, cfg: ControllerConfig) -> ControllerConfig:
    """``cfg`` with the robot config's own control tuning (``robot.control``, where set) in place."""
    if robot.control is None:
        return cfg
    return cfg.model_copy(update={k: v for k, v in robot.control.model_dump().items() if v is not None})


class AttitudeLowPass:
    """First-order low-pass of a rotation on SO(3): ``R_f <- R_f exp(a log(R_f^T R))``, ``a = dt / tau``."""

    def __init__(self, tau_s: float):
        self.tau, self.R = float(tau_s), None

    def update(self, R: np.ndarray, dt: float) -> np.ndarray:
        """The filtered attitude (3, 3) after the sample ``R`` (3, 3) ``dt`` seconds after the last."""
        if self.tau <= 0:
            return R
        if self.R is None:
            self.R = R.copy()
            return self.R
        w = rot_log(self.R.T @ R) * min(1.0, dt / self.tau)
        th = float(np.linalg.norm(w))
        if th > 1e-12:
            self.R = self.R @ rotation_about_axis(w / th, th)
        return self.R


def yaw_of(R: np.ndarray) -> float:
    """Heading (rad) of the x axis of ``R`` (3, 3) projected on the world xy plane."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of ``R`` (3, 3)."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-6:
        return 0.5 * w
    if th > np.pi - 1e-4:  # near pi: axis from the symmetric part
        A = (R + np.eye(3)) / 2
        ax = A[:, int(np.argmax(np.diag(A)))]
        return th * ax / np.linalg.norm(ax)
    return th / (2 * np.sin(th)) * w


def _vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


class SE3Controller:
    """Geometric tracking controller of the base (module docstring); returns thrust and body moments."""

    def __init__(self, mass: float, J: np.ndarray, cfg: ControllerConfig, g: float = 9.81):
        self.m, self.J, self.cfg, self.g = float(mass), np.diag(np.asarray(J, float)), cfg, g
        self.ei = np.zeros(3)
        self.eiR = np.zeros(3)
        self.freeze = False
        """While True the integrators hold their values."""

    def update(self, x, v, R, W, x_d, v_d, a_d, yaw_d, dt, M_ff=None,
               yaw_rate_d: float = 0.0) -> tuple[float, np.ndarray, np.ndarray]:
        """(thrust N, body moment (3,) N m, R_d (3, 3)) from the estimated state and the reference.

        ``M_ff`` (3,) body-frame feed-forward moment (the arm's gravity moment about the base origin);
        ``yaw_rate_d`` the reference's yaw rate about world z, rad/s.
        """
        c = self.cfg
        ex, ev = x - x_d, v - v_d
        # Conditional integration (anti-windup): only near the reference.
        self.ei = np.clip(self.ei + (0.0 if self.freeze else dt) * ex * (np.abs(ex) < 0.05),
                          -c.ki_max_n / max(c.ki, 1e-9), c.ki_max_n / max(c.ki, 1e-9))
        e3 = np.array([0.0, 0.0, 1.0])
        F = -np.asarray(c.kx) * ex - np.asarray(c.kv) * ev - c.ki * self.ei + self.m * (self.g * e3 + a_d)
        F[2] = max(F[2], 0.2 * self.m * self.g)
        # Limit the tilt of the commanded thrust axis (keeps the vertical component).
        h = np.hypot(F[0], F[1])
        hmax = F[2] * np.tan(c.max_tilt_rad)
        if h > hmax:
            F[:2] *= hmax / h
        f = float(F @ R[:, 2])
        b3 = F / np.linalg.norm(F)
        b1c = np.array([np.cos(yaw_d), np.sin(yaw_d), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        R_d = np.stack([np.cross(b2, b3), b2, b3], axis=1)
        eR = 0.5 * _vee(R_d.T @ R - R.T @ R_d)
        eR[2] = np.clip(eR[2], -c.max_yaw_err_rad, c.max_yaw_err_rad)  # a yaw jump is flown at a bounded rate
        # Roll and pitch references are slow next to their loop (W_d = 0 there); a yaw turn is not: without
        # its rate the damping alone holds the heading kW/kR s behind (and the error clip caps the rate).
        eW = W - R.T @ np.array([0.0, 0.0, yaw_rate_d])
        lim = c.kiR_max_nm / max(c.kiR, 1e-9)
        gate = np.abs(eR) < 0.05
        # The integrators are for steady disturbances (the arm and object moments). During a turn the yaw
        # error is the turn's transient; integrated, it would stay as a heading offset once the
        # integrators freeze at the set-down (a 90 deg turn left 6 deg).
        gate[2] &= abs(yaw_rate_d) < 0.05
        self.eiR = np.clip(self.eiR + (0.0 if self.freeze else dt) * eR * gate, -lim, lim)
        M = -np.asarray(c.kR) * eR - np.asarray(c.kW) * eW - c.kiR * self.eiR + np.cross(W, self.J @ W)
        if M_ff is not None:
            M = M + M_ff
        return f, M, R_d


def arm_ik(T_world_base: np.ndarray, q0: np.ndarray, T_world_ee_d: np.ndarray, robot, cfg: ControllerConfig,
           iters: int | None = None, q_rest: np.ndarray | None = None) -> np.ndarray:
    """Joint angles (J,) that bring the EE to ``T_world_ee_d`` (4, 4) from the base pose, warm-started at ``q0``.

    Damped least squares on the stacked [position; w * rotation-vector] error with the geometric
    Jacobian (hinge i: [a_i x (p_ee - o_i); a_i]); iterates are clipped inside the joint limits, so
    an unreachable part of the target (the arm's lateral direction) is left as a least-squares residual.
    With ``q_rest`` (J,) and ``cfg.ik_rest_weight`` mu > 0 each step also pulls towards ``q_rest``:
    ``(J^T J + (lambda^2 + mu^2) I) dq = J^T e + mu^2 (q_rest - q)``.
    """
    lims = (np.array([j.limits_rad for j in robot.arm.joints])
            + np.array([cfg.ik_limit_margin_rad, -cfg.ik_limit_margin_rad]))
    q = np.clip(np.asarray(q0, float).copy(), lims[:, 0], lims[:, 1])
    w = cfg.ik_rot_weight
    lam2 = cfg.ik_damping ** 2
    mu2 = cfg.ik_rest_weight ** 2
    rest = None if q_rest is None or mu2 == 0 else np.asarray(q_rest, float)
    for _ in range(iters or cfg.ik_iters):
        T, axes, origins = arm_chain(T_world_base, q, robot)
        e = np.r_[T_world_ee_d[:3, 3] - T[:3, 3], w * rot_log(T_world_ee_d[:3, :3] @ T[:3, :3].T)]
        Jm = np.stack([np.r_[np.cross(a, T[:3, 3] - o), w * a] for a, o in zip(axes, origins)], axis=1)
        if rest is None:
            dq = Jm.T @ np.linalg.solve(Jm @ Jm.T + lam2 * np.eye(6), e)
        else:
            dq = np.linalg.solve(Jm.T @ Jm + (lam2 + mu2) * np.eye(len(q)), Jm.T @ e + mu2 * (rest - q))
        q = np.clip(q + dq, lims[:, 0], lims[:, 1])
    return q


def base_target_from_ee(T_world_ee_d: np.ndarray, T_base_ee_nom: np.ndarray) -> tuple[np.ndarray, float]:
    """(base position (3,), yaw rad) that puts the EE at ``T_world_ee_d`` with the arm at its nominal pose.

    The yaw is that of ``T_world_ee_d @ inv(T_base_ee_nom)``; the position keeps the nominal offset
    rotated by that yaw only (a level base).
    """
    yaw, p = level_base_poses(np.asarray(T_world_ee_d, float)[None], T_base_ee_nom)
    return p[0], float(yaw[0])


class ReferenceTrajectory:
    """A time-parameterised EE trajectory resampled on a fine grid, with the coordinated base reference (the
    base level at the arm posture's offset ``T_base_ee`` from the EE).

    Positions are interpolated linearly, orientations by slerp; the base velocity and acceleration
    feed-forward are finite differences of the base reference, the acceleration smoothed over
    ``smooth_s`` and clipped to ``a_max`` (linear interpolation has corners).
    """

    def __init__(self, t: np.ndarray, Ts_world_ee: np.ndarray, T_base_ee: np.ndarray, dt: float = 0.01,
                 smooth_s: float = 0.2, a_max: float = 3.0):
        from artifacts.geometry import slerp_batch

        t = np.asarray(t, float)
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.grid = np.arange(self.t0, self.t1 + 1e-9, dt)
        if self.grid[-1] < self.t1:
            self.grid = np.r_[self.grid, self.t1]
        P = Ts_world_ee[:, :3, 3]
        self.p_ee = np.stack([np.interp(self.grid, t, P[:, k]) for k in range(3)], axis=1)
        idx = np.clip(np.searchsorted(t, self.grid, side="right") - 1, 0, len(t) - 2)
        s = np.clip((self.grid - t[idx]) / np.maximum(t[idx + 1] - t[idx], 1e-9), 0, 1)
        self.R_ee = np.zeros((len(self.grid), 3, 3))
        for k in np.unique(idx):  # one batched slerp per waypoint segment
            m = idx == k
            self.R_ee[m] = slerp_batch(Ts_world_ee[k][:3, :3], Ts_world_ee[k + 1][:3, :3], s[m])
        self.T_base_ee = np.asarray(T_base_ee, float)
        """(4, 4) the EE in the base frame at the flow's arm posture (held through the hold and the retreat)."""
        pb, yaw = zip(*[base_target_from_ee(make_T(R, p), self.T_base_ee) for R, p in zip(self.R_ee, self.p_ee)])
        self.p_base = np.asarray(pb)
        self.yaw = np.unwrap(np.asarray(yaw))
        self.yaw_rate = np.convolve(np.gradient(self.yaw, self.grid), np.ones(5) / 5, mode="same")
        self.v_base = np.gradient(self.p_base, self.grid, axis=0)
        a = np.gradient(self.v_base, self.grid, axis=0)
        n = max(1, int(round(smooth_s / dt)))
        ker = np.ones(n) / n
        a = np.stack([np.convolve(a[:, k], ker, mode="same") for k in range(3)], axis=1)
        self.a_base = np.clip(a, -a_max, a_max)
        seg = np.linalg.norm(np.diff(self.p_ee, axis=0), axis=1)
        self._back_len = np.r_[np.cumsum(seg[::-1])[::-1], 0.0]  # path length from each grid point to the end

    def back_out(self, d: float) -> np.ndarray:
        """The EE pose (4, 4) ``d`` metres back from the end along the path (then straight up past its start).

        The retreat after the release goes this way: the way in was planned clear of the scene, and inside a
        shelf level straight up is the board above (the reach arm's forearm met it 5 times in 11 flows)."""
        L = self._back_len
        if d >= L[0]:
            p = self.p_ee[0] + np.array([0.0, 0.0, d - L[0]])
            return make_T(self.R_ee[0], p)
        i = int(np.clip(np.searchsorted(-L, -d, side="right") - 1, 0, len(L) - 2))  # L[i] >= d > L[i + 1]
        w = (L[i] - d) / max(L[i] - L[i + 1], 1e-12)
        p = (1 - w) * self.p_ee[i] + w * self.p_ee[i + 1]
        return make_T(self.R_ee[i if w < 0.5 else i + 1], p)

    def yaw_rate_at(self, t: float) -> float:
        """Reference yaw rate (rad/s) at time ``t``; 0 past the end."""
        if t >= self.t1:
            return 0.0
        return float(self.yaw_rate[int(np.clip(np.searchsorted(self.grid, t), 0, len(self.grid) - 1))])

    def sample(self, t: float):
        """(T_world_ee_d (4, 4), p_base_d, v_base_d, a_base_d (3,), yaw_d) at time ``t`` (clamped to the ends)."""
        i = int(np.clip(np.searchsorted(self.grid, t), 0, len(self.grid) - 1))
        end = t >= self.t1
        z = np.zeros(3)
        return (make_T(self.R_ee[i], self.p_ee[i]), self.p_base[i], z if end else self.v_base[i],
                z if end else self.a_base[i], float(self.yaw[i]))
