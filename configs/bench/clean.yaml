# No injected failures, no sensor noise: the ceiling of the pipeline. Fields: tasks/bench/profiles.py.
name: clean
n_candidates: 1
sensor:  # a perfect depth camera: every sensor effect off (tasks/sim/sensor.py)
  depth_noise_at_1m_m: 0.0
  correlated_noise_at_1m_m: 0.0
  correlated_noise_px: 0.0
  edge_jump_m: 0.05
  flying_px: 0
  flying_prob: 0.0
  baseline_m: 0.0
  grazing_start_deg: 90.0
  grazing_full_deg: 90.0
  grazing_prob: 0.0
  dark_invalid_below: 0.0
  dark_invalid_prob: 0.0
  specular_invalid_prob: 0.0
  textureless_below: 0.0
  textureless_prob: 0.0
  random_invalid_prob: 0.0
  patch_sigma_px: 0.0
  patch_morph_px: 0
  misregistration_px: [0.0, 0.0]
  rgb_noise_std: 0.0
editor_scene:
  object_scale_error: 0.0
  placement_jitter_m: 0.0
  yaw_jitter_deg: 0.0
  incorrect_placement_rate: 0.0
  hallucination_rate: 0.0
  texture_change_rate: 0.0
editor_image:
  max_crop_fraction: 0.0
  max_shift_px: 0
  resize_range: [1.0, 1.0]
  aspect_jitter: 0.0
  low_res_factor: 1.0
  rgba: false
  brightness_jitter: 0.0
  colour_jitter: 0.0
  shadow_strength: 0.0
  blur_sigma_max_px: 0.0
  jpeg_quality_range: [100, 100]
mono_depth:
  kind: relative_inverse
  scale_range: [1.0, 1.0]
  shift_range: [0.0, 0.0]
  warp_fraction: 0.0
  warp_cells: 3
  noise_fraction: 0.0
  edge_blur_px: 0.0
