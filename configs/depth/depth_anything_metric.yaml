# Goal-image depth in metres from a local metric Depth Anything (e.g. Depth-Anything-V2-Metric-Indoor-Small-hf):
# pip install -e ".[models]", weights folder at the path below. A model trained at one focal length
# (reference_focal_px, pixels) is rescaled to the goal image's; leave it null for one that is not.
# Use: aeroplace run TASK --config configs/depth/depth_anything_metric.yaml
estimate_depth:
  backend: depth_anything
  weights: weights/Depth-Anything-V2-Metric-Indoor-Small-hf
  variant: metric
  reference_focal_px: null
