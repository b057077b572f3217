"""The acceptance table's arithmetic: refusals over good goal images, gross placements, per variant."""

import pytest

from tasks.bench.grounding_table import rows_of
from tasks.bench.variants import by_variant

RESULTS = {
    "t0": {"class": "shelf", "foresight_outcome": "success", "cpe_cm": 1.0, "grounding_error_cm": 0.8,
           "placed_in_goal_region": True},
    "t1": {"class": "shelf", "foresight_outcome": "success", "cpe_cm": 12.0, "grounding_error_cm": 11.0,
           "placed_in_goal_region": False},
    "t2": {"class": "shelf", "foresight_outcome": "success", "cpe_cm": None, "failed_stage": "place_object"},
    "t3": {"class": "tabletop", "foresight_outcome": "hallucination", "cpe_cm": None, "failed_stage": "foresight"},
    "t4": {"class": "tabletop", "foresight_outcome": "success", "cpe_cm": 3.0, "grounding_error_cm": None,
           "placed_in_goal_region": True},
}


def test_rows_count_refusals_over_good_goal_images_and_gross_placements():
    shelf, tabletop, every = rows_of(list(RESULTS.values()))
    assert (shelf["good"], shelf["placed"], shelf["refused"], shelf["gross"]) == (3, 2, 1, 1)
    assert shelf["refused_by_stage"] == {"place_object": 1} and shelf["refused_pct"] == pytest.approx(100 / 3)
    assert (tabletop["good"], tabletop["refused"], tabletop["gross"]) == (1, 0, 0)  # a bad goal image is no refusal
    assert every["class"] == "all" and every["cpe_mean"] == pytest.approx(16.0 / 3) and every["in_region"] == 2


def test_by_variant_groups_each_value():
    variants = {"t0": {"lighting": "dim"}, "t1": {"lighting": "dim"}, "t2": {"lighting": "warm"}, "t9": {}}
    rows = {r["class"]: r for r in by_variant(RESULTS, variants)}
    assert set(rows) == {"lighting=dim", "lighting=warm"}
    assert rows["lighting=dim"]["placed"] == 2 and rows["lighting=warm"]["refused"] == 1
