"""Scene variety of the benchmark (profiles.SceneVariety, tasks_gen.draw_variant): drawn from the seed, off
for ``clean``, and each variant changes the world as it says (XML lights and materials, the scene camera's
distance, the stand's colour, a distractor of the object's colour clear of the goal)."""

import copy
import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("mujoco")

from tasks.bench.profiles import SceneVariety, load_profile  # noqa: E402
from tasks.bench.tasks_gen import (  # noqa: E402
    DEFAULT_VARIANT,
    apply_scene_variant,
    contacts_ok,
    draw_variant,
    object_colour,
    object_radius,
    plan_tasks,
    sample_task,
)
from tasks.sim.objects import get_object  # noqa: E402
from tasks.sim.scenes import LIGHTINGS, N_TABLE_SCENES, make_scene, material_rgb, set_lighting  # noqa: E402
from tasks.sim.world import world_xml  # noqa: E402

KEYS = ("surface", "far", "pedestal_like", "colour_distractor")


def _xml(sc, obj="green_cube"):
    return ET.fromstring(world_xml({"scene": sc, "object": {"id": obj}}, np.eye(4))[0])


def _rgb(el, attr):
    return np.array([float(v) for v in el.get(attr).split()])


def test_draw_is_deterministic_and_follows_the_rates():
    v = load_profile("realistic").variety
    a = [draw_variant(0, i, v) for i in range(200)]
    assert a == [draw_variant(0, i, v) for i in range(200)]
    assert a != [draw_variant(1, i, v) for i in range(200)]
    rates = {"surface": v.untextured_rate, "far": v.far_rate, "pedestal_like": v.pedestal_like_colour_rate,
             "colour_distractor": v.colour_distractor_rate}
    for k, rate in rates.items():
        assert abs(sum(x[k] not in (False, "textured") for x in a) - 200 * rate) <= 6, k
    w = v.lighting_weights
    for name in LIGHTINGS:
        assert abs(sum(x["lighting"] == name for x in a) - 200 * w.get(name, 0) / sum(w.values())) <= 6, name


def test_clean_draws_no_variant_and_keeps_the_scene():
    v = load_profile("clean").variety
    assert all(draw_variant(s, i, v) == DEFAULT_VARIANT for s in (0, 3) for i in range(60))
    for idx in (0, N_TABLE_SCENES):
        sc = make_scene(0, idx)
        before = copy.deepcopy(sc)
        apply_scene_variant(0, {"index": 5, "object": "red_mug"}, sc, DEFAULT_VARIANT)
        assert sc == before


def test_lighting_set_ups_in_the_xml():
    rng = np.random.default_rng(0)
    base = make_scene(0, 2)
    x0 = _xml(base)
    sun0 = x0.find(".//light[@name='sun']")
    assert np.allclose(_rgb(sun0, "diffuse"), base["light"]["diffuse"], atol=1e-3)
    assert np.allclose(_rgb(x0.find("visual/headlight"), "ambient"), 0.35)
    assert len(x0.findall(".//light")) == 1
    got = {}
    for name in LIGHTINGS:
        sc = copy.deepcopy(base)
        set_lighting(rng, sc, name)
        got[name] = _xml(sc)
    assert ET.tostring(got["default"]) == ET.tostring(x0)
    key = got["warm"].find(".//light[@name='key']")  # a warm spot key light aimed at the furniture
    assert key is not None and key.get("directional") == "false" and key.get("castshadow") == "true"
    r, g, b = _rgb(key, "diffuse")
    assert r > g > b and float(key.get("cutoff")) < 90
    assert np.all(_rgb(got["dim"].find(".//light[@name='sun']"), "diffuse") <= 0.25)
    assert np.all(_rgb(got["dim"].find("visual/headlight"), "ambient") <= 0.15)
    hs = got["hard_shadows"].find(".//light[@name='sun']")
    assert hs.get("castshadow") == "true" and np.all(_rgb(hs, "diffuse") >= 0.9)
    assert np.all(_rgb(got["hard_shadows"].find("visual/headlight"), "ambient") <= 0.1)
    d = _rgb(hs, "dir")
    assert 30 <= np.degrees(np.arcsin(-d[2] / np.linalg.norm(d))) <= 55
    with pytest.raises(ValueError):
        set_lighting(rng, copy.deepcopy(base), "disco")


@pytest.mark.parametrize("idx, name", [(1, "table_top"), (N_TABLE_SCENES + 1, "shelf_wood")])
def test_untextured_surfaces_have_no_texture(idx, name):
    sc = make_scene(0, idx)
    mean = material_rgb(next(m for m in sc["materials"] if m["name"] == name))
    apply_scene_variant(0, {"index": 0, "object": "red_mug"}, sc, dict(DEFAULT_VARIANT, surface="untextured"))
    x = _xml(sc)
    mat = x.find(f"asset/material[@name='{name}']")
    assert mat.get("texture") is None and x.find(f"asset/texture[@name='tex_{name}']") is None
    assert np.allclose(_rgb(mat, "rgba")[:3], mean, atol=1e-4)
    assert x.find("asset/material[@name='stand_top']").get("texture") == "tex_stand_top"  # only the furniture


@pytest.fixture(scope="module")
def varied_task():
    """A table task drawn with every variant on, and the same task drawn with today's look."""
    plan = next(p for p in plan_tasks(0, 8) if p["class"] == "relative")
    look = {"lighting": "default", "surface": "textured", "far": True, "pedestal_like": True,
            "colour_distractor": True}
    sc = make_scene(0, plan["scene"])
    apply_scene_variant(0, plan, sc, look)
    tk = sample_task(0, plan, sc, look=look, variety=SceneVariety())
    tk0 = sample_task(0, plan, make_scene(0, plan["scene"]))
    assert tk is not None and tk0 is not None
    return plan, sc, tk, tk0


def _goal_centroid(tk):
    T = tk["T_world_obj_goal"]
    return T[:3, :3] @ tk["true_centroid_obj"] + T[:3, 3]


def test_far_scene_camera_backs_off_along_its_axis(varied_task):
    _, _, tk, tk0 = varied_task
    assert tk["variant"]["far"]
    c = _goal_centroid(tk)
    d, d0 = (np.linalg.norm(t["T_world_cam_scene"][:3, 3] - c) for t in (tk, tk0))
    assert 1.5 <= d <= 2.5 and d >= d0 + 0.3 - 1e-9
    assert np.allclose(tk["T_world_cam_scene"][:3, :3], tk0["T_world_cam_scene"][:3, :3])
    p, p0 = ((t["T_world_cam_scene"][:3, :3].T @ (c - t["T_world_cam_scene"][:3, 3])) for t in (tk, tk0))
    # Backed off along the optical axis: the goal keeps its lateral offset, so it moves towards the centre.
    assert np.allclose(p[:2], p0[:2], atol=1e-9) and p[2] > p0[2] + 0.3
    assert np.allclose(tk["T_world_obj_goal"], tk0["T_world_obj_goal"])  # the task's own draws are untouched


def test_pedestal_takes_the_object_colour(varied_task):
    plan, sc, _, _ = varied_task
    col = object_colour(get_object(plan["object"]))
    stand = next(m for m in sc["materials"] if m["name"] == "stand_top")
    default = next(m for m in make_scene(0, plan["scene"])["materials"] if m["name"] == "stand_top")
    assert np.linalg.norm(np.subtract(material_rgb(stand), col)) < 0.15
    assert material_rgb(stand) != material_rgb(default)


def test_colour_distractor_beside_the_goal(varied_task):
    plan, sc, tk, _ = varied_task
    assert tk["variant"]["colour_distractor"]
    (b,) = [b for b in sc["bodies"] if b["name"] == "distractor"]
    obj = get_object(plan["object"])
    assert np.linalg.norm(np.subtract(b["geoms"][0]["rgba"][:3], object_colour(obj))) < 0.15
    assert b["on"] == "table" and np.isclose(b["pos"][2], sc["supports"]["table"]["z"])
    gap = np.hypot(*(np.asarray(b["footprint"][:2]) - tk["T_world_obj_goal"][:2, 3]))
    assert gap > object_radius(obj) + b["footprint"][2] + 0.05
    spec = {"scene": sc, "object": {"id": obj.id}}
    assert contacts_ok(spec, tk["T_world_obj_goal"], allow_touch=True)


def test_dataset_records_the_variant(small_bench):
    import yaml

    out, index = small_bench
    v = load_profile(index["noise"]).variety
    for i, t in enumerate(index["tasks"]):
        gt = yaml.safe_load((out / t["id"] / "task.yaml").read_text())["ground_truth"]
        assert gt["variant"] == t["variant"] and set(t["variant"]) == set(DEFAULT_VARIANT)
        drawn = draw_variant(index["seed"], i, v)
        assert t["variant"]["lighting"] == drawn["lighting"] and t["variant"]["surface"] == drawn["surface"]
        for k in ("far", "pedestal_like", "colour_distractor"):
            assert drawn[k] or not t["variant"][k]  # realised only where drawn
