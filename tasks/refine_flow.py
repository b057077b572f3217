"""``refine_flow``: TrajOpt-style sequential convex refinement of the seed path into the object flow.

Variables: T waypoints of the object position and yaw, ``y_k = (p_k, w * yaw_k)`` (yaw scaled by
``yaw_weight``, how far a radian of yaw moves the AM's base, so everything is metres); the rotation is
``Rz(yaw_k) @ Q_k`` with ``Q_k`` the seed's orientation less its yaw, so a full SE(3) seed keeps its tilt.
Each iteration solves one sparse QP (CasADi ``conic``, PIQP by default; Hessian and descent rows built
once per shape, a conic kept per sparsity):

- cost: squared accelerations and jerks of ``y`` over a unit-time path, plus ``penalty`` times the
  slack of each clearance row (exact l1 penalty: the QP is always feasible);
- clearance rows: for every waypoint, its (at most) ``constraints_per_waypoint`` carried points closest
  to their margin within ``activation_m`` of it, linearised ``d + grad d . J (y - y_bar) + s >= margin``
  (distance and gradient from the nearest scene point, tasks.collision.SceneIndex, exact up to each
  point's margin + activation);
- equalities: start (and start escape) fixed, and the descent as the seed has it (the straight set-down
  from the pre-goal pose, checked by seed_path): left free along the normal, the smoothing cost pulled it
  flat, the object slid in diagonally, 5 mm under the goal, and dragged over its shelf board;
- a box trust region around the current iterate, grown / shrunk on the ratio of the true merit
  decrease to the QP's predicted one (a rejected step shrinks it below the step taken).

The speed and acceleration limits of the AM (robot ``limits``, end-effector speed, acceleration and
yaw rate) are met exactly by the time parameterisation (``tasks.time_param.time_stamps``), not by the QP.
"""

from __future__ import annotations

import threading
from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.flow import ObjectFlow, SeedPath
from artifacts.geometry import inv_T, rotation_angle, rotations_about_z, slerp_batch, transform_points
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import TaskInputs
from tasks.carried import unobserved_fraction
from tasks.config_io import Section
from tasks.envelope import ENVELOPE_SPACING_M
from tasks.errors import PlanningFailed, UnsafeTrajectory
from tasks.flow_world import FlowWorld, dense_check, flow_world, yaw_between
from tasks.robot import T_base_ee_at, level_base_poses, load_robot
from tasks.time_param import time_stamps

__all__ = ["RefineFlowConfig", "refine_flow", "resample_seed", "dense_check"]


class RefineFlowConfig(Section):
    n_waypoints: int = Field(64, ge=8)
    """Waypoints T of the flow."""
    descent_waypoints: int = Field(8, ge=2)
    """Final waypoints on the descent line above the goal (pre-goal and goal included)."""
    max_iterations: int = Field(15, ge=1)
    """Sequential convex iterations at most."""
    solver: Literal["piqp", "osqp", "qpoases", "ipopt"] = "piqp"
    """QP solver behind casadi.conic (ipopt through casadi's nlpsol QP wrapper); PIQP is the fastest here
    (timings at ``_QP_PLUGINS``)."""
    clearance_m: float = Field(0.02, ge=0)
    """Object points' clearance, metres (at most seed_path's, so the seed is feasible)."""
    goal_clearance_m: float = Field(0.005, ge=0)
    """Object points' clearance on the descent, metres."""
    envelope: Literal["full", "gripper", "none"] = "full"
    """Carried collision model besides the object (as seed_path's)."""
    envelope_clearance_m: float = Field(0.03, ge=0)
    """Gripper and AM envelope clearance, metres (as seed_path's)."""
    envelope_spacing_m: float = Field(ENVELOPE_SPACING_M, gt=0, le=0.1)
    """Spacing of the envelope's sample points, metres (as seed_path's)."""
    unobserved_radius_m: float = Field(0.3, gt=0)
    """Waypoints whose object origin is within this of the goal count for ``envelope_unobserved_fraction``."""
    object_model: Literal["box", "cloud"] = "box"
    """The object's collision points (as seed_path's)."""
    collision_voxel_m: float = Field(0.015, gt=0)
    """Voxel size of the object points in the constraints, metres."""
    max_collision_points: int = Field(256, ge=4)
    """At most this many object points in the constraints."""
    support_grow_m: float = Field(0.03, ge=0)
    """The goal's support is ignored under the goal footprint grown by this, metres (as seed_path's)."""
    grid_res_m: float = Field(0.02, gt=0)
    """Cell of the near-scene prefilter grid, metres."""
    activation_m: float = Field(0.04, gt=0)
    """Points within their margin plus this are linearised into clearance rows, metres."""
    constraints_per_waypoint: int = Field(12, ge=1)
    """Clearance rows per waypoint (its points closest to their margin)."""
    w_accel: float = Field(1.0, ge=0)
    """Weight of the squared acceleration (unit-time path)."""
    w_jerk: float = Field(1e-4, ge=0)
    """Weight of the squared jerk (unit-time path)."""
    penalty: float = Field(100.0, gt=0)
    """l1 penalty per metre of clearance violation."""
    yaw_weight_m: float | None = Field(None, gt=0)
    """Metres per radian of yaw in the cost, the trust region and the waypoint spacing; None: how far a radian
    of yaw moves the AM's base, its horizontal offset from the EE at the flow's arm posture (0.36 m for
    tarot650, 0.80 m for tarot650_reach), at least 0.1 (``yaw_weight``). At 0.1 the refinement bought
    clearance by swinging the reach robot's base 8-15 degrees (median; up to 55) off the seed's constant
    heading and back, which with a heavy object 0.8 m ahead its rotors' small yaw authority could not follow."""
    trust_init_m: float = Field(0.03, gt=0)
    """Initial trust-region half width, metres."""
    trust_min_m: float = Field(1e-4, gt=0)
    """Stop when the trust region shrinks below this, metres."""
    trust_max_m: float = Field(0.2, gt=0)
    """Largest trust-region half width, metres."""
    rel_tol: float = Field(1e-3, gt=0)
    """Converged when an accepted step improves the merit by less than this fraction."""
    dense_step_m: float = Field(0.005, gt=0)
    """Pose spacing of the dense clearance re-check between waypoints, metres (yaw weighted)."""
    dense_tol_m: float = Field(0.002, ge=0)
    """The dense re-check tolerates this much margin violation between waypoints, metres."""


def _arclen_resample(Ts: np.ndarray, n: int, w: float) -> np.ndarray:
    """(n, 4, 4) poses evenly spaced along the polyline of poses ``Ts`` (K, 4, 4) by position + w * angle."""
    if len(Ts) == 1 or n == 1:
        return np.repeat(Ts[:1], n, 0) if len(Ts) == 1 else Ts[:1]
    seg = [np.linalg.norm(b[:3, 3] - a[:3, 3]) + w * rotation_angle(a[:3, :3], b[:3, :3])
           for a, b in zip(Ts[:-1], Ts[1:])]
    s = np.r_[0.0, np.cumsum(seg)]
    si = np.linspace(0, s[-1], n)
    k = np.minimum(np.searchsorted(s, si, side="right") - 1, len(Ts) - 2)
    span = s[k + 1] - s[k]
    f = np.where(span < 1e-12, 0.0, (si - s[k]) / np.where(span < 1e-12, 1.0, span))
    out = np.zeros((n, 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, 3] = (1 - f)[:, None] * Ts[k, :3, 3] + f[:, None] * Ts[k + 1, :3, 3]
    for kk in np.unique(k):  # one batched slerp per seed segment
        m = k == kk
        out[m, :3, :3] = slerp_batch(Ts[kk][:3, :3], Ts[kk + 1][:3, :3], f[m])
    out[0], out[-1] = Ts[0], Ts[-1]
    return out


def resample_seed(seed: SeedPath, n: int, n_descent: int, w: float) -> tuple[np.ndarray, int]:
    """T = ``n`` poses (n, 4, 4) along the seed: escape, transfer, descent parts kept apart; also the number of
    leading escape waypoints."""
    Ts = seed.Ts_world_obj
    e, d = seed.n_escape, seed.n_descent
    esc, mid, dsc = Ts[: e + 1], Ts[e: len(Ts) - d + 1], Ts[len(Ts) - d:]
    n_esc = 0 if e == 0 else max(2, int(round(n * 0.1)))
    n_mid = n - n_descent - max(n_esc - 1, 0) + 1
    if n_mid < 2:
        raise ValueError(f"n_waypoints {n} too small for {n_descent} descent and {n_esc} escape waypoints")
    parts = [] if e == 0 else [_arclen_resample(esc, n_esc, w)[:-1]]
    parts += [_arclen_resample(mid, n_mid, w)[:-1], _arclen_resample(dsc, n_descent, w)]
    return np.concatenate(parts), n_esc


_QP_PLUGINS = {
    # Measured on the QPs of real tasks (T=64, 12 rows per waypoint, this 2-core machine): PIQP ~2 ms a solve,
    # feasibility error 1e-16; OSQP (eps 1e-5, polished) 13 ms median and up to 130 ms at its iteration limit
    # ("solved inaccurate"), leaving slacks near -1e-7 (the QP's cost is O(1e-6), below OSQP's absolute
    # tolerance); HiGHS ~50 ms, ProxQP ~30 ms, qpOASES ~3.6 s.
    "piqp": ("piqp", {"error_on_fail": False}),
    "osqp": ("osqp", {"osqp": {"verbose": False, "eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 4000,
                               "polishing": True}, "error_on_fail": False}),
    "qpoases": ("qpoases", {"printLevel": "none", "error_on_fail": False}),
    "ipopt": ("nlpsol", {"nlpsol": "ipopt", "error_on_fail": False, "nlpsol_options": {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}}),
}


class _QPShape:
    """The fixed part of the SCP's QP for one shape (T waypoints, smoothness weights): the Hessian, built once
    per shape and process (``_qp_shape``)."""

    def __init__(self, T: int, w_accel: float, w_jerk: float):
        self.nx = 4 * T
        # Smoothness over the unit-time path (accel D2 / h^2, jerk D3 / h^3, integrated with step h), divided by
        # T^3 so the Hessian stays O(1) whatever T is; ``penalty`` is relative to it.
        h = 1.0 / (T - 1)
        D2, D3 = np.diff(np.eye(T), 2, axis=0), np.diff(np.eye(T), 3, axis=0)
        Hs = 2 * (w_accel * D2.T @ D2 / h ** 3 + w_jerk * D3.T @ D3 / h ** 5) / (T - 1) ** 3
        self.Hs = np.kron(Hs, np.eye(4))
        self.hr, self.hc = (a.tolist() for a in np.nonzero(self.Hs))
        self.hv = self.Hs[np.nonzero(self.Hs)]


_QP_SHAPES: dict[tuple, _QPShape] = {}
_CACHE_LOCK = threading.Lock()
_SOLVERS: dict[tuple, object] = {}  # casadi conic per (solver, QP sparsity): reused while the active rows repeat


def _qp_shape(T: int, w_accel: float, w_jerk: float) -> _QPShape:
    key = (T, float(w_accel), float(w_jerk))
    with _CACHE_LOCK:
        if key not in _QP_SHAPES:
            _QP_SHAPES[key] = _QPShape(*key)
        return _QP_SHAPES[key]


def _conic(solver: str, T: int, row_k: np.ndarray, qp: _QPShape, H, A):
    """The casadi conic of this sparsity (rows' waypoints ``row_k``), built on first use; it keeps no state
    between calls (every call passes all the data and x0). At most 64 are kept."""
    import casadi as ca

    key = (solver, T, row_k.tobytes())
    with _CACHE_LOCK:  # stages may run in threads of one process
        S = _SOLVERS.get(key)
        if S is None:
            if len(_SOLVERS) >= 64:
                _SOLVERS.pop(next(iter(_SOLVERS)))
            plugin, opts = _QP_PLUGINS[solver]
            S = _SOLVERS[key] = ca.conic("S", plugin, {"h": H.sparsity(), "a": A.sparsity()}, opts)
    return S


class _Problem:
    """The fixed-structure QP of one SCP iteration and the merit of the flow."""

    def __init__(self, world: FlowWorld, Ts0: np.ndarray, n_esc: int, n_desc: int, cfg: RefineFlowConfig):
        self.world, self.cfg = world, cfg
        self.T, self.w, self.m = len(Ts0), cfg.yaw_weight_m, cfg.constraints_per_waypoint
        yaw = np.unwrap([yaw_between(T[:3, :3], Ts0[0][:3, :3]) for T in Ts0])
        self.Q = rotations_about_z(-yaw) @ Ts0[:, :3, :3]
        self.y0 = np.c_[Ts0[:, :3, 3], self.w * yaw]
        T = self.T
        self.qp = _qp_shape(T, cfg.w_accel, cfg.w_jerk)
        self.nx, self.Hs = self.qp.nx, self.qp.Hs
        # Which waypoints are checked, and with which object margin (smaller on the descent).
        self.checked = np.ones(T, bool)
        self.checked[: max(n_esc, 1)] = False  # the given start and the escape out of contact are not enforced
        self.desc = np.arange(T - n_desc, T)
        body = world.body
        self.marg = np.tile(body.margins, (T, 1))
        # Set-down: the object and the fingers holding it may come close to the support (as in seed_path).
        self.marg[self.desc[:, None], np.flatnonzero(body.kind <= 1)[None]] = cfg.goal_clearance_m
        # Fixed: start and escape, and the descent onto the goal (module docstring).
        self.fixed = np.zeros((T, 4), bool)
        self.fixed[: max(n_esc, 1)] = True
        self.fixed[self.desc] = True
        self._memo: dict[bytes, tuple] = {}
        self._upto = self.marg + cfg.activation_m  # (T, M), the same array every query

    def poses(self, y: np.ndarray) -> np.ndarray:
        """(T, 4, 4) poses of the waypoint variables ``y`` (T, 4)."""
        out = np.zeros((self.T, 4, 4))
        out[:, 3, 3] = 1.0
        out[:, :3, :3] = rotations_about_z(y[:, 3] / self.w) @ self.Q
        out[:, :3, 3] = y[:, :3]
        return out

    def _query(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (T, M, 3), distances (T, M) and gradients (T, M, 3) at ``y``; the last two queries are
        kept, so the step after an accepted iterate reuses the merit's query, and the step after a rejected one
        the iterate's."""
        key = y.tobytes()
        if key not in self._memo:
            Ts = self.poses(y)
            Pw = self.world.body.points_at(Ts)
            # Exact distances matter up to margin + activation only (rows, violations), per point.
            d, G = self.world.scene.distances_gradients(Pw, self._upto)
            if len(self._memo) >= 2:  # the current iterate and the last trial step are what the SCP revisits
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = (Pw, d.reshape(self.T, -1), G.reshape(self.T, -1, 3))
        return self._memo[key]

    def smooth(self, y: np.ndarray) -> float:
        v = y.reshape(-1)
        return float(0.5 * v @ self.Hs @ v)

    def violations(self, y: np.ndarray) -> np.ndarray:
        """(T, M) margin minus distance of every carried point (unchecked waypoints: -inf)."""
        v = self.marg - self._query(y)[1]
        v[~self.checked] = -np.inf
        return v

    def merit(self, y: np.ndarray) -> tuple[float, float]:
        v = self.violations(y)
        return self.smooth(y) + self.cfg.penalty * float(np.maximum(v, 0).sum()), float(v.max())

    def step(self, y: np.ndarray, trust: float) -> tuple[np.ndarray, float, float]:
        """Solve the QP around ``y``: the new iterate, the model's value at ``y`` and at the new iterate.

        Only the active clearance rows (and one slack each) enter the QP: each checked waypoint's (at most
        ``m``) points closest to their margin within the activation distance, in increasing slack."""
        import casadi as ca

        T, m, w, qp, nx = self.T, self.m, self.w, self.qp, self.nx
        Pw, d, G = self._query(y)
        slack = d - self.marg
        S = np.where(self.checked[:, None] & (slack < self.cfg.activation_m), slack, np.inf)
        j = np.argsort(S, axis=1, kind="stable")[:, :m]
        on = np.isfinite(np.take_along_axis(S, j, 1))
        kk, ii = np.nonzero(on)  # row a: waypoint kk[a], its ii[a]-th closest point
        jj = j[kk, ii]
        na = len(kk)
        g = G[kk, jj]  # (na, 3)
        arm = Pw[kk, jj] - y[kk, :3]
        # d/dyaw_scaled of the distance: the gradient along z x (point - waypoint), per yaw_weight metre.
        dyaw = (g[:, 1] * arm[:, 0] - g[:, 0] * arm[:, 1]) / w
        c = np.c_[g, dyaw]  # (na, 4)
        rows = np.repeat(np.arange(na), 5)
        cols = np.c_[4 * kk[:, None] + np.arange(4), nx + np.arange(na)].ravel()
        vals = np.c_[c, np.ones(na)].ravel()
        nz = nx + na
        A = ca.DM.triplet(rows.tolist(), cols.tolist(), ca.DM(vals), na, nz)
        H = ca.DM.triplet(qp.hr, qp.hc, ca.DM(qp.hv), nz, nz)
        lba_r = self.marg[kk, jj] - d[kk, jj] + np.einsum("ai,ai->a", c, y[kk])
        hinge_at_y = float(np.maximum(0.0, -slack[kk, jj]).sum())
        lba, uba = lba_r, np.full(na, np.inf)
        lo, hi = y - trust, y + trust
        lo[self.fixed], hi[self.fixed] = self.y0[self.fixed], self.y0[self.fixed]
        lbx = np.r_[lo.reshape(-1), np.zeros(na)]
        ubx = np.r_[hi.reshape(-1), np.full(na, np.inf)]
        gq = np.r_[np.zeros(nx), np.full(na, self.cfg.penalty)]
        x0 = np.r_[y.reshape(-1), np.zeros(na)]
        solver = _conic(self.cfg.solver, T, kk.astype(np.int32), qp, H, A)
        sol = solver(h=H, g=gq, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx, x0=x0)
        z = np.asarray(sol["x"]).reshape(-1)
        if not np.all(np.isfinite(z)):
            return y, 0.0, 0.0
        y_new = np.clip(z[:nx].reshape(T, 4), lo, hi)
        model_new = self.smooth(y_new) + self.cfg.penalty * float(np.maximum(z[nx:], 0).sum())
        return y_new, self.smooth(y) + self.cfg.penalty * hinge_at_y, model_new


def _scp(prob: _Problem) -> tuple[np.ndarray, int, bool]:
    """Run the SCP; returns the best iterate that meets every constraint (else the last one), iterations, converged."""
    cfg = prob.cfg
    y = prob.y0.copy()
    f, vmax = prob.merit(y)
    best = (y.copy(), prob.smooth(y)) if vmax <= 1e-6 else None
    trust, it, converged = cfg.trust_init_m, 0, False
    while it < cfg.max_iterations and trust >= cfg.trust_min_m:
        it += 1
        y_new, model_old, model_new = prob.step(y, trust)
        predicted = model_old - model_new
        if predicted <= 1e-12 * max(1.0, abs(model_old)):
            converged = vmax <= 1e-6
            break
        f_new, v_new = prob.merit(y_new)
        ratio = (f - f_new) / predicted
        if ratio > 0.1:
            rel = (f - f_new) / max(abs(f), 1e-12)
            y, f, vmax = y_new, f_new, v_new
            if vmax <= 1e-6 and (best is None or prob.smooth(y) < best[1]):
                best = (y.copy(), prob.smooth(y))
            trust = min(trust * (2.0 if ratio > 0.75 else 1.0), cfg.trust_max_m)
            if vmax <= 1e-6 and rel < cfg.rel_tol:
                converged = True
                break
        else:
            # Shrink below the step actually taken: when the box was not what limited the step, halving it alone
            # would give the same QP solution (and the same rejection) again.
            trust = 0.5 * min(trust, float(np.abs(y_new - y).max()))
    if best is None:
        return y, it, False
    return best[0], it, converged and best[1] <= prob.smooth(y) + 1e-12


def yaw_weight(cfg: RefineFlowConfig, robot, joint_angles) -> float:
    """``cfg.yaw_weight_m``, or where None the horizontal offset of the base from the EE with the arm at
    ``joint_angles`` (J,) (None: nominal), at least 0.1 m: how far a radian of yaw moves the AM's base."""
    if cfg.yaw_weight_m is not None:
        return float(cfg.yaw_weight_m)
    return max(0.1, float(np.hypot(*T_base_ee_at(robot, joint_angles)[:2, 3])))


def refine_flow(seed: SeedPath, placement: Placement, clouds: Clouds, task: TaskInputs, cfg: RefineFlowConfig
                ) -> ObjectFlow:
    """Refine ``seed`` into the object flow (module docstring); PlanningFailed / UnsafeTrajectory on failure."""
    robot = load_robot(task.robot)
    cfg = cfg.model_copy(update={"yaw_weight_m": yaw_weight(cfg, robot, seed.joint_angles)})
    Ts0, n_esc = resample_seed(seed, cfg.n_waypoints, cfg.descent_waypoints, cfg.yaw_weight_m)
    # The scene is indexed around the seed's sweep (grown by the usual distance the SCP moves it); iterates
    # leaving it are answered exactly all the same (tasks.collision.SceneIndex).
    world = flow_world(placement, clouds, task, cfg.clearance_m, cfg.envelope, cfg.envelope_clearance_m,
                       cfg.collision_voxel_m, cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       extra_flag_m=cfg.activation_m + 0.01, region_poses=Ts0, region_grow_m=0.1, preview=False,
                       object_model=cfg.object_model, envelope_spacing_m=cfg.envelope_spacing_m,
                       joint_angles=seed.joint_angles)
    prob = _Problem(world, Ts0, n_esc, cfg.descent_waypoints, cfg)
    y, iters, converged = _scp(prob)
    Ts = prob.poses(y)
    T_goal = seed.Ts_world_obj[-1]  # the placement's goal, turned when the AM needed that (SeedPath.goal_turn_rad)
    Ts[0], Ts[-1] = placement.T_world_obj_grip, T_goal
    worst, clear = dense_check(world, Ts, prob.checked, prob.desc[0], cfg)
    if worst > cfg.dense_tol_m:
        Ts_seed = Ts0  # the seed itself was checked densely by the planner: fall back on it
        w2, c2 = dense_check(world, Ts_seed, prob.checked, prob.desc[0], cfg)
        if w2 > cfg.dense_tol_m:
            raise UnsafeTrajectory(f"refine_flow: the flow comes {worst * 100:.1f} cm inside the clearance margin "
                                   f"between waypoints and the resampled seed {w2 * 100:.1f} cm")
        Ts, worst, clear, converged, y = Ts_seed, w2, c2, False, prob.y0
    if prob.merit(y)[1] > cfg.dense_tol_m:
        raise PlanningFailed(f"refine_flow: no iterate meets the clearance constraints after {iters} iterations "
                             f"(worst {prob.merit(y)[1] * 100:.1f} cm inside the margin)")
    T_obj_ee = inv_T(placement.T_world_obj_grip) @ placement.T_world_ee
    Ts_ee = Ts @ T_obj_ee
    lim = robot.limits
    t = time_stamps(Ts_ee[:, :3, 3], y[:, 3] / cfg.yaw_weight_m, lim.max_speed_mps, lim.max_accel_mps2,
                    lim.max_yaw_rate_radps)
    P_o = transform_points(inv_T(placement.T_world_obj_grip), placement.P_obj_grip)
    P = np.einsum("kij,nj->kni", Ts[:, :3, :3], P_o) + Ts[:, None, :3, 3]
    P[0], P[-1] = placement.P_obj_grip, transform_points(T_goal @ inv_T(placement.T_world_obj_goal),
                                                          placement.P_obj_goal)
    # Near the goal the AM flies close to the scene; what the scene view did not see there (a wall above a
    # top shelf, outside the frame) the planner could not avoid: the flow is only as safe as the view.
    near = np.linalg.norm(Ts[:, :3, 3] - T_goal[:3, 3], axis=1) <= cfg.unobserved_radius_m
    unobserved = unobserved_fraction(world.body, Ts[near], task.K, task.scene_view.T_world_cam, task.scene_view.depth)
    dt = np.diff(t)
    V = np.vstack([np.zeros(3), np.diff(Ts[:, :3, 3], axis=0) / dt[:, None], np.zeros(3)])
    tau = np.r_[dt[0] / 2, 0.5 * (dt[:-1] + dt[1:]), dt[-1] / 2]
    acc = np.diff(V, axis=0) / tau[:, None]
    # The whole body along the flow: the arm at the seed's posture, the base level at that posture's offset.
    q = np.asarray(robot.arm.nominal_joint_angles if seed.joint_angles is None else seed.joint_angles, np.float64)
    yaw_b, p_b = level_base_poses(Ts_ee, T_base_ee_at(robot, q))
    Ts_base = np.tile(np.eye(4), (len(Ts), 1, 1))
    Ts_base[:, :3, :3], Ts_base[:, :3, 3] = rotations_about_z(yaw_b), p_b
    return ObjectFlow(P=P, Ts_world_obj=Ts, Ts_world_ee=Ts_ee, t=t, min_clearance_m=float(clear),
                      smoothness_cost=float(((acc ** 2).sum(axis=1) * tau).sum()), n_iterations=iters,
                      solver=cfg.solver, converged=bool(converged), flow_valid=bool(worst <= cfg.dense_tol_m),
                      n_fixed_start=n_esc, n_descent=cfg.descent_waypoints, p_seed=seed.Ts_world_obj[:, :3, 3],
                      P_world_preview=seed.P_world_preview, envelope_unobserved_fraction=unobserved,
                      Ts_world_base=Ts_base, joint_angles=np.tile(q, (len(Ts), 1)))
