"""Completing the one-sided object cloud of a round object by revolution (used by ``place_object``).

The object view sees one side of the object, so ``P_obj`` holds its front and top only. For a box that
is harmless: the top face gives the whole footprint. A round object's top is often small or absent (a
bottle's neck, an open mug), and the cloud of its side wall is an arc: on the realistic seed-0
benchmark the cyan bottle's cloud is 4.4-5.2 cm deep for a 7 cm bottle, and the centre of its bounding
rectangle lies 1.0-1.5 cm towards the object camera. Every model built on the cloud inherits that: the
box and hull outlines, the visible surface, the anchor, and the planner's object.

Many objects are round (cans, bottles, jars, mugs, bowls, tape), and for those the seen half fixes the
unseen one: each horizontal slice of the side wall is an arc of a circle about one vertical axis. So:

1. **Fit**: cut the cloud into horizontal slices (``slice_m``; world z, which is the object's up in the
   object view) and fit circles with one shared centre and a radius per slice (algebraic fit, then
   Gauss-Newton on the geometric distances). Then **refit on the wall that faces the object camera**:
   the points whose outward normal on the circle faces it, each slice weighted by its own scatter and
   each point robustly. The rest are an inner wall seen through an opening or a lid, and they pull the
   axis towards the camera and shrink the radii (realistic seed 0: the tape roll's axis 0.7 cm off and
   its 4.7 cm radius fitted 4.0, the yellow can's 0.3-0.5 cm off and 3.3 fitted 2.9-3.1; after the refit
   the axes of the tape rolls, cans, jars and mugs lie within 0.05 cm of the true ones and their wall
   slices' radii within 0.1 cm). The refit is kept only where it fits its points ``min_refit_gain`` (2)
   times better than the first fit did all of them (a box's faces do not; a bottle's first fit is
   already right).
2. **Is it round?** The fit must explain the points (median |distance to its slice's circle| at most
   ``max_residual`` of the median radius) and the points must surround the axis (``min_span_deg`` of
   the 360 degrees around it, in 10 degree bins; a side wall seen level spans a little under half a turn,
   one seen from above the whole turn, through the top). A box's corners miss a circle by about a tenth
   to a fifth of its radius; a cube's by less, so a circle must also explain the points better than
   the rectangle around them does (``min_box_over_circle``: the rectangle's residual ratio at least
   that many times the circle's). Over the 237 object clouds named below, that ratio (rectangle over
   circle) is 0.20-0.75 for the green cubes, which the residual test alone let through twice, and
   1.59-21.90 for every round object (the red mugs' handles make the 1.59).
3. **Carve**: the ring a slice implies must not lie where the object view saw something else. A ring
   point is contradicted where the camera sees past it (valid depth more than ``free_space_m`` beyond
   it), or where it falls off the object's mask and nothing nearer hides it (a ring on the support, at
   the support's own depth). A slice whose ring has more than ``max_contradicted`` of its checked points
   contradicted is left out (a square plate under a can); when that leaves fewer than half of the
   slices, the object is not round after all and nothing is added (a box whose corners a circle nearly
   fits: its rings bulge past its faces).

The rings of the kept slices, sampled about ``spacing_m`` apart, are the completion: points added to
``P_obj``, never replacing it (a mug keeps its handle). A slice's ring lies at its points' mean height, so
the lowest and the highest kept slice (where they are the cloud's end slices) are laid once more at the
cloud's lowest and highest point: the completed side spans the object's height, and its base ring is the
foot the silhouette model stands on (``place_object`` does not drop a completed cloud onto its base).

Measured by re-running ``place_object`` on stored inputs (grounding error mean, cm): realistic seed 0
(83 placements) 1.068 -> 0.973, the cyan bottle 1.49 -> 0.56, the spray can 1.01 -> 0.58, the red mug
1.65 -> 1.38. Held-out seed 1: 1.236 -> 1.150. Hard seed 0: 2.158 -> 2.137. With the end rings and the
undropped hull (and ``fit_pivot: mass``, which changes no round object): seed 0 0.946 -> 0.890 (the bowl
1.61 -> 0.74), seed 1 1.128 -> 1.062, hard 2.097 -> 2.078. With the refit on the facing wall and the
completed outline not inflated (sweeps, place_object v17): seed 0 0.7750 -> 0.7366 (over each object's
5 tasks: the tape roll 0.62 -> 0.39, the red mug 1.37 -> 1.05), seed 1 0.8285 -> 0.6960, hard 1.7480 ->
1.7846 (worse on average, but one more placement in its region).

Which clouds are completed (the 237 object clouds of the realistic seed-0 and seed-1 and the hard seed-0
sets, with lift_clouds v8's fuller clouds): every black marker, cyan bottle, lime jar, spray can, tape
roll, white bowl, yellow can and red mug; 7 of 11 purple rings and 7 of 12 traffic cones (the others' square
base contradicts the rings); no green cube (2 of 12 before the rectangle test), blue box, cereal box,
tissue box, wooden block, book, tray, L-bracket, multimeter or toy car. With lift_clouds v7's clouds: 11
of 12 red mugs, 5 of 12 cones, 1 of 12 green cubes. The refit on the facing wall changes none of these
counts.

Frames: world metres, in the object view (before the grasp), z up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from artifacts.geometry import inv_T, pixels_from_points, transform_points
from tasks.silhouette import min_area_rect

__all__ = ["Revolution", "box_residual_ratio", "fit_revolution", "revolution_rings", "view_allows"]


@dataclass(frozen=True)
class Revolution:
    """A shared-axis circle fit to the horizontal slices of an object cloud (world, z up): the axis and radii
    of the refit on the facing wall where it was kept, the roundness figures of the plain fit to all points."""

    axis_xy: np.ndarray
    """(2,) the vertical axis' x and y, metres."""
    heights: np.ndarray
    """(K,) each slice's mean point height z, metres."""
    radii: np.ndarray
    """(K,) each slice's circle radius, metres."""
    residual_ratio: float
    """Median |point distance to its slice's circle| over the median radius, of the plain fit."""
    span_deg: float
    """How much of the turn about the plain fit's axis the points cover (10 degree bins), degrees."""
    box_ratio: float
    """Median |point distance to the nearest side of their minimum-area rectangle| over the median radius:
    the same figure for a box's model (``box_residual_ratio``)."""


def _fit_circles(Q: np.ndarray, kk: np.ndarray, m: int, c0: np.ndarray | None = None, robust: bool = False,
                 sigma_floor_m: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Circles with one shared centre (2,) and a radius per slice (m,) fitted to the xy points ``Q`` (N, 2)
    of slices ``kk`` (N,): the algebraic (Kasa) fit, or ``c0`` as the start, then Gauss-Newton on the
    geometric distances (the algebraic fit favours small circles on short arcs), least squares or
    ``robust``ly weighted."""
    rows = np.arange(len(Q))
    if c0 is None:
        # |q|^2 = 2 c.q + e_k with e_k = r_k^2 - |c|^2, linear in c and e.
        A = np.zeros((len(Q), 2 + m))
        A[:, :2], A[rows, 2 + kk] = 2 * Q, 1.0
        x, *_ = np.linalg.lstsq(A, (Q**2).sum(axis=1), rcond=None)
        c = x[:2]
        r = np.sqrt(np.maximum(x[2:] + c @ c, 1e-8))
    else:
        c = np.asarray(c0, float)
        d = np.linalg.norm(Q - c, axis=1)
        r = np.bincount(kk, weights=d, minlength=m) / np.maximum(np.bincount(kk, minlength=m), 1)
    for _ in range(15):
        d = Q - c
        dist = np.linalg.norm(d, axis=1) + 1e-12
        res = dist - r[kk]
        w = np.ones(len(Q))
        if robust:
            # Each slice weighted by its own scatter (a lid's points, radii 0 to r, fit no circle and must
            # not outweigh the walls' arcs), each point robustly (Cauchy: a mug's handle is not its wall).
            sigma = np.array([np.median(np.abs(res[kk == j])) if np.any(kk == j) else 1.0 for j in range(m)])
            s_k = np.maximum(1.4826 * sigma, sigma_floor_m)[kk]
            w = 1.0 / s_k / np.sqrt(1.0 + (res / (3.0 * s_k)) ** 2)
        J = np.zeros((len(Q), 2 + m))
        J[:, :2], J[rows, 2 + kk] = -d / dist[:, None], -1.0
        step, *_ = np.linalg.lstsq(J * w[:, None], -res * w, rcond=None)
        c, r = c + step[:2], r + step[2:]
        if np.abs(step).max() < 1e-6:
            break
    return c, r


def _ratio(Q: np.ndarray, kk: np.ndarray, c: np.ndarray, r: np.ndarray) -> float:
    """Median |distance of ``Q`` (N, 2) to its slice's circle| over the median radius."""
    return float(np.median(np.abs(np.linalg.norm(Q - c, axis=1) - r[kk])) / max(np.median(np.abs(r)), 1e-9))


def box_residual_ratio(Q: np.ndarray, r: np.ndarray) -> float:
    """Median |distance of the xy points ``Q`` (N, 2) to the nearest side of their minimum-area rectangle|
    over the median of the radii ``r``: how well a vertical prism on a rectangle explains them, on the
    scale of the circle fit's ``_ratio``."""
    c, U, sides = min_area_rect(Q)
    d = np.abs(0.5 * sides - np.abs((Q - c) @ U.T)).min(axis=1)
    return float(np.median(d) / max(np.median(np.abs(r)), 1e-9))


def fit_revolution(P: np.ndarray, slice_m: float = 0.01, min_slice_points: int = 12,
                   cam_xy: np.ndarray | None = None, facing_tol_m: float = 0.005, rounds: int = 4,
                   min_refit_gain: float = 2.0, max_radius_growth: float = 1.5) -> Revolution | None:
    """Fit circles with one shared centre and a radius per horizontal slice to points ``P`` (N, 3);
    None when fewer than two slices hold ``min_slice_points`` points.

    ``cam_xy`` (2,): where the camera that saw ``P`` stands (world xy). The circles are then fitted, in
    ``rounds`` passes, to the points whose outward normal on the circle faces that camera (within
    ``facing_tol_m``): the outer wall's far half faces away, so a point there is an inner wall seen
    through an opening (a tape roll, a mug) or a top face (a can's lid). Fitted with the rest, those
    pull the axis towards the camera and shrink the radii: a tape roll's outer front arc (4.7 cm) and
    inner back arc (3.3 cm) make a 4.0 cm circle 0.7 cm nearer the camera. The refit is kept where its
    residual ratio is ``min_refit_gain`` times smaller than the first fit's and its radii at most
    ``max_radius_growth`` times the first fit's largest; ``residual_ratio`` and
    ``span_deg`` are the first fit's (the roundness test)."""
    z = P[:, 2]
    k = np.floor((z - z.min()) / slice_m).astype(int)
    counts = np.bincount(k)
    ids = np.flatnonzero(counts >= min_slice_points)
    if len(ids) < 2:
        return None
    sel = np.isin(k, ids)
    Q, kk, m = P[sel, :2], np.searchsorted(ids, k[sel]), len(ids)
    c, r = _fit_circles(Q, kk, m)
    # Whether the object is round is judged on this plain fit to all the points: a box's facing points,
    # or all its points weighted robustly, can fit a circle about as well as a mug's wall with its handle.
    residual_ratio = _ratio(Q, kk, c, r)
    ang = np.arctan2(Q[:, 1] - c[1], Q[:, 0] - c[0])
    span = 10.0 * np.count_nonzero(np.histogram(ang, bins=36, range=(-np.pi, np.pi))[0])
    use, c0, r0 = np.ones(len(Q), bool), c, r
    for _ in range(rounds if cam_xy is not None else 0):
        to_cam = np.asarray(cam_xy, float) - Q
        dist = np.maximum(np.linalg.norm(to_cam, axis=1), 1e-9)  # a point right under the camera: not facing
        facing = np.einsum("ij,ij->i", Q - c, to_cam) / dist >= -facing_tol_m
        if np.array_equal(facing, use) or np.bincount(kk[facing], minlength=m).min() < 3:
            break
        use = facing
        c, r = _fit_circles(Q[use], kk[use], m, c, robust=True)
    # Kept only where the refit's wall fits its circle much better than all the points fitted theirs, and
    # that circle is the same object's: a box's near face is almost straight, and a huge circle fits a
    # straight line with a tiny residual ratio (seed-1 t006's wooden block: radii of kilometres).
    if (use.all() or min_refit_gain * _ratio(Q[use], kk[use], c, r) > residual_ratio
            or np.abs(r).max() > max_radius_growth * np.abs(r0).max()):
        c, r = c0, r0
    heights = np.bincount(kk, weights=P[sel, 2], minlength=m) / np.bincount(kk, minlength=m)
    return Revolution(axis_xy=c, heights=heights, radii=np.abs(r), residual_ratio=residual_ratio,
                      span_deg=span, box_ratio=box_residual_ratio(Q, r0))


def _nearest_depth(depth: np.ndarray) -> np.ndarray:
    """(H, W) the nearest valid depth within one pixel of each pixel (inf where none): a ring point on the
    object's silhouette rounds onto the background's pixel as often as onto the object's."""
    import cv2

    D = np.where(depth > 0, depth, np.inf).astype(np.float32)
    return cv2.erode(D, np.ones((3, 3), np.uint8))


def view_allows(K: np.ndarray, T_world_cam: np.ndarray, depth: np.ndarray, mask: np.ndarray | None,
                free_space_m: float, max_contradicted: float, mask_grow_px: int) -> Callable[[np.ndarray], bool]:
    """The object view's test of points that a completion would add: ``allows(R)`` for points ``R`` (M, 3,
    world) is False when more than ``max_contradicted`` of the points the view checks are contradicted.

    A point is contradicted where the nearest depth around its pixel (``depth`` (H, W) metres, camera
    ``K``, ``T_world_cam``) lies more than ``free_space_m`` beyond it, or where it falls off the object's
    ``mask`` (H, W; None: not used; grown by ``mask_grow_px`` for its blurred edge) and nothing nearer
    hides it (the support under the object is at the point's own depth, so only the mask tells a ring on
    it from the real base). Points off the image or over no valid depth are not checked."""
    if mask is not None and mask_grow_px > 0:
        import cv2

        k = np.ones((2 * mask_grow_px + 1, 2 * mask_grow_px + 1), np.uint8)
        mask = cv2.dilate(mask.astype(np.uint8), k) > 0
    near, T_cam_world = _nearest_depth(depth), inv_T(np.asarray(T_world_cam, np.float64))
    H, W = near.shape

    def allows(R: np.ndarray) -> bool:
        uv, z = pixels_from_points(transform_points(T_cam_world, R), K)
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W - 0.5) & (uv[:, 1] >= 0) & (uv[:, 1] < H - 0.5)
        ij = np.round(uv[inside][:, ::-1]).astype(int)
        d, z = near[ij[:, 0], ij[:, 1]], z[inside]
        ok = np.isfinite(d)
        bad = d > z + free_space_m
        if mask is not None:
            bad |= ~mask[ij[:, 0], ij[:, 1]] & (d > z - free_space_m)
        return int((ok & bad).sum()) <= max_contradicted * int(ok.sum())

    return allows


def revolution_rings(P: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, depth: np.ndarray,
                     mask: np.ndarray | None = None, *, slice_m: float = 0.01, max_residual: float = 0.1,
                     min_span_deg: float = 120.0, free_space_m: float = 0.01, max_contradicted: float = 0.1,
                     min_box_over_circle: float = 1.0, mask_grow_px: int = 2,
                     spacing_m: float = 0.005) -> tuple[np.ndarray, Revolution | None]:
    """The completion of the object cloud ``P`` (N, 3, world, object view) as a round object: ring points
    (R, 3) for the slices whose ring the object view (camera ``K``, ``T_world_cam``; ``depth`` (H, W) and
    the object's ``mask`` (H, W), grown by ``mask_grow_px`` for its blurred edge) does not contradict, and
    the fit. (0, 3) when the cloud is not round (see the module docstring); the fit is None when there
    are too few slices to try."""
    rev = fit_revolution(P, slice_m, cam_xy=np.asarray(T_world_cam, float)[:2, 3])
    none = np.zeros((0, 3))
    if rev is None or rev.residual_ratio > max_residual or rev.span_deg < min_span_deg:
        return none, rev
    if rev.box_ratio < min_box_over_circle * rev.residual_ratio:  # a rectangle explains the points better
        return none, rev
    if rev.radii.max() > np.ptp(P[:, :2], axis=0).max():  # wider than the whole cloud: no wall of this object
        return none, rev
    allows = view_allows(K, T_world_cam, depth, mask, free_space_m, max_contradicted, mask_grow_px)
    rings, kept = [], []
    for i, (h, r) in enumerate(zip(rev.heights, rev.radii)):
        a = np.linspace(0.0, 2 * np.pi, max(12, int(np.ceil(2 * np.pi * r / spacing_m))), endpoint=False)
        R = np.c_[rev.axis_xy[0] + r * np.cos(a), rev.axis_xy[1] + r * np.sin(a), np.full(len(a), h)]
        if allows(R):
            rings.append(R)
            kept.append(i)
    # Round or not is the object's property: most slices must agree (a box's base ring may pass alone).
    if 2 * len(rings) < len(rev.radii):
        return none, rev
    # A slice's ring lies at its points' mean height: the end slices' rings are laid again at the cloud's
    # lowest and highest points, so that the completed side spans the object's whole height.
    first, last = rings[0], rings[-1]
    if kept[0] == 0:
        rings.append(np.c_[first[:, :2], np.full(len(first), P[:, 2].min())])
    if kept[-1] == len(rev.radii) - 1:
        rings.append(np.c_[last[:, :2], np.full(len(last), P[:, 2].max())])
    return np.concatenate(rings), rev
