# Rates near the paper's best editor (Nano Banana Pro: 88 successes, 9 incorrect placements,
# 3 hallucinations in 100). Fields are documented in tasks/bench/profiles.py.
name: realistic
n_candidates: 3
sensor:
  # A RealSense D435-like active stereo camera (model: tasks/sim/sensor.py). Datasheet-level estimates, not a
  # calibration of a real unit. Our camera: 640x480, fovy 55 deg, f = 461 px.
  # Noise: Intel's D400 tuning paper gives RMS = z^2 * subpixel / (f * B); B = 50 mm and subpixel ~0.05 px
  # give 2.2 mm at 1 m, 9 mm at 2 m (0.45 %; the D435 datasheet bound is <= 2 % at 2 m).
  depth_noise_at_1m_m: 0.002
  correlated_noise_at_1m_m: 0.001  # slow ripples: white + this = 2.24 mm RMS at 1 m
  correlated_noise_px: 8.0
  edge_jump_m: 0.05
  flying_px: 1  # D4xx flying pixels sit in a 1-2 px band at edges
  flying_prob: 0.6
  baseline_m: 0.05  # D435 stereo baseline 50 mm (datasheet); right imager at +x, shadows left of objects
  grazing_start_deg: 72.0  # matching degrades on strongly foreshortened faces (estimate)
  grazing_full_deg: 84.0
  grazing_prob: 0.9
  dark_invalid_below: 0.08
  dark_invalid_prob: 0.6
  specular_invalid_prob: 0.5
  textureless_below: 0.01  # the IR projector fills most texture-poor areas, hence a low rate
  textureless_prob: 0.15
  random_invalid_prob: 0.02
  patch_sigma_px: 7.0
  patch_morph_px: 5
  misregistration_px: [0.3, 1.0]  # depth-to-RGB alignment error after factory calibration (estimate)
  rgb_noise_std: 2.0
  # Auto exposure as on any RGB camera: a dim room's frame is brightened (x4 at most) and gets noisier.
  auto_exposure_target: 0.4
  max_exposure_gain: 4.0
  # Measured (python -m tasks.bench.sensor_figures, seed 0, 8 tasks, 640x480; the scenes may since have
  # changed): missing object view mean 16.5 % (median 15.4, p95 23.8),
  # scene view 11.0 % (11.8, 14.8); patches median ~100 px, p90 ~560 px, 97-99 % of missing pixels in patches
  # >= 50 px; causes (obj/scene %): shadow 5.9/2.1, textureless 5.8/5.7, dark 2.9/1.3, random 2.0/2.0,
  # grazing 0.6/0.2, specular 0.2/0.0, flying (mixed, not missing) 0.4/0.6.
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
variety:
  lighting_weights: {default: 0.4, warm: 0.2, dim: 0.2, hard_shadows: 0.2}
  untextured_rate: 0.3
  far_rate: 0.25
  far_distance_m: [1.5, 2.5]
  pedestal_like_colour_rate: 0.25
  colour_distractor_rate: 0.3
