"""Typed pipeline configuration, loaded from ``configs/pipeline.yaml`` and validated on load.

A user file given with ``--config`` holds only what it changes; it is merged over the defaults
key by key and validated like them. Every field is documented by the docstring below it. The 3D
grounding stages' sections are in ``tasks/config_grounding.py``; the flow and execution stages' beside
their stages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError

from tasks.config_grounding import FootprintConfig, LiftCloudsConfig, PlaceObjectConfig
from tasks.config_io import CONFIG_DIR, Section, deep_merge, read_yaml
from tasks.errors import ConfigError
from tasks.vehicle.config import VehicleConfig

__all__ = ["CONFIG_DIR", "PipelineConfig", "load_config", "validate_config", "deep_merge", "read_yaml"]




class RetryConfig(Section):
    retries: int = Field(3, ge=0)
    """How many times a stage is retried after a transient error (network, rate limit, link loss)."""
    backoff_s: float = Field(2.0, gt=0)
    """First retry delay, seconds; each further retry doubles it."""
    jitter: float = Field(0.0, ge=0)
    """Random jitter factor added to each delay (Prefect's retry_jitter_factor)."""


class LoadTaskConfig(Section):
    max_depth_m: float = Field(30.0, gt=0)
    """Depth values above this (metres) are taken as a wrong depth_scale."""
    min_valid_depth_fraction: float = Field(0.05, ge=0, le=1)
    """A depth image with fewer valid pixels than this fraction is rejected."""
    principal_point_margin: float = Field(0.25, ge=0, le=0.5)
    """cx, cy must lie within this fraction of the image size from its centre."""
    goal_point: tuple[float, float] | None = None
    """A pixel (u, v) of the scene image to place the object at, overriding the task's ``goal_point``
    (``aeroplace run --goal-point U V``). None: the task's own, if any."""


class ForesightConfig(Section):
    backend: Literal["auto", "file", "sim", "gemini", "openai", "diffusers"] = "auto"
    """Image editor: ``file`` takes the task's goal_image, ``sim`` the benchmark's candidates under
    sim/, ``gemini`` / ``openai`` ask that API (``pip install -e ".[apis]"``, a key in the environment),
    ``diffusers`` runs a local Qwen-Image-Edit or FLUX.1 Kontext pipeline from ``weights``
    (``pip install -e ".[models]"``). ``auto`` picks file when the task has a goal_image, else sim when
    it has candidates; a model backend is only used when named here."""
    max_attempts: int = Field(3, ge=1)
    """Images requested before giving up when QA rejects them (a model backend asks again with the next
    seed, ``sim`` takes the next candidate)."""
    prompt_template: str = (
        "Place the {object} from the first image {instruction_tail} in the second image, generate the "
        "image from exactly the same camera angle as in the second image, do not change anything else "
        "in the image, place the {object} with the same orientation as in the first image."
    )
    """Prompt sent to the editor (paper section IV-A: the placement the instruction asks for, the scene's
    camera, the rest of the scene unchanged, the object's orientation as in the object view); fields
    {object}, {scene}, {instruction}, {instruction_tail}. The object view is the first image, the scene
    the second."""
    qa_max_aspect_change: float = Field(0.25, ge=0)
    """QA rejects a goal image whose aspect ratio differs from the scene's by more than this fraction."""
    qa_min_size_fraction: float = Field(0.3, gt=0, le=1)
    """QA rejects a goal image smaller than this fraction of the scene image's width."""
    model_id: str | None = None
    """Model to ask; None: the backend's default (gemini ``gemini-3-pro-image-preview``, openai
    ``gpt-image-1``; diffusers: the pipeline found in ``weights``)."""
    base_url: str | None = None
    """API endpoint override (a proxy, a gateway, a test server); None: the SDK's own endpoint."""
    request_timeout_s: float = Field(120.0, gt=0)
    """Wall-clock limit of one HTTP request to an API backend, seconds; a timeout is retried."""
    request_retries: int = Field(3, ge=0)
    """Extra tries of one request after a timeout, a connection error, HTTP 429 or 5xx (nothing else is
    retried: a refused key or a safety refusal fails at once)."""
    retry_backoff_s: float = Field(2.0, ge=0)
    """Wait before the first such retry, seconds; each further one doubles it (at most 60 s)."""
    weights: str | None = None
    """diffusers: the local folder holding the pipeline's weights (a ``save_pretrained`` / hub snapshot)."""
    device: Literal["auto", "cpu", "cuda", "mps"] = "auto"
    """diffusers: where to run; ``auto``: cuda, else mps, else the CPU."""
    dtype: Literal["auto", "float32", "float16", "bfloat16"] = "auto"
    """diffusers: weight dtype; ``auto``: bfloat16 on cuda, float16 on mps, float32 on the CPU."""
    steps: int = Field(28, ge=1)
    """diffusers: denoising steps."""
    guidance: float = Field(2.5, ge=0)
    """diffusers: guidance scale."""
    seed: int = Field(0, ge=0)
    """Seed of the first request (diffusers, gemini); attempt k uses ``seed + k``; recorded in the goal image."""


class RegisterGoalConfig(Section):
    features: Literal["sift", "orb"] = "sift"
    """Feature detector/descriptor."""
    model: Literal["homography", "similarity"] = "homography"
    """Transform fitted from goal-image pixels to scene pixels."""
    max_features: int = Field(4000, ge=50)
    """Keypoints detected per image."""
    ratio: float = Field(0.75, gt=0, lt=1)
    """Lowe ratio-test threshold."""
    ransac_px: float = Field(3.0, gt=0)
    """RANSAC inlier threshold, pixels."""
    min_inliers: int = Field(25, ge=4)
    """Fewer inliers than this: RegistrationFailed (not the same scene)."""
    max_reproj_px: float = Field(2.5, gt=0)
    """Median inlier reprojection error above this: RegistrationFailed."""
    max_scale_change: float = Field(0.5, gt=0)
    """Relative scale of the fitted map must be within 1 +- this."""
    changed_grey: float = Field(40.0, ge=0, le=255)
    """Second pass: matches whose scene point lies where the goal, warped by the first fit, differs from
    the scene by more than this (grey levels, mean over ``changed_window_px``) are dropped and the map is
    refitted; they are on the placed object or its shadow, which has no true match. 0: no second pass."""
    changed_window_px: int = Field(9, ge=1)
    """Side of the square window the difference is averaged over, pixels."""


class SegmentConfig(Section):
    plane_dist_m: float = Field(0.01, gt=0)
    """RANSAC inlier distance of the object view's support plane (stand or floor), metres."""
    plane_max_tilt_deg: float = Field(20.0, gt=0, le=90)
    """The support plane's normal must lie within this angle of world +z, degrees."""
    plane_parallel_deg: float = Field(3.0, gt=0, le=90)
    """Support planes after the first (floor, stand top, ...) must be parallel to it within this angle, degrees."""
    plane_iterations: int = Field(300, ge=10)
    """RANSAC iterations of the support-plane fit."""
    plane_refits: int = Field(5, ge=1)
    """Least-squares refits of the support plane, each on the previous fit's inliers."""
    above_plane_m: float = Field(0.005, gt=0)
    """Object-view pixels more than this above the support plane are object candidates, metres."""
    max_object_height_m: float = Field(0.35, gt=0)
    """Candidates higher than this above the support plane are background, metres (objects are graspable)."""
    max_object_extent_m: float = Field(0.40, gt=0)
    """A candidate wider than this (3-D bounding-box diagonal in xy) is furniture, not the object, metres."""
    max_planes: int = Field(4, ge=1)
    """Near-horizontal planes tried as the object's support (floor, stand top, ...), found one after another."""
    hole_join_m: float = Field(0.02, gt=0)
    """Pieces of the object that holes in its depth cut apart are joined when they stand this close to it in
    world xy, metres."""
    min_area_px: int = Field(30, ge=1)
    """Connected components smaller than this (pixels) are ignored, in both images."""
    thin_above_m: float = Field(0.002, gt=0)
    """Around the object, parts this high above the locally refitted support still join it (thin plates), metres."""
    thin_noise_factor: float = Field(4.0, gt=0)
    """... and at least this many times that local support's depth noise (robust sigma) above it."""
    grabcut_iterations: int = Field(3, ge=0)
    """cv2.grabCut iterations refining the depth mask by colour (0 disables the refinement)."""
    change_threshold: float = Field(25.0, gt=0)
    """Upper bound of the Lab distance (goal vs scene, after colour normalisation) above which a pixel has
    changed; the threshold used is ``change_noise_factor`` x the image's 75th-percentile distance, clipped
    to [change_min_threshold, change_threshold]: dark or low-contrast scenes get a lower one."""
    change_min_threshold: float = Field(8.0, gt=0)
    """Lower bound of the adaptive change threshold (Lab distance)."""
    change_noise_factor: float = Field(5.0, gt=0)
    """Adaptive change threshold = this x the 75th-percentile goal-vs-scene distance (mostly noise)."""
    palette_size: int = Field(8, ge=1, le=32)
    """Colours (k-means clusters in Lab) of the object's appearance model from the object view."""
    lightness_weight: float = Field(0.4, ge=0, le=1)
    """Weight of Lab lightness against a, b in colour distances: shading changes lightness most."""
    colour_tau: float = Field(16.0, gt=0)
    """A goal pixel looks like the object when its weighted Lab distance to the nearest palette colour is
    below this (and below its distance to the scene's colour at that pixel)."""
    min_similarity: float = Field(0.3, ge=0, le=1)
    """A candidate whose palette histogram's Bhattacharyya coefficient with the object's is below this is
    not the object (e.g. another object's texture changed by the editor)."""
    grabcut_goal_iterations: int = Field(4, ge=0)
    """cv2.grabCut iterations growing the goal candidate into the object's whole outline (0 disables)."""
    max_growth: float = Field(2.0, gt=1)
    """The grown goal mask is dropped (the candidate kept) when it exceeds both this x the object's expected
    pixel area there and this x the candidate: it spread into a same-coloured neighbour. A candidate already
    over twice this x the expected area first has its recoloured surface trimmed (segment.recolour_mask)."""
    kept_texture_ncc: float = Field(0.85, gt=0, le=1)
    """A goal pixel whose 7x7 neighbourhood correlates with the scene's by more than this (normalised
    cross-correlation of a Lab channel, where the scene is textured) shows the scene's own texture: a surface
    the editor recoloured or shaded, not the placed object (segment_goal.kept_texture). 1 disables."""
    kept_texture_min_radius_px: float = Field(4.5, gt=0)
    """Such a part of the goal mask is dropped when it reaches the mask's outline and holds a disc of this
    radius: where one of the object's straight edges lines up with one of the scene's, the correlation is
    high too, but only in a strip along them."""
    merge_near_px: int = Field(3, ge=0)
    """Other object-like candidates (palette similarity at least ``min_similarity``, less than half their pixels
    keeping the scene's texture) within this many pixels of the mask are added to it while the whole stays
    under ``merge_max_area`` x the expected area: an object of several colours, or lit from one side, can be
    cut into parts by a band the change test misses (a can's red cap above a rim of the wall's colour). At 6
    px seed-1 t018's L-bracket upright, beyond the dark edge where it meets its plate, joins the plate (IoU
    0.46 -> 0.65; no other mask of seed 0, seed 1 or hard seed 0 changed by more than 0.05 IoU), but the task
    still stopped at footprint, and ``lift_clouds.grow_front_m`` now recovers that upright from the depth:
    kept at 3 px, as every benchmark sweep ran. 0 disables."""
    merge_max_area: float = Field(1.5, gt=0)
    """Upper bound of a merged mask, times the object's expected pixel area there (``merge_near_px``)."""
    backend: Literal["weightfree", "sam"] = "weightfree"
    """``weightfree``: the masks above; ``sam``: each of them (object view and goal) refined by SAM
    (transformers, local ``sam_weights``), prompted with its box and points inside it, or with the object's
    name where the weights are a text-promptable SAM 3."""
    sam_weights: str | None = None
    """Local SAM weights folder (SamModel, Sam2Model, Sam3TrackerModel or Sam3Model, what ``save_pretrained``
    writes); nothing is downloaded. Needed by ``sam``."""
    sam_device: str = "auto"
    """Torch device of ``sam``: auto (cuda > mps > cpu), cpu, cuda, cuda:1, mps."""
    sam_points: int = Field(3, ge=0)
    """Positive points prompted with the box, each where the weight-free mask is thickest (spread apart)."""


class EstimateDepthConfig(Section):
    backend: Literal["auto", "file", "sim", "depth_anything", "none"] = "auto"
    """Monocular depth of the goal image: ``file`` takes the task's goal_depth, ``sim`` the benchmark's
    simulated depth of the chosen candidate, ``depth_anything`` runs Depth Anything (transformers, local
    ``weights``) on the goal image, ``none`` uses no goal depth: the support comes from the scene depth under
    the goal mask's base and the position from the mask's outline alone (tasks/support_from_mask.py).
    ``auto`` picks file when the task has a goal_depth, else sim when it has sim candidates, else
    depth_anything when ``weights`` is set, else none."""
    weights: str | None = None
    """Local Depth Anything weights folder (what ``save_pretrained`` writes: config.json, the weights,
    preferably preprocessor_config.json); nothing is downloaded. Needed by ``depth_anything``."""
    variant: Literal["relative", "metric"] = "relative"
    """``relative``: the model outputs relative inverse depth (kind relative_inverse); ``metric``: metres
    (kind metric). Must match the weights' depth_estimation_type where their config names one."""
    device: str = "auto"
    """Torch device of ``depth_anything``: auto (cuda > mps > cpu), cpu, cuda, cuda:1, mps."""
    reference_focal_px: float | None = Field(None, gt=0)
    """Metric variant only: the focal length (pixels) the model was trained at; its output is scaled by
    the goal image's focal length over this. Unset: the output is taken as metres as is."""


class AlignDepthConfig(Section):
    space: Literal["auto", "inverse", "depth"] = "auto"
    """Space of the affine fit ``s * D_est + b``: ``inverse`` (1/metres) or ``depth`` (metres); ``auto``
    is inverse for relative_inverse estimates and depth for relative and metric ones."""
    mask_dilate_px: int = Field(15, ge=0)
    """The goal mask is dilated by this (pixels) before its complement is used for the fit."""
    max_fit_pixels: int = Field(20000, ge=100)
    """Fit pixels are subsampled to at most this many (seeded)."""
    min_fit_pixels: int = Field(200, ge=2)
    """Fewer usable fit pixels than this: DepthAlignmentFailed."""
    ransac_iterations: int = Field(300, ge=1)
    """RANSAC iterations, each fitting (s, b) to two pixels."""
    inlier_m: float = Field(0.02, gt=0)
    """Inlier threshold, metres, plus ``inlier_rel`` times the scene depth."""
    inlier_rel: float = Field(0.02, ge=0)
    """Depth-proportional part of the inlier threshold."""
    irls_iterations: int = Field(10, ge=0)
    """Huber IRLS iterations refining the RANSAC model."""
    huber_k: float = Field(1.345, gt=0)
    """Huber threshold in units of the robust (MAD) residual scale."""
    max_depth_m: float = Field(30.0, gt=0)
    """Aligned depths above this (or non-positive) are marked invalid, metres."""
    seed: int = 0
    """Seed of the subsampling and RANSAC."""
    local_ring_px: int = Field(20, ge=0)
    """Width of the ring of unchanged pixels around the (dilated) goal mask whose scene/goal depth ratio
    rescales the depth near the object (the model's local warp); 0 disables, pixels."""
    min_local_pixels: int = Field(50, ge=1)
    """Fewer valid ring pixels than this: no local correction."""


# Stage sections that live beside their stage.
from tasks.execute import ExecuteConfig  # noqa: E402
from tasks.refine_flow import RefineFlowConfig  # noqa: E402
from tasks.seed_path import SeedPathConfig  # noqa: E402


class GoalCheckConfig(Section):
    """``check_goal`` (tasks/goal_check.py): is the registered goal image the scene with only the object placed?
    Figures below: ``python -m tasks.bench.foresight_check`` on the tuning seeds 0 and 1 (realistic, hard)."""

    enabled: bool = True
    """False accepts every goal image unchecked."""
    edge_contrast: float = Field(0.06, gt=0)
    """An edge is a brightness-normalised colour gradient over this (relative change per pixel), set on seed-0
    images: above the sensor noise of their plain walls, below the contrast of their table speckles."""
    min_changed_share: float = Field(0.35, ge=0, le=1)
    """A changed part outside the placed object is measured where at least this share of the edge length around
    it (15 px windows) is new or lost, and counts with ``min_changed_edge_cm`` when its changed region's outline
    changed by as much. Seed 0: 0.30-0.50 caught the same hallucinations, 0.35 rejected the fewest good images."""
    min_changed_edge_cm: float = Field(60.0, gt=0)
    """... more than this length of new or lost edges (cm on the scene surface, through the scene depth) along a
    changed outline is a change of structure. Seed 0: 80-120 cm missed 1-3 more of the 41 hallucinations."""
    min_new_edge_cm: float = Field(75.0, gt=0)
    """A part with more than this length of the goal's edges that the scene lacks (cm) is a change of structure
    whatever its outline: something appeared (the editor's blur and compression lose fine edges, they make
    none). Seeds 0-1: good images' parts had at most 69 cm but two (100, 188); missed added objects 77-136 cm."""
    large_changed_edge_cm: float = Field(200.0, gt=0)
    """A part with more new or lost edges than this (cm) is a change of structure whatever its outline (a box
    removed from a stack whose recoloured top box keeps the outline). Seed 0: 150-400 cm traded one catch for
    one good image rejected."""
    object_band: float = Field(0.3, ge=0)
    """Changes within this x the placed object's height (pixels) of its mask are the object's own (its outline,
    parts the mask missed: a white bowl's rim). Seeds 0-1: 0.15 rejected 3.8 % of the good images whose goal mask
    is right, 0.3 1.5 %, and caught one hallucination fewer (47 of 53)."""
    shadow_reach: float = Field(4.0, ge=0)
    """Shadow-like changes (darker, the scene's chromaticity) within this x the object's height of it are its
    cast shadow. At 2 a spray can's shadow on the floor below the box it stood on (seed-0 realistic t022) was
    a change; 4 caught every seed-0 hallucination that 2 caught."""
    min_object_similarity: float = Field(0.2, ge=0, le=1)
    """The placed object's palette histogram similarity with the object view's must reach this (seed 0: goal
    masks on the true object, IoU > 0.5, had 0.29 or more)."""
    min_object_changed_share: float = Field(0.2, ge=0, le=1)
    """The edges in and around the goal mask must have changed by at least this share, else the mask lies on a
    recoloured surface, not on a placed object (seed 0: masks on the true object had 0.29 or more, masks off it
    mostly below 0.2)."""


class PipelineConfig(Section):
    """All pipeline settings; one section per stage (the section is part of the stage's cache key)."""

    grounding: Literal["contact", "centroid"] = "contact"
    """Where the real object is set: on the contact footprint (paper) or at the generated object's
    centroid (ablation)."""
    retry: RetryConfig = RetryConfig()
    """Retries of transient errors."""
    load_task: LoadTaskConfig = LoadTaskConfig()
    """Task-folder validation."""
    foresight: ForesightConfig = ForesightConfig()
    """Visual foresight (goal image)."""
    register_goal: RegisterGoalConfig = RegisterGoalConfig()
    """Goal-to-scene registration."""
    goal_check: GoalCheckConfig = GoalCheckConfig()
    """The check ``foresight`` applies to each goal image before it is used (hallucinations, no object)."""
    segment: SegmentConfig = SegmentConfig()
    """Object masks in the object view and the registered goal image."""
    estimate_depth: EstimateDepthConfig = EstimateDepthConfig()
    """Monocular depth of the goal image."""
    align_depth: AlignDepthConfig = AlignDepthConfig()
    """Scale and shift of the goal depth against the scene depth."""
    lift_clouds: LiftCloudsConfig = LiftCloudsConfig()
    """The three world-frame point clouds."""
    footprint: FootprintConfig = FootprintConfig()
    """Contact footprint of the placed object on its support."""
    place_object: PlaceObjectConfig = PlaceObjectConfig()
    """The real object set on the footprint."""
    seed_path: SeedPathConfig = SeedPathConfig()
    """OMPL seed path of the object pose."""
    refine_flow: RefineFlowConfig = RefineFlowConfig()
    """Sequential convex refinement of the object flow."""
    execute: ExecuteConfig = ExecuteConfig()
    """Execution in MuJoCo (the AM, its controllers, realism knobs)."""
    vehicle: VehicleConfig = VehicleConfig()
    """Flying a MAVLink vehicle (``aeroplace execute --target mavlink://...``): link, setpoint stream, safety
    gate. No stage reads it, so it is in no cache key."""


def validate_config(data: dict, source: str) -> PipelineConfig:
    """``data`` as a ``PipelineConfig``; ``ConfigError`` naming ``source`` and the first bad field otherwise."""
    try:
        return PipelineConfig.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ConfigError(f"{source}: field '{field}': {err['msg']}") from None


def load_config(user_file: Path | None = None, config_dir: Path = CONFIG_DIR) -> PipelineConfig:
    """Defaults from ``config_dir/pipeline.yaml``, with ``user_file`` (partial) merged over them."""
    default_path = Path(config_dir) / "pipeline.yaml"
    data = read_yaml(default_path)
    validate_config(data, str(default_path))
    if user_file is not None:
        user = read_yaml(Path(user_file))
        if not isinstance(user, dict):
            raise ConfigError(f"{user_file}: expected a mapping at the top level")
        validate_config(deep_merge(data, user), str(user_file))
        data = deep_merge(data, user)
    return validate_config(data, str(user_file or default_path))
