"""Local image editors of ``foresight``: ``diffusers`` pipelines from a local weights folder.

``foresight.weights`` is the folder a ``save_pretrained`` (or a downloaded hub snapshot) holds, with its
``model_index.json``; nothing is downloaded. The pipeline class named there picks how the two images go in:

- ``QwenImageEditPlusPipeline`` (Qwen-Image-Edit-2509 and later) takes a list of images: the object view
  first, the scene second, as the prompt speaks of them; the output has the scene's aspect ratio.
  Guidance is Qwen's true classifier-free guidance: ``true_cfg_scale = foresight.guidance`` with an
  empty negative prompt (and ``guidance_scale`` too where the transformer is guidance-distilled).
- ``FluxKontextPipeline`` (FLUX.1 Kontext) and ``QwenImageEditPipeline`` (the first Qwen-Image-Edit) take one
  image: the object view (scaled to the scene's height) and the scene are put side by side, object left,
  a sentence saying so is put before the prompt, and the goal image is the right part of the output (the
  scene's share of its width; these editors keep an input's layout). FLUX.1 Kontext's guidance is its
  distilled ``guidance_scale = foresight.guidance``.

Device and dtype: ``foresight.device`` / ``foresight.dtype``, ``auto`` picking cuda with bfloat16, else mps
with float16, else the CPU with float32. The noise comes from a CPU ``torch.Generator`` seeded with
``foresight.seed`` (``foresight`` passes ``seed + attempt``), so a seed gives the same image on any device
kind; the ``request_id`` is ``seed-<seed>``. ``foresight.steps`` denoising steps. The loaded pipeline is
kept per (folder, device, dtype) for the process: a sweep loads it once. The latency is the pipeline
call's wall time, loading not included.

Install with ``pip install -e ".[models]"``; torch and diffusers are imported inside the functions only.
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import numpy as np

from tasks.config import ForesightConfig
from tasks.models.depth import import_or_fail, pick_device
from tasks.models.editors import EditorError, EditResult

__all__ = ["edit_diffusers", "pick_dtype", "side_by_side", "PIPELINES"]

PIPELINES = {"QwenImageEditPlusPipeline": "list", "QwenImageEditPipeline": "single", "FluxKontextPipeline": "single"}
"""Pipeline classes this backend drives, and how they take the two images (see the module docstring)."""
SIDE_BY_SIDE_NOTE = ("The input image shows two images side by side: the first image on the left, the second "
                     "image on the right; output only the edited second image's scene. ")
"""Put before the prompt of a single-image editor."""


def _setup(msg: str) -> EditorError:
    return EditorError(f"foresight diffusers: {msg}", kind="setup")


def pick_dtype(requested: str, device: str) -> str:
    """The weight dtype's name: ``requested``, or for ``auto`` bfloat16 on cuda, float16 on mps, float32 else."""
    if requested != "auto":
        return requested
    kind = device.split(":")[0]
    return {"cuda": "bfloat16", "mps": "float16"}.get(kind, "float32")


def side_by_side(object_rgb: np.ndarray, scene_rgb: np.ndarray) -> tuple[np.ndarray, float]:
    """The object view (scaled to the scene's height, aspect kept) left of the scene: ((H, Wo + W, 3) uint8,
    the fraction of the width the object view takes)."""
    import cv2

    h = scene_rgb.shape[0]
    wo = max(1, round(object_rgb.shape[1] * h / object_rgb.shape[0]))
    obj = cv2.resize(object_rgb, (wo, h), interpolation=cv2.INTER_AREA)
    return np.concatenate([obj, scene_rgb], axis=1), wo / (wo + scene_rgb.shape[1])


def _weights(path: str | None) -> Path:
    if not path:
        raise _setup("foresight.weights is not set: give the local pipeline folder (with model_index.json)")
    p = Path(path).expanduser()
    if not p.exists():
        raise _setup(f"foresight.weights {p} does not exist (a local weights folder is needed; nothing is downloaded)")
    if not p.is_dir():
        raise _setup(f"foresight.weights {p} is not a folder")
    if not (p / "model_index.json").is_file():
        raise _setup(f"foresight.weights {p} holds no model_index.json: not a diffusers pipeline folder")
    return p.resolve()


def _model_id(folder: Path) -> str:
    """The pipeline's name: model_index.json's ``_name_or_path`` where it is a hub id, else the folder's name."""
    try:
        name = json.loads((folder / "model_index.json").read_text()).get("_name_or_path")
    except (OSError, ValueError):
        name = None
    return name if isinstance(name, str) and name and not Path(name).is_absolute() else folder.name


@functools.lru_cache(maxsize=1)
def _load(path: str, device: str, dtype: str):
    """The pipeline in ``path`` on ``device`` in ``dtype``; the last one loaded is kept (they are large)."""
    import torch
    from diffusers import DiffusionPipeline

    cls = json.loads((Path(path) / "model_index.json").read_text()).get("_class_name", "?")
    if cls not in PIPELINES:
        raise EditorError(f"foresight diffusers: {path} holds a {cls}; supported: {', '.join(PIPELINES)}",
                          kind="setup")
    try:  # diffusers that know ``dtype`` warn at ``torch_dtype``; older ones know only the latter
        from diffusers.utils.deprecation_utils import _resolve_dtype  # noqa: F401

        key = "dtype"
    except ImportError:
        key = "torch_dtype"
    try:
        pipe = DiffusionPipeline.from_pretrained(path, local_files_only=True, **{key: getattr(torch, dtype)})
    except (OSError, ValueError, KeyError, TypeError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise EditorError(f"foresight diffusers: cannot load {path} ({first})", kind="setup") from None
    pipe.set_progress_bar_config(disable=True)
    return pipe.to(device)


def edit_diffusers(object_rgb: np.ndarray, scene_rgb: np.ndarray, prompt: str, cfg: ForesightConfig) -> EditResult:
    """The goal image a local diffusers editor makes from the object view and the scene (both (H, W, 3)
    uint8) and ``prompt``, seeded with ``cfg.seed``; raise ``EditorError`` (kind ``setup``) for a missing
    package or weights folder or an unsupported pipeline."""
    import_or_fail(("torch", "diffusers", "transformers"), "foresight.backend 'diffusers'", _setup)
    import torch
    from PIL import Image

    folder = _weights(cfg.weights)
    device = pick_device(cfg.device)
    dtype = pick_dtype(cfg.dtype, device)
    pipe = _load(str(folder), device, dtype)
    style = PIPELINES[type(pipe).__name__]
    generator = torch.Generator(device="cpu").manual_seed(int(cfg.seed))
    kw = dict(num_inference_steps=int(cfg.steps), generator=generator, output_type="np")
    if type(pipe).__name__.startswith("QwenImage"):
        kw.update(true_cfg_scale=float(cfg.guidance), negative_prompt=" ")
        if getattr(pipe.transformer.config, "guidance_embeds", False):
            kw.update(guidance_scale=float(cfg.guidance))
    else:
        kw.update(guidance_scale=float(cfg.guidance))
    obj = np.ascontiguousarray(object_rgb, dtype=np.uint8)
    scene = np.ascontiguousarray(scene_rgb, dtype=np.uint8)
    if style == "list":
        image, left, text = [Image.fromarray(obj), Image.fromarray(scene)], 0.0, prompt
    else:
        both, left = side_by_side(obj, scene)
        image, text = Image.fromarray(both), SIDE_BY_SIDE_NOTE + prompt
        if type(pipe).__name__ == "FluxKontextPipeline":
            kw.update(height=both.shape[0], width=both.shape[1])  # the output keeps the side-by-side layout
    t0 = time.perf_counter()
    try:
        out = pipe(image=image, prompt=text, **kw).images
    except (RuntimeError, ValueError) as e:  # out of memory, a shape the model cannot take
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise EditorError(f"foresight diffusers: {type(pipe).__name__} failed ({first})") from None
    latency = time.perf_counter() - t0
    rgb = np.clip(np.round(np.asarray(out[0], np.float32) * 255), 0, 255).astype(np.uint8)
    if left > 0:
        rgb = rgb[:, round(left * rgb.shape[1]):]
    return EditResult(rgb=np.ascontiguousarray(rgb), model_id=_model_id(folder), request_id=f"seed-{int(cfg.seed)}",
                      latency_s=float(latency), attempts=1)
