"""tasks.memo: results reused by the arguments' content, never by identity, and never shared mutably."""

import numpy as np
import pytest

from tasks.config import SegmentConfig
from tasks.memo import content_key, memo_on_content


def _counting():
    calls = []

    @memo_on_content(size=2)
    def f(a: np.ndarray, cfg: SegmentConfig, scale: float = 1.0) -> np.ndarray:
        calls.append(1)
        return a * scale

    return f, calls


def test_equal_content_is_a_hit_and_changed_content_a_miss():
    f, calls = _counting()
    a = np.arange(6.0).reshape(2, 3)
    f(a, SegmentConfig())
    f(a.copy(), SegmentConfig())  # another object, same content
    assert len(calls) == 1
    b = a.copy()
    b[1, 2] += 1e-9
    f(b, SegmentConfig())
    f(a.reshape(3, 2), SegmentConfig())  # same bytes, other shape
    f(a.astype(np.float32), SegmentConfig())
    f(a, SegmentConfig(), scale=2.0)
    assert len(calls) == 5


def test_a_changed_config_field_is_a_miss():
    f, calls = _counting()
    a = np.ones(3)
    cfg = SegmentConfig()
    f(a, cfg)
    other = cfg.model_copy(update={"min_area_px": cfg.min_area_px + 1})
    f(a, other)
    assert len(calls) == 2


def test_results_are_copies_and_the_memo_forgets_beyond_its_size():
    f, calls = _counting()
    a = np.ones(3)
    out = f(a, SegmentConfig())
    out[:] = 7.0  # the caller edits its result
    assert np.all(f(a, SegmentConfig()) == 1.0)
    f(np.zeros(3), SegmentConfig())
    f(np.full(3, 2.0), SegmentConfig())  # the first is now the oldest of three: dropped
    f(a, SegmentConfig())
    assert len(calls) == 4


def test_an_argument_it_cannot_key_is_refused():
    with pytest.raises(TypeError, match="cannot key"):
        content_key((object(),), {})
