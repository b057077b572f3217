"""``refine_flow``: TrajOpt-style sequential convex refinement of the seed path into the object flow.

Variables: T waypoints of the object position and yaw, ``y_k = (p_k, w * yaw_k)`` (yaw scaled by
``yaw_weight_m`` so everything is metres); the rotation is ``Rz(yaw_k) @ Q_k`` with ``Q_k`` the seed's
orientation less its yaw, so a full SE(3) seed keeps its tilt. Each iteration solves one sparse QP
(CasADi ``conic``, OSQP by default) of fixed structure:

- cost: squared accelerations and jerks of ``y`` over a unit-time path, plus ``penalty`` times the
  slack of each clearance row (exact l1 penalty: the QP is always feasible);
- clearance rows: for every waypoint, its ``constraints_per_waypoint`` carried points closest to
  their margin, linearised ``d + grad d . J (y - y_bar) + s >= margin`` (distance and gradient from
  the nearest scene point, tasks.collision.SceneIndex);
- equalities: start (and start escape) and goal fixed; descent waypoints on the line along the
  support normal above the goal with the goal's yaw;
- a box trust region around the current iterate, grown / shrunk on the ratio of the true merit
  decrease to the QP's predicted one.

The speed and acceleration limits of the AM (robot ``limits``, end-effector speed, acceleration and
yaw rate) are met exactly by the time parameterisation (``time_stamps``), not by the QP.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.flow import ObjectFlow, SeedPath
from artifacts.geometry import inv_T, make_T, transform_points
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import TaskInputs
from tasks.config_io import Section
from tasks.errors import PlanningFailed, UnsafeTrajectory
from tasks.robot import load_robot
from tasks.seed_path import FlowWorld, Rz, flow_world, interp_poses, slerp, yaw_between

__all__ = ["RefineFlowConfig", "refine_flow", "resample_seed", "time_stamps", "dense_check"]


class RefineFlowConfig(Section):
    n_waypoints: int = Field(64, ge=8)
    """Waypoints T of the flow."""
    descent_waypoints: int = Field(8, ge=2)
    """Final waypoints on the descent line above the goal (pre-goal and goal included)."""
    max_iterations: int = Field(15, ge=1)
    """Sequential convex iterations at most."""
    solver: Literal["osqp", "qpoases", "ipopt"] = "osqp"
    """QP solver behind casadi.conic (ipopt through casadi's nlpsol QP wrapper)."""
    clearance_m: float = Field(0.02, ge=0)
    """Object points' clearance, metres (at most seed_path's, so the seed is feasible)."""
    goal_clearance_m: float = Field(0.005, ge=0)
    """Object points' clearance on the descent, metres."""
    envelope: Literal["full", "gripper", "none"] = "full"
    """Carried collision model besides the object (as seed_path's)."""
    envelope_clearance_m: float = Field(0.03, ge=0)
    """Gripper and AM envelope clearance, metres (as seed_path's)."""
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
    yaw_weight_m: float = Field(0.1, gt=0)
    """Metres per radian of yaw in the cost and the trust region."""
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
    seg = [np.linalg.norm(b[:3, 3] - a[:3, 3]) + w * np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2,
                                                                        -1, 1)) for a, b in zip(Ts[:-1], Ts[1:])]
    s = np.r_[0.0, np.cumsum(seg)]
    out = np.empty((n, 4, 4))
    for i, si in enumerate(np.linspace(0, s[-1], n)):
        k = min(int(np.searchsorted(s, si, side="right")) - 1, len(Ts) - 2)
        f = 0.0 if s[k + 1] - s[k] < 1e-12 else (si - s[k]) / (s[k + 1] - s[k])
        out[i] = make_T(slerp(Ts[k][:3, :3], Ts[k + 1][:3, :3], f), (1 - f) * Ts[k][:3, 3] + f * Ts[k + 1][:3, 3])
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


class _Problem:
    """The fixed-structure QP of one SCP iteration and the merit of the flow."""

    def __init__(self, world: FlowWorld, Ts0: np.ndarray, n_esc: int, n_desc: int, cfg: RefineFlowConfig):
        import casadi as ca

        self.ca, self.world, self.cfg = ca, world, cfg
        self.T, self.w, self.m = len(Ts0), cfg.yaw_weight_m, cfg.constraints_per_waypoint
        yaw = np.unwrap([yaw_between(T[:3, :3], Ts0[0][:3, :3]) for T in Ts0])
        self.Q = np.stack([Rz(-a) @ T[:3, :3] for a, T in zip(yaw, Ts0)])
        self.y0 = np.c_[Ts0[:, :3, 3], self.w * yaw]
        T, m = self.T, self.m
        self.nx, self.nr = 4 * T, T * m
        # Which waypoints are checked, and with which object margin (smaller on the descent).
        self.checked = np.ones(T, bool)
        self.checked[: max(n_esc, 1)] = False  # the given start and the escape out of contact are not enforced
        self.desc = np.arange(T - n_desc, T)
        body = world.body
        self.marg = np.tile(body.margins, (T, 1))
        # Set-down: the object and the fingers holding it may come close to the support (as in seed_path).
        self.marg[self.desc[:, None], np.flatnonzero(body.kind <= 1)[None]] = cfg.goal_clearance_m
        # Fixed coordinates: start, escape, goal fully; descent yaw.
        self.fixed = np.zeros((T, 4), bool)
        self.fixed[: max(n_esc, 1)] = True
        self.fixed[-1] = True
        self.fixed[self.desc, 3] = True
        # Smoothness over the unit-time path (accel D2 / h^2, jerk D3 / h^3, integrated with step h), divided by
        # T^3 so the Hessian stays O(1) and OSQP well conditioned whatever T is; ``penalty`` is relative to it.
        h = 1.0 / (T - 1)
        D2, D3 = np.diff(np.eye(T), 2, axis=0), np.diff(np.eye(T), 3, axis=0)
        Hs = 2 * (cfg.w_accel * D2.T @ D2 / h ** 3 + cfg.w_jerk * D3.T @ D3 / h ** 5) / (T - 1) ** 3
        self.Hs = np.kron(Hs, np.eye(4))
        hr, hc = np.nonzero(self.Hs)
        self.H = ca.DM.triplet(hr.tolist(), hc.tolist(), ca.DM(self.Hs[hr, hc]), self.nx + self.nr, self.nx + self.nr)
        # Descent-line rows: two in-plane directions of the support normal, per free descent waypoint.
        nrm = world.normal
        ref = np.array([1.0, 0, 0]) if abs(nrm[0]) < 0.9 else np.array([0, 1.0, 0])
        e1 = np.cross(nrm, ref)
        e1 /= np.linalg.norm(e1)
        self.E = np.stack([e1, np.cross(nrm, e1)])
        rows, cols = [], []
        for r in range(self.nr):
            k = r // m
            rows += [r] * 5
            cols += [4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3, self.nx + r]
        self.dk = [k for k in self.desc[:-1]]
        for i, k in enumerate(self.dk):
            for j in range(2):
                rows += [self.nr + 2 * i + j] * 3
                cols += [4 * k, 4 * k + 1, 4 * k + 2]
        self.rows, self.cols, self.na = rows, cols, self.nr + 2 * len(self.dk)
        A = ca.DM.triplet(rows, cols, ca.DM(np.ones(len(rows))), self.na, self.nx + self.nr)
        opts = {"osqp": {"opts": {"osqp": {"verbose": False, "eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 4000,
                                           "polishing": True}, "error_on_fail": False}, "plugin": "osqp"},
                "qpoases": {"opts": {"printLevel": "none", "error_on_fail": False}, "plugin": "qpoases"},
                "ipopt": {"opts": {"nlpsol": "ipopt", "error_on_fail": False, "nlpsol_options": {
                    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}}, "plugin": "nlpsol"}}[cfg.solver]
        self.solver = ca.conic("S", opts["plugin"], {"h": self.H.sparsity(), "a": A.sparsity()}, opts["opts"])
        self.p_goal = self.y0[-1, :3]

    def poses(self, y: np.ndarray) -> np.ndarray:
        """(T, 4, 4) poses of the waypoint variables ``y`` (T, 4)."""
        out = np.zeros((self.T, 4, 4))
        out[:, 3, 3] = 1.0
        for k in range(self.T):
            out[k, :3, :3] = Rz(y[k, 3] / self.w) @ self.Q[k]
        out[:, :3, 3] = y[:, :3]
        return out

    def smooth(self, y: np.ndarray) -> float:
        v = y.reshape(-1)
        return float(0.5 * v @ self.Hs @ v)

    def violations(self, y: np.ndarray) -> np.ndarray:
        """(T, M) margin minus distance of every carried point (unchecked waypoints: -inf)."""
        Ts = self.poses(y)
        Pw = np.einsum("kij,mj->kmi", Ts[:, :3, :3], self.world.body.P_obj) + Ts[:, None, :3, 3]
        d = self.world.scene.distances(Pw.reshape(-1, 3)).reshape(self.T, -1)
        v = self.marg - d
        v[~self.checked] = -np.inf
        return v

    def merit(self, y: np.ndarray) -> tuple[float, float]:
        v = self.violations(y)
        return self.smooth(y) + self.cfg.penalty * float(np.maximum(v, 0).sum()), float(v.max())

    def step(self, y: np.ndarray, trust: float) -> tuple[np.ndarray, float, float]:
        """Solve the QP around ``y``: the new iterate, the model's value at ``y`` and at the new iterate."""
        ca, T, m, w = self.ca, self.T, self.m, self.w
        Ts = self.poses(y)
        Pw = np.einsum("kij,mj->kmi", Ts[:, :3, :3], self.world.body.P_obj) + Ts[:, None, :3, 3]
        d, G = self.world.scene.distances_gradients(Pw.reshape(-1, 3))
        d, G = d.reshape(T, -1), G.reshape(T, -1, 3)
        slack = d - self.marg
        vals = np.zeros(len(self.rows))
        lba, uba = np.full(self.na, -np.inf), np.full(self.na, np.inf)
        hinge_at_y = 0.0
        for k in np.flatnonzero(self.checked):
            cand = np.flatnonzero(slack[k] < self.cfg.activation_m)
            if not len(cand):
                continue
            cand = cand[np.argsort(slack[k, cand])[:m]]
            for i, j in enumerate(cand):
                r = k * m + i
                g = G[k, j]
                dyaw = g @ np.cross([0.0, 0.0, 1.0], Pw[k, j] - y[k, :3]) / w
                c = np.r_[g, dyaw]
                vals[5 * r: 5 * r + 5] = np.r_[c, 1.0]
                lba[r] = self.marg[k, j] - d[k, j] + c @ y[k]
                hinge_at_y += max(0.0, -slack[k, j])
        base = 5 * self.nr
        for i in range(len(self.dk)):
            for j in range(2):
                vals[base + 6 * i + 3 * j: base + 6 * i + 3 * j + 3] = self.E[j]
                lba[self.nr + 2 * i + j] = uba[self.nr + 2 * i + j] = self.E[j] @ self.p_goal
        A = ca.DM.triplet(self.rows, self.cols, ca.DM(vals), self.na, self.nx + self.nr)
        lo, hi = y - trust, y + trust
        lo[self.fixed], hi[self.fixed] = self.y0[self.fixed], self.y0[self.fixed]
        lbx = np.r_[lo.reshape(-1), np.zeros(self.nr)]
        ubx = np.r_[hi.reshape(-1), np.full(self.nr, np.inf)]
        g = np.r_[np.zeros(self.nx), np.full(self.nr, self.cfg.penalty)]
        x0 = np.r_[y.reshape(-1), np.zeros(self.nr)]
        sol = self.solver(h=self.H, g=g, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx, x0=x0)
        z = np.asarray(sol["x"]).reshape(-1)
        if not np.all(np.isfinite(z)):
            return y, 0.0, 0.0
        y_new = np.clip(z[: self.nx].reshape(T, 4), lo, hi)
        model_new = self.smooth(y_new) + self.cfg.penalty * float(np.maximum(z[self.nx:], 0).sum())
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
            trust *= 0.5
    if best is None:
        return y, it, False
    return best[0], it, converged and best[1] <= prob.smooth(y) + 1e-12


def time_stamps(P_ee: np.ndarray, yaw: np.ndarray, v_max: float, a_max: float, w_max: float) -> np.ndarray:
    """(T,) seconds along the waypoints ``P_ee`` (T, 3) metres with yaw (T,) rad, from rest to rest.

    Trapezoidal along arc length (forward/backward passes ``v^2 <= v0^2 + 2 a ds``, corner speeds
    ``<= sqrt(a / curvature)``, segment times at least ``|dyaw| / w_max``), then one uniform slow-down so the
    finite-difference vector acceleration (segment-midpoint velocities, rest at both ends) is <= ``a_max``.
    """
    dP = np.diff(P_ee, axis=0)
    ds = np.linalg.norm(dP, axis=1)
    n = len(P_ee)
    vlim = np.full(n, v_max)
    vlim[[0, -1]] = 0.0
    u = dP / np.maximum(ds, 1e-12)[:, None]
    for k in range(1, n - 1):
        theta = np.arccos(np.clip(u[k - 1] @ u[k], -1, 1)) if ds[k - 1] > 1e-9 and ds[k] > 1e-9 else 0.0
        kappa = theta / max(0.5 * (ds[k - 1] + ds[k]), 1e-9)
        if kappa > 1e-9:
            vlim[k] = min(vlim[k], np.sqrt(a_max / kappa))
    v = vlim.copy()
    for k in range(n - 1):
        v[k + 1] = min(v[k + 1], np.sqrt(v[k] ** 2 + 2 * a_max * ds[k]))
    for k in range(n - 2, -1, -1):
        v[k] = min(v[k], np.sqrt(v[k + 1] ** 2 + 2 * a_max * ds[k]))
    dt = 2 * ds / np.maximum(v[:-1] + v[1:], 1e-9)
    dt = np.maximum(dt, np.abs(np.diff(yaw)) / w_max)
    dt = np.maximum(dt, 1e-3)  # a zero-length, zero-yaw segment still takes a tick
    V = np.vstack([np.zeros(3), dP / dt[:, None], np.zeros(3)])
    tau = np.r_[dt[0] / 2, 0.5 * (dt[:-1] + dt[1:]), dt[-1] / 2]
    a = np.linalg.norm(np.diff(V, axis=0), axis=1) / tau
    scale = max(1.0, np.sqrt(a.max() / a_max) * (1 + 1e-9), (np.linalg.norm(V, axis=1).max() / v_max) * (1 + 1e-9))
    return np.r_[0.0, np.cumsum(dt * scale)]


def dense_check(world: FlowWorld, Ts: np.ndarray, checked: np.ndarray, marg_desc_from: int, cfg: RefineFlowConfig
                ) -> tuple[float, float]:
    """Worst margin violation (metres) and smallest object clearance over poses densely interpolated between
    waypoints ``Ts`` (T, 4, 4); segment k is checked when ``checked[k + 1]``; object margin ``goal_clearance_m``
    from waypoint ``marg_desc_from`` on."""
    obj = world.body.kind == 0
    poses, desc = [], []
    for k in range(len(Ts) - 1):
        if not checked[k + 1]:
            continue
        a, b = Ts[k], Ts[k + 1]
        ang = np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1))
        n = int(np.ceil((np.linalg.norm(b[:3, 3] - a[:3, 3]) + cfg.yaw_weight_m * ang) / cfg.dense_step_m)) + 1
        poses.append(interp_poses(a, b, max(n, 2))[1:])
        desc += [k + 1 >= marg_desc_from] * (max(n, 2) - 1)
    if not poses:
        return -np.inf, np.inf
    Tp = np.concatenate(poses)
    # One batched query for every interpolated pose (the scene index is fastest on large batches).
    Pw = np.einsum("kij,mj->kmi", Tp[:, :3, :3], world.body.P_obj) + Tp[:, None, :3, 3]
    d = world.scene.distances(Pw.reshape(-1, 3)).reshape(len(Tp), -1)
    marg = np.tile(world.body.margins, (len(Tp), 1))
    marg[np.ix_(np.asarray(desc, bool), world.body.kind <= 1)] = cfg.goal_clearance_m  # set-down, as in seed_path
    worst = float((marg - d).max())
    clear = float(world.scene.nearest(Pw[:, obj].reshape(-1, 3))[0].min())
    return worst, clear


def refine_flow(seed: SeedPath, placement: Placement, clouds: Clouds, task: TaskInputs, cfg: RefineFlowConfig
                ) -> ObjectFlow:
    """Refine ``seed`` into the object flow (module docstring); PlanningFailed / UnsafeTrajectory on failure."""
    world = flow_world(placement, clouds, task, cfg.clearance_m, cfg.envelope, cfg.envelope_clearance_m,
                       cfg.collision_voxel_m, cfg.max_collision_points, cfg.support_grow_m, cfg.grid_res_m,
                       extra_flag_m=cfg.activation_m + 0.01)
    Ts0, n_esc = resample_seed(seed, cfg.n_waypoints, cfg.descent_waypoints, cfg.yaw_weight_m)
    prob = _Problem(world, Ts0, n_esc, cfg.descent_waypoints, cfg)
    y, iters, converged = _scp(prob)
    Ts = prob.poses(y)
    Ts[0], Ts[-1] = placement.T_world_obj_grip, placement.T_world_obj_goal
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
    lim = load_robot(task.robot).limits
    t = time_stamps(Ts_ee[:, :3, 3], y[:, 3] / cfg.yaw_weight_m, lim.max_speed_mps, lim.max_accel_mps2,
                    lim.max_yaw_rate_radps)
    P_o = transform_points(inv_T(placement.T_world_obj_grip), placement.P_obj_grip)
    P = np.einsum("kij,nj->kni", Ts[:, :3, :3], P_o) + Ts[:, None, :3, 3]
    P[0], P[-1] = placement.P_obj_grip, placement.P_obj_goal
    dt = np.diff(t)
    V = np.vstack([np.zeros(3), np.diff(Ts[:, :3, 3], axis=0) / dt[:, None], np.zeros(3)])
    tau = np.r_[dt[0] / 2, 0.5 * (dt[:-1] + dt[1:]), dt[-1] / 2]
    acc = np.diff(V, axis=0) / tau[:, None]
    return ObjectFlow(P=P, Ts_world_obj=Ts, Ts_world_ee=Ts_ee, t=t, min_clearance_m=float(clear),
                      smoothness_cost=float(((acc ** 2).sum(axis=1) * tau).sum()), n_iterations=iters,
                      solver=cfg.solver, converged=bool(converged), flow_valid=bool(worst <= cfg.dense_tol_m),
                      n_fixed_start=n_esc, n_descent=cfg.descent_waypoints, p_seed=seed.Ts_world_obj[:, :3, 3],
                      P_world_preview=seed.P_world_preview)
