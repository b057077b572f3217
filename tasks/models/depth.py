"""Depth Anything (monocular depth) through ``transformers``, from a local weights folder.

The folder is what ``save_pretrained`` writes (or a downloaded Hugging Face snapshot): ``config.json``,
the weights and, usually, ``preprocessor_config.json``; without the latter the image processor is built
from Depth Anything's defaults (the backbone's image size, a multiple of its patch size, ImageNet
normalisation). Install with ``pip install -e ".[models]"``; torch and transformers are imported inside
the functions only, so the core install stays weight-free.

Variants (``estimate_depth.variant``):

- ``relative``: the model outputs relative *inverse* depth (disparity-like, larger is nearer), defined
  up to scale and shift: kind ``relative_inverse``; ``align_depth`` fits the scale and shift.
- ``metric``: the model outputs metres: kind ``metric``. A metric model trained at a reference focal
  length (``estimate_depth.reference_focal_px``, pixels of the image given to it) predicts the depth
  a camera of that focal length would see for the same apparent size; the depth at the goal image's
  own focal length ``f_px`` is ``f_px / reference_focal_px`` times the output (an object of size S
  that spans s pixels lies at ``f * S / s``). Unset: the output is taken as is.

The helpers ``pick_device``, ``weights_folder`` and ``import_or_fail``, shared by the local backends
(``tasks/models/masks.py``, ``tasks/models/editors_local.py``), live in ``tasks/models/_local.py`` and are
importable from here too.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from tasks.models._local import INSTALL_HINT, import_or_fail, load_local, pick_device, to_model, weights_folder

if TYPE_CHECKING:  # pragma: no cover
    from tasks.config import EstimateDepthConfig

__all__ = ["estimate_depth_anything", "pick_device", "weights_folder", "import_or_fail", "INSTALL_HINT"]


def _fail(msg: str) -> Exception:
    from tasks.estimate_depth import DepthEstimationFailed

    return DepthEstimationFailed(msg)


def _default_processor(config):
    """Depth Anything's image processor when the folder has none: resize keeping the aspect ratio to the
    backbone's image size, a multiple of its patch size; ImageNet mean and std."""
    from transformers import DPTImageProcessor

    backbone = getattr(config, "backbone_config", None)
    size = int(getattr(backbone, "image_size", 518) or 518)
    patch = getattr(config, "patch_size", None) or getattr(backbone, "patch_size", 14)
    patch = int(patch[0] if isinstance(patch, (list, tuple)) else patch)
    return DPTImageProcessor(do_resize=True, size={"height": size, "width": size}, keep_aspect_ratio=True,
                             ensure_multiple_of=patch, resample=3, do_rescale=True, rescale_factor=1 / 255,
                             do_normalize=True, image_mean=[0.485, 0.456, 0.406], image_std=[0.229, 0.224, 0.225],
                             do_pad=False)


@functools.lru_cache(maxsize=2)
def _load(path: str, device: str):
    """(model, processor) from the local folder ``path``, in eval mode on ``device``; cached per process."""
    from transformers import AutoImageProcessor, AutoModelForDepthEstimation

    return load_local(path, device, AutoModelForDepthEstimation, AutoImageProcessor,
                      lambda model: _default_processor(model.config),
                      model_fail=lambda why: _fail(f"estimate_depth.weights {path}: not a depth-estimation model "
                                                   f"folder ({why})"))


def estimate_depth_anything(rgb: np.ndarray, cfg: EstimateDepthConfig, f_px: float | None = None
                            ) -> tuple[np.ndarray, str]:
    """Depth Anything's estimate of ``rgb`` (H, W, 3) uint8: ((H, W) float32 in the returned kind's space, kind).

    ``kind`` is ``relative_inverse`` (variant ``relative``) or ``metric`` (metres). ``f_px``: the image's
    focal length in its own pixels, needed for a metric variant with ``cfg.reference_focal_px`` (see the
    module docstring). The prediction is resized bilinearly to (H, W); non-finite values become 0 (no
    estimate)."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
    import_or_fail(("torch", "transformers"), "estimate_depth.backend 'depth_anything'", _fail)
    folder = weights_folder(cfg.weights, "estimate_depth.weights", _fail)
    import torch

    model, processor = _load(str(folder), pick_device(cfg.device))
    trained = getattr(model.config, "depth_estimation_type", None)
    if trained is not None and trained != cfg.variant:
        raise _fail(f"estimate_depth.weights {folder} is a {trained} model but estimate_depth.variant is "
                    f"'{cfg.variant}'")
    h, w = rgb.shape[:2]
    inputs = processor(images=rgb, return_tensors="pt")
    pixel_values = to_model(inputs, model)["pixel_values"]
    with torch.no_grad():
        pred = model(pixel_values=pixel_values).predicted_depth
        if pred.ndim == 3:
            pred = pred[:, None]
        pred = torch.nn.functional.interpolate(pred.float(), size=(h, w), mode="bilinear", align_corners=False)
    depth = pred[0, 0].cpu().numpy().astype(np.float32)
    depth[~np.isfinite(depth)] = 0
    if cfg.variant == "relative":
        return depth, "relative_inverse"
    if cfg.reference_focal_px is not None:
        if f_px is None or not f_px > 0:
            raise ValueError(f"a metric variant with reference_focal_px needs the image's focal length, got {f_px}")
        depth *= np.float32(f_px / cfg.reference_focal_px)
    return depth, "metric"
