"""The flight record: FlightRecorder's MCAP read back independently (mcap reader + the file's own protobuf
descriptors), truncated and crashed files, the secret scrub, and the MuJoCo flight's MCAP."""

import base64
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from artifacts.flight_record import FlightRecorder
from artifacts.mcap_log import flight_mcap_bytes, summarize_mcap
from flows.audit import audit_main

ROOT = Path(__file__).resolve().parents[2]
META = {"task_id": "tabletop_000", "run_id": "run-1", "target": "mavlink://127.0.0.1:14540",
        "inputs_sha256": "ab" * 32, "config": json.dumps({"setpoint_hz": 20}), "software": "aeroplace-flow test"}
N_STEPS, DT = 40, 0.05


def _mav():
    from pymavlink import mavutil

    return mavutil.mavlink, mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def record_flight(path: Path, n: int = N_STEPS, chunk_size: int = 4096, scene: bool = True) -> dict:
    """A synthetic MAVLink flight: scene, tf, poses, setpoints (in and out MAVLink), events, verdict ok."""
    rng = np.random.default_rng(0)
    m, mav = _mav()
    inp = {"scene_rgb": rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
           "goal_rgb": rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
           "P_world": rng.normal(size=(500, 3)), "P_obj": 0.05 * rng.normal(size=(60, 3)),
           "Ps_flow": np.linspace(0, 1, 10)[:, None, None] + 0.05 * rng.normal(size=(10, 60, 3)),
           "p_base_path": np.c_[np.linspace(0, 1, 10), np.zeros(10), np.ones(10)]}
    with FlightRecorder(path, META, chunk_size=chunk_size) as rec:
        if scene:
            rec.scene(0.0, **inp)
        rec.event(0.0, "mode", "OFFBOARD")
        rec.event(0.0, "arm", "armed")
        for k in range(n):
            t = DT * k
            T = np.eye(4)
            T[:3, 3] = [0.02 * k, 0.0, 1.0]
            rec.tf(t, T_world_base=T, T_world_ee=T, T_world_obj=T)
            rec.vehicle_pose(t, T)
            rec.setpoint(t, T[:3, 3], [0.4, 0.0, 0.0], 0.1)
            rec.joints(t, [0.0, 0.1, 0.2], q_cmd=[0.0, 0.1, 0.25], gripper="closed")
            rec.tracking(t, 0.01 * (k % 3))
            # NED on the wire: z down.
            sp = mav.set_position_target_local_ned_encode(int(1e3 * t), 1, 1, m.MAV_FRAME_LOCAL_NED, 0b0000111111000000,
                                                          0.02 * k, 0.0, -1.0, 0.4, 0, 0, 0, 0, 0, 0.1, 0)
            rec.mavlink(t, "out", sp.get_type(), sp.to_dict(), sp.pack(mav))
            if k % 10 == 0:
                hb = mav.heartbeat_encode(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, 0, 0, m.MAV_STATE_ACTIVE)
                rec.mavlink(t, "in", hb.get_type(), {**hb.to_dict(), "nan": float("nan"), "blob": b"\x01\xff"},
                            hb.pack(mav))
        rec.event(t, "gripper", "open")
        rec.event(t, "verdict", "ok")
        rec.close()
        rec.close()  # idempotent
    return inp


def proto_class(schema):
    """The message class of a protobuf ``schema`` built only from the FileDescriptorSet stored in the MCAP."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_recorded_flight_reads_back_independently(tmp_path):
    import cv2
    from mcap.reader import make_reader

    path = tmp_path / "flight.mcap"
    inp = record_flight(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert [(md.name, md.metadata) for md in reader.iter_metadata()] == [("flight", META)]
        first = {}
        for schema, channel, msg in reader.iter_messages():
            first.setdefault(channel.topic, (schema, channel, msg))
    stats = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    n, n_hb = N_STEPS, math.ceil(N_STEPS / 10)
    assert stats == {"/camera/scene": 1, "/camera/goal": 1, "/cloud/scene": 1, "/cloud/object": 1, "/flow": 1,
                     "/tf": n, "/vehicle/pose": n, "/setpoint": n, "/setpoint/state": n, "/arm/joints": n,
                     "/tracking": n, "/mavlink/out": n, "/mavlink/in": n_hb, "/events": 4, "/events/json": 4}

    schema, channel, msg = first["/camera/scene"]
    assert (schema.encoding, schema.name, channel.message_encoding) == ("protobuf", "foxglove.CompressedImage",
                                                                        "protobuf")
    img = proto_class(schema).FromString(msg.data)
    assert img.format == "png"
    bgr = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    np.testing.assert_array_equal(bgr[..., ::-1], inp["scene_rgb"])

    schema, _, msg = first["/cloud/scene"]
    assert schema.name == "foxglove.PointCloud"
    cloud = proto_class(schema).FromString(msg.data)
    assert cloud.frame_id == "world" and cloud.point_stride == 12
    assert [(f.name, f.offset, f.type) for f in cloud.fields] == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]  # FLOAT32
    P = np.frombuffer(cloud.data, "<f4").reshape(-1, 3)
    np.testing.assert_array_equal(P, inp["P_world"].astype(np.float32))

    schema, _, msg = first["/tf"]
    tf = proto_class(schema).FromString(msg.data)
    assert [(x.parent_frame_id, x.child_frame_id) for x in tf.transforms] == [("world", "base"), ("world", "ee"),
                                                                              ("world", "object")]
    assert tf.transforms[0].rotation.w == 1.0 and tf.transforms[0].translation.z == 1.0
    schema, _, msg = first["/events"]
    log = proto_class(schema).FromString(msg.data)
    assert (schema.name, log.name, log.message) == ("foxglove.Log", "mode", "OFFBOARD")

    # JSON channels carry a JSON schema, strict JSON (NaN -> null, bytes -> hex) and the raw wire bytes.
    schema, channel, msg = first["/mavlink/in"]
    assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json") and json.loads(schema.data)
    hb = json.loads(msg.data, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert hb["fields"]["nan"] is None and hb["fields"]["blob"] == "01ff"
    _, mav = _mav()
    assert mav.parse_buffer(base64.b64decode(hb["raw"]))[0].get_type() == "HEARTBEAT"

    s = summarize_mcap(path)
    assert not s["truncated"] and s["outcome"] == "ok" and s["safety_events"] == 0 and s["metadata"] == META
    assert s["messages"] == stats and s["schemas"]["/camera/goal"] == "foxglove.CompressedImage"
    assert s["mavlink_counts"] == {"out": {"SET_POSITION_TARGET_LOCAL_NED": n}, "in": {"HEARTBEAT": n_hb}}
    assert s["setpoint_rate_hz"] == pytest.approx(1 / DT)
    e = 0.01 * (np.arange(n) % 3)
    assert s["tracking_rms_m"] == pytest.approx(np.sqrt(np.mean(e ** 2))) and s["tracking_max_m"] == pytest.approx(0.02)
    assert [(ev["kind"], ev["text"]) for ev in s["events"]] == [("mode", "OFFBOARD"), ("arm", "armed"),
                                                                ("gripper", "open"), ("verdict", "ok")]
    assert s["duration_s"] == pytest.approx(DT * (n - 1))


def test_truncated_file_is_read_up_to_its_last_chunk(tmp_path, capsys):
    full = tmp_path / "flight.mcap"
    record_flight(full, n=200, scene=False)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(0.6 * len(data))])
    s_full, s_cut = summarize_mcap(full), summarize_mcap(cut)
    assert not s_full["truncated"] and s_cut["truncated"]
    total_full, total_cut = sum(s_full["messages"].values()), sum(s_cut["messages"].values())
    assert 0 < total_cut < total_full
    assert s_cut["metadata"] == META and s_cut["outcome"] == "unknown"  # the verdict was in the lost tail
    assert audit_main(full) == 0
    out = capsys.readouterr().out
    assert "outcome ok" in out and "SET_POSITION_TARGET_LOCAL_NED" in out and "TRUNCATED" not in out
    assert audit_main(cut) == 1
    assert "TRUNCATED" in capsys.readouterr().out


def test_audit_refuses_missing_and_non_mcap_files(tmp_path, capsys):
    assert audit_main(tmp_path / "absent.mcap") == 2
    assert capsys.readouterr().err.strip() == f"error: audit: {tmp_path / 'absent.mcap'}: no such file"
    (tmp_path / "notes.mcap").write_text("not a flight")
    assert audit_main(tmp_path / "notes.mcap") == 2
    assert capsys.readouterr().err.startswith(f"error: audit: {tmp_path / 'notes.mcap'}: not an MCAP")
    with pytest.raises(ValueError, match="not an MCAP"):
        summarize_mcap(b"PK\x03\x04")


CRASH = """
import os, signal, sys
from pathlib import Path
from artifacts.flight_record import FlightRecorder
rec = FlightRecorder(Path(sys.argv[1]), {"task_id": "crash"}, chunk_size=2048)
for k in range(5000):
    rec.tracking(0.01 * k, 0.001 * k)
    rec.event(0.01 * k, "phase", f"step {k}")
    if k == 2000:
        os.kill(os.getpid(), signal.SIGKILL)  # no close(): the footer is never written
"""


def test_crashed_recorder_leaves_a_readable_truncated_file(tmp_path):
    path = tmp_path / "crash.mcap"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", CRASH, str(path)], cwd=ROOT, env=env, capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    s = summarize_mcap(path)
    assert s["truncated"] and s["metadata"] == {"task_id": "crash"}
    assert 0 < s["messages"]["/tracking"] <= 2001
    assert [e["text"] for e in s["events"][:2]] == ["step 0", "step 1"]
    assert audit_main(path) == 1


SECRET = "sk-test-FAKE-1234567890abcdef"


def test_secrets_never_reach_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    with pytest.raises(ValueError, match="names a secret"):
        FlightRecorder(tmp_path / "a.mcap", {"openai_api_key": "whatever"})
    with pytest.raises(ValueError, match="secret environment variable"):
        FlightRecorder(tmp_path / "b.mcap", {"config": json.dumps({"llm": {"key": SECRET}})})
    m, mav = _mav()
    st = mav.statustext_encode(m.MAV_SEVERITY_INFO, f"key={SECRET}".encode())
    path = tmp_path / "flight.mcap"
    # Uncompressed, so that a leak would show as plain bytes; the marker proves the text itself is there.
    with FlightRecorder(path, {**META, "note": "marker-meta-42"}, compression="none") as rec:
        rec.event(0.1, "link", f"connected with {SECRET} marker-event-42", level="warning")
        rec.mavlink(0.2, "in", st.get_type(), st.to_dict(), st.pack(mav))
        rec.event(0.3, "verdict", "ok")
    data = path.read_bytes()
    assert SECRET.encode() not in data and SECRET[8:].encode() not in data
    assert b"marker-event-42" in data and b"marker-meta-42" in data and b"***" in data
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        (_, _, msg), = make_reader(f).iter_messages(topics=["/mavlink/in"])
    st_json = json.loads(msg.data)  # base64 would hide the secret from the byte search: the raw is dropped
    assert st_json["fields"]["text"] == "key=***" and st_json["raw"] is None
    s = summarize_mcap(path)
    assert s["events"][0]["text"] == "connected with *** marker-event-42" and s["events"][0]["level"] == "warning"


def fake_report(K: int = 30, diverged: bool = False) -> SimpleNamespace:
    """An ExecutionReport-like bundle of telemetry arrays: K samples, 3 joints, 4 rotors, one contact."""
    rng = np.random.default_rng(0)
    t = 0.05 * np.arange(K)
    pose = np.zeros((K, 7))
    pose[:, 0], pose[:, 2], pose[:, 3] = np.linspace(0, 1, K), 1.0, 1.0  # identity quaternion wxyz
    ee = pose.copy()
    ee[:, 2] -= 0.3
    target = ee.copy()
    target[:, :3] += 0.01 * rng.normal(size=(K, 3))
    return SimpleNamespace(target="sim", t=t, base_pose=pose, ee_pose=ee, ee_target=target, obj_pose=ee.copy(),
                           joints=rng.normal(size=(K, 3)), joint_cmd=rng.normal(size=(K, 3)),
                           gripper_opening=np.full(K, 0.04), thrust_cmd=np.full((K, 4), 3.5),
                           contact_t=np.array([0.7]), contact_pairs=["object|table"], diverged=diverged)


def test_mujoco_flight_mcap_topics_and_determinism(tmp_path):
    rep = fake_report()
    K = len(rep.t)
    events = [(0.0, "phase:settle"), (0.5, "phase:track"), (float(rep.t[-1]), "verdict:ok")]
    scene = {"scene_rgb": np.zeros((48, 64, 3), np.uint8), "P_obj": np.ones((5, 3))}
    a = flight_mcap_bytes(rep, events, scene=scene, metadata={"task_id": "t0"})
    assert a == flight_mcap_bytes(rep, events, scene=scene, metadata={"task_id": "t0"})  # simulated time only
    s = summarize_mcap(a)
    per_sample = ["/tf", "/vehicle/pose", "/ee/pose", "/ee/target", "/object/pose", "/arm/joints", "/rotors",
                  "/tracking"]
    assert s["messages"] == {**dict.fromkeys(per_sample, K), "/events": 4, "/events/json": 4,
                             "/camera/scene": 1, "/cloud/object": 1}
    assert s["outcome"] == "ok" and s["safety_events"] == 0 and not s["truncated"]
    assert [(e["kind"], e["text"]) for e in s["events"]] == [
        ("phase", "settle"), ("phase", "track"), ("contact", "object|table"), ("verdict", "ok")]
    assert [e["t"] for e in s["events"]] == pytest.approx([0.0, 0.5, 0.7, rep.t[-1]], abs=1e-9)  # ns log times
    err = np.linalg.norm(rep.ee_pose[:, :3] - rep.ee_target[:, :3], axis=1)
    assert s["tracking_max_m"] == pytest.approx(err.max()) and s["duration_s"] == pytest.approx(rep.t[-1])
    assert s["metadata"]["task_id"] == "t0" and s["metadata"]["software"].startswith("aeroplace-flow")

    bad = flight_mcap_bytes(fake_report(diverged=True), [(0.0, "phase:settle"), (1.45, "verdict:unstable")])
    s_bad = summarize_mcap(bad)
    assert s_bad["outcome"] == "abort: controller diverged" and s_bad["safety_events"] == 1
    (tmp_path / "bad.mcap").write_bytes(bad)
    assert audit_main(tmp_path / "bad.mcap") == 1
