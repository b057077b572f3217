"""The ``gemini`` and ``openai`` editors against the loopback server, when the answer is final: a refused key,
a rejected request or a safety refusal fails at once with one line (one request), a missing key names its
environment variables, and an image that foresight's QA rejects is asked for again."""

from __future__ import annotations

import numpy as np
import pytest
from editors_api_support import KEY, Gemini, H, W, _cfg, _edit, _images, _no_key, _task
from loopback_api_support import FakeAPI

from tasks.foresight import ForesightFailed, foresight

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
    assert [r.split(":")[0] for r in out.rejected] == ["attempt 0 (unusable)", "attempt 1 (unusable)"]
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
    assert len(srv.seen) == 2 and "attempt 0 (unusable): image is blank" in msg \
        and "attempt 1 (unusable): foresight" in msg
    assert "no image" in msg
