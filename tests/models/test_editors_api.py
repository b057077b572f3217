"""The ``gemini`` and ``openai`` image editors of ``foresight``, through the real SDKs, against a loopback
HTTP server that speaks each API's wire format (Gemini ``generateContent`` JSON, OpenAI ``images/edits``
multipart): both images and the prompt are sent, the answer becomes the goal image, and 429 / 5xx / timeouts
are retried with backoff. Refusals: test_editors_api_failures.py; the API key: test_editors_api_keys.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from editors_api_support import KEY, Gemini, H, OpenAI, W, _cfg, _edit, _images, _task
from loopback_api_support import FakeAPI

from tasks.config import ForesightConfig
from tasks.foresight import ForesightFailed, build_prompt, foresight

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
