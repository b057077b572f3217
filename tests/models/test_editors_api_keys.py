"""The API key of the ``gemini`` and ``openai`` editors appears in no log line, exception, artifact or run
folder: the loopback server echoes it in its errors, the SDKs log at DEBUG, and a whole ``aeroplace run``
goes through the editor."""

from __future__ import annotations

import dataclasses
import json
import logging
import traceback
from pathlib import Path

import cv2
import numpy as np
import pytest
from editors_api_support import KEY, Gemini, OpenAI, _cfg, _images, _no_key, _task
from loopback_api_support import FakeAPI

from artifacts.store import load_artifact, save_artifact
from tasks.foresight import ForesightFailed, foresight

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
