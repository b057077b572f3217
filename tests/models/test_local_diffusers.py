"""The diffusers image editors (``foresight.backend: diffusers``): a tiny FLUX.1 Kontext pipeline saved to a
folder and loaded back from it (nothing downloaded), and the Qwen-Image-Edit pipelines against a stand-in."""

from __future__ import annotations

import json

import numpy as np
import pytest
from local_models_support import _diffusers, _rgb, _tiny_tokenizers, _torch

from tasks.config import ForesightConfig

# -- diffusers image editors ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def kontext_folder(tmp_path_factory):
    """A tiny FLUX.1 Kontext pipeline (1 + 1 transformer blocks, hidden 32; a 4-level VAE with 4 channels;
    2-layer CLIP and T5 text encoders of hidden 32) saved with its tokenizers."""
    torch = _torch()
    _diffusers()
    from diffusers import AutoencoderKL, FlowMatchEulerDiscreteScheduler, FluxKontextPipeline, FluxTransformer2DModel
    from transformers import CLIPTextConfig, CLIPTextModel, T5Config, T5EncoderModel

    torch.manual_seed(0)
    clip_tok, t5_tok = _tiny_tokenizers()
    clip = CLIPTextModel(CLIPTextConfig(vocab_size=len(clip_tok), hidden_size=32, intermediate_size=37,
                                        num_hidden_layers=2, num_attention_heads=4, max_position_embeddings=77,
                                        projection_dim=32, bos_token_id=0, eos_token_id=1, pad_token_id=1))
    t5 = T5EncoderModel(T5Config(vocab_size=len(t5_tok), d_model=32, d_kv=8, d_ff=37, num_layers=2, num_heads=4,
                                 relative_attention_num_buckets=8, decoder_start_token_id=0, pad_token_id=0,
                                 eos_token_id=1))
    transformer = FluxTransformer2DModel(patch_size=1, in_channels=16, num_layers=1, num_single_layers=1,
                                         attention_head_dim=16, num_attention_heads=2, joint_attention_dim=32,
                                         pooled_projection_dim=32, axes_dims_rope=[4, 4, 8])
    vae = AutoencoderKL(in_channels=3, out_channels=3, block_out_channels=(4, 4, 4, 4),
                        down_block_types=["DownEncoderBlock2D"] * 4, up_block_types=["UpDecoderBlock2D"] * 4,
                        layers_per_block=1, latent_channels=4, norm_num_groups=1, use_quant_conv=False,
                        use_post_quant_conv=False, shift_factor=0.0609, scaling_factor=1.5035)
    folder = tmp_path_factory.mktemp("kontext") / "flux-kontext-tiny"
    FluxKontextPipeline(scheduler=FlowMatchEulerDiscreteScheduler(), vae=vae, text_encoder=clip, tokenizer=clip_tok,
                        text_encoder_2=t5, tokenizer_2=t5_tok, transformer=transformer).save_pretrained(folder)
    return str(folder)


def test_flux_kontext_edits_the_scene_beside_the_object_view_seeded(kontext_folder):
    from tasks.models import editors_local
    from tasks.models.editors import EditResult

    cfg = ForesightConfig(backend="diffusers", weights=kontext_folder, device="cpu", steps=1, guidance=2.5, seed=3)
    obj, scene = _rgb(1, 48, 48), _rgb(2, 48, 64)
    res = editors_local.edit_diffusers(obj, scene, "place the box on the table", cfg)
    assert isinstance(res, EditResult) and res.rgb.dtype == np.uint8 and res.rgb.ndim == 3 and res.rgb.shape[2] == 3
    h, w = res.rgb.shape[:2]
    assert w / h == pytest.approx(64 / 48, rel=0.05)  # the scene's part of the side-by-side output
    assert res.model_id == "flux-kontext-tiny" and res.request_id == "seed-3" and res.attempts == 1
    assert res.latency_s > 0
    again = editors_local.edit_diffusers(obj, scene, "place the box on the table", cfg)
    np.testing.assert_array_equal(again.rgb, res.rgb)  # the seed fixes the image
    assert editors_local._load.cache_info().hits >= 1  # loaded once per (folder, device, dtype)


def test_the_foresight_stage_asks_the_local_editor_with_seed_plus_attempt(kontext_folder):
    from artifacts.grounding import GoalImage
    from tasks.foresight import foresight
    from tests.tasks.synth import tiny_task

    task = tiny_task(scene_rgb=_rgb(2, 60, 80), obj_rgb=_rgb(1, 60, 80))
    goal = foresight(task, ForesightConfig(backend="diffusers", weights=kontext_folder, device="cpu", steps=1,
                                           seed=11, max_attempts=1, qa_min_size_fraction=0.05))
    assert isinstance(goal, GoalImage) and goal.backend == "diffusers" and goal.qa_passed
    assert goal.seed == 11 and goal.request_id == "seed-11" and goal.model_id == "flux-kontext-tiny"
    assert goal.rgb.dtype == np.uint8 and goal.latency_s > 0 and "box" in goal.prompt


def test_a_missing_or_foreign_diffusers_folder_is_a_setup_error(tmp_path, da_relative):
    _diffusers()
    from tasks.models.editors import EditorError
    from tasks.models.editors_local import edit_diffusers

    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "model_index.json").write_text(json.dumps({"_class_name": "StableDiffusionPipeline"}))
    for weights, message in ((None, "foresight.weights is not set"), (str(tmp_path / "nope"), "does not exist"),
                             (da_relative, "holds no model_index.json"),
                             (str(tmp_path / "other"), "holds a StableDiffusionPipeline; supported")):
        with pytest.raises(EditorError, match=message) as e:
            edit_diffusers(_rgb(), _rgb(1), "p", ForesightConfig(backend="diffusers", weights=weights, device="cpu"))
        assert e.value.kind == "setup" and "\n" not in str(e.value)


def _stand_in(name, guidance_embeds=False):
    """A pipeline object of class ``name`` that records its call and returns a grey (96, 128) image."""
    import types

    def call(self, image=None, prompt=None, **kw):
        self.calls.append(dict(image=image, prompt=prompt, **kw))
        return types.SimpleNamespace(images=[np.full((96, 128, 3), 0.5, np.float32)])

    cls = type(name, (), {"__call__": call})
    pipe = cls()
    pipe.calls = []
    pipe.transformer = types.SimpleNamespace(config=types.SimpleNamespace(guidance_embeds=guidance_embeds))
    return pipe


@pytest.mark.parametrize("name", ["QwenImageEditPlusPipeline", "QwenImageEditPipeline"])
def test_qwen_image_edit_pipelines_get_the_images_the_way_each_takes_them(name, tmp_path, monkeypatch):
    """Checked against a stand-in: a tiny real Qwen-Image-Edit pipeline cannot be built here (see below)."""
    _diffusers()
    from PIL import Image

    from tasks.models import editors_local

    (tmp_path / "qwen-edit").mkdir()
    (tmp_path / "qwen-edit" / "model_index.json").write_text(json.dumps({"_class_name": name}))
    pipe = _stand_in(name)
    monkeypatch.setattr(editors_local, "_load", lambda path, device, dtype: pipe)
    obj, scene = _rgb(1, 48, 32), _rgb(2, 48, 64)
    cfg = ForesightConfig(backend="diffusers", weights=str(tmp_path / "qwen-edit"), device="cpu", steps=2,
                          guidance=4.0, seed=7)
    res = editors_local.edit_diffusers(obj, scene, "place the box on the table", cfg)
    (call,) = pipe.calls
    assert call["num_inference_steps"] == 2 and call["true_cfg_scale"] == 4.0 and call["negative_prompt"] == " "
    assert "guidance_scale" not in call and call["output_type"] == "np"
    assert call["generator"].initial_seed() == 7 and res.request_id == "seed-7" and res.model_id == "qwen-edit"
    if name == "QwenImageEditPlusPipeline":  # a list: the object view first, the scene second
        assert [np.asarray(im).shape for im in call["image"]] == [obj.shape, scene.shape]
        np.testing.assert_array_equal(np.asarray(call["image"][1]), scene)
        assert call["prompt"] == "place the box on the table" and res.rgb.shape == (96, 128, 3)
    else:  # one image: side by side, the scene's part of the output kept
        assert isinstance(call["image"], Image.Image) and np.asarray(call["image"]).shape == (48, 96, 3)
        np.testing.assert_array_equal(np.asarray(call["image"])[:, 32:], scene)
        assert call["prompt"].startswith(editors_local.SIDE_BY_SIDE_NOTE) and res.rgb.shape == (96, 128 - 43, 3)
    assert res.rgb.dtype == np.uint8 and (res.rgb == 128).all()


def test_a_tiny_real_qwen_image_edit_pipeline():
    _diffusers()
    pytest.importorskip("torchvision", reason="the Qwen-Image-Edit pipelines' processor (transformers' "
                        "Qwen2VLProcessor) cannot be built without torchvision: transformers 5.27 raises "
                        "'video_processing_auto requires the Torchvision library' for its video_processor "
                        "slot, and the models extra does not install torchvision")
    pytest.skip("with torchvision a tiny Qwen-Image-Edit pipeline (Qwen2.5-VL text encoder, byte-level Qwen2 "
                "tokenizer, QwenImage VAE) could be built; not written, as it could not be run here")
