"""The model and API backends of the pipeline's stages: image editors, depth and masks.

Every backend module here imports its SDK or framework lazily, inside the call that needs it, and
the stages import these modules only when a config names the backend: the core install stays
weight-free and API-free. ``editors``: the ``gemini`` and ``openai`` image editors of ``foresight``
(``pip install -e ".[apis]"``). The local-weights backends (``pip install -e ".[models]"``):
``editors_local`` (diffusers editors), ``depth`` (Depth Anything) and ``masks`` (SAM), their shared
loading steps in ``_local``.
"""
