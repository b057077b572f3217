"""region_margin: the distance inside a goal region's nearest edge, negative outside, agreeing with the
region test, and in camera pixels; the edge-margin benchmark refuses a folder it cannot read."""

import numpy as np
import pytest

from tasks.bench.edge_margin import main, margin_px
from tasks.bench.regions import in_shape, rect_polygon, region_margin, relative_shape

RECT = [-1.0, 1.0, -1.0, 1.0]  # the support's top


def test_margin_of_a_polygon_and_an_annulus():
    square = {"shape": {"type": "polygon", "xy": rect_polygon(0, 1, 0, 1)}, "support_rect": RECT}
    assert region_margin([0.3, 0.5], square) == pytest.approx(0.3)
    assert region_margin([1.2, 0.5], square) == pytest.approx(-0.2)
    assert region_margin([0.5, 0.95], {**square, "support_rect": [-1, 1, -1, 0.9]}) == pytest.approx(-0.05)
    ring = {"shape": {"type": "annulus", "center": [0, 0], "r_min": 0.2, "r_max": 0.5}, "support_rect": RECT}
    assert region_margin([0.0, 0.25], ring) == pytest.approx(0.05)
    assert region_margin([0.0, 0.6], ring) == pytest.approx(-0.1)


def test_margin_is_non_negative_exactly_where_the_point_is_in_the_region():
    rng = np.random.default_rng(0)
    shapes = [relative_shape(rel, {"xy": [0.1, -0.2], "radius": 0.05}, 0.03) for rel in ("left_of", "behind")]
    shapes.append(relative_shape("next_to", {"xy": [0.0, 0.0], "radius": 0.05}, 0.03))
    for shape in shapes:
        region = {"shape": shape, "support_rect": [-0.25, 0.25, -0.4, 0.4]}
        for xy in rng.uniform(-0.4, 0.4, (300, 2)):
            inside = in_shape(xy, shape) and -0.25 <= xy[0] <= 0.25 and -0.4 <= xy[1] <= 0.4
            m = region_margin(xy, region)
            assert (m >= -1e-9) == inside or abs(m) < 1e-9


def test_edge_margin_names_a_folder_it_cannot_read(tmp_path, capsys):
    assert main([str(tmp_path / "nope")]) == 2
    assert "nope: not a folder" in capsys.readouterr().err
    assert main([str(tmp_path)]) == 2
    assert "no task there has a scored good goal image" in capsys.readouterr().err


def test_margin_in_pixels_shrinks_with_the_distance_from_the_camera():
    from artifacts.geometry import make_T

    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    T_world_cam = make_T(np.eye(3), [0.5, 0.0, 0.0])  # looking along world +z
    assert margin_px(np.array([0.5, 0.1, 2.0]), 0.01, K, T_world_cam) == pytest.approx(2.5)
    assert margin_px(np.array([0.0, 0.0, 4.0]), 0.01, K, T_world_cam) == pytest.approx(1.25)
