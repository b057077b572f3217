"""What the local-weights backends share: install checks, the weights folder, the device, the loading.

A local backend (``depth``, ``masks``, ``editors_local``) runs a model from a folder that ``save_pretrained``
wrote (or a downloaded Hugging Face snapshot); nothing is ever downloaded. Each module keeps its own
``functools.lru_cache``'d ``_load(path, device, ...)``, so that a sweep loads a model once per process and the
tests can inspect or replace one backend's loader without touching the others; the steps inside it come from
here. torch and transformers are imported inside the functions only: the core install stays weight-free.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["INSTALL_HINT", "READ_ERRORS", "import_or_fail", "weights_folder", "pick_device", "first_line",
           "from_folder", "load_local", "to_model"]

INSTALL_HINT = 'pip install -e ".[models]"'
READ_ERRORS: tuple[type[Exception], ...] = (OSError, ValueError, KeyError)
"""What ``from_pretrained`` raises for a folder it cannot read (missing or malformed files, unknown types)."""


def import_or_fail(names: tuple[str, ...], what: str, error: Callable[[str], Exception]) -> None:
    """Import each module in ``names``; a missing one raises ``error`` with one line naming ``what`` needs it
    and the install command."""
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError:
            raise error(f"{what} needs {' and '.join(names)} ({name} is not installed): {INSTALL_HINT}") from None


def weights_folder(path: str | None, field: str, error: Callable[[str], Exception]) -> Path:
    """The local weights folder ``path`` (config field ``field``), resolved; unset, missing or not a folder
    raises ``error`` with one line."""
    if not path:
        raise error(f"{field} is not set: give the local weights folder (e.g. --config with '{field}: /path')")
    p = Path(path).expanduser()
    if not p.exists():
        raise error(f"{field} {p} does not exist (a local weights folder is needed; nothing is downloaded)")
    if not p.is_dir():
        raise error(f"{field} {p} is not a folder (give the folder save_pretrained wrote, with config.json)")
    if not (p / "config.json").is_file() and not (p / "model_index.json").is_file():
        raise error(f"{field} {p} holds no config.json (nor model_index.json): not a weights folder")
    return p.resolve()


def pick_device(requested: str = "auto") -> str:
    """The torch device: ``requested`` as given, or for ``auto`` cuda > mps > cpu."""
    import torch

    if requested != "auto":
        return requested
    if torch.cuda.is_available():
        return "cuda"
    mps = getattr(torch.backends, "mps", None)
    if mps is not None and mps.is_available():
        return "mps"
    return "cpu"


def first_line(e: BaseException) -> str:
    """The first line of ``e``'s message, or its class name when it has none (error messages stay one line)."""
    return str(e).splitlines()[0] if str(e) else type(e).__name__


def from_folder(cls: Any, path: str, fail: Callable[[str], Exception] | None = None) -> Any:
    """``cls.from_pretrained(path)`` from local files only. With ``fail``, a folder it cannot read
    (``READ_ERRORS``) raises ``fail(first line of the error)`` instead, without the chained traceback;
    without it, the error propagates as raised."""
    try:
        return cls.from_pretrained(path, local_files_only=True)
    except READ_ERRORS as e:
        if fail is None:
            raise
        raise fail(first_line(e)) from None


def load_local(path: str, device: str, model_cls: Any, processor_cls: Any, default_processor: Callable[[Any], Any],
               *, model_fail: Callable[[str], Exception] | None = None,
               processor_errors: tuple[type[Exception], ...] = READ_ERRORS) -> tuple[Any, Any]:
    """(model, processor) from the local weights folder ``path``: ``model_cls``'s model in eval mode on
    ``device``, and ``processor_cls``'s processor from the folder, or ``default_processor(model)`` when the
    folder has none (``processor_errors`` raised reading it; ``default_processor`` may itself raise).
    ``model_fail``: as ``from_folder``'s ``fail``, for the model."""
    model = from_folder(model_cls, path, model_fail)
    try:
        processor = processor_cls.from_pretrained(path, local_files_only=True)
    except processor_errors:
        processor = default_processor(model)
    return model.to(device).eval(), processor


def to_model(inputs: Any, model: Any) -> dict:
    """The processor's tensors (a mapping of name to tensor, others dropped) on ``model``'s device, the
    floating ones in its dtype (a half-precision model takes half-precision pixels)."""
    import torch

    param = next(model.parameters())
    return {k: (v.to(param.device, dtype=param.dtype) if v.is_floating_point() else v.to(param.device))
            for k, v in inputs.items() if isinstance(v, torch.Tensor)}
