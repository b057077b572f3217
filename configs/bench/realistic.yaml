# Rates near the paper's best editor (Nano Banana Pro: 88 successes, 9 incorrect placements,
# 3 hallucinations in 100). Fields are documented in tasks/bench/profiles.py.
name: realistic
n_candidates: 3
sensor:
  depth_noise_at_1m_m: 0.002
  edge_invalid_px: 1
  edge_jump_m: 0.05
  dark_invalid_below: 0.06
  dark_invalid_prob: 0.5
  specular_invalid_prob: 0.3
  random_invalid_prob: 0.005
  rgb_noise_std: 2.0
editor_scene:
  object_scale_error: 0.25
  placement_jitter_m: 0.01
  yaw_jitter_deg: 10.0
  incorrect_placement_rate: 0.09
  hallucination_rate: 0.03
  texture_change_rate: 0.3
editor_image:
  max_crop_fraction: 0.07
  max_shift_px: 4
  resize_range: [0.9, 1.1]
  aspect_jitter: 0.06
  low_res_factor: 1.0
  rgba: true
  brightness_jitter: 0.08
  colour_jitter: 0.04
  shadow_strength: 0.25
  blur_sigma_max_px: 0.8
  jpeg_quality_range: [85, 98]
mono_depth:
  kind: relative_inverse
  scale_range: [0.5, 2.0]
  shift_range: [-0.1, 0.1]
  warp_fraction: 0.03
  warp_cells: 3
  noise_fraction: 0.004
  edge_blur_px: 1.5
