"""replay_place's config overrides: a section's field, place_object's by default, refused when unknown."""

from __future__ import annotations

import pytest

from tasks.bench.replay_place import main, with_overrides
from tasks.config import load_config


def test_overrides_reach_their_section_and_leave_the_rest():
    base = load_config()
    cfg = with_overrides(base, {"lift_clouds": {"veil_max_angle_deg": 60}, "place_object": {"self_check": "record"}})
    assert cfg.lift_clouds.veil_max_angle_deg == 60 and cfg.place_object.self_check == "record"
    assert cfg.lift_clouds.obj_fill_px == base.lift_clouds.obj_fill_px and cfg.footprint == base.footprint
    assert base.lift_clouds.veil_max_angle_deg != 60  # the loaded config is not changed


@pytest.mark.parametrize("overrides, message", [
    ({"nosuch": {"x": 1}}, "no config section 'nosuch'"),
    ({"lift_clouds": {"nosuch": 1}}, "nosuch"),
    ({"lift_clouds": {"veil_max_angle_deg": 95}}, "less than 90"),
])
def test_an_unknown_or_out_of_range_override_is_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        with_overrides(load_config(), overrides)


def test_the_command_line_names_a_bad_override(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path), "--set", "lift_clouds.nosuch=1"])
    assert e.value.code == 2 and "--set" in capsys.readouterr().err
