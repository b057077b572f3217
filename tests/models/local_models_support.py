"""Tiny randomly initialised models for the local backends' tests, built from configs (nothing downloaded)
and saved with ``save_pretrained`` to a folder, as a user's weights folder would be; the images they are run
on ((H, W, 3) uint8 RGB) and the weight-free prior mask SAM is prompted from ((H, W) bool). torch,
transformers and diffusers missing: the calling test is skipped."""

from __future__ import annotations

import numpy as np
import pytest

H, W = 48, 64  # the images the functions are run on


def _torch():
    torch = pytest.importorskip("torch", reason="torch is not installed (pip install -e \".[models]\")")
    torch.set_num_threads(2)
    return torch


def _transformers():
    _torch()
    return pytest.importorskip("transformers", reason="transformers is not installed (pip install -e \".[models]\")")


def _diffusers():
    _transformers()
    return pytest.importorskip("diffusers", reason="diffusers is not installed (pip install -e \".[models]\")")


def _rgb(seed=0, h=H, w=W):
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.uint8) + rng.integers(60, 200, 3).astype(np.uint8)
    img[h // 4: 3 * h // 4, w // 3: 2 * w // 3] = (200, 30, 30)
    return np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)


def _prior():
    prior = np.zeros((H, W), bool)
    prior[12:36, 21:43] = True
    return prior


# -- tiny models ---------------------------------------------------------------------------------------------


def _depth_anything(folder, kind="relative", processor=True):
    """A 2-layer Depth Anything (Dinov2 backbone, hidden 32, patch 14, image 56) saved to ``folder``; its
    head's last bias is raised so that the relative head's final ReLU does not clip everything to 0."""
    torch = _torch()
    tr = _transformers()
    torch.manual_seed(0)
    backbone = tr.Dinov2Config(image_size=56, patch_size=14, hidden_size=32, num_hidden_layers=2, num_attention_heads=2,
                               intermediate_size=64, out_indices=[1, 2], reshape_hidden_states=False)
    cfg = tr.DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=32, reassemble_factors=[2, 1],
                                 neck_hidden_sizes=[16, 32], fusion_hidden_size=16, head_hidden_size=8,
                                 depth_estimation_type=kind, max_depth=20)
    model = tr.DepthAnythingForDepthEstimation(cfg)
    with torch.no_grad():
        model.head.conv3.bias.fill_(1.0)
    model.save_pretrained(folder)
    if processor:
        tr.DPTImageProcessor(size={"height": 56, "width": 56}, keep_aspect_ratio=True, ensure_multiple_of=14,
                             image_mean=[0.485, 0.456, 0.406], image_std=[0.229, 0.224, 0.225]).save_pretrained(folder)
    return str(folder)


def _sam(folder, processor=True):
    """A 2-layer SAM (vision hidden 32 at 64 px, patch 8; prompt encoder and mask decoder hidden 16)."""
    torch = _torch()
    tr = _transformers()
    torch.manual_seed(0)
    vision = tr.SamVisionConfig(hidden_size=32, output_channels=16, num_hidden_layers=2, num_attention_heads=2,
                                image_size=64, patch_size=8, window_size=4, global_attn_indexes=[1], mlp_dim=64,
                                num_pos_feats=8)
    prompt = tr.SamPromptEncoderConfig(hidden_size=16, image_size=64, patch_size=8, mask_input_channels=4)
    decoder = tr.SamMaskDecoderConfig(hidden_size=16, mlp_dim=32, num_hidden_layers=2, num_attention_heads=2,
                                      iou_head_hidden_dim=16)
    tr.SamModel(tr.SamConfig(vision_config=vision, prompt_encoder_config=prompt,
                             mask_decoder_config=decoder)).save_pretrained(folder)
    if processor:
        from tasks.models.masks import _default_processor

        _default_processor(tr.SamConfig(vision_config=vision)).save_pretrained(folder)
    return str(folder)


def _tiny_tokenizers():
    """A CLIP BPE tokenizer (lower-case letters, no merges) and a T5 unigram one, built offline with the
    ``tokenizers`` library (the pipelines' tests otherwise fetch tiny ones from the hub)."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers
    from transformers import CLIPTokenizer, T5TokenizerFast

    letters = "abcdefghijklmnopqrstuvwxyz"
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for c in letters:
        vocab[c] = len(vocab)
    for c in letters:
        vocab[c + "</w>"] = len(vocab)
    clip = CLIPTokenizer(vocab=vocab, merges=[], model_max_length=77)
    pieces = [("<pad>", 0.0), ("</s>", 0.0), ("<unk>", 0.0), ("\u2581", -2.0)]
    pieces += [("\u2581" + c, -2.0) for c in letters] + [(c, -3.0) for c in letters]
    uni = Tokenizer(models.Unigram(pieces, unk_id=2))
    uni.pre_tokenizer, uni.decoder = pre_tokenizers.Metaspace(), decoders.Metaspace()
    t5 = T5TokenizerFast(tokenizer_object=uni, eos_token="</s>", unk_token="<unk>", pad_token="<pad>", extra_ids=0,
                         model_max_length=512)
    return clip, t5
