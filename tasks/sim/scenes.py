"""The benchmark's 20 placement scenes, generated deterministically from (seed, scene index).

Frames: world z up, metres. Every scene is axis-aligned so that the instructions' directions are
fixed in the world: the scene camera stands on the -y side looking towards +y, so "left" is -x,
"right" is +x, "in front of" is -y (towards the viewer) and "behind" is +y.

Scenes 0-11 are table scenes (a table with reference objects, a stack of boxes, sometimes a tray
and a coloured mat, and clutter); scenes 12-19 are shelf scenes (a shelf unit of 3-5 levels with
clutter). Every scene also holds the object-view stand at ``stand_xy`` (the pick location), far
to the -x side, in front of the left wall, so the object view sees the stand against that wall.

A scene is a JSON-able dict (``sim/world.json`` stores it): ``materials``, static ``bodies`` (each
with a world ``pos`` and body-frame geoms), ``supports`` (name -> label, top height ``z``, top
rectangle ``rect`` = [xmin, xmax, ymin, ymax]), ``refs`` (reference objects for relative placement),
``camera`` (eye, target of the default scene view) and the stand.
"""

from __future__ import annotations

import numpy as np

from tasks.sim.objects import Geom

__all__ = ["N_SCENES", "N_TABLE_SCENES", "LIGHTINGS", "make_scene", "make_scenes", "footprints_on", "set_lighting",
           "untexture_surfaces", "colour_stand", "add_distractor", "material_rgb"]

N_SCENES = 20
N_TABLE_SCENES = 12

_COLOURS = {"red": (0.8, 0.12, 0.1), "blue": (0.15, 0.3, 0.85), "green": (0.15, 0.6, 0.2), "yellow": (0.95, 0.8, 0.15),
            "orange": (0.95, 0.5, 0.1), "purple": (0.5, 0.2, 0.65), "white": (0.9, 0.9, 0.88), "black": (0.1, 0.1, 0.1),
            "grey": (0.5, 0.5, 0.52), "brown": (0.55, 0.35, 0.2), "pink": (0.95, 0.55, 0.7), "teal": (0.1, 0.55, 0.55)}


def _rgba(c, a=1.0):
    return tuple(float(v) for v in _COLOURS[c]) + (a,) if isinstance(c, str) else tuple(c) + (a,)


def _mat(name: str, builtin: str, rgb1, rgb2, kind: str = "cube", mark: str = "none", markrgb=(0, 0, 0),
         random: float = 0.0, repeat=(1, 1), size: int = 128, specular: float = 0.2) -> dict:
    return {"name": name, "texture": {"type": kind, "builtin": builtin, "rgb1": [float(v) for v in rgb1],
                                      "rgb2": [float(v) for v in rgb2], "mark": mark,
                                      "markrgb": [float(v) for v in markrgb],
                                      "random": float(random), "width": size, "height": size},
            "texrepeat": [float(v) for v in repeat], "specular": specular}


def _proc(name: str, rng, rgb1, rgb2, per_m: float = 2.0, speckle: float = 0.004) -> dict:
    """A procedural tileable noise texture (tasks.sim.world.procedural_texture_png), ``per_m`` tiles per metre."""
    return {"name": name, "texture": {"type": "2d", "builtin": "procedural", "seed": int(rng.integers(2**31)),
                                      "rgb1": [float(v) for v in rgb1], "rgb2": [float(v) for v in rgb2],
                                      "random": speckle, "width": 256, "height": 256},
            "texrepeat": [per_m, per_m], "specular": 0.15}


def _box(hx, hy, hz, x=0.0, y=0.0, z=0.0, rgba=(0.5, 0.5, 0.5, 1), material=None, specular=False) -> dict:
    """A box geom whose *bottom* is at ``z`` (body frame)."""
    return Geom("box", (hx, hy, hz), (x, y, z + hz), rgba=rgba, material=material, specular=specular).to_json()


def _cyl(r, h, x=0.0, y=0.0, z=0.0, rgba=(0.5, 0.5, 0.5, 1), material=None, specular=False) -> dict:
    return Geom("cylinder", (r, h / 2), (x, y, z + h / 2), rgba=rgba, material=material, specular=specular).to_json()


def _body(name, kind, pos, geoms, label=None, movable=False) -> dict:
    return {"name": name, "kind": kind, "label": label, "pos": [float(v) for v in pos], "geoms": geoms,
            "movable": movable}


def _rand_rgb(rng, lo=0.2, hi=0.9):
    return [float(v) for v in rng.uniform(lo, hi, 3)]


def _room(rng, sc: dict, x_lo: float, x_hi: float, y_back: float) -> None:
    """Floor, back wall, left and right walls (textured planes) and the lights."""
    a, b = _rand_rgb(rng, 0.3, 0.8), _rand_rgb(rng, 0.15, 0.6)
    sc["materials"] += [
        _mat("floor", str(rng.choice(["checker", "checker", "gradient"])), a, b, "2d", "random", _rand_rgb(rng), 0.02,
             (int(rng.integers(6, 14)),) * 2, 256, 0.1),
        _mat("wall", "flat", _rand_rgb(rng, 0.55, 0.9), _rand_rgb(rng, 0.55, 0.9), "2d",
             str(rng.choice(["random", "cross"])), _rand_rgb(rng, 0.1, 0.5), 0.03, (int(rng.integers(3, 8)),) * 2,
             256, 0.05)]
    # Planes: zero-size would be infinite for rendering; the half-sizes bound what is drawn.
    sc["planes"] = [
        {"name": "floor", "pos": [0.0, 0.0, 0.0], "zaxis": [0, 0, 1], "size": [12.0, 12.0, 0.1], "material": "floor"},
        {"name": "wall_back", "pos": [0.0, y_back, 2.0], "zaxis": [0, -1, 0], "size": [12.0, 2.0, 0.1],
         "material": "wall"},
        {"name": "wall_left", "pos": [x_lo, 0.0, 2.0], "zaxis": [1, 0, 0], "size": [2.0, 12.0, 0.1],
         "material": "wall"},
        {"name": "wall_right", "pos": [x_hi, 0.0, 2.0], "zaxis": [-1, 0, 0], "size": [2.0, 12.0, 0.1],
         "material": "wall"}]
    sc["light"] = {"dir": [float(rng.uniform(-0.4, 0.4)), float(rng.uniform(0.1, 0.5)), -1.0],
                   "diffuse": float(rng.uniform(0.5, 0.8))}


def _stand(rng, sc: dict, xy) -> None:
    """The object-view stand: a small textured table at the pick location."""
    h = float(rng.uniform(0.55, 0.75))
    sc["materials"].append(_proc("stand_top", rng, _rand_rgb(rng, 0.5, 0.9), _rand_rgb(rng, 0.15, 0.45), 3.0))
    legs = [_box(0.02, 0.02, (h - 0.03) / 2, sx * 0.15, sy * 0.15, 0.0, (0.2, 0.2, 0.2, 1))
            for sx in (-1, 1) for sy in (-1, 1)]
    sc["bodies"].append(_body("stand", "stand", (xy[0], xy[1], 0.0),
                              legs + [_box(0.2, 0.2, 0.015, 0, 0, h - 0.03, material="stand_top")], "the stand"))
    sc["stand"] = {"xy": [float(xy[0]), float(xy[1])], "z": h}


def _table(rng, sc, cx, cy, L, D, H, name="table"):
    c1, c2 = _rand_rgb(rng, 0.45, 0.85), _rand_rgb(rng, 0.3, 0.6)
    sc["materials"].append(_proc(f"{name}_top", rng, c1, c2, float(rng.uniform(1.2, 2.5))))
    t = 0.03
    geoms = [_box(L / 2, D / 2, t / 2, 0, 0, H - t, material=f"{name}_top")]
    geoms += [_box(0.025, 0.025, (H - t) / 2, sx * (L / 2 - 0.05), sy * (D / 2 - 0.05), 0, (0.25, 0.2, 0.15, 1))
              for sx in (-1, 1) for sy in (-1, 1)]
    sc["bodies"].append(_body(name, "table", (cx, cy, 0.0), geoms, "the table"))
    sc["supports"][name] = {"label": "the table", "kind": "table", "z": float(H),
                            "rect": [cx - L / 2, cx + L / 2, cy - D / 2, cy + D / 2]}


def _place_free(rng, sc, support, r, tries=200, margin=0.03):
    """A free (x, y) on ``support`` for a footprint of radius ``r``, or None."""
    x0, x1, y0, y1 = sc["supports"][support]["rect"]
    for _ in range(tries):
        x, y = rng.uniform(x0 + r + margin, x1 - r - margin), rng.uniform(y0 + r + margin, y1 - r - margin)
        if all(np.hypot(x - f[0], y - f[1]) > r + f[2] + margin for f in footprints_on(sc, support)):
            return float(x), float(y)
    return None


def footprints_on(sc: dict, support: str) -> list[tuple[float, float, float]]:
    """(x, y, radius) of every body standing on ``support`` (refs, clutter, stack, tray, mat)."""
    return [tuple(b["footprint"]) for b in sc["bodies"] if b.get("on") == support and "footprint" in b]


def _ref_object(rng, sc, name, colour, kind, support, xy=None, label=None):
    """A reference or clutter item (can, box, vase, jar) standing on ``support``."""
    z = sc["supports"][support]["z"]
    if kind == "can":
        r, h = 0.033, 0.12
        geoms = [_cyl(r, h, rgba=_rgba(colour), specular=bool(rng.random() < 0.5)),
                 _cyl(r + 0.0005, 0.04, z=0.04, rgba=_rgba("white"))]
    elif kind == "vase":
        r, h = 0.05, 0.2
        geoms = [_cyl(r, 0.14, rgba=_rgba(colour)), _cyl(0.03, 0.06, z=0.14, rgba=_rgba(colour))]
    elif kind == "jar":
        r, h = 0.045, 0.1
        geoms = [_cyl(r, 0.08, rgba=_rgba(colour)), _cyl(r + 0.002, 0.02, z=0.08, rgba=_rgba("black"))]
    else:  # box
        hx, hy, h = float(rng.uniform(0.04, 0.07)), float(rng.uniform(0.03, 0.05)), float(rng.uniform(0.06, 0.14))
        r = float(np.hypot(hx, hy))
        geoms = [_box(hx, hy, h / 2, rgba=_rgba(colour))]
    if xy is None:
        xy = _place_free(rng, sc, support, r)
        if xy is None:
            return None
    b = _body(name, "ref", (xy[0], xy[1], z), geoms, label or f"the {colour} {kind}", movable=True)
    b.update(on=support, footprint=[xy[0], xy[1], r], height=h)
    sc["bodies"].append(b)
    return b


def _table_scene(rng, sc):
    L, D, H = float(rng.uniform(1.1, 1.6)), float(rng.uniform(0.65, 0.9)), float(rng.uniform(0.6, 0.8))
    cx, cy = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.3, 0.3))
    _table(rng, sc, cx, cy, L, D, H)
    # The stack of boxes stands at one end of the table, so the rest stays free for placements.
    side = float(rng.choice([-1, 1]))
    n_box = int(rng.integers(1, 4))
    bx, by, z = cx + side * (L / 2 - 0.2), cy + float(rng.uniform(-0.1, 0.1)), H
    colours = list(rng.permutation(["red", "blue", "green", "yellow", "orange", "purple", "teal"]))
    for k in range(n_box):
        hx, hy = float(rng.uniform(0.13, 0.16)) - 0.01 * k, float(rng.uniform(0.11, 0.14)) - 0.01 * k
        hz = float(rng.uniform(0.05, 0.09))
        c = colours.pop()
        sc["materials"].append(_mat(f"crate_{k}", "checker", _COLOURS[c], np.array(_COLOURS[c]) * 0.7, "cube",
                                    "edge", (0.95, 0.95, 0.95), size=32))
        b = _body(f"stack_box_{k}", "stack", (bx, by, z), [_box(hx, hy, hz, material=f"crate_{k}")], f"the {c} box")
        if k == 0:
            b.update(on="table", footprint=[bx, by, float(np.hypot(hx, hy))], height=0.0)
        sc["bodies"].append(b)
        z += 2 * hz
        top = {"label": f"the {c} box", "kind": "stack", "z": float(z), "rect": [bx - hx, bx + hx, by - hy, by + hy],
               "n_boxes": n_box}
    sc["supports"]["stack_top"] = top
    sc["bodies"][-n_box]["height"] = float(z - H)
    if rng.random() < 0.5:  # a tray to put things in
        tx, ty = float(rng.uniform(0.16, 0.2)), float(rng.uniform(0.12, 0.15))
        xy = _place_free(rng, sc, "table", float(np.hypot(tx, ty)))
        if xy is not None:
            grey = (0.25, 0.27, 0.3, 1)
            w = 0.005
            geoms = [_box(tx, ty, 0.005, rgba=grey)] + [
                _box(tx, w, 0.02, 0, s * (ty - w), 0.01, grey) for s in (-1, 1)] + [
                _box(w, ty, 0.02, s * (tx - w), 0, 0.01, grey) for s in (-1, 1)]
            b = _body("tray", "tray", (xy[0], xy[1], H), geoms, "the tray")
            b.update(on="table", footprint=[xy[0], xy[1], float(np.hypot(tx, ty))], height=0.05)
            sc["bodies"].append(b)
            sc["supports"]["tray"] = {"label": "the tray", "kind": "tray", "z": float(H + 0.01),
                                      "rect": [xy[0] - tx + 2 * w, xy[0] + tx - 2 * w,
                                               xy[1] - ty + 2 * w, xy[1] + ty - 2 * w]}
    if rng.random() < 0.5:  # a coloured mat: the "marked region" of tabletop tasks
        c = str(rng.choice(["green", "blue", "red", "yellow"]))
        m = float(rng.uniform(0.12, 0.16))
        xy = _place_free(rng, sc, "table", m * 1.42)
        if xy is not None:
            b = _body("mat", "mat", (xy[0], xy[1], H), [_box(m, m, 0.002, rgba=_rgba(c))], f"the {c} mat")
            b.update(on="table", footprint=[xy[0], xy[1], m * 1.42], height=0.004)
            sc["bodies"].append(b)
            sc["supports"]["mat"] = {"label": f"the {c} mat", "kind": "mat", "z": float(H + 0.004),
                                     "rect": [xy[0] - m, xy[0] + m, xy[1] - m, xy[1] + m]}
    # Two cans (for "between the two cans") or a can and another reference, then clutter.
    cols = list(rng.permutation(["red", "blue", "green", "yellow", "white", "black", "orange", "purple"]))
    kinds = ["can", "can"] if rng.random() < 0.6 else [str(rng.choice(["can", "box", "jar"])), "vase"]
    for i, k in enumerate(kinds):
        _ref_object(rng, sc, f"ref_{i}", cols.pop(), k, "table")
    for i in range(int(rng.integers(0, 3))):
        _ref_object(rng, sc, f"clutter_{i}", cols.pop(), str(rng.choice(["box", "jar"])), "table")
    tx0, tx1, ty0, ty1 = sc["supports"]["table"]["rect"]
    sc["camera"] = {"eye": [cx + float(rng.uniform(-0.25, 0.25)), ty0 - float(rng.uniform(0.75, 1.05)),
                            H + float(rng.uniform(0.65, 0.85))], "target": [cx, cy + 0.05, H]}
    return cx, cy, ty1


def _shelf_scene(rng, sc):
    W, D = float(rng.uniform(0.75, 1.0)), float(rng.uniform(0.3, 0.36))
    n = int(rng.integers(3, 6))
    gap = float(rng.uniform(0.3, 0.36)) if n <= 4 else float(rng.uniform(0.27, 0.3))
    cx, y_back = float(rng.uniform(-0.4, 0.4)), float(rng.uniform(0.6, 0.9))
    cy = y_back - D / 2 - 0.02
    c1, c2 = _rand_rgb(rng, 0.4, 0.85), _rand_rgb(rng, 0.25, 0.6)
    sc["materials"].append(_proc("shelf_wood", rng, c1, c2, float(rng.uniform(2.0, 3.5))))
    t, side = 0.02, 0.02
    z0 = 0.08
    top = z0 + (n - 1) * gap
    geoms = [_box(side / 2, D / 2, (top + t) / 2, s * (W / 2 + side / 2), 0, 0, material="shelf_wood") for s in (-1, 1)]
    geoms.append(_box(W / 2 + side, 0.005, (top + t) / 2, 0, D / 2 + 0.005, 0, material="shelf_wood"))  # back panel
    names = ["the bottom shelf", "the second shelf", "the third shelf", "the fourth shelf", "the fifth shelf"]
    for k in range(n):
        zb = z0 + k * gap - t
        geoms.append(_box(W / 2, D / 2, t / 2, 0, 0, zb, material="shelf_wood"))
        label = "the top shelf" if k == n - 1 else names[k]
        sc["supports"][f"shelf_{k}"] = {"label": label, "kind": "shelf", "z": float(zb + t), "level": k, "n_levels": n,
                                        "rect": [cx - W / 2, cx + W / 2, cy - D / 2, cy + D / 2],
                                        "clearance": float(gap - t) if k < n - 1 else 1.0}
    sc["bodies"].append(_body("shelf", "shelf", (cx, cy, 0.0), geoms, "the shelf"))
    cols = list(rng.permutation(list(_COLOURS)))
    for k in range(n):
        for i in range(int(rng.integers(0, 3))):
            kind = str(rng.choice(["box", "jar", "can"]))
            if kind == "box" and k < n - 1 and gap < 0.3:
                kind = "jar"
            _ref_object(rng, sc, f"clutter_{k}_{i}", cols[(3 * k + i) % len(cols)], kind, f"shelf_{k}")
    # Far enough to frame the whole unit with fovy ~55 deg: distance ~ 1.1 x its larger side. Above the
    # top shelf the view must also hold the space the AM flies in to set an object down there (its rotors
    # pass 0.6-0.75 m above the board, beside the wall): the planner can only avoid what the view saw.
    # The eye is where the AM hovers to look, 0.6-0.9 m above the top board, so the board is seen from
    # above (15-25 deg), not edge-on.
    above = 0.8
    dist = 0.95 * max(W + 0.1, top + above) + float(rng.uniform(0.05, 0.25))
    sc["camera"] = {"eye": [cx + float(rng.uniform(-0.25, 0.25)), cy - D / 2 - dist,
                            float(top + rng.uniform(0.6, 0.9))],
                    "target": [cx, cy, (top + above) * 0.5]}
    return cx, cy, y_back


def make_scene(seed: int, index: int) -> dict:
    """Scene ``index`` (0..19) of the benchmark drawn with ``seed``; a JSON-able dict (module docstring)."""
    if not 0 <= index < N_SCENES:
        raise ValueError(f"scene index must be in [0, {N_SCENES}), got {index}")
    rng = np.random.default_rng([int(seed), 7001, int(index)])
    kind = "table" if index < N_TABLE_SCENES else "shelf"
    sc: dict = {"name": f"scene_{index:02d}", "kind": kind, "materials": [], "bodies": [], "supports": {}}
    cx, cy, y_back = (_table_scene if kind == "table" else _shelf_scene)(rng, sc)
    stand_xy = (cx - float(rng.uniform(2.2, 2.6)), cy - float(rng.uniform(0.6, 1.0)))
    _stand(rng, sc, stand_xy)
    # Back wall behind the furniture; left wall 1.2-1.5 m behind the stand (the object view's background).
    _room(rng, sc, stand_xy[0] - float(rng.uniform(1.2, 1.5)), cx + 2.5, y_back + (0.02 if kind == "shelf" else 0.6))
    sc["refs"] = {b["name"]: {"label": b["label"], "xy": b["footprint"][:2], "radius": b["footprint"][2],
                              "height": b["height"], "on": b["on"]}
                  for b in sc["bodies"] if b["kind"] == "ref" and not b["name"].startswith("clutter")}
    return sc


def make_scenes(seed: int) -> list[dict]:
    """All 20 scenes of ``seed``."""
    return [make_scene(seed, i) for i in range(N_SCENES)]


# -- per-task variety (tasks.bench.tasks_gen.draw_variant): each edits a scene dict in place -------------------

LIGHTINGS = ("default", "warm", "dim", "hard_shadows")
"""Lighting set-ups: today's sun and headlight; a warm spot key light over the furniture (the sun a warm
fill); a dim room; a strong low sun with little ambient light (hard, dark shadows)."""


def set_lighting(rng, sc: dict, kind: str) -> None:
    """Replace the scene's lights by set-up ``kind`` (``LIGHTINGS``; world z up, metres; colours 0-1)."""
    if kind not in LIGHTINGS:
        raise ValueError(f"unknown lighting {kind!r} (choices: {', '.join(LIGHTINGS)})")
    L = sc["light"]
    grey = lambda v: [float(v)] * 3  # noqa: E731
    if kind == "warm":
        tint = np.array([1.0, 0.8, 0.55])
        tgt = np.asarray(sc["camera"]["target"], float)
        pos = tgt + [float(rng.choice([-1, 1]) * rng.uniform(0.6, 1.3)), -float(rng.uniform(0.4, 1.0)),
                     float(rng.uniform(1.5, 2.1))]
        L.update(rgb=(tint * L["diffuse"] * 0.45).tolist(), headlight={
            "ambient": (tint * 0.3).tolist(), "diffuse": (tint * 0.2).tolist(), "specular": grey(0.05)},
            spot={"pos": pos.tolist(), "dir": (tgt - pos).tolist(), "rgb": (tint * rng.uniform(0.8, 1.0)).tolist(),
                  "cutoff_deg": float(rng.uniform(40, 55)), "exponent": 4.0})
    elif kind == "dim":
        L.update(diffuse=float(rng.uniform(0.15, 0.25)), specular=0.05, headlight={
            "ambient": grey(rng.uniform(0.1, 0.14)), "diffuse": grey(0.06), "specular": grey(0.02)})
    elif kind == "hard_shadows":
        a = float(rng.uniform(-np.pi / 3, np.pi / 3)) + np.pi / 2  # from the front half, 35-50 deg elevation
        el = float(rng.uniform(np.radians(35), np.radians(50)))
        L.update(dir=[float(np.cos(a) * np.cos(el)), float(np.sin(a) * np.cos(el)), -float(np.sin(el))],
                 diffuse=float(rng.uniform(0.9, 1.0)), specular=0.4,
                 headlight={"ambient": grey(0.08), "diffuse": grey(0.08), "specular": grey(0.02)})


def material_rgb(m: dict) -> list[float]:
    """Mean colour (0-1) of a scene or object material: its texture's two colours averaged, or its ``rgba``."""
    t = m.get("texture")
    return [float(v) for v in (m["rgba"][:3] if t is None else (np.add(t["rgb1"], t["rgb2"]) / 2))]


def untexture_surfaces(sc: dict, names=("table_top", "shelf_wood")) -> None:
    """Make the furniture's surfaces plain: materials ``names`` lose their texture, keeping its mean colour."""
    for m in sc["materials"]:
        if m["name"] in names:
            m["rgba"] = material_rgb(m) + [1.0]
            m["texture"] = None


def colour_stand(rng, sc: dict, rgb) -> None:
    """Give the object-view stand's top a faint texture within about +-0.1 of colour ``rgb`` (0-1), with a
    quarter of the usual coloured dots."""
    c = np.clip(np.asarray(rgb, float) + rng.uniform(-0.05, 0.05, 3), 0.02, 0.98)
    for m in sc["materials"]:
        if m["name"] == "stand_top":
            m["texture"].update(rgb1=np.clip(c * 1.08, 0, 1).tolist(), rgb2=np.clip(c * 0.92, 0, 1).tolist(),
                                random=m["texture"]["random"] / 4)


def add_distractor(rng, sc: dict, support: str, rgb, near, kinds=("box", "jar", "can"), tries: int = 80,
                   max_h: float = 1.0, reject=None):
    """A ``distractor`` item (kind out of ``kinds``) of colour ``rgb`` (0-1) on ``support``, clear of its
    bodies by 3 cm; ``near`` = (x, y, r_clear, r_max), world metres: its footprint edge lies between
    ``r_clear`` and ``r_max`` from (x, y). ``max_h``: its height limit; ``reject(body) -> bool`` (called
    with the body already in the scene) refuses a spot. Returns the body dict (appended to ``sc["bodies"]``)
    or None. Draws come from ``rng``."""
    col = tuple(float(v) for v in np.clip(np.asarray(rgb, float) * rng.uniform(0.93, 1.05), 0, 1))
    x0, x1, y0, y1 = sc["supports"][support]["rect"]
    others = footprints_on(sc, support)
    for _ in range(tries):
        b = _ref_object(rng, sc, "distractor", col, str(rng.choice(list(kinds))), support, (0.0, 0.0),
                        "the distractor")
        sc["bodies"].remove(b)
        r = b["footprint"][2]
        a, e = rng.uniform(0, 2 * np.pi), rng.uniform(near[2], near[3])
        x, y = near[0] + (r + e) * np.cos(a), near[1] + (r + e) * np.sin(a)
        if (b["height"] > max_h or not (x0 + r + 0.01 < x < x1 - r - 0.01 and y0 + r + 0.01 < y < y1 - r - 0.01)
                or any(np.hypot(x - f[0], y - f[1]) < r + f[2] + 0.03 for f in others)):
            continue
        b["pos"][:2], b["footprint"][:2] = [float(x), float(y)], [float(x), float(y)]
        sc["bodies"].append(b)
        if reject is None or not reject(b):
            return b
        sc["bodies"].remove(b)
    return None
