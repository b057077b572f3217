"""The ``gemini`` and ``openai`` image editors of ``foresight``, through the real SDKs, against a loopback
HTTP server that speaks each API's wire format (Gemini ``generateContent`` JSON, OpenAI ``images/edits``
multipart): both images and the prompt are sent, the answer becomes the goal image, 429 / 5xx / timeouts
are retried with backoff, a refused key or a safety refusal fails at once with one line, and the API key
appears in no log line, exception, artifact or run folder."""

from __future__ import annotations

import base64
import dataclasses
import email.parser
import email.policy
import json
import logging
import threading
import time
import traceback
import types
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import numpy as np
import pytest

from artifacts.store import load_artifact, save_artifact
from tasks.config import ForesightConfig
from tasks.foresight import ForesightFailed, build_prompt, foresight
from tests.tasks.synth import tiny_task

KEY = "sk-LEAKCHECK-d41d8cd98f00b204e980"  # distinctive: searched for everywhere afterwards
H, W = 60, 80


# -- a loopback server ---------------------------------------------------------------------------------------


@dataclasses.dataclass
class Reply:
    status: int = 200
    body: dict | None = None
    headers: dict = dataclasses.field(default_factory=dict)
    delay_s: float = 0.0  # sleep before answering (a timeout when above the client's limit)


@dataclasses.dataclass
class Seen:
    path: str
    headers: dict
    body: bytes


class FakeAPI:
    """Serves ``replies`` in order (the last one again after that); keeps every request seen."""

    def __init__(self, replies: list[Reply]):
        self.replies, self.seen, self.lock = list(replies), [], threading.Lock()
        api = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):  # quiet
                pass

            def do_POST(self):
                if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
                    body = b""
                    while (size := int(self.rfile.readline().strip(), 16)) > 0:
                        body += self.rfile.read(size)
                        self.rfile.readline()
                    self.rfile.readline()
                else:
                    body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                with api.lock:
                    api.seen.append(Seen(self.path, {k.lower(): v for k, v in self.headers.items()}, body))
                    reply = api.replies[min(len(api.seen), len(api.replies)) - 1]
                if reply.delay_s:
                    time.sleep(reply.delay_s)
                data = json.dumps(reply.body or {}).encode()
                try:
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except OSError:  # the client gave up (a timeout test)
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.server.block_on_close = False
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


# -- each API's wire format ----------------------------------------------------------------------------------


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


@pytest.fixture(params=APIS)
def api(request, monkeypatch):
    """One API, its SDK present (else skipped), its key set to ``KEY`` and no other key around."""
    reason = {"gemini": "google-genai is not installed (pip install -e \".[apis]\")",
              "openai": "openai is not installed (pip install -e \".[apis]\")"}[request.param.name]
    pytest.importorskip(request.param.module, reason=reason)
    for var in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "OPENAI_BASE_URL", "OPENAI_ORG_ID",
                "OPENAI_PROJECT_ID"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv(request.param.key_var, KEY)
    return request.param


@pytest.fixture
def waits(monkeypatch):
    """The backoff waits the retry loop asks for (recorded, not slept: the loop's behaviour, not the clock)."""
    from tasks.models import editors

    asked: list[float] = []
    monkeypatch.setattr(editors, "time", types.SimpleNamespace(sleep=asked.append, perf_counter=time.perf_counter))
    return asked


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


# -- the request, the answer ---------------------------------------------------------------------------------


def test_the_request_carries_both_images_and_the_prompt_and_the_answer_is_the_goal_image(api, waits):
    obj, scene, goal = _images()
    task = _task(obj, scene)
    with FakeAPI([api.ok(goal)]) as srv:
        cfg = _cfg(srv.url, backend=api.name, seed=7)
        out = foresight(task, cfg)
    assert len(srv.seen) == 1 and waits == []
    prompt, images, extra = api.request(srv.seen[0])
    assert prompt == build_prompt(task, cfg) == out.prompt
    assert "Place the box from the first image on the table in the second image" in prompt
    assert len(images) == 2 and np.array_equal(images[0], obj) and np.array_equal(images[1], scene)  # object first
    assert api.sent_key(srv.seen[0]) == KEY
    assert np.array_equal(out.rgb, goal) and out.rgb.dtype == np.uint8 and out.rgb.shape == (H, W, 3)
    assert (out.backend, out.model_id, out.attempt, out.qa_passed) == (api.name, api.model, 0, True)
    assert out.latency_s > 0
    if api is Gemini:
        assert extra["responseModalities"] == ["IMAGE"] and extra["seed"] == 7
        assert extra["imageConfig"]["aspectRatio"] == "4:3"  # the scene's 80 x 60
        assert (out.request_id, out.seed) == ("resp-gemini-1", 7)
    else:
        assert extra["model"] == api.model and extra["n"] == "1" and extra["size"] == "1536x1024"  # nearest 4:3
        assert (out.request_id, out.seed) == ("req_openai_1", None)
        assert len(srv.seen[0].headers["x-client-request-id"]) == 32  # ours, sent along


def test_a_request_id_is_made_up_when_the_api_names_none(api):
    obj, scene, goal = _images()
    reply = api.ok(goal)
    reply.body.pop("responseId", None)
    reply.headers.pop("x-request-id", None)
    with FakeAPI([reply]) as srv:
        res = _edit(api)(obj, scene, "p", _cfg(srv.url, backend=api.name))
    assert len(res.request_id) == 32 and res.attempts == 1
    if api is OpenAI:  # the one we sent with the request
        assert res.request_id == srv.seen[0].headers["x-client-request-id"]


# -- retries -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("status", [429, 500, 503])
def test_rate_limits_and_server_errors_are_retried_with_backoff(api, waits, status):
    obj, scene, goal = _images()
    with FakeAPI([api.error(status), api.ok(goal)]) as srv:
        res = _edit(api)(obj, scene, "a prompt", _cfg(srv.url, backend=api.name, request_retries=3))
    assert res.attempts == 2 and len(srv.seen) == 2 and np.array_equal(res.rgb, goal)
    assert waits == [0.01]
    assert api.request(srv.seen[0])[0] == api.request(srv.seen[1])[0] == "a prompt"  # the same request again


def test_retries_stop_after_request_retries_with_doubling_waits(api, waits):
    obj, scene, _ = _images()
    with FakeAPI([api.error(503, "overloaded")]) as srv:
        with pytest.raises(ForesightFailed) as info:
            _edit(api)(obj, scene, "p", _cfg(srv.url, backend=api.name, request_retries=3))
    assert len(srv.seen) == 4 and waits == [0.01, 0.02, 0.04]
    assert f"foresight {api.name}: 4 tries failed; the last: HTTP 503" in str(info.value)
    assert info.value.kind == "transient" and "\n" not in str(info.value)


def test_the_backoff_doubles_up_to_its_cap():
    from tasks.models.editors import MAX_BACKOFF_S, _backoff_s

    cfg = ForesightConfig(retry_backoff_s=2.0)
    assert [_backoff_s(cfg, k) for k in range(7)] == [2, 4, 8, 16, 32, MAX_BACKOFF_S, MAX_BACKOFF_S]


def test_a_timeout_is_retried(api, waits):
    obj, scene, goal = _images()
    with FakeAPI([dataclasses.replace(api.ok(goal), delay_s=3.0), api.ok(goal)]) as srv:  # the first one too late
        res = _edit(api)(obj, scene, "p", _cfg(srv.url, backend=api.name, timeout=0.5))
    assert res.attempts == 2 and len(srv.seen) == 2 and np.array_equal(res.rgb, goal) and waits == [0.01]
    assert res.latency_s < 3.0  # the latency is the successful request's, not the one that timed out


def test_a_timeout_every_time_fails_saying_so(api, waits):
    obj, scene, goal = _images()
    with FakeAPI([dataclasses.replace(api.ok(goal), delay_s=3.0)]) as srv:
        with pytest.raises(ForesightFailed, match=r"2 tries failed; the last: timed out after 0.5 s"):
            _edit(api)(obj, scene, "p", _cfg(srv.url, backend=api.name, timeout=0.5, request_retries=1))
    assert len(srv.seen) == 2


def test_a_connection_refused_is_retried_then_fails(api, waits):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    obj, scene, _ = _images()
    with pytest.raises(ForesightFailed, match=r"3 tries failed; the last: connection failed"):
        _edit(api)(obj, scene, "p", _cfg(f"http://127.0.0.1:{port}", backend=api.name, request_retries=2))
    assert waits == [0.01, 0.02]


# -- final failures: one line, one request -------------------------------------------------------------------


@pytest.mark.parametrize("status", [401, 403])
def test_a_refused_key_fails_at_once_with_one_clear_line(api, waits, status):
    obj, scene, _ = _images()
    with FakeAPI([api.error(status, f"Incorrect API key provided: {KEY}")]) as srv:
        with pytest.raises(ForesightFailed) as info:
            foresight(_task(obj, scene), _cfg(srv.url, backend=api.name, max_attempts=3))
    msg = str(info.value)
    assert len(srv.seen) == 1 and waits == []  # neither retried nor asked again
    assert msg.startswith(f"foresight {api.name}: the API refused the key (HTTP {status}); check {api.key_var}"), msg
    assert "\n" not in msg and info.value.kind == "auth"
    _no_key(msg)


def test_gemini_answers_a_wrong_key_with_400_api_key_invalid():
    pytest.importorskip("google.genai", reason="google-genai is not installed (pip install -e \".[apis]\")")
    obj, scene, _ = _images()
    reply = Gemini.error(400, "API key not valid. Please pass a valid API key.")
    reply.body["error"]["details"] = [{"@type": "type.googleapis.com/google.rpc.ErrorInfo", "reason": "API_KEY_INVALID",
                                       "domain": "googleapis.com"}]
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("GEMINI_API_KEY", raising=False)
        mp.setenv("GOOGLE_API_KEY", KEY)  # the second variable is read when the first is unset
        with FakeAPI([reply]) as srv:
            with pytest.raises(ForesightFailed, match=r"refused the key \(HTTP 400 API_KEY_INVALID\); "
                                                      r"check GOOGLE_API_KEY$"):
                foresight(_task(obj, scene), _cfg(srv.url, backend="gemini"))
    assert len(srv.seen) == 1 and Gemini.sent_key(srv.seen[0]) == KEY


def test_another_client_error_fails_at_once_with_the_apis_message(api, waits):
    obj, scene, _ = _images()
    with FakeAPI([api.error(400, "Invalid image size")]) as srv:
        with pytest.raises(ForesightFailed, match=r"rejected the request \(HTTP 400\).*Invalid image size"):
            _edit(api)(obj, scene, "p", _cfg(srv.url, backend=api.name))
    assert len(srv.seen) == 1 and waits == []


@pytest.mark.parametrize("which", [0, 1])
def test_a_safety_refusal_fails_at_once_saying_it_was_refused_and_why(api, waits, which):
    obj, scene, _ = _images()
    with FakeAPI([api.refusals()[which]]) as srv:
        with pytest.raises(ForesightFailed) as info:
            foresight(_task(obj, scene), _cfg(srv.url, backend=api.name, max_attempts=3))
    msg = str(info.value)
    assert len(srv.seen) == 1 and waits == [] and info.value.kind == "refused" and "\n" not in msg
    assert f"foresight {api.name}: the request was refused" in msg
    why = {("gemini", 0): "prompt was blocked (SAFETY: unsafe)", ("gemini", 1): "finish reason IMAGE_SAFETY",
           ("openai", 0): "moderation_blocked", ("openai", 1): "content_policy_violation"}[api.name, which]
    assert why in msg, msg


def test_a_missing_key_names_the_environment_variables(api, monkeypatch):
    monkeypatch.delenv(api.key_var)
    obj, scene, _ = _images()
    with FakeAPI([api.ok(obj)]) as srv:
        with pytest.raises(ForesightFailed) as info:
            foresight(_task(obj, scene), _cfg(srv.url, backend=api.name))
    want = {"gemini": "foresight gemini: no API key; set GEMINI_API_KEY or GOOGLE_API_KEY in the environment",
            "openai": "foresight openai: no API key; set OPENAI_API_KEY in the environment"}[api.name]
    assert str(info.value) == want and srv.seen == []


# -- asking again --------------------------------------------------------------------------------------------


def test_an_image_qa_rejects_is_asked_for_again_with_the_next_seed(api, waits):
    obj, scene, goal = _images()
    blank = np.full((H, W, 3), 90, np.uint8)
    with FakeAPI([api.ok(blank), api.no_image(), api.ok(goal)]) as srv:
        out = foresight(_task(obj, scene), _cfg(srv.url, backend=api.name, max_attempts=3, seed=5))
    assert len(srv.seen) == 3 and waits == [] and np.array_equal(out.rgb, goal) and out.attempt == 2
    if api is Gemini:
        assert [api.request(s)[2]["seed"] for s in srv.seen] == [5, 6, 7] and out.seed == 7
    else:
        assert out.seed is None


def test_every_attempt_rejected_fails_with_each_reason(api):
    obj, scene, _ = _images()
    with FakeAPI([api.ok(np.full((H, W, 3), 90, np.uint8)), api.no_image()]) as srv:
        with pytest.raises(ForesightFailed) as info:
            foresight(_task(obj, scene), _cfg(srv.url, backend=api.name, max_attempts=2))
    msg = str(info.value)
    assert len(srv.seen) == 2 and "attempt 0: image is blank" in msg and "attempt 1: foresight" in msg
    assert "no image" in msg


# -- the key goes nowhere ------------------------------------------------------------------------------------


def test_the_key_appears_in_no_log_exception_or_artifact(api, waits, caplog, tmp_path):
    """The server echoes the key in every error message; the SDKs log at DEBUG; nothing we keep shows it."""
    caplog.set_level(logging.DEBUG)
    obj, scene, goal = _images()
    task = _task(obj, scene)
    echo = f" (key {KEY})"
    texts = []
    for replies in ([api.error(401, echo)], [api.error(403, echo)], [api.error(500, echo)], [api.error(400, echo)],
                    api.refusals(echo)[:1], api.refusals(echo)[1:]):
        with FakeAPI(replies) as srv:
            with pytest.raises(ForesightFailed) as info:
                foresight(task, _cfg(srv.url, backend=api.name, request_retries=1, max_attempts=1))
        e = info.value
        assert e.__cause__ is None and (e.__context__ is None or e.__suppress_context__)
        texts += [str(e), repr(e), "".join(traceback.format_exception(e))]
    with FakeAPI([api.error(429, echo), api.ok(goal)]) as srv:
        out = foresight(task, _cfg(srv.url, backend=api.name))
    assert api.sent_key(srv.seen[-1]) == KEY  # it was sent, so it was there to leak
    assert any("retrying" in r.getMessage() for r in caplog.records)
    assert any("***" in t for t in texts)  # echoed keys were scrubbed, not dropped with the message
    ref = save_artifact(out, tmp_path / "foresight", "foresight")
    stored = b"".join(p.read_bytes() for p in Path(ref.path).rglob("*") if p.is_file())
    assert KEY.encode() not in stored
    back = load_artifact(Path(ref.path))
    assert (back.model_id, back.request_id, back.seed, back.latency_s) == (out.model_id, out.request_id, out.seed,
                                                                           out.latency_s)
    fields = json.dumps(dataclasses.asdict(dataclasses.replace(out, rgb=np.zeros(0))), default=str)
    _no_key(caplog.text, *texts, *(r.getMessage() for r in caplog.records), fields)


# -- the command line ----------------------------------------------------------------------------------------


def test_a_full_run_through_register_goal_keeps_no_key(api, toy_task_dir, tmp_path, prefect_harness, capsys, caplog):
    """``aeroplace run --config`` with the editor behind the loopback server: the goal image is the editor's,
    registered onto the scene; then a refused key fails the run at foresight with its line; the whole run
    folder, the printed output and the logs never hold the key."""
    from flows.cli import main

    caplog.set_level(logging.DEBUG)
    goal = cv2.imread(str(toy_task_dir / "goal.png"), cv2.IMREAD_COLOR)[..., ::-1]
    runs = tmp_path / "runs"
    run_dir = runs / toy_task_dir.name
    with FakeAPI([api.ok(goal)]) as srv:
        base = srv.url + ("/v1" if api is OpenAI else "")
        cfg = tmp_path / "editor.yaml"
        cfg.write_text(f"foresight: {{backend: {api.name}, base_url: '{base}', retry_backoff_s: 0.01}}\n")
        code = main(["run", str(toy_task_dir), "--runs", str(runs), "--until", "register_goal", "--config", str(cfg)])
        result = json.loads((run_dir / "result.json").read_text())
        assert code == 0, result.get("error")
        art = load_artifact(run_dir / "foresight")
        request_id = "resp-gemini-1" if api is Gemini else "req_openai_1"
        assert (art.backend, art.model_id, art.request_id, art.prompt) == (api.name, api.model, request_id,
                                                                           api.request(srv.seen[0])[0])
        assert art.latency_s > 0 and art.seed == (0 if api is Gemini else None)
        assert np.array_equal(art.rgb, goal) and result["stages"]["register_goal"]["status"] == "completed"
        _, images, _ = api.request(srv.seen[0])
        assert np.array_equal(images[0], cv2.imread(str(toy_task_dir / "obj_rgb.png"))[..., ::-1])
        assert np.array_equal(images[1], cv2.imread(str(toy_task_dir / "scene_rgb.png"))[..., ::-1])
    with FakeAPI([api.error(401, f"bad key {KEY}")]) as srv:  # a new config (the url): foresight runs again
        cfg.write_text(f"foresight: {{backend: {api.name}, base_url: '{srv.url}{'/v1' if api is OpenAI else ''}'}}\n")
        code = main(["run", str(toy_task_dir), "--runs", str(runs), "--until", "register_goal", "--config", str(cfg)])
    result = json.loads((run_dir / "result.json").read_text())
    assert code == 1 and result["failed_stage"] == "foresight" and len(srv.seen) == 1
    assert f"the API refused the key (HTTP 401); check {api.key_var}" in result["error"]
    printed = capsys.readouterr()
    assert "refused the key" in printed.err
    leaked = [str(p) for p in run_dir.rglob("*") if p.is_file() and KEY.encode() in p.read_bytes()]
    assert leaked == []
    _no_key(printed.out, printed.err, caplog.text)
