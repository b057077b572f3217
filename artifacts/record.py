"""Turn frozen artifact dataclasses into (arrays, json) records and back, and hash them.

A record is two parts: ``arrays`` (flat ``{"a.b": ndarray}``, stored as ``npz``) and ``fields``
(a JSON tree of everything else). Nested dataclasses and lists of them are walked; arrays inside
them get dotted keys. No pickle is involved anywhere: object arrays are refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import types
import typing
import zipfile
from functools import cache
from typing import Any, Union

import numpy as np

__all__ = ["to_record", "from_record", "content_hash", "npz_bytes", "arrays_from_npz", "canonical_json"]

_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed zip timestamps: identical content -> identical bytes


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: the form that is hashed."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _strip_optional(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def _is_array_type(tp: Any) -> bool:
    return _strip_optional(tp) is np.ndarray


def _list_item_type(tp: Any) -> Any | None:
    tp = _strip_optional(tp)
    if typing.get_origin(tp) in (list, tuple):
        args = typing.get_args(tp)
        return args[0] if args else None
    return None


def _encode(value: Any, tp: Any, key: str, arrays: dict[str, np.ndarray]) -> Any:
    if value is None:
        return None
    if _is_array_type(tp):
        arr = np.asarray(value)
        if arr.dtype == object:
            raise ValueError(f"{key}: object arrays cannot be stored")
        arrays[key] = np.ascontiguousarray(arr)
        return {"__array__": key}
    inner = _strip_optional(tp)
    if dataclasses.is_dataclass(inner):
        return _encode_dataclass(value, key, arrays)
    item = _list_item_type(tp)
    if item is not None:
        return [_encode(v, item, f"{key}.{i}", arrays) for i, v in enumerate(value)]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): (v.item() if isinstance(v, np.generic) else v) for k, v in value.items()}
    return value


def _encode_dataclass(obj: Any, prefix: str, arrays: dict[str, np.ndarray]) -> dict:
    hints = _hints(type(obj))
    out = {}
    for f in dataclasses.fields(obj):
        key = f"{prefix}.{f.name}" if prefix else f.name
        out[f.name] = _encode(getattr(obj, f.name), hints[f.name], key, arrays)
    return out


def _decode(value: Any, tp: Any, arrays: dict[str, np.ndarray]) -> Any:
    if value is None:
        return None
    if isinstance(value, dict) and "__array__" in value:
        return arrays[value["__array__"]]
    inner = _strip_optional(tp)
    if dataclasses.is_dataclass(inner):
        return _decode_dataclass(inner, value, arrays)
    item = _list_item_type(tp)
    if item is not None:
        seq = [_decode(v, item, arrays) for v in value]
        return tuple(seq) if typing.get_origin(inner) is tuple else seq
    return value


def _decode_dataclass(cls: type, fields: dict, arrays: dict[str, np.ndarray]) -> Any:
    hints = _hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in fields:
            raise ValueError(f"{cls.__name__}: stored record lacks field '{f.name}'")
        kwargs[f.name] = _decode(fields[f.name], hints[f.name], arrays)
    return cls(**kwargs)


def to_record(obj: Any) -> tuple[dict[str, np.ndarray], dict]:
    """Split a dataclass instance into ``(arrays, fields)``."""
    arrays: dict[str, np.ndarray] = {}
    fields = _encode_dataclass(obj, "", arrays)
    return arrays, fields


def from_record(cls: type, arrays: dict[str, np.ndarray], fields: dict) -> Any:
    """Rebuild an instance of ``cls`` from ``(arrays, fields)``."""
    return _decode_dataclass(cls, fields, arrays)


def content_hash(type_name: str, schema: str, arrays: dict[str, np.ndarray], fields: dict) -> str:
    """sha256 over the type, schema version, canonical fields JSON and every array's dtype/shape/bytes."""
    h = hashlib.sha256()
    h.update(f"{type_name}\n{schema}\n".encode())
    h.update(canonical_json(fields).encode())
    for key in sorted(arrays):
        arr = np.ascontiguousarray(arrays[key])
        h.update(f"\n{key}|{arr.dtype.str}|{arr.shape}|".encode())
        h.update(memoryview(arr).cast("B") if arr.size else b"")
    return h.hexdigest()


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` archive of ``arrays`` with fixed timestamps, so the bytes depend on content only.

    Deflate level 1: half the time of the default level for 3 % more bytes on images and depth maps, and
    writing artifacts was a tenth of a sweep's work. (``ZipFile(compresslevel=)`` does not reach an entry
    given as a ``ZipInfo``; ``writestr``'s argument does.)"""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", allowZip64=True) as zf:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_EPOCH)
            npy = io.BytesIO()
            np.lib.format.write_array(npy, np.ascontiguousarray(arrays[key]), allow_pickle=False)
            zf.writestr(info, npy.getbuffer(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=1)
    return buf.getvalue()


def arrays_from_npz(path: str) -> dict[str, np.ndarray]:
    """Load every array of an ``.npz`` (pickle refused)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
