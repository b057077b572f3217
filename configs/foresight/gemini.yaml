# Goal images from Gemini ("Nano Banana Pro", the paper's editor): pip install -e ".[apis]" and
# export GEMINI_API_KEY (or GOOGLE_API_KEY). Use: aeroplace run TASK --config configs/foresight/gemini.yaml
foresight:
  backend: gemini
  model_id: gemini-3-pro-image-preview
