# A weaker editor and depth model (rates between the paper's FLUX.1 Kontext and Omni-Gen2).
# Fields: tasks/bench/profiles.py.
name: hard
n_candidates: 3
sensor:
  depth_noise_at_1m_m: 0.004
  edge_invalid_px: 2
  edge_jump_m: 0.05
  dark_invalid_below: 0.08
  dark_invalid_prob: 0.7
  specular_invalid_prob: 0.5
  random_invalid_prob: 0.01
  rgb_noise_std: 4.0
editor_scene:
  object_scale_error: 0.40
  placement_jitter_m: 0.02
  yaw_jitter_deg: 20.0
  incorrect_placement_rate: 0.15
  hallucination_rate: 0.10
  texture_change_rate: 0.6
editor_image:
  max_crop_fraction: 0.07
  max_shift_px: 8
  resize_range: [0.9, 1.1]
  aspect_jitter: 0.08
  low_res_factor: 0.6
  rgba: true
  brightness_jitter: 0.15
  colour_jitter: 0.08
  shadow_strength: 0.4
  blur_sigma_max_px: 1.5
  jpeg_quality_range: [70, 90]
mono_depth:
  kind: relative_inverse
  scale_range: [0.3, 3.0]
  shift_range: [-0.2, 0.2]
  warp_fraction: 0.08
  warp_cells: 4
  noise_fraction: 0.01
  edge_blur_px: 3.0
