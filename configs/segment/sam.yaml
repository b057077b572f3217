# Masks refined by a local SAM (transformers format: SamModel e.g. sam-vit-base, Sam2Model, or a text-promptable
# Sam3Model, which is asked for the object's name): pip install -e ".[models]", weights folder at the path below.
# Each weight-free mask (object view, goal) prompts SAM with its box and points inside it.
# Use: aeroplace run TASK --config configs/segment/sam.yaml
segment:
  backend: sam
  sam_weights: weights/sam-vit-base
