"""``flows.sweep.sweep_config``: a sweep renders keyframes unless asked otherwise."""

from __future__ import annotations

import pytest

from flows.sweep import sweep_config


def test_a_sweep_renders_keyframes_by_default(tmp_path):
    assert sweep_config(None)["execute"]["flight"]["video"] == "keyframes"
    assert sweep_config(None, "full")["execute"]["flight"]["video"] == "full"
    other = tmp_path / "other.yaml"
    other.write_text("execute:\n  flight:\n    video_fps: 5.0\n")
    assert sweep_config(other)["execute"]["flight"]["video"] == "keyframes"
    assert sweep_config(other)["execute"]["flight"]["video_fps"] == 5.0


def test_a_config_file_that_sets_the_video_is_kept_and_the_flag_wins(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("execute:\n  flight:\n    video: none\n")
    assert sweep_config(f)["execute"]["flight"]["video"] == "none"
    assert sweep_config(f, "full")["execute"]["flight"]["video"] == "full"
    with pytest.raises(ValueError, match="videos"):
        sweep_config(None, "some")
