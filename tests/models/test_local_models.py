"""The local model backends on tiny randomly initialised models built from configs (nothing downloaded):
Depth Anything (``estimate_depth.backend: depth_anything``), SAM (``segment.backend: sam``) and the
diffusers image editors (``foresight.backend: diffusers``). Each model is saved with ``save_pretrained``
to a temporary folder and loaded back by our code from that path, as a user's weights folder would be.
Also: a relative ``goal_depth`` may hold any finite value (``load_task``)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import yaml

from tasks.config import EstimateDepthConfig, ForesightConfig, LoadTaskConfig, SegmentConfig
from tasks.errors import SegmentationFailed, TaskFormatError

H, W = 48, 64  # the images the functions are run on


def _torch():
    torch = pytest.importorskip("torch", reason="torch is not installed (pip install -e \".[models]\")")
    torch.set_num_threads(2)
    return torch


def _transformers():
    _torch()
    return pytest.importorskip("transformers", reason="transformers is not installed (pip install -e \".[models]\")")


def _rgb(seed=0, h=H, w=W):
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.uint8) + rng.integers(60, 200, 3).astype(np.uint8)
    img[h // 4: 3 * h // 4, w // 3: 2 * w // 3] = (200, 30, 30)
    return np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)


# -- tiny models --------------------------------------------------------------------------------------------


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


@pytest.fixture(scope="module")
def da_relative(tmp_path_factory):
    return _depth_anything(tmp_path_factory.mktemp("da") / "depth-anything-tiny")


@pytest.fixture(scope="module")
def sam_folder(tmp_path_factory):
    return _sam(tmp_path_factory.mktemp("sam") / "sam-tiny")


@pytest.fixture(scope="module")
def toy_registered(toy_task_dir):
    """(TaskInputs, GoalImage, GoalRegistration) of the toy task, chained as flows/pipeline.py does."""
    from tasks.config import RegisterGoalConfig
    from tasks.foresight import foresight
    from tasks.load_task import load_task
    from tasks.register_goal import register_goal

    task = load_task(toy_task_dir)
    goal = foresight(task, ForesightConfig())
    return task, goal, register_goal(goal, task, RegisterGoalConfig())


# -- Depth Anything -----------------------------------------------------------------------------------------


def test_depth_anything_relative_is_inverse_depth_on_the_goal_images_grid(da_relative):
    from tasks.models.depth import estimate_depth_anything

    depth, kind = estimate_depth_anything(_rgb(), EstimateDepthConfig(weights=da_relative, device="cpu"))
    assert kind == "relative_inverse"
    assert depth.shape == (H, W) and depth.dtype == np.float32 and np.isfinite(depth).all() and (depth > 0).any()


def test_depth_anything_metric_scales_by_the_focal_length_and_builds_a_missing_processor(tmp_path):
    from tasks.models.depth import estimate_depth_anything

    folder = _depth_anything(tmp_path / "da-metric", kind="metric", processor=False)
    assert not (tmp_path / "da-metric" / "preprocessor_config.json").exists()
    cfg = EstimateDepthConfig(weights=folder, variant="metric", device="cpu")
    plain, kind = estimate_depth_anything(_rgb(1, 40, 70), cfg)
    assert kind == "metric" and plain.shape == (40, 70) and np.isfinite(plain).all() and (plain > 0).all()
    scaled, _ = estimate_depth_anything(_rgb(1, 40, 70), cfg.model_copy(update={"reference_focal_px": 300.0}),
                                        f_px=600.0)
    np.testing.assert_allclose(scaled, 2 * plain, rtol=1e-5)
    with pytest.raises(Exception, match="is a metric model but estimate_depth.variant is 'relative'"):
        estimate_depth_anything(_rgb(), cfg.model_copy(update={"variant": "relative"}))


def test_estimate_depth_stage_runs_depth_anything_on_any_goal_image_and_warps_it(da_relative, toy_registered):
    from artifacts.grounding import EstimatedDepth
    from tasks.estimate_depth import estimate_depth

    task, goal, reg = toy_registered
    goal = type(goal)(**{**goal.__dict__, "backend": "gemini"})  # whatever editor made it
    cfg = EstimateDepthConfig(backend="depth_anything", weights=da_relative, device="cpu")
    out = estimate_depth(reg, goal, task, cfg)
    assert isinstance(out, EstimatedDepth) and out.backend == "depth_anything" and out.kind == "relative_inverse"
    assert out.depth_est.shape == (task.height, task.width) == out.valid.shape
    assert out.valid.mean() > 0.5 and not (out.valid & ~reg.valid).any()
    assert np.isfinite(out.depth_est).all() and (out.depth_est[out.valid] != 0).all()
    # auto picks it when the task has no goal_depth nor sim candidates and weights are given
    auto = estimate_depth(reg, goal, task, EstimateDepthConfig(weights=da_relative, device="cpu"))
    np.testing.assert_array_equal(auto.depth_est, out.depth_est)


def test_the_goal_images_focal_length_follows_the_registrations_scale():
    from artifacts.grounding import GoalRegistration
    from tasks.estimate_depth import goal_focal_px
    from tests.tasks.synth import tiny_task

    task = tiny_task()  # f = 60 px
    H = np.array([[2.0, 0, 3], [0, 2.0, 1], [0, 0, 1]])  # the goal image at half the scene's resolution
    reg = GoalRegistration(H_scene_goal=H, model="similarity", rgb=np.zeros((60, 80, 3), np.uint8),
                           valid=np.ones((60, 80), bool), n_matches=0, n_inliers=0, reproj_error_px=0.0)
    assert goal_focal_px(reg, task, (30, 40)) == pytest.approx(30.0)


@pytest.mark.parametrize("weights, message", [(None, "estimate_depth.weights is not set"),
                                              ("missing", "does not exist"), ("file", "is not a folder"),
                                              ("empty", "holds no config.json")])
def test_a_missing_depth_weights_folder_is_one_clear_line(weights, message, tmp_path, toy_registered):
    from tasks.estimate_depth import DepthEstimationFailed, estimate_depth

    (tmp_path / "file").write_text("x")
    (tmp_path / "empty").mkdir()
    task, goal, reg = toy_registered
    path = None if weights is None else str(tmp_path / weights)
    with pytest.raises(DepthEstimationFailed, match=message) as e:
        estimate_depth(reg, goal, task, EstimateDepthConfig(backend="depth_anything", weights=path))
    assert "\n" not in str(e.value)


def test_missing_torch_or_transformers_says_what_to_install(monkeypatch, tmp_path):
    from tasks.estimate_depth import DepthEstimationFailed
    from tasks.models.depth import estimate_depth_anything
    from tasks.models.masks import sam_mask

    monkeypatch.setitem(sys.modules, "transformers", None)  # import transformers -> ImportError
    with pytest.raises(DepthEstimationFailed, match=r'transformers is not installed\): pip install -e "\.\[models\]"'):
        estimate_depth_anything(_rgb(), EstimateDepthConfig(weights=str(tmp_path)))
    with pytest.raises(SegmentationFailed, match=r'pip install -e "\.\[models\]"'):
        sam_mask(_rgb(), np.ones((H, W), bool), SegmentConfig(sam_weights=str(tmp_path)))


# -- SAM ----------------------------------------------------------------------------------------------------


def _prior():
    prior = np.zeros((H, W), bool)
    prior[12:36, 21:43] = True
    return prior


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


# -- load_task: a relative goal_depth -----------------------------------------------------------------------


def _with_goal_depth(task, values, kind):
    """Give the task folder a goal_depth.npy (``values(h, w)`` on the goal image's grid) of ``kind``; returns
    a function that loads the task."""
    import cv2

    from tasks.load_task import load_task

    spec = yaml.safe_load((task / "task.yaml").read_text())
    h, w = cv2.imread(str(task / spec["goal_image"])).shape[:2]
    np.save(task / "goal_depth.npy", values(h, w))
    spec.update(goal_depth="goal_depth.npy", goal_depth_kind=kind)
    (task / "task.yaml").write_text(yaml.safe_dump(spec))
    return lambda: load_task(task, LoadTaskConfig())


def _ramp(lo, hi):
    return lambda h, w: np.linspace(lo, hi, h * w, dtype=np.float32).reshape(h, w)


@pytest.mark.parametrize("kind", ["relative", "relative_inverse"])
def test_a_relative_goal_depth_may_hold_any_finite_value_negative_ones_and_zero_included(task_copy, kind):
    loaded = _with_goal_depth(task_copy, _ramp(-3.0, 2.0), kind)()
    assert loaded.goal_depth_kind == kind
    assert loaded.goal_depth.min() == pytest.approx(-3.0) and loaded.goal_depth.max() == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_relative_goal_depth_with_a_non_finite_value_is_refused(task_copy, bad):
    def values(h, w):
        d = _ramp(-1.0, 1.0)(h, w)
        d[3, 4] = bad
        return d

    with pytest.raises(TaskFormatError, match="goal_depth.*1 non-finite values"):
        _with_goal_depth(task_copy, values, "relative_inverse")()


def test_a_metric_goal_depth_stays_positive_only(task_copy):
    with pytest.raises(TaskFormatError, match="negative depth values"):
        _with_goal_depth(task_copy, _ramp(-1.0, 2.0), "metric")()


def test_estimate_depth_keeps_a_relative_file_depths_zeros_and_negatives(task_copy, toy_task_dir):
    from tasks.config import RegisterGoalConfig
    from tasks.estimate_depth import estimate_depth
    from tasks.foresight import foresight
    from tasks.register_goal import register_goal

    task = _with_goal_depth(task_copy, _ramp(-1.0, 1.0), "relative")()
    goal = foresight(task, ForesightConfig())
    reg = register_goal(goal, task, RegisterGoalConfig())
    out = estimate_depth(reg, goal, task, EstimateDepthConfig())
    assert out.backend == "file" and (out.depth_est[out.valid] < 0).any()
    assert (out.valid == reg.valid).mean() > 0.99  # every covered pixel has an estimate, whatever its sign


# -- diffusers image editors --------------------------------------------------------------------------------


def _diffusers():
    _transformers()
    return pytest.importorskip("diffusers", reason="diffusers is not installed (pip install -e \".[models]\")")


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


@pytest.mark.parametrize("name, section, backend", [("depth/depth_anything.yaml", "estimate_depth", "depth_anything"),
                                                    ("depth/depth_anything_metric.yaml", "estimate_depth",
                                                     "depth_anything"),
                                                    ("segment/sam.yaml", "segment", "sam")])
def test_the_shipped_override_files_validate_and_name_their_backend(name, section, backend):
    from tasks.config import CONFIG_DIR, load_config

    cfg = load_config(CONFIG_DIR / name)
    assert getattr(cfg, section).backend == backend
