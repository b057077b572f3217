# Pipeline defaults. A file given with --config holds only what it changes (e.g. `grounding: contact`).
# Every field is documented in tasks/config.py.
grounding: contact
retry:
  retries: 3
  backoff_s: 2.0
  jitter: 0.0
load_task:
  max_depth_m: 30.0
  min_valid_depth_fraction: 0.05
  principal_point_margin: 0.25
foresight:
  backend: auto
  max_attempts: 3
  qa_max_aspect_change: 0.25
  qa_min_size_fraction: 0.3
register_goal:
  features: sift
  model: homography
  max_features: 4000
  ratio: 0.75
  ransac_px: 3.0
  min_inliers: 25
  max_reproj_px: 2.5
  max_scale_change: 0.5
segment:
  plane_dist_m: 0.01
  plane_max_tilt_deg: 20.0
  plane_iterations: 300
  above_plane_m: 0.005
  max_object_height_m: 1.0
  min_area_px: 30
  grabcut_iterations: 3
  change_threshold: 25.0
  hist_bins: [30, 32]
  min_similarity: 0.35
  backproject_threshold: 0.05
estimate_depth: {backend: auto}
align_depth: {space: auto, mask_dilate_px: 15, max_fit_pixels: 20000, min_fit_pixels: 200, ransac_iterations: 300, inlier_m: 0.02, inlier_rel: 0.02, irls_iterations: 10, huber_k: 1.345, max_depth_m: 30.0, seed: 0}
lift_clouds: {obj_voxel_m: 0.005, world_voxel_m: 0.01, obj_erode_px: 0, gen_erode_px: 0, sor_neighbors: 20, sor_std_ratio: 2.0, radius_factor: 3.0, radius_min_points: 3, dbscan_factor: 3.0, normal_radius_factor: 3.0, min_points: 20}
footprint: {contact_band_m: 0.015, low_percentile: 1.0, search_xy_m: 0.04, search_dz_m: 0.04, normal_tol_deg: 25.0, plane_dist_m: 0.006, hull_margin_m: 0.0, min_support_points: 5}
place_object: {yaw: keep, anchor: rect_centre}
