# Goal-image depth from a local Depth Anything (relative, transformers format, e.g. Depth-Anything-V2-Small-hf):
# pip install -e ".[models]", put the weights folder (config.json, model.safetensors, preprocessor_config.json)
# at the path below or change it. Runs on any goal image (file, sim, gemini, openai, diffusers).
# Use: aeroplace run TASK --config configs/depth/depth_anything.yaml
estimate_depth:
  backend: depth_anything
  weights: weights/Depth-Anything-V2-Small-hf
  variant: relative
