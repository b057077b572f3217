"""Image-editor API backends of ``foresight``: ``gemini`` (google-genai SDK) and ``openai`` (openai SDK).

Both take the object view and the scene view (in that order: the prompt speaks of "the first image"
and "the second image") as PNG bytes and the prompt in one request, and return the edited image as
an ``EditResult``. The SDKs' own retries are off; ``_with_retries`` retries timeouts, connection
errors, HTTP 429 and 5xx with exponential backoff, and nothing else: a refused key, a safety refusal
or a bad request fails at once with one line (``EditorError``, a ``ForesightFailed``). The API key is
read from the environment, passed to the SDK and nowhere else: every message that leaves this module
is scrubbed of it, and the exceptions raised here carry no SDK exception as their cause or context.
"""

from __future__ import annotations

import enum
import logging
import os
import time
import urllib.parse
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tasks.config import ForesightConfig
from tasks.foresight import ForesightFailed

__all__ = ["EditResult", "EditorError", "edit_gemini", "edit_openai", "DEFAULT_MODELS", "KEY_ENV", "png_bytes",
           "decode_image"]

log = logging.getLogger(__name__)

DEFAULT_MODELS = {"gemini": "gemini-3-pro-image-preview", "openai": "gpt-image-1"}
"""The model each API backend asks when ``foresight.model_id`` is None."""
KEY_ENV = {"gemini": ("GEMINI_API_KEY", "GOOGLE_API_KEY"), "openai": ("OPENAI_API_KEY",)}
"""Environment variables holding each backend's API key, in the order they are read."""
MAX_BACKOFF_S = 60.0
"""Longest wait between two tries of one request, seconds."""

# Gemini's finish / block reasons that mean the request was refused (not merely answered without an image).
_GEMINI_REFUSALS = {"SAFETY", "PROHIBITED_CONTENT", "BLOCKLIST", "SPII", "RECITATION", "IMAGE_SAFETY",
                    "IMAGE_PROHIBITED_CONTENT", "IMAGE_RECITATION", "MODEL_ARMOR", "JAILBREAK"}
_OPENAI_REFUSALS = {"content_policy_violation", "moderation_blocked"}
_GEMINI_ASPECTS = ("1:1", "2:3", "3:2", "3:4", "4:3", "4:5", "5:4", "9:16", "16:9", "21:9")
_OPENAI_SIZES = ("1024x1024", "1536x1024", "1024x1536")
# Exception classes (by name: httpx and its fork httpx2 have the same names) of a timeout or a lost connection.
_NETWORK_NAMES = {"TimeoutException", "NetworkError", "ConnectError", "ReadError", "WriteError",
                  "RemoteProtocolError", "APIConnectionError", "APITimeoutError", "TransportError"}


@dataclass(frozen=True)
class EditResult:
    """What an image editor returned for one request."""

    rgb: np.ndarray
    """(H, W, 3) uint8 RGB edited image, in the editor's own pixel grid."""
    model_id: str
    """Model that made it."""
    request_id: str
    """The API's id of the successful request (a response id or header), else one we made up (and sent)."""
    latency_s: float
    """Wall time of the successful request, seconds (retries and backoff not included)."""
    attempts: int
    """HTTP tries it took (1: the first one succeeded)."""


class EditorError(ForesightFailed):
    """An image editor gave no image. ``kind``: ``setup`` (SDK or key missing), ``auth`` (key refused),
    ``refused`` (safety), ``no_image`` (answered without an image: worth asking again), ``transient``
    (retries used up), ``failed`` (anything else)."""

    def __init__(self, message: str, kind: str = "failed"):
        super().__init__(message)
        self.kind = kind


class _Retry(Exception):
    """One try failed in a way worth retrying; ``reason`` is already scrubbed."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


# -- helpers ------------------------------------------------------------------------------------------------------


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 RGB image."""
    import cv2

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb.astype(np.uint8)[..., ::-1]))
    if not ok:
        raise ValueError("could not encode the image as PNG")
    return buf.tobytes()


def decode_image(data: bytes) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB from encoded image bytes (PNG, JPEG, WebP; alpha dropped), or None."""
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return None if img is None else np.ascontiguousarray(img[..., ::-1])


def _scrub(text: Any, key: str | None, limit: int = 300) -> str:
    """``text`` without ``key`` (plain or URL-quoted), on one line, at most ``limit`` characters."""
    s = " ".join(str(text).split())
    if key:
        for form in {key, urllib.parse.quote(key, safe=""), urllib.parse.quote_plus(key)}:
            s = s.replace(form, "***")
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _api_key(backend: str) -> tuple[str, str]:
    """(key, the variable it came from); a missing key is an ``EditorError`` naming the variables."""
    names = KEY_ENV[backend]
    for name in names:
        value = os.environ.get(name, "").strip()
        if value:
            return value, name
    raise EditorError(f"foresight {backend}: no API key; set {' or '.join(names)} in the environment", kind="setup")


def _import_error(backend: str, package: str) -> EditorError:
    return EditorError(f"foresight {backend}: the {package} package is not installed; "
                       f"pip install -e \".[apis]\"", kind="setup")


def _name(value: Any) -> str:
    """An enum's value or anything else as text."""
    return str(value.value if isinstance(value, enum.Enum) else value)


def _is_network(exc: BaseException) -> bool:
    return isinstance(exc, (TimeoutError, ConnectionError)) or any(
        c.__name__ in _NETWORK_NAMES for c in type(exc).__mro__)


def _is_timeout(exc: BaseException) -> bool:
    return isinstance(exc, TimeoutError) or any("Timeout" in c.__name__ for c in type(exc).__mro__)


def _network_failure(backend: str, exc: BaseException, cfg: ForesightConfig, key: str) -> _Retry:
    if _is_timeout(exc):
        return _Retry(f"timed out after {cfg.request_timeout_s:g} s")
    return _Retry(f"connection failed ({type(exc).__name__}: {_scrub(exc, key, 120)})")


def _status_failure(backend: str, status: int, message: str, key_var: str) -> Exception:
    """The error for an HTTP error status: ``_Retry`` for 429 and 5xx, else a final ``EditorError``."""
    if status in (401, 403):
        line = f"foresight {backend}: the API refused the key (HTTP {status}); check {key_var}"
        # A 401 is always the key; a 403 may also be a project or region without access: say what the API said.
        return EditorError(line + (f" ({message})" if status == 403 and message else ""), kind="auth")
    if status == 429 or status >= 500:
        return _Retry(f"HTTP {status}" + (f": {message}" if message else ""))
    return EditorError(f"foresight {backend}: the API rejected the request (HTTP {status}): {message}")


def _backoff_s(cfg: ForesightConfig, retry: int) -> float:
    """Wait before retry number ``retry`` (0-based): ``retry_backoff_s * 2**retry``, capped."""
    return min(cfg.retry_backoff_s * 2.0**retry, MAX_BACKOFF_S)


def _with_retries(backend: str, cfg: ForesightConfig, once: Callable[[], Any]) -> tuple[Any, float, int]:
    """Call ``once`` until it returns or fails finally; (its result, its wall time, tries made).

    ``once`` raises ``_Retry`` for a failure worth retrying and ``EditorError`` for a final one."""
    tries = cfg.request_retries + 1
    reason = ""
    for k in range(tries):
        if k:
            wait = _backoff_s(cfg, k - 1)
            log.warning("foresight %s: try %d of %d failed (%s); retrying in %.2g s", backend, k, tries, reason, wait)
            time.sleep(wait)
        t0 = time.perf_counter()
        try:
            out = once()
        except _Retry as e:
            reason = e.reason
            continue
        return out, time.perf_counter() - t0, k + 1
    # Raised outside the except clause: the exception carries no SDK exception as its context.
    raise EditorError(f"foresight {backend}: {tries} tries failed; the last: {reason}", kind="transient")


# -- Gemini -------------------------------------------------------------------------------------------------------


def _nearest_aspect(rgb: np.ndarray, choices: tuple[str, ...], sep: str) -> str:
    h, w = rgb.shape[:2]

    def misfit(c: str) -> float:
        a, b = (float(x) for x in c.split(sep))
        return abs(np.log((a / b) / (w / h)))

    return min(choices, key=misfit)


def edit_gemini(object_rgb: np.ndarray, scene_rgb: np.ndarray, prompt: str, cfg: ForesightConfig) -> EditResult:
    """One edited image from Gemini (``generateContent`` with both images and the prompt, image output).

    Key: ``GEMINI_API_KEY``, else ``GOOGLE_API_KEY``. ``cfg.seed`` is sent as the generation seed and the
    output aspect ratio is the supported one nearest the scene's."""
    try:
        from google import genai
        from google.genai import errors as genai_errors
        from google.genai import types
    except ImportError:
        raise _import_error("gemini", "google-genai") from None
    key, key_var = _api_key("gemini")
    model = cfg.model_id or DEFAULT_MODELS["gemini"]
    # v1beta: where the image models and image output live; one try per call: the retries are ours.
    http = types.HttpOptions(base_url=cfg.base_url, api_version="v1beta",
                             timeout=max(1, round(cfg.request_timeout_s * 1000)),
                             retry_options=types.HttpRetryOptions(attempts=1))
    client = genai.Client(api_key=key, vertexai=False, http_options=http)
    contents = [prompt, types.Part.from_bytes(data=png_bytes(object_rgb), mime_type="image/png"),
                types.Part.from_bytes(data=png_bytes(scene_rgb), mime_type="image/png")]
    config = types.GenerateContentConfig(
        response_modalities=["IMAGE"], seed=cfg.seed,
        image_config=types.ImageConfig(aspect_ratio=_nearest_aspect(scene_rgb, _GEMINI_ASPECTS, ":")))

    def once() -> Any:
        failure: Exception | None = None
        try:
            response = client.models.generate_content(model=model, contents=contents, config=config)
        except genai_errors.APIError as e:
            message = _scrub(f"{e.status or ''} {e.message or ''}", key)
            if int(e.code or 0) == 400 and ("API_KEY_INVALID" in str(e.details) or "api key" in message.lower()):
                # Gemini answers a wrong key with 400 INVALID_ARGUMENT, reason API_KEY_INVALID
                failure = EditorError(f"foresight gemini: the API refused the key (HTTP 400 API_KEY_INVALID); "
                                      f"check {key_var}", kind="auth")
            else:
                failure = _status_failure("gemini", int(e.code or 0), message, key_var)
        except Exception as e:  # noqa: BLE001 - every SDK failure becomes one of ours, scrubbed
            failure = (_network_failure("gemini", e, cfg, key) if _is_network(e) else
                       EditorError(f"foresight gemini: the request failed ({type(e).__name__}: {_scrub(e, key)})"))
        if failure is not None:
            raise failure
        return response

    try:
        response, latency, tries = _with_retries("gemini", cfg, once)
    finally:
        _close(client)
    rgb = _gemini_image(response, key)
    request_id = getattr(response, "response_id", None) or uuid.uuid4().hex
    log.info("foresight gemini: %s answered in %.2f s (request %s, %d tries)", model, latency, request_id, tries)
    return EditResult(rgb=rgb, model_id=model, request_id=str(request_id), latency_s=float(latency), attempts=tries)


def _gemini_image(response: Any, key: str) -> np.ndarray:
    """The first image part of a ``GenerateContentResponse``, or the ``EditorError`` saying why there is none."""
    feedback = getattr(response, "prompt_feedback", None)
    block = getattr(feedback, "block_reason", None) if feedback is not None else None
    if block:
        why = _name(block) + (f": {feedback.block_reason_message}" if getattr(feedback, "block_reason_message", None)
                              else "")
        raise EditorError(f"foresight gemini: the request was refused: the prompt was blocked ({_scrub(why, key)})",
                          kind="refused")
    candidates = getattr(response, "candidates", None) or []
    texts = []
    for cand in candidates:
        for part in getattr(getattr(cand, "content", None), "parts", None) or []:
            blob = getattr(part, "inline_data", None)
            if blob is not None and blob.data and (blob.mime_type or "image/").startswith("image/"):
                rgb = decode_image(blob.data)
                if rgb is None:
                    raise EditorError(f"foresight gemini: the returned image ({blob.mime_type}) could not be decoded",
                                      kind="no_image")
                return rgb
            if getattr(part, "text", None):
                texts.append(part.text)
    finish = _name(candidates[0].finish_reason) if candidates and candidates[0].finish_reason else "none"
    message = getattr(candidates[0], "finish_message", None) if candidates else None
    detail = f"finish reason {finish}" + (f": {message}" if message else "")
    if finish in _GEMINI_REFUSALS:
        raise EditorError(f"foresight gemini: the request was refused ({_scrub(detail, key)})", kind="refused")
    said = f"; it said: {' '.join(texts)}" if texts else ""
    raise EditorError(f"foresight gemini: the response held no image ({_scrub(detail + said, key)})", kind="no_image")


def _close(client: Any) -> None:
    try:
        client.close()
    except Exception:  # noqa: BLE001 - closing is best effort
        pass


# -- OpenAI -------------------------------------------------------------------------------------------------------


def edit_openai(object_rgb: np.ndarray, scene_rgb: np.ndarray, prompt: str, cfg: ForesightConfig) -> EditResult:
    """One edited image from OpenAI's image edit endpoint (both images, object first, and the prompt).

    Key: ``OPENAI_API_KEY``. GPT Image models are asked for the supported size nearest the scene's aspect."""
    try:
        import openai
    except ImportError:
        raise _import_error("openai", "openai") from None
    key, key_var = _api_key("openai")
    model = cfg.model_id or DEFAULT_MODELS["openai"]
    client = openai.OpenAI(api_key=key, base_url=cfg.base_url, timeout=cfg.request_timeout_s, max_retries=0)
    images = [("object.png", png_bytes(object_rgb), "image/png"), ("scene.png", png_bytes(scene_rgb), "image/png")]
    kwargs: dict[str, Any] = {"model": model, "image": images, "prompt": prompt, "n": 1}
    if model.startswith("gpt-image"):
        kwargs["size"] = _nearest_aspect(scene_rgb, _OPENAI_SIZES, "x")
    else:  # the older image models answer with a URL unless asked for the data
        kwargs["response_format"] = "b64_json"

    def once() -> Any:
        client_request_id = uuid.uuid4().hex  # OpenAI logs it with the request; ours when the answer names none
        failure: Exception | None = None
        try:
            raw = client.images.with_raw_response.edit(**kwargs,
                                                       extra_headers={"X-Client-Request-Id": client_request_id})
            parsed = raw.parse()
        except openai.APIStatusError as e:
            failure = _openai_status_failure(e, key, key_var)
        except Exception as e:  # noqa: BLE001 - every SDK failure becomes one of ours, scrubbed
            failure = (_network_failure("openai", e, cfg, key) if _is_network(e) else
                       EditorError(f"foresight openai: the request failed ({type(e).__name__}: {_scrub(e, key)})"))
        if failure is not None:
            raise failure
        return parsed, raw.headers.get("x-request-id") or client_request_id

    try:
        (response, request_id), latency, tries = _with_retries("openai", cfg, once)
    finally:
        _close(client)
    rgb = _openai_image(response)
    log.info("foresight openai: %s answered in %.2f s (request %s, %d tries)", model, latency, request_id, tries)
    return EditResult(rgb=rgb, model_id=model, request_id=str(request_id), latency_s=float(latency), attempts=tries)


def _openai_status_failure(e: Any, key: str, key_var: str) -> Exception:
    status = int(getattr(e, "status_code", 0) or 0)
    body = e.body if isinstance(getattr(e, "body", None), dict) else {}
    body = body.get("error", body) if isinstance(body.get("error"), dict) else body
    message = _scrub(body.get("message") or getattr(e, "message", "") or "", key)
    code = str(getattr(e, "code", None) or body.get("code") or "")
    if code in _OPENAI_REFUSALS or (status == 400 and body.get("type") == "image_generation_user_error"
                                    and "safety" in message.lower()):
        return EditorError(f"foresight openai: the request was refused ({code or 'safety system'}: {message})",
                           kind="refused")
    if status == 429 and code == "insufficient_quota":  # no retry helps: the account has no quota left
        return EditorError(f"foresight openai: the account's quota is used up (HTTP 429): {message}")
    return _status_failure("openai", status, message, key_var)


def _openai_image(response: Any) -> np.ndarray:
    data = getattr(response, "data", None) or []
    b64 = getattr(data[0], "b64_json", None) if data else None
    if not b64:
        raise EditorError("foresight openai: the response held no image data (b64_json)", kind="no_image")
    import base64
    import binascii

    try:
        raw = base64.b64decode(b64, validate=False)
    except (binascii.Error, ValueError):
        raw = b""
    rgb = decode_image(raw) if raw else None
    if rgb is None:
        raise EditorError("foresight openai: the returned image could not be decoded", kind="no_image")
    return rgb
