# Goal images from a local FLUX.1 Kontext [dev] diffusers pipeline: pip install -e ".[models]", put the
# weights folder (with model_index.json) at the path below or change it; a CUDA GPU is strongly advised.
# Use: aeroplace run TASK --config configs/foresight/diffusers_flux_kontext.yaml
foresight:
  backend: diffusers
  weights: weights/FLUX.1-Kontext-dev
  steps: 28
  guidance: 2.5
