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
  model_id: null
  base_url: null
  request_timeout_s: 120.0
  request_retries: 3
  retry_backoff_s: 2.0
  weights: null
  device: auto
  dtype: auto
  steps: 28
  guidance: 2.5
  seed: 0
register_goal:
  features: sift
  model: homography
  max_features: 4000
  ratio: 0.75
  ransac_px: 3.0
  min_inliers: 25
  max_reproj_px: 2.5
  max_scale_change: 0.5
  changed_grey: 40.0
  changed_window_px: 9
goal_check: {enabled: true, edge_contrast: 0.06, min_changed_share: 0.35, min_changed_edge_cm: 60.0,
  min_new_edge_cm: 75.0, large_changed_edge_cm: 200.0, object_band: 0.3, shadow_reach: 4.0, min_object_similarity: 0.2,
  min_object_changed_share: 0.2}
segment:
  plane_dist_m: 0.01
  plane_max_tilt_deg: 20.0
  plane_parallel_deg: 3.0
  plane_iterations: 300
  plane_refits: 5
  above_plane_m: 0.005
  max_object_height_m: 0.35
  max_object_extent_m: 0.40
  max_planes: 4
  hole_join_m: 0.02
  min_area_px: 30
  thin_above_m: 0.002
  thin_noise_factor: 4.0
  grabcut_iterations: 3
  change_threshold: 25.0
  change_min_threshold: 8.0
  change_noise_factor: 5.0
  palette_size: 8
  lightness_weight: 0.4
  colour_tau: 16.0
  min_similarity: 0.3
  grabcut_goal_iterations: 4
  max_growth: 2.0
  kept_texture_ncc: 0.85
  kept_texture_min_radius_px: 4.5
  merge_near_px: 3
  merge_max_area: 1.5
  backend: weightfree
  sam_weights: null
  sam_device: auto
  sam_points: 3
estimate_depth: {backend: auto, weights: null, variant: relative, device: auto, reference_focal_px: null}
align_depth: {space: auto, mask_dilate_px: 15, max_fit_pixels: 20000, min_fit_pixels: 200, ransac_iterations: 300, inlier_m: 0.02, inlier_rel: 0.02, irls_iterations: 10, huber_k: 1.345, max_depth_m: 30.0, seed: 0, local_ring_px: 20, min_local_pixels: 50}
lift_clouds: {base_min_gap_m: 0.015, obj_voxel_m: 0.005, world_voxel_m: 0.01, obj_erode_px: 0, veil_max_angle_deg: 75.0, obj_fill_px: 3, obj_fill_max_residual_m: 0.002,
  gen_erode_px: 0, gen_core_erode_px: 2, readmit_factor: 1.2,
  unchanged_depth_m: 0.015, unchanged_min_radius_px: 4.5, unchanged_min_kept: 0.6, unchanged_max_residual_m: 0.035,
  sor_neighbors: 20, sor_std_ratio: 2.0, radius_factor: 3.0, radius_min_points: 3, dbscan_factor: 3.0, normal_radius_factor: 3.0, min_points: 20,
  unchanged_fill_px: 3, grow_front_m: 0.05, grow_front_px: 15, grow_front_rounds: 3,
  occluder_band_px: 6, occluder_depth_m: 0.03, occluder_height_m: 0.02}
footprint: {contact_band_m: 0.015, low_percentile: 1.0, search_xy_m: 0.04, search_dz_m: 0.04, normal_tol_deg: 25.0, plane_dist_m: 0.006, min_tilted_support_points: 20, hull_margin_m: 0.0, min_support_points: 5,
  max_depth_rescale: 1.25, rescale_keep_fraction: 0.5, grazing_view_deg: 10.0, occlusion_probe_m: 0.03,
  occlusion_margin_m: 0.03, occluded_search_xy_m: 0.15, occluded_drop_m: 0.2, occluder_min_kept: 0.25,
  low_top_tol_m: 0.01, low_top_min_share: 0.8, low_top_cell_m: 0.01, height_ratio_range: [0.3, 1.6]}
place_object: {yaw: keep, anchor: rect_centre, refine: visible+silhouette, silhouette_model: hull, complete: revolve+mirror,
  revolve_slice_m: 0.01, revolve_max_residual: 0.1, revolve_min_span_deg: 120.0, revolve_min_box_over_circle: 1.0,
  revolve_free_space_m: 0.01, revolve_max_contradicted: 0.1, fit_pivot: mass, fit_pivot_min_offset_m: 0.012,
  visible_model: auto, visible_hull_max_fill: 0.8,
  silhouette_weight_across: 0.9, silhouette_weight_along: 0.0, silhouette_search_m: 0.08, min_silhouette_iou: 0.25,
  self_check: refuse, min_outline_iou: 0.15, max_mask_scale: 2.0, max_unexplained_part: 0.75, max_base_offset_m: 0.2,
  silhouette_scales: [0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25],
  silhouette_yaws_deg: [-90.0, -80.0, -70.0, -60.0, -50.0, -40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 40.0,
    50.0, 60.0, 70.0, 80.0, 90.0], visible_refit: true,
  silhouette_along_huber_m: 0.025, level: true}
seed_path: {planner: RRTConnect, state_space: xyz_yaw, try_straight_line: true, max_iterations: 400,
  time_limit_s: 30.0, simplify_iterations: 20, simplify_time_s: 2.0, seed: 0, clearance_m: 0.02, goal_clearance_m: 0.005, envelope: full,
  envelope_clearance_m: 0.03, envelope_spacing_m: 0.035, object_model: box, collision_voxel_m: 0.015,
  max_collision_points: 256, descent_height_m: 0.1, descent_poses: 6, support_grow_m: 0.03, check_resolution_m: 0.01,
  yaw_weight_m: 0.1, yaw_margin_rad: 0.8, bounds_margin_m: 0.6, start_recovery: true,
  start_escape_m: 0.15, grid_res_m: 0.02, goal_preferred_clearance_m: 0.012, goal_nudge_max_m: 0.015,
  goal_yaw_search_deg: [15, -15, 30, -30, 45, -45, 60, -60, 90, -90, 135, -135, 180]}
refine_flow: {n_waypoints: 64, descent_waypoints: 8, max_iterations: 15, solver: piqp,
  clearance_m: 0.02, goal_clearance_m: 0.005, envelope: full, envelope_clearance_m: 0.03, envelope_spacing_m: 0.035,
  object_model: box, collision_voxel_m: 0.015, max_collision_points: 256, support_grow_m: 0.03, grid_res_m: 0.02,
  activation_m: 0.04, constraints_per_waypoint: 12, w_accel: 1.0, w_jerk: 0.0001,
  penalty: 100.0, yaw_weight_m: null, trust_init_m: 0.03, trust_min_m: 0.0001, trust_max_m: 0.2,
  rel_tol: 0.001, dense_step_m: 0.005, dense_tol_m: 0.002, unobserved_radius_m: 0.3}
execute:
  target: sim
  model: {link_mass_kg: 0.06, wrist_mass_kg: 0.05, finger_mass_kg: 0.02, joint_kp: 120.0,
    joint_kv: 2.0, joint_torque_nm: 4.0, finger_kp: 400.0, finger_force_n: 8.0, finger_friction: 1.5,
    grip: contact, rotor_tau_s: 0.03, camera_pitch_deg: 20.0}
  controller:
    kx: [40.0, 40.0, 40.0]
    kv: [20.0, 20.0, 20.0]
    ki: 15.0
    ki_max_n: 6.0
    kR: [15.0, 15.0, 2.0]
    kW: [2.4, 2.4, 0.8]
    kiR: 10.0
    kiR_max_nm: 3.0
    max_tilt_rad: 0.5
    max_yaw_err_rad: 0.2
    ik_damping: 0.03
    ik_rot_weight: 0.15
    ik_iters: 4
    arm_ki: 4.0
    ik_limit_margin_rad: 0.02
  realism: {enabled: true, seed: 0, pos_sigma_m: 0.001, att_sigma_rad: 0.003, vel_sigma_mps: 0.005,
    gyro_sigma_radps: 0.02, thrust_noise_frac: 0.02, wind_sigma_n: 0.1, wind_tau_s: 2.0}
  flight:
    control_hz: 250.0
    arm_hz: 50.0
    arm_ramp: true
    yaw_rate_feedforward: true
    telemetry_hz: 50.0
    settle_min_s: 1.5
    settle_max_s: 5.0
    settle_tol_m: 0.01
    hold_s: 0.6
    open_s: 0.4
    release_open_m: 0.03
    release_clearance_m: 0.003
    retreat_m: 0.15
    after_release_s: 2.5
    max_tilt_rad: 1.0
    max_error_m: 1.0
    video: full  # full (MP4 + keyframes) | keyframes | none; aeroplace sweep renders keyframes unless told
    video_fps: 10.0
    video_size: [320, 240]
  mcap: true
  release_tol_m: 0.05
vehicle:
  local_frame: {origin_world_m: [0.0, 0.0, 0.0], north_heading_rad: 0.0}
  system_id: 245
  component_id: 191
  heartbeat_hz: 1.0
  connect_timeout_s: 10.0
  setpoint_hz: 30.0
  arm_hz: 15.0
  pre_offboard_s: 1.5
  command_timeout_s: 0.5
  command_retries: 4
  mode_confirm_s: 5.0
  speed_factor: 1.0
  safety:
    geofence_min_m: [-20.0, -20.0, 0.2]
    geofence_max_m: [20.0, 20.0, 6.0]
    max_speed_mps: 1.0
    max_accel_mps2: 2.0
    max_yaw_rate_radps: 1.2
    min_clearance_m: 0.0
    max_start_offset_m: 0.15
    min_battery_frac: 0.3
    max_tracking_error_m: 0.25
    link_timeout_s: 0.5
    heartbeat_timeout_s: 5.0
    min_setpoint_hz: 20.0
    rate_window_s: 1.0
    on_violation: hold
