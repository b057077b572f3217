"""One flight's MCAP audit trail, written through foxglove-sdk chunk by chunk as the flight goes.

Every flight gets its own ``foxglove.Context`` (so two flights recorded in one process never share a
channel) and one ``foxglove.open_mcap`` sink on it. Channels are created on first use, so a topic that
a flight never logs does not appear in its file. Log time of every message is ``t0_ns + round(t * 1e9)``
and every ``timestamp`` field carries the same time; nothing reads the wall clock, so the same flight
gives the same bytes.

Topics (schema; encoding):

- ``/camera/scene``, ``/camera/goal``: ``foxglove.CompressedImage`` (protobuf), PNG.
- ``/cloud/scene``, ``/cloud/object``: ``foxglove.PointCloud`` (protobuf), frame ``world``, packed
  little-endian float32 ``x, y, z`` (stride 12).
- ``/flow``: ``foxglove.SceneUpdate`` (protobuf), line strips in ``world``: the object's centroid path,
  up to 8 of its point tracks, the base path.
- ``/tf``: ``foxglove.FrameTransforms`` (protobuf), parent ``world``, children ``base``, ``ee``, ``object``.
- ``/vehicle/pose``, ``/ee/pose``, ``/ee/target``, ``/object/pose``, ``/setpoint``:
  ``foxglove.PoseInFrame`` (protobuf), frame ``world``.
- ``/setpoint/state``: ``aeroplace.Setpoint`` (JSON) ``{t, p_world, v_world, a_world, yaw_rad}``.
- ``/arm/joints``: ``aeroplace.Joints`` (JSON) ``{t, q, q_cmd, gripper}`` (rad; "open"/"closed" or metres).
- ``/rotors``: ``aeroplace.Rotors`` (JSON) ``{t, thrust_n}``.
- ``/tracking``: ``aeroplace.Tracking`` (JSON) ``{t, error_m}``.
- ``/mavlink/in``, ``/mavlink/out``: ``aeroplace.Mavlink`` (JSON) ``{t, type, fields, raw}`` (raw base64).
- ``/events``: ``foxglove.Log`` (protobuf; ``name`` is the kind) and ``/events/json``:
  ``aeroplace.Event`` (JSON) ``{t, kind, level, text}``, the copy the audit reads without protobuf.

Secrets: metadata whose key names a secret, or whose value holds one, is refused; any string in
MAVLink fields or event text that holds the value of a secret-named environment variable is written
with that value replaced by ``***``.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import threading
from pathlib import Path
from typing import Literal

import numpy as np

__all__ = ["EVENT_KINDS", "FlightRecorder", "scrub", "secret_values"]

EVENT_KINDS = ("mode", "arm", "gripper", "safety", "abort", "phase", "verdict", "link", "contact", "vehicle")
"""Kinds of ``/events`` (``vehicle``: a STATUSTEXT the vehicle sent); the audit reads ``safety``, ``abort`` and
``verdict``."""

_SECRET_NAME = re.compile(r"KEY|TOKEN|SECRET|PASSWORD", re.IGNORECASE)
_MIN_SECRET_LEN = 6
"""Shorter values ("1", "yes") would blank out ordinary text everywhere and are no credential."""
_LEVELS = ("info", "warning", "error")


def secret_values(environ=None) -> list[str]:
    """Values of the environment variables whose name contains KEY, TOKEN, SECRET or PASSWORD, longest first."""
    env = os.environ if environ is None else environ
    vals = {v for k, v in env.items() if _SECRET_NAME.search(k) and len(v) >= _MIN_SECRET_LEN}
    # Longest first, so a secret that contains another is replaced whole.
    return sorted(vals, key=len, reverse=True)


def scrub(s: str, secrets: list[str]) -> str:
    """``s`` with every occurrence of each of ``secrets`` replaced by ``***``."""
    for v in secrets:
        if v in s:
            s = s.replace(v, "***")
    return s


def _json_safe(x, secrets: list[str]):
    """``x`` as JSON-ready values: numpy -> Python, bytes -> hex, NaN/inf -> None, strings scrubbed."""
    if isinstance(x, dict):
        return {scrub(str(k), secrets): _json_safe(v, secrets) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_json_safe(v, secrets) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, (bytes, bytearray, memoryview)):
        b = bytes(x)
        for v in secrets:  # before hex, where the secret could no longer be found
            b = b.replace(v.encode(), b"***")
        return b.hex()
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if x is None:
        return None
    return scrub(str(x), secrets)


def _obj(title: str, **props) -> dict:
    return {"title": title, "type": "object", "properties": props}


_NUM, _STR = {"type": ["number", "null"]}, {"type": "string"}
_VEC = {"type": ["array", "null"], "items": _NUM}
_JSON_SCHEMAS = {
    "/setpoint/state": _obj("aeroplace.Setpoint", t=_NUM, p_world=_VEC, v_world=_VEC, a_world=_VEC, yaw_rad=_NUM),
    "/arm/joints": _obj("aeroplace.Joints", t=_NUM, q=_VEC, q_cmd=_VEC,
                        gripper={"type": ["string", "number", "null"]}),
    "/rotors": _obj("aeroplace.Rotors", t=_NUM, thrust_n=_VEC),
    "/tracking": _obj("aeroplace.Tracking", t=_NUM, error_m=_NUM),
    "/mavlink/in": _obj("aeroplace.Mavlink", t=_NUM, type=_STR, fields={"type": "object"},
                        raw={"type": ["string", "null"], "contentEncoding": "base64"}),
    "/events/json": _obj("aeroplace.Event", t=_NUM, kind=_STR, level=_STR, text=_STR),
}
_JSON_SCHEMAS["/mavlink/out"] = _JSON_SCHEMAS["/mavlink/in"]


def _pose7(T) -> np.ndarray:
    """(7,) position and quaternion wxyz from a (4, 4) transform or a (7,) xyz + wxyz pose."""
    from artifacts.geometry import quat_wxyz_from_matrix

    T = np.asarray(T, dtype=np.float64)
    if T.shape == (7,):
        return T
    if T.shape == (4, 4):
        return np.concatenate([T[:3, 3], quat_wxyz_from_matrix(T[:3, :3])])
    raise ValueError(f"pose must be (4, 4) or (7,) xyz + quat wxyz, got {T.shape}")


class FlightRecorder:
    """One flight's MCAP file (foxglove-sdk, one Context per flight), written in chunks as it goes."""

    def __init__(self, path: Path, metadata: dict[str, str], *, t0_ns: int = 0, chunk_size: int = 256 * 1024,
                 compression: Literal["zstd", "lz4", "none"] = "zstd"):
        """Open ``path`` (overwritten; atomic renames are the caller's concern) and write the ``flight`` metadata.

        ``metadata``: str -> str (task id, run id, target, input hashes, config JSON, software version).
        ``chunk_size``: target uncompressed bytes per chunk; a crash loses at most the open chunk.
        """
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self._secrets = secret_values()
        for k, v in metadata.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise ValueError(f"metadata must be str -> str, got {k!r}: {type(v).__name__}")
            if _SECRET_NAME.search(k):
                raise ValueError(f"metadata key {k!r} names a secret; refusing to record it")
            if scrub(v, self._secrets) != v:
                raise ValueError(f"metadata value of {k!r} holds the value of a secret environment variable")
        if int(t0_ns) < 0:
            raise ValueError(f"t0_ns must be >= 0, got {t0_ns}")
        self._t0_ns = int(t0_ns)
        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}[compression]
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(
            Path(path), allow_overwrite=True, context=self._ctx,
            writer_options=MCAPWriteOptions(chunk_size=int(chunk_size), compression=comp, profile=""))
        self._writer.write_metadata("flight", dict(metadata))
        self._channels: dict[str, object] = {}
        self._lock = threading.Lock()  # a MAVLink flight logs from its reader, streamer and main threads
        self._closed = False

    # -- plumbing ---------------------------------------------------------------------------------------

    def _ns(self, t: float) -> int:
        ns = self._t0_ns + int(round(float(t) * 1e9))
        if ns < 0:
            raise ValueError(f"log time before the start of the file: t={t}")
        return ns

    def _stamp(self, t: float):
        from foxglove.messages import Timestamp

        ns = self._ns(t)
        return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _channel(self, topic: str, kind: str):
        """The channel for ``topic``, created on first use: ``kind`` is a foxglove.channels class name or "json"."""
        with self._lock:
            ch = self._channels.get(topic)
            if ch is None:
                if self._closed:
                    raise ValueError(f"flight record is closed; cannot log {topic}")
                import foxglove
                import foxglove.channels as fc

                ch = (foxglove.Channel(topic, schema=_JSON_SCHEMAS[topic], context=self._ctx) if kind == "json"
                      else getattr(fc, kind)(topic, context=self._ctx))
                self._channels[topic] = ch
        return ch

    def _json(self, topic: str, t: float, msg: dict) -> None:
        data = json.dumps(_json_safe({"t": float(t), **msg}, self._secrets), separators=(",", ":"), allow_nan=False)
        self._channel(topic, "json").log(data.encode(), log_time=self._ns(t))

    def _pose_msg(self, T):
        from foxglove.messages import Pose, Quaternion, Vector3

        p = _pose7(T)
        # foxglove quaternions are x, y, z, w; the project's are w, x, y, z.
        return Pose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(x=p[4], y=p[5], z=p[6], w=p[3]))

    def _pose(self, topic: str, t: float, T) -> None:
        from foxglove.messages import PoseInFrame

        msg = PoseInFrame(timestamp=self._stamp(t), frame_id="world", pose=self._pose_msg(T))
        self._channel(topic, "PoseInFrameChannel").log(msg, log_time=self._ns(t))

    # -- scene ------------------------------------------------------------------------------------------

    def scene(self, t: float, *, scene_rgb=None, goal_rgb=None, P_world=None, P_obj=None,
              Ps_flow=None, p_base_path=None) -> None:
        """The task's inputs and plan: camera images, clouds (world frame) and the flow as lines.

        ``scene_rgb``, ``goal_rgb``: (H, W, 3) uint8 RGB. ``P_world`` (N, 3), ``P_obj`` (M, 3): metres, world
        frame. ``Ps_flow``: (T, N, 3) object points over the flow or (T, 3) its centroid path; ``p_base_path``:
        (T, 3) base positions; both world frame.
        """
        for topic, rgb in (("/camera/scene", scene_rgb), ("/camera/goal", goal_rgb)):
            if rgb is not None:
                self._image(topic, t, rgb)
        for topic, P in (("/cloud/scene", P_world), ("/cloud/object", P_obj)):
            if P is not None:
                self._cloud(topic, t, P)
        if Ps_flow is not None or p_base_path is not None:
            self._flow(t, Ps_flow, p_base_path)

    def _image(self, topic: str, t: float, rgb) -> None:
        import cv2
        from foxglove.messages import CompressedImage

        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"{topic}: image must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))  # OpenCV encodes BGR
        if not ok:
            raise ValueError(f"{topic}: PNG encoding failed for {rgb.shape}")
        msg = CompressedImage(timestamp=self._stamp(t), frame_id="camera", data=png.tobytes(), format="png")
        self._channel(topic, "CompressedImageChannel").log(msg, log_time=self._ns(t))

    def _cloud(self, topic: str, t: float, P) -> None:
        from foxglove.messages import PackedElementField, PackedElementFieldNumericType, PointCloud

        P = np.asarray(P, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"{topic}: points must be (N, 3), got {P.shape}")
        P = P[np.isfinite(P).all(axis=1)]  # invalid depth pixels carry no point
        f32 = PackedElementFieldNumericType.Float32
        fields = [PackedElementField(name=n, offset=4 * i, type=f32) for i, n in enumerate("xyz")]
        msg = PointCloud(timestamp=self._stamp(t), frame_id="world", pose=self._pose_msg(np.eye(4)), point_stride=12,
                         fields=fields, data=P.astype("<f4").tobytes())
        self._channel(topic, "PointCloudChannel").log(msg, log_time=self._ns(t))

    def _flow(self, t: float, Ps_flow, p_base_path) -> None:
        from foxglove.messages import Color, LinePrimitive, LinePrimitiveLineType, Point3, SceneEntity, SceneUpdate

        def strip(P, rgba, thickness):
            pts = [Point3(x=p[0], y=p[1], z=p[2]) for p in np.asarray(P, dtype=np.float64) if np.isfinite(p).all()]
            r, g, b, a = rgba
            return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=self._pose_msg(np.eye(4)),
                                 thickness=thickness, scale_invariant=True, points=pts, color=Color(r=r, g=g, b=b, a=a))

        entities = []
        if Ps_flow is not None:
            Ps = np.asarray(Ps_flow, dtype=np.float64)
            if Ps.ndim == 2 and Ps.shape[1] == 3:
                lines = [strip(Ps, (1.0, 0.5, 0.0, 1.0), 4.0)]
            elif Ps.ndim == 3 and Ps.shape[2] == 3:
                # The centroid path plus a few point tracks: all N tracks would swamp the scene and the file.
                tracks = np.unique(np.linspace(0, Ps.shape[1] - 1, min(8, Ps.shape[1])).astype(int))
                lines = [strip(np.nanmean(Ps, axis=1), (1.0, 0.5, 0.0, 1.0), 4.0)]
                lines += [strip(Ps[:, i], (1.0, 0.8, 0.3, 0.6), 1.5) for i in tracks]
            else:
                raise ValueError(f"Ps_flow must be (T, N, 3) or (T, 3), got {Ps.shape}")
            entities.append(SceneEntity(timestamp=self._stamp(t), frame_id="world", id="object_flow", lines=lines))
        if p_base_path is not None:
            pb = np.asarray(p_base_path, dtype=np.float64)
            if pb.ndim != 2 or pb.shape[1] != 3:
                raise ValueError(f"p_base_path must be (T, 3), got {pb.shape}")
            entities.append(SceneEntity(timestamp=self._stamp(t), frame_id="world", id="base_path",
                                        lines=[strip(pb, (0.2, 0.5, 1.0, 1.0), 3.0)]))
        self._channel("/flow", "SceneUpdateChannel").log(SceneUpdate(entities=entities), log_time=self._ns(t))

    # -- state ------------------------------------------------------------------------------------------

    def tf(self, t: float, T_world_base=None, T_world_ee=None, T_world_obj=None) -> None:
        """``/tf``: world -> base, ee, object for those given ((4, 4) transforms or (7,) xyz + quat wxyz)."""
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3

        tfs = []
        for child, T in (("base", T_world_base), ("ee", T_world_ee), ("object", T_world_obj)):
            if T is not None:
                p = _pose7(T)
                tfs.append(FrameTransform(timestamp=self._stamp(t), parent_frame_id="world", child_frame_id=child,
                                          translation=Vector3(x=p[0], y=p[1], z=p[2]),
                                          rotation=Quaternion(x=p[4], y=p[5], z=p[6], w=p[3])))
        if tfs:
            self._channel("/tf", "FrameTransformsChannel").log(FrameTransforms(transforms=tfs), log_time=self._ns(t))

    def vehicle_pose(self, t: float, T_world_base) -> None:
        """``/vehicle/pose``: the base in the world frame ((4, 4) or (7,) xyz + quat wxyz)."""
        self._pose("/vehicle/pose", t, T_world_base)

    def ee_pose(self, t: float, T_world_ee, T_world_ee_target=None) -> None:
        """``/ee/pose`` and (when given) ``/ee/target``: the end effector and its command, world frame."""
        self._pose("/ee/pose", t, T_world_ee)
        if T_world_ee_target is not None:
            self._pose("/ee/target", t, T_world_ee_target)

    def object_pose(self, t: float, T_world_obj) -> None:
        """``/object/pose``: the object in the world frame."""
        self._pose("/object/pose", t, T_world_obj)

    def setpoint(self, t: float, p_world, v_world, yaw_rad: float, *, a_world=None) -> None:
        """``/setpoint`` (PoseInFrame: position, yaw about world z) and ``/setpoint/state`` (JSON with v, a).

        ``p_world``, ``v_world``, ``a_world``: (3,) metres, m/s, m/s^2 in the world frame (z up, not NED).
        """
        p = np.asarray(p_world, dtype=np.float64).reshape(3)
        T = np.concatenate([p, [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]])
        self._pose("/setpoint", t, T)
        self._json("/setpoint/state", t, {"p_world": p, "v_world": np.asarray(v_world, dtype=np.float64).reshape(3),
                                          "a_world": None if a_world is None else np.asarray(a_world, float).reshape(3),
                                          "yaw_rad": float(yaw_rad)})

    def joints(self, t: float, q, q_cmd=None, gripper=None) -> None:
        """``/arm/joints``: ``q``, ``q_cmd`` (J,) radians; ``gripper`` "open"/"closed" or the opening in metres."""
        self._json("/arm/joints", t, {"q": np.asarray(q, float), "q_cmd": None if q_cmd is None else
                                      np.asarray(q_cmd, float), "gripper": gripper})

    def rotors(self, t: float, thrust_n) -> None:
        """``/rotors``: (R,) commanded rotor thrusts, newtons."""
        self._json("/rotors", t, {"thrust_n": np.asarray(thrust_n, float)})

    def tracking(self, t: float, error_m: float) -> None:
        """``/tracking``: base or EE tracking error, metres (the audit's RMS and max)."""
        self._json("/tracking", t, {"error_m": float(error_m)})

    def mavlink(self, t: float, direction: str, msg_type: str, fields: dict, raw: bytes) -> None:
        """``/mavlink/in`` or ``/mavlink/out``: one MAVLink message, decoded ``fields`` and ``raw`` wire bytes."""
        if direction not in ("in", "out"):
            raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
        raw = bytes(raw)
        # A secret inside a payload (STATUSTEXT, PARAM_VALUE) would survive in base64: drop the raw bytes.
        leaked = any(v.encode() in raw for v in self._secrets)
        self._json(f"/mavlink/{direction}", t, {"type": str(msg_type), "fields": dict(fields),
                                                "raw": None if leaked else base64.b64encode(raw).decode()})

    def event(self, t: float, kind: str, text: str, level: str = "info") -> None:
        """``/events`` (foxglove.Log) and ``/events/json``: ``kind`` of ``EVENT_KINDS``, level info/warning/error.

        A ``verdict`` event's text is the outcome: ``ok`` or the reason.
        """
        from foxglove.messages import Log, LogLevel

        if kind not in EVENT_KINDS:
            raise ValueError(f"event kind must be one of {EVENT_KINDS}, got {kind!r}")
        if level not in _LEVELS:
            raise ValueError(f"event level must be one of {_LEVELS}, got {level!r}")
        text = scrub(str(text), self._secrets)
        lv = {"info": LogLevel.Info, "warning": LogLevel.Warning, "error": LogLevel.Error}[level]
        msg = Log(timestamp=self._stamp(t), level=lv, message=text, name=kind)
        self._channel("/events", "LogChannel").log(msg, log_time=self._ns(t))
        self._json("/events/json", t, {"kind": kind, "level": level, "text": text})

    def close(self) -> None:
        """Finish the file (summary section and footer). Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._writer.close()
        for ch in self._channels.values():
            ch.close()

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
