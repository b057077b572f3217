"""Collision model of the object flow, the scene side: a scene distance index and the goal's support patch.

The scene is the point cloud ``P_world`` (S, 3); the moving body is a set of points carried with the
object (tasks.carried), each with its own clearance margin, metres; a pose is free when every point is
at least its margin from the scene.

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

__all__ = ["SceneIndex", "voxel_downsample", "support_patch_mask"]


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
