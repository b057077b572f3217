"""Each image API's wire format, as the loopback server (``loopback_api_support``) speaks it: Gemini
``generateContent`` JSON and OpenAI ``images/edits`` multipart, the replies a test queues and the requests it
reads back; and the inputs of the editor tests (images (H, W, 3) uint8 RGB, a task, a config, the API key)."""

from __future__ import annotations

import base64
import dataclasses
import email.parser
import email.policy
import json

import cv2
import numpy as np
import pytest
from loopback_api_support import Reply, Seen

from tasks.config import ForesightConfig
from tests.tasks.synth import tiny_task

KEY = "sk-LEAKCHECK-d41d8cd98f00b204e980"  # distinctive: searched for everywhere afterwards
H, W = 60, 80


def _b64_png(rgb: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    assert ok
    return base64.b64encode(buf.tobytes()).decode()


def _rgb(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None, "not an image"
    return img[..., ::-1]


class Gemini:
    name, module, key_var, model = "gemini", "google.genai", "GEMINI_API_KEY", "gemini-3-pro-image-preview"

    @staticmethod
    def ok(rgb, response_id="resp-gemini-1"):
        return Reply(200, {"candidates": [{"content": {"role": "model", "parts": [
            {"inlineData": {"mimeType": "image/png", "data": _b64_png(rgb)}}]}, "finishReason": "STOP", "index": 0}],
            "responseId": response_id, "modelVersion": Gemini.model})

    @staticmethod
    def error(status, message="failed", code=None):
        names = {400: "INVALID_ARGUMENT", 401: "UNAUTHENTICATED", 403: "PERMISSION_DENIED",
                 429: "RESOURCE_EXHAUSTED", 500: "INTERNAL", 503: "UNAVAILABLE"}
        return Reply(status, {"error": {"code": status, "message": message, "status": names.get(status, "UNKNOWN")}})

    @staticmethod
    def refusals(echo=""):
        return [Reply(200, {"promptFeedback": {"blockReason": "SAFETY", "blockReasonMessage": "unsafe" + echo},
                            "responseId": "r"}),
                Reply(200, {"candidates": [{"finishReason": "IMAGE_SAFETY", "finishMessage": "unsafe image" + echo,
                                            "index": 0}], "responseId": "r"})]

    @staticmethod
    def no_image():
        return Reply(200, {"candidates": [{"content": {"role": "model", "parts": [{"text": "I cannot draw that."}]},
                                           "finishReason": "STOP", "index": 0}], "responseId": "r"})

    @staticmethod
    def request(seen: Seen) -> tuple[str, list[np.ndarray], dict]:
        """(prompt, images in order, generationConfig) of a generateContent request."""
        assert seen.path == f"/v1beta/models/{Gemini.model}:generateContent", seen.path
        body = json.loads(seen.body)
        parts = [p for c in body["contents"] for p in c["parts"]]
        texts = [p["text"] for p in parts if "text" in p]
        # JSON bytes: the SDK sends base64 in its URL-safe alphabet (the API reads either)
        images = [_rgb(base64.urlsafe_b64decode(p["inlineData"]["data"].replace("+", "-").replace("/", "_")))
                  for p in parts if "inlineData" in p]
        # proto JSON: the API reads camelCase and snake_case names alike, and the SDK sends mime_type
        assert all((p["inlineData"].get("mimeType") or p["inlineData"].get("mime_type")) == "image/png"
                   for p in parts if "inlineData" in p)
        assert "text" in parts[0], "the prompt comes first"
        return " ".join(texts), images, body.get("generationConfig", {})

    @staticmethod
    def sent_key(seen: Seen) -> str:
        return seen.headers.get("x-goog-api-key", "")


class OpenAI:
    name, module, key_var, model = "openai", "openai", "OPENAI_API_KEY", "gpt-image-1"

    @staticmethod
    def ok(rgb, request_id="req_openai_1"):
        return Reply(200, {"created": 1700000000, "data": [{"b64_json": _b64_png(rgb)}]}, {"x-request-id": request_id})

    @staticmethod
    def error(status, message="failed", code=None):
        return Reply(status, {"error": {"message": message, "type": "invalid_request_error", "param": None,
                                        "code": code}})

    @staticmethod
    def refusals(echo=""):
        return [Reply(400, {"error": {"message": "Your request was rejected by the safety system." + echo,
                                      "type": "image_generation_user_error", "param": None,
                                      "code": "moderation_blocked"}}),
                Reply(400, {"error": {"message": "Your request was rejected as a result of our safety system." + echo,
                                      "type": "invalid_request_error", "param": None,
                                      "code": "content_policy_violation"}})]

    @staticmethod
    def no_image():
        return Reply(200, {"created": 1700000000, "data": []}, {"x-request-id": "req_empty"})

    @staticmethod
    def request(seen: Seen) -> tuple[str, list[np.ndarray], dict]:
        """(prompt, images in order, the other form fields) of an images/edits multipart request."""
        assert seen.path == "/v1/images/edits", seen.path
        ctype = seen.headers["content-type"]
        assert ctype.startswith("multipart/form-data"), ctype
        msg = email.parser.BytesParser(policy=email.policy.HTTP).parsebytes(
            b"Content-Type: " + ctype.encode() + b"\r\n\r\n" + seen.body)
        fields, images = {}, []
        for part in msg.iter_parts():
            name = part.get_param("name", header="content-disposition")
            data = part.get_payload(decode=True)
            if name.startswith("image"):
                assert part.get_content_type() == "image/png"
                images.append(_rgb(data))
            else:
                fields[name] = data.decode()
        return fields.pop("prompt"), images, fields

    @staticmethod
    def sent_key(seen: Seen) -> str:
        return seen.headers.get("authorization", "").removeprefix("Bearer ")


APIS = [pytest.param(Gemini, id="gemini"), pytest.param(OpenAI, id="openai")]


def _images(seed=0):
    rng = np.random.default_rng(seed)
    obj = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    scene = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    goal = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    return obj, scene, goal


def _task(obj, scene):
    return dataclasses.replace(tiny_task(obj_rgb=obj, scene_rgb=scene), instruction="put the box on the table",
                               object_name="box")


def _cfg(url, **kw):
    base = {"gemini": url, "openai": url + "/v1"}
    backend = kw.pop("backend")
    return ForesightConfig(backend=backend, base_url=base[backend], request_timeout_s=kw.pop("timeout", 5.0),
                           retry_backoff_s=0.01, **kw)


def _edit(api):
    from tasks.models.editors import edit_gemini, edit_openai

    return {"gemini": edit_gemini, "openai": edit_openai}[api.name]


def _no_key(*texts: str) -> None:
    for t in texts:
        assert KEY not in t, t
