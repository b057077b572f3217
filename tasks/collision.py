"""Collision model of the object flow: a scene distance index and the carried collision points.

The scene is the point cloud ``P_world`` (S, 3); the moving body is a set of points carried with the
object: the (downsampled) object itself and the gripper, rigid with it, and a conservative envelope of
the AM (body, rotor discs, arm links at the nominal joint angles; tasks.envelope), which follows the
level base the controller flies, not the wrist's tilt (``LevelBase``). Each moving point has its own
clearance margin, metres; a pose is free when every point is at least its margin from the scene.

Distance queries are exact Euclidean nearest-neighbour distances (open3d's batched tensor KNN),
behind a boolean "near" grid: a grid cell is flagged when it lies within a cube of half-width
``ceil((flag_radius + res * sqrt(3)) / res)`` cells of a cell holding a scene point, so a query point
in an unflagged cell is provably
farther than ``flag_radius`` from every scene point and skips the KNN. Measured on this 2-core
machine (tasks/bench/perf_flow.py): the grid lookup of 300 points costs ~20 us, a batched KNN of
300 points 0.2-0.7 ms (per-point ``KDTreeFlann`` calls from Python are slower still); most planner
states are far from the scene, so the grid + KNN hybrid is the cheapest exact check there. Two more
savings keep every answer the same: a ``region`` box of the expected queries (the index then holds only
the scene around it, the rest on demand), and per-query ``upto`` radii (a point needs an exact distance
only up to its own margin: one near grid per radius).
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import inv_T, transform_points
from tasks.envelope import am_envelope_ee
from tasks.robot import RobotConfig, T_world_ee_from_joints

ENVELOPE_SPACING_M = 0.035
"""Default spacing of the AM envelope's sample points, metres (seed_path and refine_flow configs)."""

__all__ = ["ENVELOPE_SPACING_M", "SceneIndex", "LevelBase", "CarriedBody", "voxel_downsample", "carried_body",
           "support_patch_mask", "gripper_points_ee", "unobserved_fraction"]


def voxel_downsample(P: np.ndarray, voxel_m: float, max_points: int | None = None, seed: int = 0) -> np.ndarray:
    """One point (the first, in input order) per ``voxel_m`` cell of ``P`` (N, 3); then at most ``max_points``
    chosen with a seeded RNG. Returns (M, 3), a subset of ``P``."""
    P = np.asarray(P, np.float64)
    if len(P) == 0:
        return P.reshape(0, 3)
    V = np.floor(P / voxel_m).astype(np.int64)
    V -= V.min(axis=0)
    dims = V.max(axis=0) + 1
    # One int64 key per cell: np.unique on a 1-D key is ~10x faster than on rows (axis=0), same cells; when the
    # cells are few enough for a dense table, the first index per cell by np.minimum.at is twice as fast again.
    key = (V[:, 0] * dims[1] + V[:, 1]) * dims[2] + V[:, 2]
    ncell = int(dims.prod())
    if ncell <= 16 * len(P) + 1024:
        first = np.full(ncell, len(P), np.int64)
        np.minimum.at(first, key, np.arange(len(P)))
        first = first[first < len(P)]
    else:
        _, first = np.unique(key, return_index=True)
    Q = P[np.sort(first)]
    if max_points is not None and len(Q) > max_points:
        Q = Q[np.sort(np.random.default_rng(seed).choice(len(Q), max_points, replace=False))]
    return Q


def _near_grid(P: np.ndarray, flag_radius: float, res: float) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) and boolean grid of ``res`` cells flagged within a cube of half-width
    ``ceil((flag_radius + res * sqrt(3)) / res)`` cells of a cell holding one of the points ``P`` (S, 3)."""
    r = flag_radius + res * np.sqrt(3.0)
    ncell = int(np.ceil(r / res))
    if not len(P):
        return np.zeros(3), np.zeros((1, 1, 1), bool)
    lo = P.min(axis=0) - (ncell + 1) * res
    hi = P.max(axis=0) + (ncell + 1) * res
    dims = np.ceil((hi - lo) / res).astype(np.int64) + 1
    occ = np.floor((P - lo) / res).astype(np.int64)
    near = np.zeros(dims, bool)
    near[occ[:, 0], occ[:, 1], occ[:, 2]] = True
    # Dilate by a cube of half-width ncell (it contains the ball of radius r): separable, one axis at a time,
    # and per axis in doubling steps (1, 2, 4, ...: dilating a set of reach r0 by +-s gives reach r0 + s), so
    # it costs 3 * log2(ncell) shifted ORs of the grid instead of 3 * ncell; the same cells either way.
    for ax in range(3):
        done, s = 0, 1
        while done < ncell:
            s = min(s, ncell - done)
            src = near.copy()
            a = [slice(None)] * 3
            b = [slice(None)] * 3
            a[ax], b[ax] = slice(s, None), slice(None, -s)
            near[tuple(a)] |= src[tuple(b)]
            near[tuple(b)] |= src[tuple(a)]
            done, s = done + s, 2 * s
    return lo, near


class _Exact:
    """Exact nearest neighbours (open3d tensor KNN) among points ``P`` (S, 3), with their near grids (one per
    flag radius asked for, built on first use)."""

    def __init__(self, P: np.ndarray, flag_radius: float, res: float):
        import open3d as o3d

        self._o3c = o3d.core
        self.P, self.res, self.flag_radius = P, res, flag_radius
        self.nns = None
        if len(P):
            self.nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(np.ascontiguousarray(P)))
            self.nns.knn_index()
        self.grids = {flag_radius: _near_grid(P, flag_radius, res)}

    def near_mask(self, Q: np.ndarray, radius: float | None = None) -> np.ndarray:
        radius = self.flag_radius if radius is None else radius
        if radius not in self.grids:
            self.grids[radius] = _near_grid(self.P, radius, self.res)
        lo, near = self.grids[radius]
        idx = np.floor((Q - lo) / self.res).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.array(near.shape)), axis=1)
        out = np.zeros(len(Q), bool)
        i = idx[inside]
        out[inside] = near[i[:, 0], i[:, 1], i[:, 2]]
        return out

    def nearest(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.nns is None or not len(Q):
            return np.full(len(Q), np.inf), np.zeros(len(Q), np.int64)
        idx, d2 = self.nns.knn_search(self._o3c.Tensor(np.ascontiguousarray(Q)), 1)
        return np.sqrt(d2.numpy()[:, 0]), idx.numpy()[:, 0].astype(np.int64)


class SceneIndex:
    """Exact nearest-scene-point distances of query points, with a conservative near-grid prefilter.

    With a ``region`` (lo, hi) box where the queries are expected, the KNN tree and the near grid hold only the
    scene points within ``pad = flag_radius_m + res_m`` of the box (a few percent of a room scan around one
    flow, so building them costs milliseconds instead of ~60 ms): for a query in the box every scene point within
    ``pad`` of it is among them, so its distance is exact whenever the subset's answer is at most ``pad``; other
    queries (outside the box, or farther than ``pad`` where :meth:`nearest` must be exact) go to an index of
    the whole scene, built on first use. Answers are the same as without a region.
    """

    def __init__(self, P_world: np.ndarray, N_world: np.ndarray | None = None, flag_radius_m: float = 0.1,
                 res_m: float = 0.02, region: tuple[np.ndarray, np.ndarray] | None = None):
        """``P_world`` (S, 3) world metres, ``N_world`` (S, 3) unit normals or None; queries farther than
        ``flag_radius_m`` from the scene are answered by the grid alone (grid cell ``res_m`` metres);
        ``region``: optional (lo (3,), hi (3,)) box of the expected queries, world metres."""
        self.P = np.ascontiguousarray(P_world, np.float64).reshape(-1, 3)
        self.N = None if N_world is None else np.asarray(N_world, np.float64).reshape(-1, 3)
        self.flag_radius = float(flag_radius_m)
        self.res = float(res_m)
        self.pad = self.flag_radius + self.res
        self._full: _Exact | None = None
        self._groups: tuple | None = None
        if region is None:
            self.region, self._core_ids = None, None
            self._core = self._full = _Exact(self.P, self.flag_radius, self.res)
        else:
            self.region = (np.asarray(region[0], np.float64), np.asarray(region[1], np.float64))
            sel = np.all((self.P >= self.region[0] - self.pad) & (self.P <= self.region[1] + self.pad), axis=1)
            self._core_ids = np.flatnonzero(sel)
            self._core = _Exact(self.P[self._core_ids], self.flag_radius, self.res)

    def drop_region(self) -> None:
        """Answer every query from the whole scene's index from now on (for queries spread over the scene, as an
        OMPL search's, where splitting each batch between the two indices costs more than it saves)."""
        self._core, self.region, self._core_ids = self._whole(), None, None

    def _whole(self) -> _Exact:
        if self._full is None:
            self._full = _Exact(self.P, self.flag_radius, self.res)
        return self._full

    def _in_region(self, Q: np.ndarray) -> np.ndarray | None:
        """(M,) bool: queries inside the region box; None without a region (everything is)."""
        if self.region is None:
            return None
        return np.all((Q >= self.region[0]) & (Q <= self.region[1]), axis=1)

    def _radii(self, upto) -> np.ndarray:
        """Flag radii for ``upto`` (any shape): rounded up to a whole grid cell (a few grids serve every margin),
        at most ``flag_radius_m``."""
        r = np.minimum(np.ceil(np.asarray(upto, np.float64) / self.res - 1e-9) * self.res, self.flag_radius)
        return np.round(r, 9)

    def near_mask(self, Q: np.ndarray, upto: np.ndarray | float | None = None) -> np.ndarray:
        """Bool of shape ``Q.shape[:-1]``: query points (..., 3) that may lie within ``flag_radius_m`` of the scene
        (within ``upto`` metres when given, broadcastable to ``Q.shape[:-1]``; the rest lie farther than that)."""
        Q = np.asarray(Q, np.float64)
        shape = Q.shape[:-1]
        radii = None if upto is None else self._radii(upto)
        if radii is None or radii.ndim == 0:
            return self._near_mask_r(Q.reshape(-1, 3), None if radii is None else float(radii)).reshape(shape)
        out = np.zeros(shape, bool)
        for r, m in self._radius_groups(upto, radii, shape):
            out[m] = self._near_mask_r(Q[m], r)
        return out

    def _radius_groups(self, upto, radii: np.ndarray, shape: tuple) -> list[tuple[float, np.ndarray]]:
        """(radius, bool mask of ``shape``) per distinct radius; the last grouping is kept while the caller
        passes the same ``upto`` array again (the SCP does, every iteration; it never writes to it)."""
        key = (shape, radii.shape)
        if self._groups is not None and self._groups[0] is upto and self._groups[1] == key:
            return self._groups[2]
        rb = np.broadcast_to(radii, shape)
        groups = [(float(r), rb == r) for r in np.unique(radii)]  # a few distinct radii
        self._groups = (upto, key, groups)
        return groups

    def _near_mask_r(self, Q: np.ndarray, radius: float | None) -> np.ndarray:
        inb = self._in_region(Q)
        if inb is None:
            return self._core.near_mask(Q, radius)
        out = np.zeros(len(Q), bool)
        out[inb] = self._core.near_mask(Q[inb], radius)
        if not inb.all():
            out[~inb] = self._whole().near_mask(Q[~inb], radius)
        return out

    def _nearest(self, Q: np.ndarray, exact_beyond_pad: bool) -> tuple[np.ndarray, np.ndarray]:
        inb = self._in_region(Q)
        if inb is None:
            return self._core.nearest(Q)
        d, i = np.full(len(Q), np.inf), np.zeros(len(Q), np.int64)
        m = np.flatnonzero(inb)
        if len(m):
            dm, im = self._core.nearest(Q[m])
            d[m], i[m] = dm, self._core_ids[im] if len(self._core_ids) else im
        redo = ~inb | (d > self.pad) if exact_beyond_pad else ~inb
        if redo.any():
            d[redo], i[redo] = self._whole().nearest(Q[redo])
        return d, i

    def nearest(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact nearest scene point of each query (M, 3): distances (M,) metres and indices (M,) into P_world."""
        Q = np.ascontiguousarray(Q, np.float64).reshape(-1, 3)
        if not len(self.P) or not len(Q):
            return np.full(len(Q), np.inf), np.zeros(len(Q), np.int64)
        return self._nearest(Q, True)

    def min_distance(self, Q: np.ndarray) -> float:
        """Exact smallest distance of the queries (M, 3) to the scene, metres (inf without either)."""
        Q = np.ascontiguousarray(Q, np.float64).reshape(-1, 3)
        if not len(self.P) or not len(Q):
            return float("inf")
        d = self._nearest(Q, False)[0]
        # Subset answers at most ``pad`` are exact, and a larger one means the true distance exceeds ``pad`` too.
        if d.min() <= self.pad or self.region is None:
            return float(d.min())
        return float(self.nearest(Q)[0].min())

    def distances(self, Q: np.ndarray, upto: np.ndarray | float | None = None) -> np.ndarray:
        """Distances (...) of queries (..., 3) to the scene, exact up to ``flag_radius_m`` (or up to ``upto``,
        metres, broadcastable to ``Q.shape[:-1]``, at most ``flag_radius_m``, where only that matters: fewer exact
        queries); farther points read more than that (exact, an upper bound, or ``inf``), never less than their
        true distance."""
        Q = np.asarray(Q, np.float64)
        d = np.full(Q.shape[:-1], np.inf)
        m = self.near_mask(Q, upto)
        if m.any() and len(self.P):
            d[m] = self._nearest(Q[m], False)[0]
        return d

    def distances_gradients(self, Q: np.ndarray, upto: np.ndarray | float | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Distances (M,) as :meth:`distances` and their gradients (M, 3) w.r.t. the query points (..., 3) (unit
        vectors pointing away from the nearest scene point; the scene normal where the query sits on the point),
        flattened to M rows. Far points: inf, zero gradient."""
        mask = self.near_mask(Q, upto).reshape(-1)
        Q = np.asarray(Q, np.float64).reshape(-1, 3)
        d, G = np.full(len(Q), np.inf), np.zeros((len(Q), 3))
        m = np.flatnonzero(mask)
        if len(m) and len(self.P):
            dm, im = self._nearest(Q[m], False)
            v = Q[m] - self.P[im]
            on = dm < 1e-6  # the direction is undefined on the point itself: fall back on its normal
            G[m[~on]] = v[~on] / dm[~on, None]
            if on.any():
                G[m[on]] = self.N[im[on]] if self.N is not None else np.array([0.0, 0.0, 1.0])
            d[m] = dm
        return d, G


HEADING_RATE = 1.5
"""The level base's heading turns at most this many times the object's rotation angle (it is the heading
of the base's x axis, which stays within 48 deg of horizontal while the EE points within 48 deg of down)."""


class LevelBase:
    """Where the AM's body is while the EE is at a pose: level, at the nominal arm offset, headed as the EE
    (the controller's base reference, tasks.sim.controllers.base_target_from_ee), so the body and rotors
    do not tilt with the wrist. ``T_obj_ee`` (4, 4) the grasp; ``T_base_ee`` (4, 4) the nominal arm."""

    def __init__(self, T_obj_ee: np.ndarray, T_base_ee: np.ndarray):
        self.T_obj_ee = np.asarray(T_obj_ee, np.float64)
        self.T_base_ee = np.asarray(T_base_ee, np.float64)
        self.T_ee_base = inv_T(self.T_base_ee)

    def points_at_grip(self, T_world_obj: np.ndarray, P_base: np.ndarray) -> np.ndarray:
        """(K, 3) world: base-frame points ``P_base`` (K, 3) with the object at ``T_world_obj`` (4, 4)."""
        Rz, p = self.poses(np.asarray(T_world_obj, np.float64)[None])
        return P_base @ Rz[0].T + p[0]

    def poses(self, Ts_world_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (K, 3, 3) (about z only) and positions (K, 3) of the base at object poses (K, 4, 4)."""
        T_ee = Ts_world_obj @ self.T_obj_ee
        R_b = T_ee[:, :3, :3] @ self.T_ee_base[:3, :3]
        yaw = np.arctan2(R_b[:, 1, 0], R_b[:, 0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        Rz = np.zeros((len(yaw), 3, 3))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
        return Rz, T_ee[:, :3, 3] - Rz @ self.T_base_ee[:3, 3]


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
                 envelope_spacing_m: float = ENVELOPE_SPACING_M, object_model: str = "box") -> CarriedBody:
    """The collision points carried with the object, in the object frame.

    ``object_model``: ``box`` adds the surface of the object's bounding box (minimum-area rectangle in the
    horizontal plane x its height; it stands upright in the gripper) to its one-sided cloud: the side
    the object view did not see is still the object. ``cloud``: the cloud alone.

    ``envelope``: ``full`` (gripper + AM body, rotors, arm), ``gripper`` or ``none``. The gripper's margins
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
        P_src = np.concatenate([P_src, P_box])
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
        E_ee, cover = am_envelope_ee(robot, envelope_spacing_m)
        level = LevelBase(T_obj_ee, T_world_ee_from_joints(np.eye(4), np.array(robot.arm.nominal_joint_angles), robot))
        P_base = transform_points(level.T_base_ee, E_ee)
        parts.append(transform_points(T_obj_world, level.points_at_grip(T_world_obj_grip, P_base)))
        marg.append(envelope_clearance_m + cover)
        kind.append(np.full(len(E_ee), 2, np.int8))
    return CarriedBody(np.concatenate(parts), np.concatenate(marg), np.concatenate(kind), level, P_base)


def support_patch_mask(P_world: np.ndarray, P_obj_goal: np.ndarray, normal: np.ndarray, height_m: float,
                       grow_m: float, above_tol_m: float = 0.015, below_m: float = 0.10, noise_k: float = 3.5,
                       above_cap_m: float = 0.03, N_world: np.ndarray | None = None,
                       max_tilt_deg: float = 45.0) -> np.ndarray:
    """(S,) bool: scene points of the goal's own support under the placed object, excluded from collision.

    The object must touch its support at the goal, so the support points under its footprint (in-plane
    within ``grow_m`` of the goal object's projection, and from ``below_m`` under to a tolerance over the
    support plane ``normal . p = height_m``) are not obstacles; the rest of the support still is.

    The tolerance is ``above_tol_m``, or the support's own scatter there when that is larger: the median
    height plus ``noise_k`` robust sigmas (MAD) of the points within ``above_cap_m`` of the plane, at most
    ``above_cap_m``. A noisy depth camera scatters a shelf board's points by a centimetre (sigma 0.7-0.9 cm
    on the benchmark's hard profile at 2 m), and points of the board 1.6-2.1 cm up refused goals that were
    clear; the median and MAD ignore an obstacle covering less than half the patch, so it stays one. Points
    above ``above_tol_m`` are taken only with their normals ``N_world`` (S, 3) within ``max_tilt_deg`` of the
    support's (a board's scatter faces up, a tray's low wall beside the goal does not: on the hard profile
    83-97 % of the first, 0-21 % of the second), and not at all without normals.
    """
    import open3d as o3d

    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    h = P_world @ n - height_m
    cand = np.flatnonzero((h <= max(above_tol_m, above_cap_m)) & (h >= -below_m))
    out = np.zeros(len(P_world), bool)
    if not len(cand) or not len(P_obj_goal):
        return out
    flat = lambda P: np.ascontiguousarray(P - np.outer(P @ n, n))  # noqa: E731  (project onto the plane)
    F_goal = flat(np.asarray(P_obj_goal, np.float64))
    # A candidate within grow_m of the footprint (in the plane) lies in its bounding box grown by grow_m: the
    # rest of the support (most of a table) is dropped before the KNN.
    F = flat(P_world[cand])
    cand = cand[np.all((F >= F_goal.min(axis=0) - grow_m) & (F <= F_goal.max(axis=0) + grow_m), axis=1)]
    if not len(cand):
        return out
    nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(F_goal))
    nns.knn_index()
    _, d2 = nns.knn_search(o3d.core.Tensor(flat(P_world[cand])), 1)
    cand = cand[np.sqrt(d2.numpy()[:, 0]) <= grow_m]
    hc = h[cand]
    near = hc[np.abs(hc) <= above_cap_m]
    tol = above_tol_m
    if len(near) >= 20:
        med = float(np.median(near))
        sigma = 1.4826 * float(np.median(np.abs(near - med)))
        tol = min(max(above_tol_m, med + noise_k * sigma), max(above_tol_m, above_cap_m))
    take = hc <= above_tol_m
    if tol > above_tol_m and N_world is not None:
        up = np.asarray(N_world, np.float64)[cand] @ n >= np.cos(np.radians(max_tilt_deg))
        take |= (hc <= tol) & up
    out[cand[take]] = True
    return out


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
