"""MCAP record of one flight (JSON messages, Foxglove schemas where one fits) and its summary.

Topics: ``/tf`` (foxglove.FrameTransforms: world -> am_base, am_ee, object), ``/am/base``, ``/am/ee``,
``/am/ee_target``, ``/object/pose`` (foxglove.PoseInFrame), ``/am/joints`` (angles, commands, gripper
opening), ``/am/rotors`` (thrust commands, N), ``/contacts`` (scene contact events), ``/events``
(phase changes and the verdict). Log times are simulated time in nanoseconds from 0, so the same
flight gives the same bytes. Only flight data is written: no environment, host or key material.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

__all__ = ["flight_mcap_bytes", "summarize_mcap"]

_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_TF = {"type": "object", "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                                        "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}}
SCHEMAS = {
    "foxglove.PoseInFrame": {"type": "object", "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                                                              "pose": _POSE}},
    "foxglove.FrameTransforms": {"type": "object", "properties": {"transforms": {"type": "array", "items": _TF}}},
    "aeroplace.Joints": {"type": "object", "properties": {"t": {"type": "number"}, "q": {"type": "array"},
                                                          "q_cmd": {"type": "array"}, "gripper_m": {"type": "number"}}},
    "aeroplace.Rotors": {"type": "object", "properties": {"t": {"type": "number"}, "thrust_n": {"type": "array"}}},
    "aeroplace.Event": {"type": "object", "properties": {"t": {"type": "number"}, "event": {"type": "string"}}},
}


def _time(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(p7: np.ndarray) -> dict:
    p, q = p7[:3], p7[3:]
    return {"position": dict(zip("xyz", map(float, p))),
            "orientation": {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])}}


def flight_mcap_bytes(report, events: list[tuple[float, str]] = ()) -> bytes:
    """The MCAP bytes of a flight from an ``ExecutionReport``-like object (telemetry arrays)."""
    from mcap.writer import CompressionType, Writer

    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.ZSTD)
    w.start(profile="", library="aeroplace-flow")
    sid = {name: w.register_schema(name=name, encoding="jsonschema", data=json.dumps(s).encode())
           for name, s in SCHEMAS.items()}
    topics = {"/tf": "foxglove.FrameTransforms", "/am/base": "foxglove.PoseInFrame", "/am/ee": "foxglove.PoseInFrame",
              "/am/ee_target": "foxglove.PoseInFrame", "/object/pose": "foxglove.PoseInFrame",
              "/am/joints": "aeroplace.Joints", "/am/rotors": "aeroplace.Rotors", "/contacts": "aeroplace.Event",
              "/events": "aeroplace.Event"}
    cid = {tp: w.register_channel(topic=tp, message_encoding="json", schema_id=sid[s]) for tp, s in topics.items()}

    def put(topic: str, t: float, msg: dict) -> None:
        ns = int(round(t * 1e9))
        w.add_message(channel_id=cid[topic], log_time=ns, publish_time=ns,
                      data=json.dumps(msg, separators=(",", ":")).encode())

    poses = {"/am/base": ("am_base", report.base_pose), "/am/ee": ("am_ee", report.ee_pose),
             "/am/ee_target": ("am_ee_target", report.ee_target), "/object/pose": ("object", report.obj_pose)}
    ev = sorted([(float(t), str(e)) for t, e in events] +
                [(float(t), f"contact:{p}") for t, p in zip(report.contact_t, report.contact_pairs)])
    ei = 0
    for k, t in enumerate(np.asarray(report.t)):
        while ei < len(ev) and ev[ei][0] <= t:
            put("/contacts" if ev[ei][1].startswith("contact:") else "/events", ev[ei][0],
                {"t": ev[ei][0], "event": ev[ei][1]})
            ei += 1
        tfs = []
        for topic, (frame, arr) in poses.items():
            pose = _pose(arr[k])
            put(topic, t, {"timestamp": _time(t), "frame_id": "world", "pose": pose})
            if frame != "am_ee_target":
                tfs.append({"timestamp": _time(t), "parent_frame_id": "world", "child_frame_id": frame,
                            "translation": pose["position"], "rotation": pose["orientation"]})
        put("/tf", t, {"transforms": tfs})
        put("/am/joints", t, {"t": float(t), "q": [float(v) for v in report.joints[k]],
                              "q_cmd": [float(v) for v in report.joint_cmd[k]],
                              "gripper_m": float(report.gripper_opening[k])})
        put("/am/rotors", t, {"t": float(t), "thrust_n": [float(v) for v in report.thrust_cmd[k]]})
    for t, e in ev[ei:]:
        put("/contacts" if e.startswith("contact:") else "/events", t, {"t": t, "event": e})
    w.finish()
    return buf.getvalue()


def summarize_mcap(path_or_bytes) -> dict:
    """Summary of a flight MCAP (``aeroplace audit``): duration, message counts per topic, events."""
    from mcap.reader import make_reader

    data = path_or_bytes if isinstance(path_or_bytes, (bytes, bytearray)) else Path(path_or_bytes).read_bytes()
    reader = make_reader(io.BytesIO(data))
    counts: dict[str, int] = {}
    events, t0, t1 = [], None, None
    for _schema, channel, msg in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        t = msg.log_time / 1e9
        t0 = t if t0 is None else min(t0, t)
        t1 = t if t1 is None else max(t1, t)
        if channel.topic in ("/events", "/contacts"):
            events.append(json.loads(msg.data))
    return {"duration_s": (t1 - t0) if t0 is not None else 0.0, "messages": counts, "events": events}
