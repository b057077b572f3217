"""``foresight``: get the goal image (visual foresight, paper section III-B) and check it.

Backends: ``file`` (a goal image made elsewhere, from the task folder), ``sim`` (the benchmark's
simulated editor, whose candidates were rendered at generation time), and the image editors
``gemini`` and ``openai`` (APIs, ``tasks/models/editors.py``) and ``diffusers`` (local weights,
``tasks/models/editors_local.py``), imported only when named. Each editor gets the object view first,
the scene view second and the prompt. A QA check rejects unusable images; the next attempt then asks
again (a model backend with the next seed, ``sim`` takes the next candidate), up to ``max_attempts``.
"""

from __future__ import annotations

import re

import numpy as np

from artifacts.grounding import GoalImage
from artifacts.inputs import TaskInputs
from tasks.config import ForesightConfig
from tasks.errors import AeroplaceError

__all__ = ["foresight", "build_prompt", "qa_check", "choose_backend", "ForesightFailed", "MODEL_BACKENDS"]

MODEL_BACKENDS = ("gemini", "openai", "diffusers")
"""Backends that ask an image editor (chosen only when the config names one)."""
_SEEDED = ("gemini", "diffusers")  # backends that take a seed: attempt k asks with cfg.seed + k


class ForesightFailed(AeroplaceError):
    """No acceptable goal image could be obtained."""


def choose_backend(task: TaskInputs, cfg: ForesightConfig) -> str:
    """The backend to use: the configured one, or for ``auto`` file > sim."""
    if cfg.backend != "auto":
        return cfg.backend
    if task.goal_image is not None:
        return "file"
    if task.sim_candidates:
        return "sim"
    raise ForesightFailed("no goal_image in the task and no sim/ candidates; set foresight.backend to an image "
                          "editor (gemini, openai or diffusers)")


def build_prompt(task: TaskInputs, cfg: ForesightConfig) -> str:
    """Fill the prompt template (paper section IV-A) from the instruction."""
    # "place the red mug on the top shelf" -> tail "on the top shelf"
    tail = re.sub(rf"^.*?\b{re.escape(task.object_name)}\b", "", task.instruction, count=1, flags=re.I).strip()
    # The template goes on after the tail: a question's or a sentence's end mark would end it there.
    tail = tail.rstrip("?!. ")
    return cfg.prompt_template.format(object=task.object_name, scene=task.scene_name, instruction=task.instruction,
                                      instruction_tail=tail or task.instruction)


def qa_check(image: np.ndarray, task: TaskInputs, cfg: ForesightConfig) -> tuple[bool, str]:
    """Reject goal images that cannot show the scene from the same camera: wrong aspect, too small, blank."""
    h, w = image.shape[:2]
    aspect, scene_aspect = w / h, task.width / task.height
    change = abs(aspect / scene_aspect - 1.0)
    if change > cfg.qa_max_aspect_change:
        return False, f"aspect {w}x{h} differs from the scene's {task.width}x{task.height} by {100 * change:.0f}%"
    if w < cfg.qa_min_size_fraction * task.width:
        return False, f"width {w} px is below {cfg.qa_min_size_fraction:.0%} of the scene's {task.width} px"
    if float(image.std()) < 2.0:
        return False, "image is blank"
    return True, f"ok ({w}x{h}, aspect change {100 * change:.1f}%)"


def foresight(task: TaskInputs, cfg: ForesightConfig) -> GoalImage:
    """Produce the goal image for ``task``; raise ``ForesightFailed`` when every attempt is rejected."""
    backend = choose_backend(task, cfg)
    prompt = build_prompt(task, cfg)
    if backend in MODEL_BACKENDS:
        return _from_editor(task, cfg, backend, prompt)
    if backend == "file":
        if task.goal_image is None:
            raise ForesightFailed("foresight.backend is 'file' but the task has no goal_image")
        candidates = [task.goal_image]
        prompt = ""
    elif backend == "sim":
        if not task.sim_candidates:
            raise ForesightFailed("foresight.backend is 'sim' but the task has no sim/candidates.json")
        candidates = [c.image for c in task.sim_candidates]
    else:  # pragma: no cover - Literal validation makes this unreachable
        raise ForesightFailed(f"unknown backend {backend}")
    reasons = []
    for attempt, image in enumerate(candidates[: cfg.max_attempts]):
        ok, why = qa_check(image, task, cfg)
        if ok:
            return GoalImage(rgb=image, backend=backend, prompt=prompt, attempt=attempt, qa_passed=True, qa_reason=why)
        reasons.append(f"attempt {attempt}: {why}")
    raise ForesightFailed("QA rejected every goal image: " + "; ".join(reasons))


def _editor(backend: str):
    """The edit function of a model backend, imported now (the SDKs and weights stay out of the core install)."""
    if backend == "gemini":
        from tasks.models.editors import edit_gemini

        return edit_gemini
    if backend == "openai":
        from tasks.models.editors import edit_openai

        return edit_openai
    try:
        from tasks.models.editors_local import edit_diffusers
    except ModuleNotFoundError as e:
        if e.name == "tasks.models.editors_local":
            raise ForesightFailed("foresight diffusers: this install has no local editor backend "
                                  "(tasks/models/editors_local.py)") from None
        raise ForesightFailed(f"foresight diffusers: the {e.name} package is not installed; "
                              f"pip install -e \".[models]\"") from None
    return edit_diffusers


def _from_editor(task: TaskInputs, cfg: ForesightConfig, backend: str, prompt: str) -> GoalImage:
    """Ask the editor up to ``max_attempts`` times (attempt k with seed ``cfg.seed + k``) until QA accepts."""
    from tasks.models.editors import EditorError

    edit = _editor(backend)
    reasons = []
    for attempt in range(cfg.max_attempts):
        seed = cfg.seed + attempt if backend in _SEEDED else None
        try:
            result = edit(task.object_view.rgb, task.scene_view.rgb, prompt,
                          cfg if seed is None else cfg.model_copy(update={"seed": seed}))
        except EditorError as e:
            if e.kind != "no_image":  # a refused key or request, a missing SDK: asking again cannot help
                raise
            reasons.append(f"attempt {attempt}: {e}")
            continue
        image = np.asarray(result.rgb)
        ok, why = qa_check(image, task, cfg)
        if ok:
            return GoalImage(rgb=image, backend=backend, prompt=prompt, attempt=attempt, qa_passed=True, qa_reason=why,
                             model_id=result.model_id, request_id=result.request_id, seed=seed,
                             latency_s=float(result.latency_s))
        reasons.append(f"attempt {attempt}: {why}")
    raise ForesightFailed(f"{backend}: no acceptable goal image in {cfg.max_attempts} attempts: " + "; ".join(reasons))
