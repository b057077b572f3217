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
