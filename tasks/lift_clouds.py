"""``lift_clouds``: the paper's three point clouds, in the world frame (section III-C).

- ``P_obj``: object-view depth inside the (eroded) object mask, less its veil (``drop_veil``: flying pixels and
  the background's depth under a misregistered outline), its holes there filled from the object's own
  depth (``fill_mask_edge``: the sensor drops the band along the object's outline), lifted with
  ``object_view.T_world_cam``, then its unseen lower part down to the stand (tasks/object_base.py);
- ``P_obj_gen``: aligned goal depth inside the (eroded) goal mask, lifted with ``scene_view.T_world_cam``
  (the goal image is registered onto the scene camera's grid); the mask first loses the thick parts at
  its outline where the goal depth is not in front of the scene depth (``drop_unchanged``: a recoloured
  support, a cast shadow: the scene's own surface, which colour alone could not tell from the object),
  then gains the parts beside it that stand well in front of the scene depth (``grow_in_front``: a part
  of the object the colour test missed);
- ``P_world``: every valid scene-depth pixel, with normals oriented towards the scene camera.

``P_obj_gen``'s points next to a nearer part of the goal image outside the mask (a can the object stands
behind) are flagged (``next_to_occluder``): the monocular depth blurs across that edge and pulls them
towards the occluder, which lifts them, so the footprint's height test can leave them out.

Each cloud is voxel-downsampled first (bounded cost, even density), then cleaned with Open3D's
statistical outlier removal; the object clouds also get radius outlier removal and keep only their
largest DBSCAN cluster (the paper's projection-outlier filtering: flying pixels at depth edges form
detached fragments, which the largest-cluster rule drops), ``P_obj`` also the clusters standing over it.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import depth_at_points, near_in_xy, points_from_depth, transform_points
from artifacts.grounding import AlignedDepth, Clouds, Masks
from artifacts.inputs import TaskInputs
from tasks.config_grounding import LiftCloudsConfig
from tasks.errors import SegmentationFailed
from tasks.object_base import base_completion
from tasks.segment_goal import drop_outline_parts

__all__ = ["lift_clouds", "goal_clouds", "drop_unchanged", "grow_in_front", "fill_depth_holes", "lift_masked",
           "next_to_occluder", "clean_object_cloud", "clean_world_cloud", "fill_mask_edge", "drop_veil"]


def _erode(mask: np.ndarray, px: int) -> np.ndarray:
    import cv2

    if px <= 0:
        return mask.astype(bool)
    k = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    return cv2.erode(mask.astype(np.uint8), k) > 0


def lift_masked(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray | None = None
                ) -> np.ndarray:
    """World points (N, 3) metres of the valid ``depth`` (H, W) pixels under ``mask`` (H, W) bool."""
    P_cam, _ = points_from_depth(depth, K, mask)
    return transform_points(T_world_cam, P_cam)


def _pcd(P: np.ndarray):
    import open3d as o3d

    pcd = o3d.geometry.PointCloud()
    pcd.points = o3d.utility.Vector3dVector(np.asarray(P, np.float64).reshape(-1, 3))
    return pcd


def clean_object_cloud(P: np.ndarray, voxel_m: float, cfg: LiftCloudsConfig, readmit: bool = False) -> np.ndarray:
    """Downsample and de-outlier an object cloud (N, 3) world metres; returns (M, 3), possibly empty.
    ``readmit`` (the object view's sensor depth): take back the boundary the filters cut (``readmit_factor``),
    and keep the DBSCAN clusters that stand over the largest one (holes cut the object apart)."""
    if len(P) == 0:
        return np.zeros((0, 3))
    pcd = voxels = _pcd(P).voxel_down_sample(voxel_m)
    if len(pcd.points) > cfg.sor_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=cfg.sor_neighbors, std_ratio=cfg.sor_std_ratio)
    if len(pcd.points) < 2:
        return np.asarray(pcd.points).copy()
    # A far or grazing view samples the surface more coarsely than the voxel grid (one pixel of a top
    # face seen at 25 degrees spans centimetres): scale the neighbourhoods by the actual point spacing,
    # or the sparse far edge of the object would be filtered away as "outliers".
    spacing = max(voxel_m, float(np.median(np.asarray(pcd.compute_nearest_neighbor_distance()))))
    pcd, _ = pcd.remove_radius_outlier(nb_points=cfg.radius_min_points, radius=cfg.radius_factor * spacing)
    if len(pcd.points) == 0:
        return np.zeros((0, 3))
    labels = np.asarray(pcd.cluster_dbscan(eps=cfg.dbscan_factor * spacing, min_points=cfg.radius_min_points))
    P_out = np.asarray(pcd.points)
    if (labels >= 0).any():
        sizes = np.bincount(labels[labels >= 0])
        keep = labels == sizes.argmax()
        if readmit:
            # The sensor's holes also cut an object in 3-D (an L-bracket's upright from its plate, a bottle's
            # cap from its body): a cluster standing over the kept part's footprint is that object's too.
            for k in np.argsort(sizes)[::-1][1:]:
                if near_in_xy(P_out[keep], P_out[labels == k], 2 * voxel_m).mean() >= 0.5:
                    keep |= labels == k
        P_out = P_out[keep]
    if readmit and cfg.readmit_factor > 0 and len(P_out):
        # The statistical filter also takes a surface's boundary (half its neighbourhood is missing there):
        # on the realistic seed-0 object views it cut 2-6 mm off a box's far edge. A dropped point within
        # about one spacing of the kept cloud is that boundary, not a detached flying pixel: taken back.
        kept = _pcd(P_out)
        d = np.asarray(voxels.compute_point_cloud_distance(kept))
        back = (d > 0) & (d <= cfg.readmit_factor * spacing)
        P_out = np.concatenate([P_out, np.asarray(voxels.points)[back]])
    return P_out.copy()


def clean_world_cloud(P: np.ndarray, camera_world: np.ndarray, cfg: LiftCloudsConfig) -> tuple[np.ndarray, np.ndarray]:
    """Downsample, de-outlier and give normals to the scene cloud; returns points (S, 3) and unit normals (S, 3).

    Args:
        P: (N, 3) world metres.
        camera_world: (3,) scene camera position, world metres: normals are turned to face it, so a
            support surface seen from above gets normals near +z.
    """
    import open3d as o3d

    pcd = _pcd(P).voxel_down_sample(cfg.world_voxel_m)
    if len(pcd.points) > cfg.sor_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=cfg.sor_neighbors, std_ratio=cfg.sor_std_ratio)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.normal_radius_factor * cfg.world_voxel_m,
                                                              max_nn=30))
    pcd.orient_normals_towards_camera_location(np.asarray(camera_world, np.float64).reshape(3, 1))
    return np.asarray(pcd.points).copy(), np.asarray(pcd.normals).copy()


def drop_veil(depth: np.ndarray, f_px: float, max_angle_deg: float) -> np.ndarray:
    """``depth`` (H, W) metres with its veil pixels set to 0 (no depth).

    A stereo sensor mixes the two sides of a depth edge into the pixels along it (flying pixels), and an
    RGB-depth misregistration puts the background's depth under the object's outline: either way two
    neighbouring pixels' points lie nearly along the camera ray, as no surface the sensor can still see does.
    Of each such pair (8-neighbours, the segment between their points within ``90 - max_angle_deg`` degrees
    of the ray: depth step > tan(max_angle_deg) * z * spacing / f) the farther pixel is dropped, the one that
    took depth from behind the edge; the object's own edge, the nearer, stays (the laser-scan shadow filter's
    rule). 0 disables."""
    out = np.where(np.isfinite(depth) & (depth > 0), depth, 0).astype(np.float32)
    if max_angle_deg <= 0:
        return out
    tan = float(np.tan(np.radians(max_angle_deg)))
    H, W = out.shape
    pad = np.pad(out, 1)
    veil = np.zeros((H, W), bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == dx == 0:
                continue
            q = pad[1 + dy:1 + dy + H, 1 + dx:1 + dx + W]
            step = tan * q * np.hypot(dx, dy) / f_px
            veil |= (q > 0) & (out - q > step)
    out[veil & (out > 0)] = 0
    return out


def fill_depth_holes(depth: np.ndarray, radius_px: int, where: np.ndarray) -> np.ndarray:
    """``depth`` (H, W) metres with its holes (0 or not finite) under ``where`` (H, W) bool set to the median
    of the valid depth in the (2 ``radius_px`` + 1)^2 window around; holes with no valid depth there stay 0."""
    from numpy.lib.stride_tricks import sliding_window_view

    valid = np.isfinite(depth) & (depth > 0)
    out = np.where(valid, depth, 0.0).astype(np.float32)
    ys, xs = np.nonzero(where & ~valid)
    if radius_px <= 0 or len(ys) == 0:
        return out
    padded = np.pad(np.where(valid, depth, np.nan).astype(np.float32), radius_px, constant_values=np.nan)
    windows = sliding_window_view(padded, (2 * radius_px + 1,) * 2)[ys, xs].reshape(len(ys), -1)
    seen = np.isfinite(windows).any(axis=1)
    out[ys[seen], xs[seen]] = np.nanmedian(windows[seen], axis=1)
    return out


def fill_mask_edge(depth: np.ndarray, mask: np.ndarray, radius_px: int, max_residual_m: float = 0.002,
                   min_neighbours: int = 6) -> np.ndarray:
    """``depth`` (H, W) metres with its holes (0 or not finite) under ``mask`` (H, W) bool filled from the
    valid depth under ``mask`` within ``radius_px``: the plane through them, extended to the hole.

    A depth sensor drops the pixels along a depth edge (the band where the object's outline meets the far
    background), so an object cloud lifted from it lacks its outline on that side: on realistic seed-0
    object views (t010, t043, t084, t095) the lifted cloud's far edge fell 5-8 mm short of the object's (a
    box's top face, seen from above), and so does every model built from it (its rectangle, hull and box).
    The mask, from colour, holds that band. Only the object's own depth is used (the window's pixels under
    ``mask``), fitted as a plane, 1/z linear in the pixel (exact for a plane under a pinhole camera). A hole
    stays 0 where fewer than ``min_neighbours`` such pixels are around, the fit is degenerate, or the pixels
    lie off their plane by more than ``max_residual_m`` RMS: a depth edge inside the mask (a tray's rim over
    its floor: which side the hole belongs to is unknown). Against samples of the true surface (realistic seed
    0), the filled points lie as near as the sensor's own: median 3.50 against 3.53 mm for the blue box,
    both set by the samples' spacing."""
    from numpy.lib.stride_tricks import sliding_window_view

    valid = np.isfinite(depth) & (depth > 0)
    out = np.where(valid, depth, 0.0).astype(np.float32)
    ys, xs = np.nonzero(mask & ~valid)
    if radius_px <= 0 or len(ys) == 0:
        return out
    k = 2 * radius_px + 1
    inv = np.pad(np.where(valid & mask, 1.0 / np.where(valid, depth, 1.0), np.nan), radius_px, constant_values=np.nan)
    w = sliding_window_view(inv, (k, k))[ys, xs].reshape(len(ys), -1)  # (M, k*k) 1/z, nan where not usable
    du, dv = np.meshgrid(np.arange(-radius_px, radius_px + 1), np.arange(-radius_px, radius_px + 1))
    A = np.stack([np.ones(k * k), du.ravel(), dv.ravel()], axis=1)  # (k*k, 3): 1/z = a + b du + c dv
    use = np.isfinite(w)
    W = use.astype(np.float64)
    AtA = np.einsum("mj,ja,jb->mab", W, A, A)
    Aty = np.einsum("mj,ja,mj->ma", W, A, np.where(use, w, 0.0))
    # Usable pixels on one line (a single row along the outline) fix no plane: their normal matrix is singular.
    ok = (use.sum(axis=1) >= min_neighbours) & (np.linalg.det(AtA) > 1e-6 * (k * k) ** 3)
    coef = np.zeros((len(ys), 3))
    coef[ok] = np.linalg.solve(AtA[ok], Aty[ok][..., None])[..., 0]
    ok &= coef[:, 0] > 0  # 1/z at the hole itself (du = dv = 0)
    z = 1.0 / np.where(use, w, 1.0)
    z_fit = 1.0 / np.maximum(coef @ A.T, 1e-9)  # (M, k*k) the plane's depth at each window pixel
    rms = np.sqrt((W * (z - z_fit) ** 2).sum(axis=1) / np.maximum(W.sum(axis=1), 1))
    ok &= rms <= max_residual_m
    out[ys[ok], xs[ok]] = 1.0 / coef[ok, 0]
    return out


def drop_unchanged(goal_mask: np.ndarray, aligned: AlignedDepth, scene_depth: np.ndarray, cfg: LiftCloudsConfig
                   ) -> np.ndarray:
    """(H, W) bool: ``goal_mask`` less the thick parts at its outline where the aligned goal depth is not in
    front of the scene depth (``unchanged_depth_m``): the scene's own surface, recoloured or shaded by the
    editor, which the colour-based segmentation could not tell from the object (a placed object hides the
    scene, so it cannot be seen behind it either). ``goal_mask`` itself when the test is
    off, the aligned depth is too far off the scene's (``unchanged_max_residual_m``) or the test would take
    too much of the mask (``unchanged_min_kept``)."""
    mask = goal_mask.astype(bool)
    if cfg.unchanged_depth_m <= 0 or aligned.residual_median_m > cfg.unchanged_max_residual_m:
        return mask
    d = aligned.depth_gen
    # A sensor's holes (a glossy can lid, the band along a depth edge) would cut the scene's surface into
    # specks too thin to drop: there the scene depth is the median of the valid depth around.
    scene_depth = fill_depth_holes(scene_depth, cfg.unchanged_fill_px, mask)
    same = (scene_depth > 0) & (d > 0) & (d > scene_depth - cfg.unchanged_depth_m)
    return drop_outline_parts(mask, same, mask & ~same, cfg.unchanged_min_radius_px, cfg.unchanged_min_kept)


def grow_in_front(goal_mask: np.ndarray, aligned: AlignedDepth, scene_depth: np.ndarray, cfg: LiftCloudsConfig
                  ) -> np.ndarray:
    """(H, W) bool: ``goal_mask`` with the parts beside it (within ``grow_front_px``) where the aligned goal
    depth stands more than ``grow_front_m`` in front of the scene depth: something placed there, which the
    colour test missed (an L-bracket's grey upright, a spray can's grey body read as shadow). Only parts that
    survive a 5 x 5 opening and touch the mask, for ``grow_front_rounds`` rounds (a long part is taken band
    by band); ``goal_mask`` itself when off or the depth is not credible."""
    import cv2

    mask = goal_mask.astype(bool)
    if cfg.grow_front_m <= 0 or aligned.residual_median_m > cfg.unchanged_max_residual_m or not mask.any():
        return mask
    d = aligned.depth_gen
    k = 2 * cfg.grow_front_px + 1
    in_front = (scene_depth > 0) & (d > 0) & (d < scene_depth - cfg.grow_front_m)
    for _ in range(cfg.grow_front_rounds):
        band = (cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8)) > 0) & ~mask
        front = cv2.morphologyEx((band & in_front).astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
        _, labels = cv2.connectedComponents(front, connectivity=8)
        touch = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        ids = np.unique(labels[touch & (labels > 0)])
        grown = np.isin(labels, ids[ids > 0])
        if not grown.any():
            break
        mask = mask | grown
    return mask


def next_to_occluder(P_gen: np.ndarray, goal_mask: np.ndarray, aligned: AlignedDepth, task: TaskInputs,
                     cfg: LiftCloudsConfig) -> np.ndarray:
    """(M,) bool: the points of ``P_gen`` (M, 3) world metres whose scene-view pixel lies within
    ``occluder_band_px`` of an occluder: a pixel outside ``goal_mask`` (H, W) whose aligned goal depth is
    nearer than the object's median depth by more than ``occluder_depth_m`` and whose point stands more
    than ``occluder_height_m`` above the object's lowest points (a can the object stands behind, not the
    support in front of it). The goal depth on both sides of the edge shares its scale error."""
    import cv2

    if cfg.occluder_band_px <= 0 or len(P_gen) == 0:
        return np.zeros(len(P_gen), bool)
    sv, K = task.scene_view, task.K
    _, z, _ = depth_at_points(P_gen, K, sv.T_world_cam, sv.depth)  # z: each point's depth in the scene camera
    nearer = ~goal_mask.astype(bool) & (aligned.depth_gen < float(np.median(z)) - cfg.occluder_depth_m)
    P_cam, uv = points_from_depth(aligned.depth_gen, K, nearer)
    high = transform_points(sv.T_world_cam, P_cam)[:, 2] > float(np.percentile(P_gen[:, 2], 1)) + cfg.occluder_height_m
    occluder = np.zeros(goal_mask.shape, np.uint8)
    occluder[uv[high, 1], uv[high, 0]] = 1
    k = 2 * cfg.occluder_band_px + 1
    band = cv2.dilate(occluder, np.ones((k, k), np.uint8)).astype(np.float32)
    inside, _, on_band = depth_at_points(P_gen, K, sv.T_world_cam, band)  # the band's value at each point
    return inside & (on_band > 0)


def goal_clouds(aligned: AlignedDepth, masks: Masks, task: TaskInputs, cfg: LiftCloudsConfig) -> dict:
    """The goal-side fields of ``Clouds``, by name: ``P_obj_gen`` and ``P_obj_gen_core`` (world, metres), the
    aligned goal depth inside the goal mask less its unchanged scene surface (``drop_unchanged``) and with
    what it missed in front (``grow_in_front``), and inside that mask eroded by ``gen_core_erode_px``;
    ``goal_mask``, that mask (H, W) bool; ``gen_occluded`` (``next_to_occluder``). ``SegmentationFailed``
    when too few points."""
    sv = task.scene_view
    goal_mask = grow_in_front(drop_unchanged(masks.goal_mask, aligned, sv.depth, cfg), aligned, sv.depth, cfg)
    gen_mask = _erode(goal_mask, cfg.gen_erode_px)
    if not gen_mask.any():  # a thin mask would vanish entirely: keep it uneroded then
        gen_mask = goal_mask
    P_gen = clean_object_cloud(lift_masked(aligned.depth_gen, task.K, sv.T_world_cam, gen_mask), cfg.obj_voxel_m, cfg)
    if len(P_gen) < cfg.min_points:
        raise SegmentationFailed(f"the goal mask holds {len(P_gen)} clean aligned-depth points "
                                 f"(need {cfg.min_points})")
    core_mask = _erode(goal_mask, cfg.gen_core_erode_px)
    P_core = clean_object_cloud(lift_masked(aligned.depth_gen, task.K, sv.T_world_cam, core_mask), cfg.obj_voxel_m, cfg)
    if len(P_core) < cfg.min_points:  # a small or thin object has no core to speak of: the whole cloud
        P_core = P_gen
    return {"P_obj_gen": P_gen, "P_obj_gen_core": P_core, "goal_mask": goal_mask,
            "gen_occluded": next_to_occluder(P_gen, goal_mask, aligned, task, cfg)}


def lift_clouds(aligned: AlignedDepth, masks: Masks, task: TaskInputs, cfg: LiftCloudsConfig) -> Clouds:
    """The three world clouds; raise ``SegmentationFailed`` when an object mask holds too few valid points."""
    ov, sv = task.object_view, task.scene_view
    obj_mask = _erode(masks.obj_mask, cfg.obj_erode_px)
    f_px = float(np.sqrt(task.K[0, 0] * task.K[1, 1]))
    obj_depth = fill_mask_edge(drop_veil(ov.depth, f_px, cfg.veil_max_angle_deg), obj_mask, cfg.obj_fill_px,
                               cfg.obj_fill_max_residual_m)
    P_obj = clean_object_cloud(lift_masked(obj_depth, task.K, ov.T_world_cam, obj_mask), cfg.obj_voxel_m, cfg,
                               readmit=True)
    if len(P_obj) < cfg.min_points:
        raise SegmentationFailed(f"the object mask holds {len(P_obj)} clean depth points in the object view "
                                 f"(need {cfg.min_points})")
    base = np.zeros((0, 3))
    if cfg.base_min_gap_m > 0:
        base = base_completion(P_obj, masks.obj_mask, ov.depth, task.K, ov.T_world_cam, cfg.obj_voxel_m,
                               cfg.base_min_gap_m)
    if aligned.space == "none":  # no goal depth: the goal side is the mask alone (tasks/support_from_mask.py)
        goal = {"P_obj_gen": np.zeros((0, 3)), "goal_mask": masks.goal_mask.astype(bool)}
    else:
        goal = goal_clouds(aligned, masks, task, cfg)
    P_world, N_world = clean_world_cloud(lift_masked(sv.depth, task.K, sv.T_world_cam), sv.T_world_cam[:3, 3], cfg)
    return Clouds(P_obj=np.concatenate([P_obj, base]), P_world=P_world, N_world=N_world, voxel_m=cfg.obj_voxel_m,
                  world_voxel_m=cfg.world_voxel_m, n_obj_base=len(base), **goal)
