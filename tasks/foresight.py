"""``foresight``: get the goal image (visual foresight, paper section III-B) and check it.

Backends: ``file`` (a goal image made elsewhere, from the task folder), ``sim`` (the benchmark's
simulated editor, whose candidates were rendered at generation time), and the image editors
``gemini`` and ``openai`` (APIs, ``tasks/models/editors.py``) and ``diffusers`` (local weights,
``tasks/models/editors_local.py``), imported only when named. Each editor gets the object view first,
the scene view second and the prompt.

Each image is checked before it is used (``accept``): the QA check rejects unusable images (aspect, size,
blank); then the image is registered onto the scene (``register_goal``) and the goal check
(``tasks/goal_check.py``) rejects hallucinations (objects added, removed or moved) and images with no placed
object, or one that does not look like the object view. A rejected image is asked for again (a model backend
with the next seed, ``sim`` takes the next candidate) up to ``max_attempts``; then the stage fails with every
attempt's reason. The check runs here, not as a stage of its own, because a rejection must reach the loop that
asks again; ``register_goal`` and ``segment`` then repeat their work on the accepted image (deterministic, so
they agree with what was checked).
"""

from __future__ import annotations

import re
from typing import NamedTuple

import numpy as np

from artifacts.grounding import GoalImage
from artifacts.inputs import TaskInputs
from tasks.config import ForesightConfig, GoalCheckConfig, RegisterGoalConfig, SegmentConfig
from tasks.errors import AeroplaceError, RegistrationFailed, SegmentationFailed

__all__ = ["foresight", "build_prompt", "qa_check", "accept", "Verdict", "choose_backend", "ForesightFailed",
           "MODEL_BACKENDS", "REJECTION_KINDS", "rejection_kinds"]

MODEL_BACKENDS = ("gemini", "openai", "diffusers")
"""Backends that ask an image editor (chosen only when the config names one)."""
_SEEDED = ("gemini", "diffusers")  # backends that take a seed: attempt k asks with cfg.seed + k


REJECTION_KINDS = ("unusable", "unregistered", "incorrect_placement", "hallucination")
"""What a rejected goal image was: QA failed; not the scene (registration failed); the instruction not done (no
placed object); the scene altered (objects added, removed, moved, or another object placed)."""


class ForesightFailed(AeroplaceError):
    """No acceptable goal image could be obtained."""


class Verdict(NamedTuple):
    """Whether one goal image may be used, and why."""

    ok: bool
    kind: str
    """``ok`` or one of ``REJECTION_KINDS``."""
    reason: str
    figures: dict[str, float]


def rejection_kinds(text: str) -> list[str]:
    """The kinds of the rejections ``text`` lists as ``foresight`` words them (``attempt k (kind): ...``), in order:
    one ``rejected`` line, or a ``ForesightFailed`` message."""
    return [k for k in re.findall(r"\battempt \d+ \((\w+)\): ", text) if k in REJECTION_KINDS]


def choose_backend(task: TaskInputs, cfg: ForesightConfig) -> str:
    """The backend to use: ``goal_point`` for a task with a goal point (no image is made), else the configured
    one, or for ``auto`` file > sim."""
    if task.goal_point is not None:
        return "goal_point"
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


def accept(image: np.ndarray, task: TaskInputs, cfg: ForesightConfig, register: RegisterGoalConfig,
           seg: SegmentConfig, check: GoalCheckConfig | None) -> Verdict:
    """QA, then (unless ``check`` is None or disabled) registration and the goal check of one image."""
    from tasks.goal_check import check_goal
    from tasks.register_goal import register_goal

    ok, why = qa_check(image, task, cfg)
    if not ok:
        return Verdict(False, "unusable", why, {})
    if check is None or not check.enabled:
        return Verdict(True, "ok", why, {})
    probe = GoalImage(rgb=image, backend="", prompt="", attempt=0, qa_passed=True, qa_reason=why)
    try:
        reg = register_goal(probe, task, register)
    except RegistrationFailed as e:
        return Verdict(False, "unregistered", f"the scene cannot be registered: {e}", {})
    try:
        v = check_goal(reg, task, check, seg)
    except SegmentationFailed as e:
        # The object view has no object: no goal image can be judged, and ``segment`` will fail on its own.
        return Verdict(True, "ok", f"{why}; goal check skipped: the object view has no object mask ({e})", {})
    return Verdict(v.ok, v.kind, v.reason if not v.ok else f"{why}; {v.reason}", dict(v.figures))


def _accepted(image: np.ndarray, verdict: Verdict, attempt: int, rejected: list[str], **fields) -> GoalImage:
    return GoalImage(rgb=image, attempt=attempt, qa_passed=True, qa_reason=verdict.reason,
                     check_figures=verdict.figures, rejected=rejected, **fields)


def foresight(task: TaskInputs, cfg: ForesightConfig, register_goal: RegisterGoalConfig | None = None,
              segment: SegmentConfig | None = None, goal_check: GoalCheckConfig | None = None) -> GoalImage:
    """Produce the goal image for ``task``; raise ``ForesightFailed`` when every attempt is rejected.

    The pipeline passes the ``register_goal``, ``segment`` and ``goal_check`` sections; without
    ``goal_check`` only the QA check runs."""
    backend = choose_backend(task, cfg)
    if backend == "goal_point":  # the user said where: the scene itself stands in for the goal image
        u, v = task.goal_point
        return GoalImage(rgb=task.scene_view.rgb, backend="goal_point", prompt="", attempt=0, qa_passed=True,
                         qa_reason=f"goal point ({u:g}, {v:g}) of the scene image: no goal image is made")
    prompt = build_prompt(task, cfg)
    judge = lambda image: accept(image, task, cfg, register_goal or RegisterGoalConfig(),  # noqa: E731
                                 segment or SegmentConfig(), goal_check)
    if backend in MODEL_BACKENDS:
        return _from_editor(task, cfg, backend, prompt, judge)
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
    reasons: list[str] = []
    for attempt, image in enumerate(candidates[: cfg.max_attempts]):
        v = judge(image)
        if v.ok:
            return _accepted(image, v, attempt, reasons, backend=backend, prompt=prompt)
        reasons.append(f"attempt {attempt} ({v.kind}): {v.reason}")
    raise ForesightFailed(f"{backend}: every goal image was rejected ({len(reasons)} of {len(candidates)} tried): "
                          + "; ".join(reasons))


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


def _from_editor(task: TaskInputs, cfg: ForesightConfig, backend: str, prompt: str, judge) -> GoalImage:
    """Ask the editor up to ``max_attempts`` times (attempt k with seed ``cfg.seed + k``) until ``judge``
    accepts."""
    from tasks.models.editors import EditorError

    edit = _editor(backend)
    reasons: list[str] = []
    for attempt in range(cfg.max_attempts):
        seed = cfg.seed + attempt if backend in _SEEDED else None
        try:
            result = edit(task.object_view.rgb, task.scene_view.rgb, prompt,
                          cfg if seed is None else cfg.model_copy(update={"seed": seed}))
        except EditorError as e:
            if e.kind != "no_image":  # a refused key or request, a missing SDK: asking again cannot help
                raise
            reasons.append(f"attempt {attempt} (unusable): {e}")
            continue
        image = np.asarray(result.rgb)
        v = judge(image)
        if v.ok:
            return _accepted(image, v, attempt, reasons, backend=backend, prompt=prompt, model_id=result.model_id,
                             request_id=result.request_id, seed=seed, latency_s=float(result.latency_s))
        reasons.append(f"attempt {attempt} ({v.kind}): {v.reason}")
    raise ForesightFailed(f"{backend}: no acceptable goal image in {cfg.max_attempts} attempts: " + "; ".join(reasons))
