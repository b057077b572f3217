"""Object library, world building and rendering: sizes, centroids, rest stability, K and depth."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from artifacts.geometry import look_at, make_T  # noqa: E402
from tasks.sim.objects import OBJECTS, get_object, sample_surface_points  # noqa: E402
from tasks.sim.render import K_from_fovy, render_views  # noqa: E402
from tasks.sim.scenes import N_SCENES, make_scene  # noqa: E402
from tasks.sim.world import OBJECT_BODY, build_world  # noqa: E402


def test_library_sizes_and_grasp():
    assert len(OBJECTS) == 20
    assert len({o.name for o in OBJECTS.values()}) == 20
    for o in OBJECTS.values():
        lo, hi = o.bounds()
        ext = hi - lo
        assert 0.03 <= ext.max() <= 0.25, o.id
        assert lo[2] == pytest.approx(0.0, abs=1e-3), f"{o.id}: origin must be at the bottom"
        # Top grasp closes along grasp_axis: it must fit the 0.14 m opening.
        assert ext[1 if o.grasp_axis == "y" else 0] <= 0.14, o.id
    with pytest.raises(KeyError, match="unknown object"):
        get_object("nope")


def test_top_grasp_point_has_material_between_the_fingers():
    """The fingers (pads about 2 cm wide, 3 cm tall) close along grasp_axis at the grasp point: there must
    be object surface on both sides of it within the opening, in the pads' slab. An L-bracket grasped
    over its centroid closes on air (the benchmark's first grasp did)."""
    from tasks.bench.tasks_gen import grasp_point_obj

    rng = np.random.default_rng(0)
    for o in OBJECTS.values():
        g = grasp_point_obj(o)
        P = sample_surface_points(o, 6000, rng, outer_only=False) - g
        close, slide = (1, 0) if o.grasp_axis == "y" else (0, 1)
        slab = (np.abs(P[:, slide]) < 0.01) & (np.abs(P[:, 2]) < 0.015) & (np.abs(P[:, close]) < 0.07)
        assert (slab & (P[:, close] < 0)).any() and (slab & (P[:, close] > 0)).any(), o.id


def test_centroid_and_mass_match_mujoco():
    spec = {"scene": make_scene(0, 0), "object": {"id": "red_mug"}}
    for oid in ("red_mug", "l_bracket", "cyan_bottle"):
        spec["object"]["id"] = oid
        m = build_world(spec, make_T(t=[0.0, 0.0, 3.0]), free_object=False)
        b = m.body(OBJECT_BODY)
        np.testing.assert_allclose(b.ipos, get_object(oid).true_centroid_obj(), atol=1e-6)
        assert b.mass[0] == pytest.approx(get_object(oid).mass_kg, rel=1e-4)
        P = sample_surface_points(get_object(oid), 300, np.random.default_rng(0))
        assert P.shape[1] == 3 and len(P) > 100


def test_every_object_rests_on_a_table():
    """Each library object set upright on the (empty) stand top stays put for 2 s (< 5 mm, < 2 deg)."""
    import mujoco

    sc = make_scene(0, 0)
    st = sc["stand"]
    for oid in OBJECTS:
        m = build_world({"scene": sc, "object": {"id": oid}}, make_T(t=[st["xy"][0], st["xy"][1], st["z"]]))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        bid = m.body(OBJECT_BODY).id
        p0 = d.xpos[bid].copy()
        for _ in range(1000):
            mujoco.mj_step(m, d)
        tilt = np.degrees(np.arccos(np.clip(d.xmat[bid][8], -1, 1)))
        assert np.linalg.norm(d.xpos[bid] - p0) < 0.005 and tilt < 2.0, oid


def test_scenes_distinct_and_named():
    a, b = make_scene(0, 3), make_scene(1, 3)
    assert a != b and make_scene(0, 3) == a
    for i in range(N_SCENES):
        sc = make_scene(0, i)
        assert all(s["label"] for s in sc["supports"].values())
        if sc["kind"] == "table":
            assert {"table", "stack_top"} <= set(sc["supports"]) and len(sc["refs"]) >= 2
        else:
            assert 3 <= sum(k.startswith("shelf_") for k in sc["supports"]) <= 5


def test_depth_and_K_match_raycast():
    """Rendered z-depth, K from fovy and the OpenCV pose agree with mj_ray through the same pixels."""
    import mujoco

    sc = make_scene(0, 1)
    w, h = 200, 150
    T = look_at(sc["camera"]["eye"], sc["camera"]["target"])
    spec = {"scene": sc, "object": {"id": "green_cube"},
            "cameras": {"c": {"T_world_cam": T.tolist(), "fovy_deg": 55.0}}}
    m = build_world(spec, include_object=False, offscreen=(w, h))
    v = render_views(m, ["c"], w, h)["c"]
    K = K_from_fovy(55.0, w, h)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    gid = np.zeros(1, np.int32)
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(150):
        u, vv = int(rng.integers(0, w)), int(rng.integers(0, h))
        ray = T[:3, :3] @ np.array([(u - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], 1.0])
        n = np.linalg.norm(ray)
        dist = mujoco.mj_ray(m, d, T[:3, 3], ray / n, None, 1, -1, gid)
        if dist < 0 or v["depth"][vv, u] == 0:
            continue
        errs.append(abs(dist / n - v["depth"][vv, u]))
        if errs[-1] < 0.01:  # off silhouettes the segmentation names the geom the ray hit
            assert v["geom"][vv, u] == gid[0]
    errs = np.asarray(errs)
    assert len(errs) > 100 and np.median(errs) < 1e-3 and np.mean(errs < 0.005) > 0.97
