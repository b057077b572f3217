"""SAM (``segment.backend: sam``) on a tiny randomly initialised model loaded from its folder (nothing
downloaded), prompted from a weight-free mask; and the text-promptable SAM 3, checked against a stand-in."""

from __future__ import annotations

import numpy as np
import pytest
from local_models_support import H, W, _prior, _rgb, _sam, _torch, _transformers

from tasks.config import SegmentConfig
from tasks.errors import SegmentationFailed

# -- SAM -----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sam_folder(tmp_path_factory):
    return _sam(tmp_path_factory.mktemp("sam") / "sam-tiny")


def test_sam_returns_a_bool_mask_of_the_image_size_overlapping_the_prompt_box(sam_folder):
    from tasks.models.masks import prompt_from_mask, sam_mask

    prior = _prior()
    box, points = prompt_from_mask(prior, 3)
    assert box == [21.0, 12.0, 43.0, 36.0] and 2 <= len(points) <= 3 and all(prior[int(y), int(x)] for x, y in points)
    mask, score = sam_mask(_rgb(), prior, SegmentConfig(backend="sam", sam_weights=sam_folder, sam_device="cpu"))
    assert mask.shape == (H, W) and mask.dtype == bool and mask.any() and 0.0 <= score <= 1.0
    assert (mask & prior).any()


def test_sam_builds_its_processor_when_the_folder_has_none(tmp_path):
    from tasks.models.masks import sam_mask

    folder = _sam(tmp_path / "sam-bare", processor=False)
    mask, _ = sam_mask(_rgb(), _prior(), SegmentConfig(sam_weights=folder, sam_device="cpu"))
    assert mask.shape == (H, W) and mask.any()


def test_an_empty_sam_output_is_a_clear_error_not_an_empty_mask(sam_folder, monkeypatch):
    from tasks.models import masks

    model, _, _ = masks._load(str(masks.weights_folder(sam_folder, "x", SegmentationFailed)), "cpu")
    real = model.forward

    def nothing(*args, **kwargs):
        out = real(*args, **kwargs)
        out.pred_masks = out.pred_masks * 0 - 10.0  # every logit below the 0 threshold
        return out

    monkeypatch.setattr(model, "forward", nothing)
    with pytest.raises(SegmentationFailed, match=r"SAM returned an empty goal mask for the prompt box \[21, 12, 43"):
        masks.sam_mask(_rgb(), _prior(), SegmentConfig(sam_weights=sam_folder, sam_device="cpu"), what="goal mask")


def test_a_missing_sam_weights_folder_is_one_clear_line(tmp_path):
    from tasks.models.masks import sam_mask

    for weights, message in ((None, "segment.sam_weights is not set"), (str(tmp_path / "nope"), "does not exist")):
        with pytest.raises(SegmentationFailed, match=message) as e:
            sam_mask(_rgb(), _prior(), SegmentConfig(backend="sam", sam_weights=weights))
        assert "\n" not in str(e.value)


def test_a_non_sam_folder_is_refused(da_relative):
    from tasks.models.masks import sam_mask

    with pytest.raises(SegmentationFailed, match="is a 'depth_anything' model, not SAM"):
        sam_mask(_rgb(), _prior(), SegmentConfig(sam_weights=da_relative, sam_device="cpu"))


def test_segment_stage_with_sam_refines_both_masks(sam_folder, toy_registered):
    from tasks.segment import segment

    task, _, reg = toy_registered
    free = segment(reg, task, SegmentConfig())
    out = segment(reg, task, SegmentConfig(backend="sam", sam_weights=sam_folder, sam_device="cpu"))
    assert out.method == free.method + "+sam"
    assert out.obj_mask.shape == out.goal_mask.shape == (task.height, task.width)
    assert out.obj_mask.dtype == bool and out.obj_mask.any() and out.goal_mask.any()
    assert not (out.goal_mask & ~reg.valid).any()
    assert (out.obj_mask & free.obj_mask).any() and (out.goal_mask & free.goal_mask).any()


# -- SAM 3 ---------------------------------------------------------------------------------------------------


def _sam3_stand_in(instances):
    """(model, processor) standing in for a text-promptable SAM 3: the processor records its call, the
    post-processing returns ``instances`` [(mask, score)]."""
    torch = _torch()

    class Model(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.p = torch.nn.Parameter(torch.zeros(1))

        def forward(self, **inputs):
            return "outputs"

    class Processor:
        calls = []

        def __call__(self, **kw):
            self.calls.append(kw)
            return {"pixel_values": torch.zeros(1, 3, 8, 8)}

        def post_process_instance_segmentation(self, out, threshold, mask_threshold, target_sizes):
            assert out == "outputs" and target_sizes == [(H, W)]
            masks = torch.tensor(np.array([m for m, _ in instances]).reshape(-1, H, W))
            return [{"masks": masks, "scores": torch.tensor([s for _, s in instances], dtype=torch.float32)}]

    return Model(), Processor()


def test_a_text_promptable_sam3_is_asked_for_the_objects_name_and_the_instance_on_the_prior_is_kept(
        tmp_path, monkeypatch):
    """Checked against a stand-in: transformers' Sam3ImageProcessor needs torchvision (see the skip below)."""
    _transformers()
    from tasks.models import masks

    (tmp_path / "sam3").mkdir()
    (tmp_path / "sam3" / "config.json").write_text("{}")
    prior = _prior()
    elsewhere = np.zeros((H, W), bool)
    elsewhere[:10, :10] = True
    on_prior = np.zeros((H, W), bool)
    on_prior[14:34, 22:40] = True
    model, processor = _sam3_stand_in([(elsewhere, 0.9), (on_prior, 0.5)])
    monkeypatch.setattr(masks, "_load", lambda path, device: (model, processor, "sam3"))
    cfg = SegmentConfig(backend="sam", sam_weights=str(tmp_path / "sam3"), sam_device="cpu")
    mask, score = masks.sam_mask(_rgb(), prior, cfg, text="red mug", what="goal mask")
    np.testing.assert_array_equal(mask, on_prior)
    assert score == pytest.approx(0.5)
    (call,) = processor.calls
    assert call["text"] == "red mug" and call["input_boxes"] == [[[21.0, 12.0, 43.0, 36.0]]]
    model, processor = _sam3_stand_in([(elsewhere, 0.9)])
    monkeypatch.setattr(masks, "_load", lambda path, device: (model, processor, "sam3"))
    with pytest.raises(SegmentationFailed, match="SAM 3 found no 'red mug' where the weight-free goal mask lies"):
        masks.sam_mask(_rgb(), prior, cfg, text="red mug", what="goal mask")


def test_a_tiny_real_sam3():
    _transformers()
    pytest.importorskip("torchvision", reason="transformers 5.27's Sam3ImageProcessor (SAM 3's only image "
                        "processor) raises 'Sam3ImageProcessor requires the Torchvision library', and the models "
                        "extra does not install torchvision")
    pytest.skip("with torchvision a tiny SAM 3 (ViT, DETR encoder/decoder, CLIP text encoder and an offline CLIP "
                "tokenizer) could be built; not written, as it could not be run here")
