# A weaker editor and depth model (rates between the paper's FLUX.1 Kontext and Omni-Gen2).
# Fields: tasks/bench/profiles.py.
name: hard
n_candidates: 3
sensor:
  # A ZED Mini-like passive stereo camera (model: tasks/sim/sensor.py). Datasheet-level estimates, not a
  # calibration of a real unit. Our camera: 640x480, fovy 55 deg, f = 461 px.
  # Noise: white + correlated = 4.5 mm RMS at 1 m, i.e. ~0.13 px disparity error with B = 63 mm; 40 mm at
  # 3 m (1.3 %; ZED datasheets quote < 1 % up to 3 m in good conditions).
  depth_noise_at_1m_m: 0.004
  correlated_noise_at_1m_m: 0.002
  correlated_noise_px: 8.0
  edge_jump_m: 0.05
  flying_px: 2  # wider aggregation windows smear edges more
  flying_prob: 0.6
  # ZED Mini baseline 63 mm (datasheet). A ZED 2 (120 mm) doubles the shadows: ~14 % of object-view pixels
  # from shadow alone in our views, too many next to the other causes.
  baseline_m: 0.063
  grazing_start_deg: 68.0
  grazing_full_deg: 82.0
  grazing_prob: 1.0
  dark_invalid_below: 0.10
  dark_invalid_prob: 0.6
  specular_invalid_prob: 0.6
  textureless_below: 0.01  # no projector: plain walls and floors fail more often
  textureless_prob: 0.18
  random_invalid_prob: 0.02
  patch_sigma_px: 9.0
  patch_morph_px: 5
  misregistration_px: [0.5, 2.0]  # a looser depth-to-RGB calibration (estimate)
  rgb_noise_std: 4.0
  # Auto exposure as on any RGB camera: a dim room's frame is brightened (x4 at most) and gets noisier.
  auto_exposure_target: 0.4
  max_exposure_gain: 4.0
  # Measured (python -m tasks.bench.sensor_figures, seed 0, 8 tasks, 640x480; the scenes may since have
  # changed): missing object view mean 21.5 % (median 20.3, p95 28.2),
  # scene view 15.9 % (14.4, 25.1); patches median ~155 px, p90 ~1000 px, 99 % of missing pixels in patches
  # >= 50 px; causes (obj/scene %): shadow 7.5/2.7, textureless 7.2/7.9, dark 4.8/3.6, random 2.0/2.1,
  # grazing 1.4/0.3, specular 0.3/0.1, flying (mixed, not missing) 0.9/1.2.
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
variety:
  lighting_weights: {default: 0.25, warm: 0.25, dim: 0.25, hard_shadows: 0.25}
  untextured_rate: 0.4
  far_rate: 0.35
  far_distance_m: [1.5, 2.5]
  pedestal_like_colour_rate: 0.35
  colour_distractor_rate: 0.45
