"""A MuJoCo flight as MCAP (through ``FlightRecorder``) and the audit summary of any flight MCAP.

``flight_mcap_bytes`` maps an ``ExecutionReport``'s telemetry onto the recorder's topics: ``/tf``,
``/vehicle/pose`` (base), ``/ee/pose``, ``/ee/target``, ``/object/pose``, ``/arm/joints``, ``/rotors``,
``/tracking`` (EE error to its target, each sample) and ``/events`` + ``/events/json`` (phases, contacts
as kind ``contact``, the verdict). Log times are simulated seconds from 0, so the same flight gives the
same bytes.

``summarize_mcap`` reads a file sequentially (no seeking), so a file cut by a crash still yields every
message up to its last complete chunk; such a file is reported ``truncated``.
"""

from __future__ import annotations

import io
import json
import math
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["flight_mcap_bytes", "summarize_mcap"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


def _software() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"aeroplace-flow {version('aeroplace-flow')}"
    except PackageNotFoundError:
        return "aeroplace-flow (not installed)"


def _events(events) -> list[tuple[float, str, str, str]]:
    """``(t, kind, text, level)`` from ``(t, "kind:text")`` strings (tasks.execute) or ``(t, kind, text[, level])``."""
    out = []
    for e in events:
        if len(e) == 2:
            kind, _, text = str(e[1]).partition(":")
        else:
            kind, text = str(e[1]), str(e[2])
        level = e[3] if len(e) > 3 else ("error" if kind == "abort" or (kind == "verdict" and text != "ok")
                                         else "info")
        out.append((float(e[0]), kind, text, level))
    return out


def flight_mcap_bytes(report, events=(), scene: dict | None = None, metadata: dict | None = None) -> bytes:
    """The MCAP bytes of a MuJoCo flight from an ``ExecutionReport``-like object (telemetry arrays).

    ``report``: ``t`` (K,), ``base_pose``, ``ee_pose``, ``ee_target``, ``obj_pose`` (K, 7) xyz + quat wxyz in
    the world frame, ``joints``, ``joint_cmd`` (K, J) rad, ``gripper_opening`` (K,) m, ``thrust_cmd`` (K, 4) N,
    ``contact_t`` (C,) s and ``contact_pairs`` (C,). ``events``: ``(t, "kind:text")`` or ``(t, kind, text[,
    level])``. ``scene``: keyword arguments of ``FlightRecorder.scene`` (logged at t = 0). ``metadata``: extra
    str -> str for the ``flight`` metadata record.
    """
    from artifacts.flight_record import FlightRecorder

    t = np.asarray(report.t, dtype=np.float64)
    ev = _events(events)
    if getattr(report, "diverged", False) and not any(k == "abort" for _, k, _, _ in ev):
        ev.append((float(t[-1]) if len(t) else 0.0, "abort", "controller diverged", "error"))
    ct = report.contact_t if report.contact_t is not None else ()
    cp = report.contact_pairs if report.contact_pairs is not None else ()
    ev += [(float(tc), "contact", str(p), "info") for tc, p in zip(ct, cp)]
    ev.sort(key=lambda e: e[0])  # stable: same-time events keep their order
    meta = {"software": _software(), "target": str(getattr(report, "target", "sim")), "time": "simulated"}
    meta.update(metadata or {})

    def opt(name):
        a = getattr(report, name, None)
        return None if a is None or len(a) != len(t) else np.asarray(a)

    ee_target, q_cmd, grip, thrust = (opt(n) for n in ("ee_target", "joint_cmd", "gripper_opening", "thrust_cmd"))
    with tempfile.TemporaryDirectory(prefix="aeroplace-mcap-") as tmp:
        path = Path(tmp) / "flight.mcap"
        with FlightRecorder(path, meta, t0_ns=0) as rec:
            if scene:
                rec.scene(0.0, **scene)
            ei = 0
            for k, tk in enumerate(t):
                while ei < len(ev) and ev[ei][0] <= tk:
                    rec.event(ev[ei][0], ev[ei][1], ev[ei][2], ev[ei][3])
                    ei += 1
                base, ee, obj = report.base_pose[k], report.ee_pose[k], report.obj_pose[k]
                rec.tf(tk, T_world_base=base, T_world_ee=ee, T_world_obj=obj)
                rec.vehicle_pose(tk, base)
                rec.ee_pose(tk, ee, None if ee_target is None else ee_target[k])
                rec.object_pose(tk, obj)
                rec.joints(tk, report.joints[k], None if q_cmd is None else q_cmd[k],
                           None if grip is None else float(grip[k]))
                if thrust is not None:
                    rec.rotors(tk, thrust[k])
                if ee_target is not None:
                    rec.tracking(tk, float(np.linalg.norm(np.asarray(ee[:3]) - ee_target[k, :3])))
            for e in ev[ei:]:
                rec.event(*e)
        return path.read_bytes()


def _read_records(data: bytes):
    """Schemas, channels, messages and metadata of an MCAP read front to back; and whether it is complete.

    Complete means the footer and the closing magic were read; otherwise reading stops at the first record
    that cannot be read whole (an open chunk's length is still the writer's placeholder, a chunk is cut
    short, its CRC fails) and everything before it is kept.
    """
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, messages, metadata = {}, {}, [], []
    complete = False
    try:
        for r in StreamReader(io.BytesIO(data), validate_crcs=True, record_size_limit=len(data)).records:
            if isinstance(r, Message):
                messages.append(r)
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Metadata):
                metadata.append(r)
            elif isinstance(r, Footer):
                complete = True  # the reader then checks the closing magic; a failure there lands below
    except Exception:  # noqa: BLE001 - the cut tail of a crashed file can fail in any decoder (struct, zstd, lz4)
        complete = False
    return schemas, channels, messages, metadata, complete


def summarize_mcap(path_or_bytes) -> dict:
    """The audit summary of a flight MCAP (``aeroplace audit``).

    Keys: ``duration_s``, ``truncated``, ``messages`` {topic: n}, ``schemas`` {topic: schema name},
    ``mavlink_counts`` {"in"|"out": {type: n}}, ``setpoint_rate_hz`` (intervals between the first and last
    outgoing SET_POSITION_TARGET_LOCAL_NED over their span; None with fewer than two), ``tracking_rms_m``,
    ``tracking_max_m`` (None without ``/tracking``), ``events`` [{t, kind, level, text}] in time order,
    ``outcome`` ("abort: <text>" after an abort, else the last verdict's text, else "unknown"),
    ``safety_events`` (error-level safety events plus aborts), ``metadata`` (the ``flight`` record; other
    records' keys as ``name/key``). Raises ``FileNotFoundError`` or ``ValueError`` (not an MCAP).
    """
    data = bytes(path_or_bytes) if isinstance(path_or_bytes, (bytes, bytearray, memoryview)) \
        else Path(path_or_bytes).read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise ValueError(f"not an MCAP file (starts with {data[:8]!r})")
    schemas, channels, messages, metadata_records, complete = _read_records(data)
    messages.sort(key=lambda m: m.log_time)  # stable; file order is chunk order, not time order

    counts: dict[str, int] = {}
    mav: dict[str, dict[str, int]] = {}
    sp_times, errors, events = [], [], []
    for m in messages:
        ch = channels.get(m.channel_id)
        if ch is None:
            continue
        counts[ch.topic] = counts.get(ch.topic, 0) + 1
        if ch.message_encoding != "json" or ch.topic not in ("/mavlink/in", "/mavlink/out", "/tracking",
                                                             "/events/json"):
            continue
        try:
            msg = json.loads(m.data)
        except ValueError:
            continue
        t = m.log_time / 1e9
        if ch.topic == "/tracking":
            if msg.get("error_m") is not None and math.isfinite(msg["error_m"]):
                errors.append(float(msg["error_m"]))
        elif ch.topic == "/events/json":
            events.append({"t": t, "kind": msg.get("kind", ""), "level": msg.get("level", "info"),
                           "text": msg.get("text", "")})
        else:
            direction, mtype = ch.topic.rsplit("/", 1)[1], str(msg.get("type", "?"))
            per_type = mav.setdefault(direction, {})
            per_type[mtype] = per_type.get(mtype, 0) + 1
            if direction == "out" and mtype == "SET_POSITION_TARGET_LOCAL_NED":
                sp_times.append(t)

    aborts = [e for e in events if e["kind"] == "abort"]
    verdicts = [e for e in events if e["kind"] == "verdict"]
    outcome = (f"abort: {aborts[0]['text']}" if aborts else verdicts[-1]["text"] if verdicts else "unknown")
    span = (sp_times[-1] - sp_times[0]) if len(sp_times) >= 2 else 0.0
    metadata = {}
    for rec in metadata_records:
        metadata.update(rec.metadata if rec.name == "flight" else {f"{rec.name}/{k}": v
                                                                    for k, v in rec.metadata.items()})
    e = np.asarray(errors)
    return {
        "duration_s": (messages[-1].log_time - messages[0].log_time) / 1e9 if messages else 0.0,
        "truncated": not complete,
        "messages": counts,
        "schemas": {ch.topic: (schemas[ch.schema_id].name if ch.schema_id in schemas else "")
                    for ch in channels.values()},
        "mavlink_counts": mav,
        "setpoint_rate_hz": (len(sp_times) - 1) / span if span > 0 else None,
        "tracking_rms_m": float(np.sqrt(np.mean(e ** 2))) if len(e) else None,
        "tracking_max_m": float(e.max()) if len(e) else None,
        "events": events,
        "outcome": outcome,
        "safety_events": sum(ev["kind"] == "safety" and ev["level"] == "error" for ev in events) + len(aborts),
        "metadata": metadata,
    }
