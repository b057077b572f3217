# Goal images from OpenAI's image edit endpoint (GPT Image): pip install -e ".[apis]" and export
# OPENAI_API_KEY. Use: aeroplace run TASK --config configs/foresight/openai.yaml
foresight:
  backend: openai
  model_id: gpt-image-1
