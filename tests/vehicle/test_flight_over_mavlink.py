"""The offboard client against our SITL on loopback: a whole placement, a lossy link, a cut link, the
geofence, a killed client, and no secret in the record."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from flight_support import free_udp_port, plain_run, running_sitl, vehicle_config

SPEED = 3.0
FAKE_KEY = "sk-FAKE-aeroplace-test-0123456789abcdef"


@pytest.fixture(scope="module")
def flown_run(small_bench, tmp_path_factory):
    """(task_dir, run_dir, config) of a tabletop task run through ``execute`` (MuJoCo) without Prefect."""
    out, index = small_bench
    task = out / next(t for t in index["tasks"] if t["class"] == "tabletop")["id"]
    run_dir = tmp_path_factory.mktemp("runs") / task.name
    config = plain_run(task, run_dir)
    return task, run_dir, config


def _fly(run_dir, port, config, out_dir, abort=None):
    from flows.vehicle_cmd import fly_run, load_run_flight

    return fly_run(load_run_flight(run_dir), f"mavlink://127.0.0.1:{port}", config, out_dir, abort=abort,
                   say=lambda s: None)


def _judge(sitl, run_dir):
    """The SITL's truth, judged like a MuJoCo execution against the same planned goal."""
    from artifacts.store import RunStore
    from tasks.execute import ExecuteConfig, report_from_telemetry
    from tasks.sim.verdict import Goal

    sim = RunStore(run_dir).load("execute")
    goal = Goal(*_planned_goal(run_dir))
    rep = report_from_telemetry(sitl.telemetry(), goal, ExecuteConfig(mcap=False), target="mavlink")
    return rep, sim


def _planned_goal(run_dir):
    import json

    from artifacts.geometry import inv_T
    from artifacts.store import RunStore
    from tasks.sim.objects import get_object

    store = RunStore(run_dir)
    flow = store.load("refine_flow")
    task_dir = json.loads((run_dir / "result.json").read_text())["task_dir"]
    spec = json.loads((Path(task_dir) / "sim" / "world.json").read_text())
    Ts = np.asarray(flow.Ts_world_obj, float)
    T_motion = Ts[-1] @ inv_T(Ts[0])
    return T_motion @ np.asarray(spec["T_world_obj_start"], float), get_object(spec["object"]["id"]).true_centroid_obj()


def test_a_whole_placement_over_mavlink_lands_where_the_sim_puts_it(flown_run, tmp_path):
    from artifacts.mcap_log import summarize_mcap

    task, run_dir, config = flown_run
    port = free_udp_port()
    with running_sitl(task, port, SPEED) as sitl:
        out = _fly(run_dir, port, vehicle_config(config, SPEED), tmp_path / "f1")
        time.sleep(0.2)
        rep, sim = _judge(sitl, run_dir)
        assert sitl.mode == "LOITER"  # handed back to Hold at the end
    d = float(np.linalg.norm(rep.obj_pose[-1, :3] - sim.obj_pose[-1, :3]))
    print(f"mavlink: {out.reason}, {out.setpoint_rate_hz:.1f} Hz, verdict {rep.reason} (sim {sim.reason}), "
          f"object {100 * d:.2f} cm from the MuJoCo execution's")
    assert out.ok and out.reason == "ok"
    assert out.setpoint_rate_hz >= 20.0
    assert (rep.success, rep.reason) == (sim.success, sim.reason) == (True, "ok")
    assert d < 0.02
    s = summarize_mcap(tmp_path / "f1" / "flight.mcap")
    assert not s["truncated"] and s["outcome"] == "ok" and s["safety_events"] == 0
    out_counts, in_counts = s["mavlink_counts"]["out"], s["mavlink_counts"]["in"]
    assert out_counts["SET_POSITION_TARGET_LOCAL_NED"] > 100 and out_counts["COMMAND_LONG"] > 10
    assert in_counts["HEARTBEAT"] > 3 and in_counts["COMMAND_ACK"] > 3 and in_counts["LOCAL_POSITION_NED"] > 100
    kinds = [e["kind"] for e in s["events"]]
    assert {"mode", "arm", "gripper", "verdict"} <= set(kinds)
    for topic in ("/camera/scene", "/cloud/scene", "/flow", "/tf", "/setpoint", "/vehicle/pose", "/arm/joints"):
        assert s["messages"].get(topic, 0) >= 1, topic


def test_a_lossy_link_still_places_or_aborts_safely_with_the_reason(flown_run, tmp_path):
    from artifacts.mcap_log import summarize_mcap
    from tasks.vehicle.link import LinkFaults

    task, run_dir, config = flown_run
    port = free_udp_port()
    with running_sitl(task, port, SPEED, faults=LinkFaults(loss=0.2, seed=3)) as sitl:
        out = _fly(run_dir, port, vehicle_config(config, SPEED), tmp_path / "f2")
        time.sleep(0.2)
        rep, _ = _judge(sitl, run_dir)
        mode = sitl.mode
    s = summarize_mcap(tmp_path / "f2" / "flight.mcap")
    print(f"20 % loss: {out.reason}, {out.setpoint_rate_hz:.1f} Hz sent, verdict {rep.reason}, vehicle {mode}")
    if out.ok:
        assert rep.success, rep.reason
    else:
        assert mode in ("LOITER", "LAND") and s["safety_events"] >= 1 and out.reason in s["outcome"]


def test_a_cut_link_makes_the_vehicle_hold_and_the_client_record_the_abort(flown_run, tmp_path):
    from artifacts.mcap_log import summarize_mcap
    from tasks.vehicle.link import LinkFaults

    task, run_dir, config = flown_run
    port = free_udp_port()
    with running_sitl(task, port, SPEED, faults=LinkFaults(cut_at_s=6.0)) as sitl:
        out = _fly(run_dir, port, vehicle_config(config, SPEED), tmp_path / "f3")
        time.sleep(1.5)  # longer than the offboard-loss timeout at this speed
        mode, texts = sitl.mode, list(sitl.statustexts)
    s = summarize_mcap(tmp_path / "f3" / "flight.mcap")
    print(f"cut at 6 s: {out.reason}; vehicle {mode}; {texts[-1:]}")
    assert not out.ok and out.reason.startswith("link lost")
    assert mode == "LOITER" and any("offboard" in text.lower() for _, _, text in texts)
    assert s["outcome"].startswith("abort") and s["safety_events"] >= 1


def test_a_flow_outside_the_geofence_is_refused_before_arming(flown_run, tmp_path):
    from tasks.vehicle.fly import SafetyRefusal

    task, run_dir, config = flown_run
    port = free_udp_port()
    with running_sitl(task, port, SPEED) as sitl:
        fence = vehicle_config(config, SPEED, geofence_max_m=[20.0, 20.0, 0.5])
        with pytest.raises(SafetyRefusal, match="geofence"):
            _fly(run_dir, port, fence, tmp_path / "f4")
        assert not sitl.armed and sitl.mode == "LOITER"
    from artifacts.mcap_log import summarize_mcap

    s = summarize_mcap(tmp_path / "f4" / "flight.mcap")
    assert "SET_POSITION_TARGET_LOCAL_NED" not in s["mavlink_counts"].get("out", {})
    assert "COMMAND_LONG" not in s["mavlink_counts"].get("out", {})
    assert s["safety_events"] >= 1


def test_a_killed_client_leaves_a_readable_record_and_no_secret_anywhere(flown_run, tmp_path):
    import yaml

    from artifacts.mcap_log import summarize_mcap
    from flows.audit import audit_main

    task, run_dir, config = flown_run
    port = free_udp_port()
    cfg_path = tmp_path / "vehicle.yaml"
    cfg_path.write_text(yaml.safe_dump({"vehicle": {"speed_factor": SPEED}}))
    env = dict(os.environ, OPENAI_API_KEY=FAKE_KEY, GEMINI_API_KEY=FAKE_KEY + "x")
    with running_sitl(task, port, SPEED):
        proc = subprocess.Popen([sys.executable, "-m", "flows.cli", "execute", str(run_dir), "--target",
                                 f"mavlink://127.0.0.1:{port}", "--config", str(cfg_path)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        flights = run_dir / "flights"
        end = time.monotonic() + 60
        mcap = None
        while time.monotonic() < end:  # kill it in the air: once chunks of link traffic are on disk
            found = sorted(flights.glob("*/flight.mcap")) if flights.is_dir() else []
            if found and summarize_mcap(found[-1])["messages"].get("/mavlink/out", 0) > 50:
                mcap = found[-1]
                break
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=10)
    assert mcap is not None, stderr.decode()[-2000:]
    s = summarize_mcap(mcap)
    print(f"killed: {sum(s['messages'].values())} messages read, truncated {s['truncated']}")
    assert s["truncated"] and s["messages"].get("/mavlink/out", 0) > 50
    assert audit_main(mcap) == 1
    for blob in (mcap.read_bytes(), _decompressed_records(mcap), stdout, stderr):
        assert FAKE_KEY.encode() not in blob and b"sk-FAKE" not in blob


def _decompressed_records(path) -> bytes:
    """Every record's content of an MCAP (chunks decompressed), up to a truncation, as one byte string."""
    import io

    from mcap.stream_reader import StreamReader

    out = []
    try:
        for rec in StreamReader(io.BytesIO(Path(path).read_bytes()), emit_chunks=False).records:
            for v in vars(rec).values():
                if isinstance(v, (bytes, bytearray, memoryview)):
                    out.append(bytes(v))
                elif isinstance(v, (str, dict)):
                    out.append(str(v).encode())
    except Exception:  # the truncated end of a killed flight's file
        pass
    assert len(out) > 100
    return b"".join(out)


def test_the_command_line_dry_run_refusal_and_audit(flown_run, tmp_path, capsys):
    import yaml

    from flows.cli import main

    task, run_dir, config = flown_run
    port = free_udp_port()
    ok_cfg, fence_cfg = tmp_path / "ok.yaml", tmp_path / "fence.yaml"
    ok_cfg.write_text(yaml.safe_dump({"vehicle": {"speed_factor": SPEED}}))
    fence_cfg.write_text(yaml.safe_dump({"vehicle": {"speed_factor": SPEED,
                                                     "safety": {"geofence_max_m": [20.0, 20.0, 0.5]}}}))
    target = f"mavlink://127.0.0.1:{port}"
    with running_sitl(task, port, SPEED) as sitl:
        assert main(["execute", str(run_dir), "--target", target, "--config", str(ok_cfg), "--dry-run"]) == 0
        out = capsys.readouterr().out
        assert "check geofence" in out and "(not sent)" in out
        assert not sitl.armed and sitl.fc.setpoint is None  # a dry run moves nothing
        assert main(["execute", str(run_dir), "--target", target, "--config", str(fence_cfg)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: execute: safety: geofence:"), err
        assert not sitl.armed
    refused = sorted((run_dir / "flights").glob("*/flight.mcap"))[-1]
    assert main(["audit", str(refused)]) == 1  # a refusal is a safety event
    printed = capsys.readouterr().out
    assert "geofence: FAIL" in printed
    assert main(["audit", str(tmp_path / "nothing.mcap")]) == 2
