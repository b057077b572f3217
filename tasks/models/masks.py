"""SAM masks through ``transformers``, from a local weights folder, prompted from a weight-free mask.

``segment.backend: sam`` refines each weight-free mask (the object view's and the goal's) with SAM: the
prompt is the mask's bounding box and ``segment.sam_points`` positive points where it is thickest
(spread apart). Of the masks SAM returns (multimask output) the one with the best predicted IoU score
that is not empty is kept; when all are empty, ``SegmentationFailed`` (never an empty mask).

The weights folder is what ``save_pretrained`` writes. Its ``config.json``'s model type picks the classes:

- ``sam`` / ``sam_hq`` (SamModel, SamHQModel), ``sam2`` (Sam2Model), ``sam3_tracker`` (Sam3TrackerModel):
  box and point prompts. Without the processor files, a ``sam`` / ``sam_hq`` folder gets the processor
  built from the model config (longest edge and padding at the vision encoder's image size); the others
  need theirs.
- ``sam3`` (Sam3Model, text-promptable): prompted with the object's name and the box as a positive
  exemplar; of the instances it finds with a score of at least ``TEXT_SCORE_THRESHOLD``, the one that
  overlaps the weight-free mask most is kept (none overlapping: ``SegmentationFailed``). Its folder must
  hold its processor (tokenizer included).

Install with ``pip install -e ".[models]"``; torch and transformers are imported inside the functions only.
"""

from __future__ import annotations

import functools
import importlib.util
from typing import TYPE_CHECKING

import numpy as np

from tasks.errors import SegmentationFailed
from tasks.models._local import (
    READ_ERRORS,
    from_folder,
    import_or_fail,
    load_local,
    pick_device,
    to_model,
    weights_folder,
)

if TYPE_CHECKING:  # pragma: no cover
    from tasks.config import SegmentConfig

__all__ = ["sam_mask", "prompt_from_mask", "TEXT_SCORE_THRESHOLD"]

TEXT_SCORE_THRESHOLD = 0.3
"""SAM 3 instances scoring below this (its detection score, presence included) are not candidates."""

_POINT_TYPES = ("sam", "sam_hq", "sam2", "sam3_tracker")
_TEXT_TYPES = ("sam3",)


def prompt_from_mask(mask: np.ndarray, n_points: int) -> tuple[list[float], list[list[float]]]:
    """The box ``[x0, y0, x1, y1]`` (pixel edges) of ``mask`` (H, W) bool and up to ``n_points`` points
    ``[x, y]`` inside it: each the pixel farthest from the mask's outline outside the discs (radius: their
    distance to the outline) around the points before it, while that distance is at least a quarter of
    the first one's (1 px at least)."""
    import cv2

    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        raise SegmentationFailed("no weight-free mask to prompt SAM with")
    box = [float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)]
    dist = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    points, floor = [], max(1.0, 0.25 * float(dist.max()))
    yy, xx = np.ogrid[: dist.shape[0], : dist.shape[1]]
    for _ in range(n_points):
        y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
        if dist[y, x] < floor:  # only outline pixels left: a point there could fall on the background
            break
        points.append([float(x), float(y)])
        dist[(yy - y) ** 2 + (xx - x) ** 2 <= max(2.0, float(dist[y, x])) ** 2] = 0
    return box, points


def _default_processor(config):
    """SAM's processor when the folder has none: resize the longest edge to the vision encoder's image
    size and pad to a square of it (SAM's own preprocessing)."""
    from transformers import SamProcessor

    if importlib.util.find_spec("torchvision") is not None:
        from transformers import SamImageProcessor as ImageProcessor
    else:  # transformers' PIL backend (what SamImageProcessor falls back to, without its warning)
        from transformers import SamImageProcessorPil as ImageProcessor
    size = int(config.vision_config.image_size)
    return SamProcessor(image_processor=ImageProcessor(size={"longest_edge": size},
                                                       pad_size={"height": size, "width": size}))


@functools.lru_cache(maxsize=2)
def _load(path: str, device: str):
    """(model, processor, model_type) from the local folder ``path``, eval mode on ``device``; cached."""
    from transformers import AutoConfig, AutoModel, AutoProcessor

    config = from_folder(AutoConfig, path, lambda why: SegmentationFailed(
        f"segment.sam_weights {path}: unreadable config ({why})"))
    kind = getattr(config, "model_type", "")
    if kind not in _POINT_TYPES + _TEXT_TYPES:
        raise SegmentationFailed(f"segment.sam_weights {path} is a '{kind}' model, not SAM "
                                 f"({', '.join(_POINT_TYPES + _TEXT_TYPES)})")

    def no_processor(model):
        # Only a sam / sam_hq processor can be built from the config; the others need their own files.
        if kind not in ("sam", "sam_hq"):
            raise SegmentationFailed(f"segment.sam_weights {path}: a '{kind}' folder needs its processor files "
                                     "(preprocessor_config.json, and the tokenizer for sam3)") from None
        return _default_processor(config)

    # A model that cannot be read after its config could be raises as is (a damaged weights file, say).
    model, processor = load_local(path, device, AutoModel, AutoProcessor, no_processor,
                                  processor_errors=(*READ_ERRORS, TypeError))
    return model, processor, kind


def _point_prompted(model, processor, rgb, box, points) -> tuple[np.ndarray, np.ndarray]:
    """(K, H, W) bool masks and (K,) predicted IoU scores for one box (+ points) prompt."""
    import torch

    kw = {"input_boxes": [[box]]}
    if points:
        kw.update(input_points=[[points]], input_labels=[[[1] * len(points)]])
    inputs = processor(images=rgb, return_tensors="pt", **kw)
    t = to_model(inputs, model)
    with torch.no_grad():
        out = model(pixel_values=t["pixel_values"], input_boxes=t["input_boxes"],
                    input_points=t.get("input_points"), input_labels=t.get("input_labels"), multimask_output=True)
    post = [inputs["original_sizes"]]
    if "reshaped_input_sizes" in inputs:  # sam / sam_hq; sam2 and sam3_tracker need only the original size
        post.append(inputs["reshaped_input_sizes"])
    masks = processor.post_process_masks(out.pred_masks.float().cpu(), *post)[0]  # (boxes, K, H, W)
    return masks[0].numpy().astype(bool), out.iou_scores[0, 0].float().cpu().numpy()


def _text_prompted(model, processor, rgb, box, text) -> tuple[np.ndarray, np.ndarray]:
    """(N, H, W) bool instance masks and (N,) scores that SAM 3 finds for ``text`` and the box exemplar."""
    import torch

    inputs = processor(images=rgb, text=text, input_boxes=[[box]], input_boxes_labels=[[1]], return_tensors="pt")
    with torch.no_grad():
        out = model(**to_model(inputs, model))
    res = processor.post_process_instance_segmentation(out, threshold=TEXT_SCORE_THRESHOLD, mask_threshold=0.5,
                                                       target_sizes=[rgb.shape[:2]])[0]
    masks = res["masks"].cpu().numpy().astype(bool).reshape(-1, *rgb.shape[:2])
    return masks, res["scores"].float().cpu().numpy().reshape(-1)


def sam_mask(rgb: np.ndarray, prior: np.ndarray, cfg: SegmentConfig, text: str | None = None,
             what: str = "mask") -> tuple[np.ndarray, float]:
    """SAM's mask (H, W) bool of the object that ``prior`` (H, W) bool marks in ``rgb`` (H, W, 3) uint8, and
    its score in [0, 1]; raise ``SegmentationFailed`` when SAM returns nothing (``what`` names the mask).

    ``text`` (the object's name) is used by a text-promptable SAM 3 folder only; the others take the
    prior's box and points."""
    rgb, prior = np.asarray(rgb), np.asarray(prior, bool)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8 or prior.shape != rgb.shape[:2]:
        raise ValueError(f"rgb must be (H, W, 3) uint8 and prior (H, W): got {rgb.dtype} {rgb.shape}, {prior.shape}")
    import_or_fail(("torch", "transformers"), "segment.backend 'sam'", SegmentationFailed)
    folder = weights_folder(cfg.sam_weights, "segment.sam_weights", SegmentationFailed)
    model, processor, kind = _load(str(folder), pick_device(cfg.sam_device))
    box, points = prompt_from_mask(prior, cfg.sam_points)
    if kind in _TEXT_TYPES:  # without a name, SAM 3 takes the box as its only (visual) prompt
        masks, scores = _text_prompted(model, processor, rgb, box, text or None)
        overlap = np.array([(m & prior).sum() / max(1, (m | prior).sum()) for m in masks], float)
        if not (overlap > 0).any():
            raise SegmentationFailed(f"SAM 3 found no {repr(text) if text else 'object'} where the weight-free "
                                     f"{what} lies (box {[round(v) for v in box]}; {len(masks)} instances above "
                                     f"score {TEXT_SCORE_THRESHOLD})")
        best = int(np.argmax(overlap))
    else:
        masks, scores = _point_prompted(model, processor, rgb, box, points)
        keep = masks.reshape(len(masks), -1).any(axis=1)
        if not keep.any():
            raise SegmentationFailed(f"SAM returned an empty {what} for the prompt box {[round(v) for v in box]}")
        best = int(np.argmax(np.where(keep, scores, -np.inf)))
    return masks[best], float(np.clip(scores[best], 0.0, 1.0))
