# Goal images from a local Qwen-Image-Edit (2509 or later) diffusers pipeline: pip install -e ".[models]",
# put the weights folder (with model_index.json) at the path below or change it; a CUDA GPU is strongly advised.
# Use: aeroplace run TASK --config configs/foresight/diffusers_qwen.yaml
foresight:
  backend: diffusers
  weights: weights/Qwen-Image-Edit-2509
  steps: 40
  guidance: 4.0
