"""A small in-process memo for pure functions of arrays, configs and artifacts, keyed by their content.

``foresight`` checks each goal image by segmenting it as ``segment`` will (tasks/goal_check.py), so
the object view's mask and the accepted image's goal mask were computed twice per task, a tenth of a
cold sweep's work. The functions are pure, so the second call can take the first's result: the key is a
digest of every argument's content (array bytes, a config's JSON, an artifact's content hash), never
an object's identity. Results are deep-copied out, so a caller that edits one cannot change another's.
A memo is per process and holds the last ``size`` results; a sweep's workers each keep their own.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["memo_on_content", "content_key"]


def _feed(h, x: Any) -> None:
    if x is None or isinstance(x, (bool, int, float, str)):
        h.update(f"{type(x).__name__}:{x!r};".encode())
    elif isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        h.update(f"nd:{a.dtype.str}{a.shape};".encode())
        h.update(memoryview(a).cast("B") if a.size else b"")
    elif hasattr(x, "model_dump_json"):  # a pydantic config section
        h.update(f"cfg:{type(x).__name__}:{x.model_dump_json()};".encode())
    elif hasattr(x, "SCHEMA"):  # an artifact
        from artifacts.store import artifact_hash

        h.update(f"art:{artifact_hash(x)};".encode())
    elif isinstance(x, (tuple, list)):
        h.update(f"seq{len(x)}(".encode())
        for v in x:
            _feed(h, v)
        h.update(b")")
    else:
        raise TypeError(f"memo_on_content: cannot key an argument of type {type(x).__name__}")


def content_key(args: tuple, kwargs: dict) -> str:
    """Digest of the arguments' content."""
    h = hashlib.blake2b(digest_size=20)
    _feed(h, list(args))
    for k in sorted(kwargs):
        h.update(f"{k}=".encode())
        _feed(h, kwargs[k])
    return h.hexdigest()


def memo_on_content(size: int = 4) -> Callable:
    """Decorator: remember the last ``size`` results of a pure function by its arguments' content."""

    def wrap(fn: Callable) -> Callable:
        cache: OrderedDict[str, Any] = OrderedDict()
        lock = threading.Lock()

        @functools.wraps(fn)
        def memoised(*args, **kwargs):
            key = content_key(args, kwargs)
            with lock:
                if key in cache:
                    cache.move_to_end(key)
                    return copy.deepcopy(cache[key])
            out = fn(*args, **kwargs)
            with lock:
                cache[key] = copy.deepcopy(out)
                while len(cache) > size:
                    cache.popitem(last=False)
            return out

        memoised.cache_clear = lambda: cache.clear()
        return memoised

    return wrap
