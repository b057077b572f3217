"""The benchmark's object library: 20 graspable objects built from MuJoCo primitive geoms.

Object frame convention (all objects): the origin is the **bottom-centre resting point** (the centre
of the support footprint, on the plane the object stands on in its canonical upright pose), z up,
metres. So an upright object resting on a horizontal surface at height ``h`` has
``T_world_obj = [Rz(yaw) | (x, y, h)]``, which is how goal poses are built analytically.

Every object is a list of primitive geoms (box, cylinder, capsule) in that frame. Non-convex shapes
(mug, bowl, ring, tape, tray) are unions of convex pieces, so MuJoCo's contacts see the true shape.
Geom ``size`` follows MuJoCo: box half-extents (3,), cylinder/capsule ``[radius, half_length]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from artifacts.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix, rotation_about_axis

__all__ = ["Geom", "ObjectSpec", "OBJECTS", "get_object", "object_ids", "sample_surface_points",
           "geom_volume", "point_inside_geom"]


@dataclass(frozen=True)
class Geom:
    """One primitive geom of an object or scene body, in its body frame."""

    type: str
    """box | cylinder | capsule."""
    size: tuple[float, ...]
    """MuJoCo size: box half-extents (3,), cylinder/capsule (radius, half-length), metres."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre in the body frame, metres."""
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Orientation in the body frame, wxyz."""
    rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    """Colour (multiplies the material's texture when one is set)."""
    material: str | None = None
    """Name of a material in ``MATERIALS`` / the scene's materials, or None."""
    specular: bool = False
    """Metal or glass: the depth sensor drops pixels here (profile.sensor.specular_invalid_prob)."""

    def to_json(self) -> dict:
        return {"type": self.type, "size": list(self.size), "pos": list(self.pos), "quat": list(self.quat),
                "rgba": list(self.rgba), "material": self.material, "specular": self.specular}


@dataclass(frozen=True)
class ObjectSpec:
    """A library object."""

    id: str
    """Library id (``red_mug``)."""
    name: str
    """Phrase used in instructions (``red mug``; the instruction adds the article)."""
    geoms: tuple[Geom, ...]
    """Primitive geoms in the object frame (origin bottom-centre, z up)."""
    mass_kg: float
    """True total mass, kg (spread over the geoms by volume)."""
    friction: float
    """Sliding friction coefficient."""
    grasp_axis: str = "y"
    """Object-frame horizontal axis the fingers close along for a top grasp (the narrow one)."""
    grasp_xy: tuple[float, float] | None = None
    """Object-frame xy the fingers centre on for a top grasp, metres; None: over the centroid (for an
    L-bracket that is empty space, so it is grasped by its upright plate)."""
    materials: tuple[dict, ...] = field(default=())
    """Texture/material definitions this object needs (``{name, texture{...}, ...}``)."""

    @property
    def height(self) -> float:
        """Height of the upright object, metres."""
        return float(self.bounds()[1][2])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo (3,), hi (3,)) in the object frame, metres."""
        P = sample_surface_points(self, 1500, np.random.default_rng(0), outer_only=False)
        return P.min(axis=0), P.max(axis=0)

    def true_centroid_obj(self) -> np.ndarray:
        """Centre of mass (3,) in the object frame for uniform density, metres (= MuJoCo's body COM)."""
        vols = np.array([geom_volume(g) for g in self.geoms])
        pos = np.array([g.pos for g in self.geoms])
        return (vols[:, None] * pos).sum(axis=0) / vols.sum()

    def geom_masses(self) -> list[float]:
        """Mass of each geom (kg), proportional to its volume, summing to ``mass_kg``."""
        vols = np.array([geom_volume(g) for g in self.geoms])
        return [float(m) for m in self.mass_kg * vols / vols.sum()]


# -- geometry helpers ------------------------------------------------------------------------------------

def geom_volume(g: Geom) -> float:
    """Volume of a primitive geom, m^3."""
    if g.type == "box":
        return 8.0 * g.size[0] * g.size[1] * g.size[2]
    r, hl = g.size[0], g.size[1]
    if g.type == "cylinder":
        return np.pi * r * r * 2 * hl
    if g.type == "capsule":
        return np.pi * r * r * 2 * hl + 4.0 / 3.0 * np.pi * r ** 3
    raise ValueError(f"unsupported geom type {g.type!r}")


def point_inside_geom(g: Geom, P: np.ndarray, shrink: float = 1e-4) -> np.ndarray:
    """Which points (N, 3) in the body frame lie strictly inside geom ``g``; returns (N,) bool."""
    R = matrix_from_quat_wxyz(np.array(g.quat))
    L = (np.asarray(P) - np.array(g.pos)) @ R  # into the geom frame
    if g.type == "box":
        return np.all(np.abs(L) < np.array(g.size) - shrink, axis=1)
    r, hl = g.size[0], g.size[1]
    rad = np.hypot(L[:, 0], L[:, 1])
    if g.type == "cylinder":
        return (rad < r - shrink) & (np.abs(L[:, 2]) < hl - shrink)
    zc = np.clip(L[:, 2], -hl, hl)  # capsule: distance to the core segment
    return np.linalg.norm(L - np.stack([np.zeros_like(zc), np.zeros_like(zc), zc], 1), axis=1) < r - shrink


def _geom_area(g: Geom) -> float:
    if g.type == "box":
        a, b, c = (2 * s for s in g.size)
        return 2 * (a * b + b * c + a * c)
    r, hl = g.size[0], g.size[1]
    if g.type == "cylinder":
        return 2 * np.pi * r * 2 * hl + 2 * np.pi * r * r
    return 2 * np.pi * r * 2 * hl + 4 * np.pi * r * r


def _sample_geom_surface(g: Geom, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points (n, 3) uniformly on the surface of ``g``, in the body frame."""
    if g.type == "box":
        s = np.array(g.size)
        areas = np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]]).repeat(2)
        face = rng.choice(6, size=n, p=areas / areas.sum())
        L = rng.uniform(-1, 1, size=(n, 3)) * s
        axis = face // 2
        L[np.arange(n), axis] = np.where(face % 2 == 0, -1.0, 1.0) * s[axis]
    else:
        r, hl = g.size[0], g.size[1]
        side = 2 * np.pi * r * 2 * hl
        cap = np.pi * r * r if g.type == "cylinder" else 2 * np.pi * r * r
        part = rng.choice(3, size=n, p=np.array([side, cap, cap]) / (side + 2 * cap))
        phi = rng.uniform(0, 2 * np.pi, n)
        L = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-hl, hl, n)], 1)
        sign = np.where(part == 1, -1.0, 1.0)
        caps = part > 0
        if g.type == "cylinder":
            rr = r * np.sqrt(rng.uniform(0, 1, n))
            L[caps] = np.stack([rr * np.cos(phi), rr * np.sin(phi), sign * hl], 1)[caps]
        else:  # hemispheres
            v = rng.standard_normal((n, 3))
            v /= np.linalg.norm(v, axis=1, keepdims=True)
            v[:, 2] = np.abs(v[:, 2]) * sign
            L[caps] = (v * r + np.stack([np.zeros(n), np.zeros(n), sign * hl], 1))[caps]
    R = matrix_from_quat_wxyz(np.array(g.quat))
    return L @ R.T + np.array(g.pos)


def sample_surface_points(obj: ObjectSpec, n: int, rng: np.random.Generator, outer_only: bool = True) -> np.ndarray:
    """About ``n`` points (M, 3) on the object's surface in the object frame, metres.

    With ``outer_only`` the points that fall inside another geom of the same object (where convex
    pieces overlap) are dropped, so the set approximates the true outer surface.
    """
    areas = np.array([_geom_area(g) for g in obj.geoms])
    counts = np.maximum(1, np.round(n * areas / areas.sum()).astype(int))
    pts = []
    for i, (g, c) in enumerate(zip(obj.geoms, counts)):
        P = _sample_geom_surface(g, int(c), rng)
        if outer_only:
            keep = np.ones(len(P), bool)
            for j, h in enumerate(obj.geoms):
                if j != i:
                    keep &= ~point_inside_geom(h, P)
            P = P[keep]
        pts.append(P)
    return np.concatenate(pts, axis=0)


def _q(axis, angle) -> tuple[float, float, float, float]:
    return tuple(float(v) for v in quat_wxyz_from_matrix(rotation_about_axis(np.array(axis, float), angle)))


def _ring(n: int, radius: float, z: float, half: tuple[float, float, float], rgba, tilt: float = 0.0,
          material=None) -> list[Geom]:
    """n boxes around a circle (a hollow wall); each box's x is radial. ``tilt`` leans them outward."""
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        R = rotation_about_axis(np.array([0, 0, 1.0]), a) @ rotation_about_axis(np.array([0, 1.0, 0]), tilt)
        out.append(Geom("box", half, (radius * np.cos(a), radius * np.sin(a), z),
                        tuple(quat_wxyz_from_matrix(R)), rgba, material))
    return out


def _tex(name: str, builtin: str, rgb1, rgb2, mark: str = "none", markrgb=(0, 0, 0), random: float = 0.0,
         size: int = 64) -> dict:
    """A MuJoCo builtin cube texture + material (cube textures map onto any primitive)."""
    return {"name": name, "texture": {"type": "cube", "builtin": builtin, "rgb1": list(rgb1), "rgb2": list(rgb2),
                                      "mark": mark, "markrgb": list(markrgb), "random": random,
                                      "width": size, "height": size}}


def _cyl(r, z0, h, rgba, material=None, specular=False) -> Geom:
    return Geom("cylinder", (r, h / 2), (0.0, 0.0, z0 + h / 2), rgba=rgba, material=material, specular=specular)


def _box(hx, hy, hz, x=0.0, y=0.0, z0=0.0, rgba=(0.5, 0.5, 0.5, 1), material=None, specular=False) -> Geom:
    return Geom("box", (hx, hy, hz), (x, y, z0 + hz), rgba=rgba, material=material, specular=specular)


def _build() -> dict[str, ObjectSpec]:
    W = (1.0, 1.0, 1.0, 1.0)
    objs: list[ObjectSpec] = []
    add = objs.append
    # Mug: 12-box wall (hollow, open top), a bottom disc and a 3-capsule handle on +x.
    red = (0.8, 0.1, 0.1, 1)
    handle = [Geom("capsule", (0.006, 0.012), (0.052, 0, 0.075), _q([0, 1, 0], np.pi / 2), red),
              Geom("capsule", (0.006, 0.022), (0.064, 0, 0.050), rgba=red),
              Geom("capsule", (0.006, 0.012), (0.052, 0, 0.025), _q([0, 1, 0], np.pi / 2), red)]
    add(ObjectSpec("red_mug", "red mug", tuple([_cyl(0.040, 0, 0.008, red)]
                   + _ring(12, 0.037, 0.0475, (0.004, 0.0105, 0.0475), red) + handle), 0.30, 0.8))
    add(ObjectSpec("blue_box", "blue box", (_box(0.05, 0.035, 0.03, material="m_blue_box"),), 0.15, 0.7,
                   materials=(_tex("m_blue_box", "checker", (0.1, 0.2, 0.8), (0.05, 0.1, 0.45)),)))
    add(ObjectSpec("green_cube", "green cube", (_box(0.03, 0.03, 0.03, material="m_green"),), 0.12, 0.8,
                   materials=(_tex("m_green", "flat", (0.1, 0.65, 0.2), (0.1, 0.6, 0.2), "random", (0.9, 1, 0.9),
                                   0.08),)))
    add(ObjectSpec("yellow_can", "yellow can", (_cyl(0.033, 0, 0.12, (0.95, 0.8, 0.1, 1)),
                   _cyl(0.0335, 0.035, 0.05, (0.9, 0.3, 0.05, 1))), 0.35, 0.6))
    add(ObjectSpec("spray_can", "silver spray can", (_cyl(0.03, 0, 0.16, (0.75, 0.75, 0.78, 1), specular=True),
                   _cyl(0.022, 0.16, 0.03, (0.85, 0.1, 0.1, 1))), 0.30, 0.5))
    cyan = (0.2, 0.75, 0.85, 1)
    add(ObjectSpec("cyan_bottle", "cyan bottle", (_cyl(0.035, 0, 0.14, cyan, specular=True),
                   _cyl(0.025, 0.14, 0.02, cyan), _cyl(0.014, 0.16, 0.03, cyan), _cyl(0.016, 0.19, 0.015, W)),
                   0.45, 0.6))
    add(ObjectSpec("magenta_book", "magenta book", (_box(0.09, 0.06, 0.015, material="m_book"),), 0.40, 0.9,
                   materials=(_tex("m_book", "gradient", (0.85, 0.1, 0.6), (0.4, 0.05, 0.3), "edge", (1, 1, 1)),)))
    white = (0.92, 0.92, 0.9, 1)
    add(ObjectSpec("white_bowl", "white bowl", tuple([_cyl(0.035, 0, 0.008, white)]
                   + _ring(14, 0.05, 0.03, (0.004, 0.0125, 0.03), white, tilt=0.45)), 0.25, 0.7))
    grey = (0.3, 0.32, 0.35, 1)
    add(ObjectSpec("grey_tray", "grey tray", (_box(0.11, 0.06, 0.005, rgba=grey),
                   _box(0.11, 0.003, 0.015, 0, 0.057, rgba=grey), _box(0.11, 0.003, 0.015, 0, -0.057, rgba=grey),
                   _box(0.003, 0.06, 0.015, 0.107, 0, rgba=grey),
                   _box(0.003, 0.06, 0.015, -0.107, 0, rgba=grey)), 0.30, 0.7))
    steel = (0.7, 0.72, 0.75, 1)
    add(ObjectSpec("l_bracket", "steel L-bracket", (_box(0.06, 0.025, 0.003, rgba=steel, specular=True),
                   _box(0.003, 0.025, 0.04, -0.057, 0, 0.006, rgba=steel, specular=True)), 0.20, 0.5,
                   grasp_xy=(-0.057, 0.0)))
    add(ObjectSpec("multimeter", "yellow multimeter", (_box(0.075, 0.04, 0.0225, rgba=(0.95, 0.75, 0.1, 1)),
                   _box(0.03, 0.025, 0.001, -0.035, 0, 0.045, rgba=(0.1, 0.2, 0.15, 1)),
                   Geom("cylinder", (0.015, 0.003), (0.035, 0, 0.048), rgba=(0.1, 0.1, 0.1, 1))), 0.35, 0.8))
    orange = (1.0, 0.45, 0.05, 1)
    cone = [_box(0.06, 0.06, 0.005, rgba=orange)]
    for k, (r, stripe) in enumerate([(0.045, 0), (0.038, 0), (0.031, 1), (0.024, 0), (0.017, 0), (0.011, 0)]):
        cone.append(_cyl(r, 0.01 + 0.026 * k, 0.026, W if stripe else orange))
    add(ObjectSpec("traffic_cone", "orange traffic cone", tuple(cone), 0.25, 0.8))
    purple = (0.5, 0.15, 0.7, 1)
    ring = []
    for k in range(16):
        a = 2 * np.pi * (k + 0.5) / 16
        ring.append(Geom("capsule", (0.012, 0.05 * np.tan(np.pi / 16)), (0.05 * np.cos(a), 0.05 * np.sin(a), 0.012),
                         _q([np.cos(a), np.sin(a), 0], np.pi / 2), purple))
    add(ObjectSpec("purple_ring", "purple ring", tuple(ring), 0.15, 0.9))
    add(ObjectSpec("cereal_box", "cereal box", (_box(0.06, 0.025, 0.11, material="m_cereal"),), 0.35, 0.7,
                   materials=(_tex("m_cereal", "checker", (0.9, 0.75, 0.1), (0.8, 0.15, 0.1), "random", (1, 1, 1),
                                   0.03),)))
    add(ObjectSpec("tissue_box", "pink tissue box", (_box(0.11, 0.055, 0.045, rgba=(0.95, 0.55, 0.7, 1)),
                   _box(0.03, 0.02, 0.005, 0, 0, 0.09, rgba=W)), 0.20, 0.8))
    add(ObjectSpec("black_marker", "black marker", (_cyl(0.011, 0, 0.11, (0.08, 0.08, 0.08, 1)),
                   _cyl(0.012, 0.11, 0.025, (0.9, 0.9, 0.9, 1))), 0.03, 0.6))
    add(ObjectSpec("wooden_block", "wooden block", (_box(0.05, 0.025, 0.02, material="m_wood"),), 0.08, 0.9,
                   materials=(_tex("m_wood", "checker", (0.75, 0.55, 0.3), (0.6, 0.4, 0.2), "random", (0.3, 0.2, 0.1),
                                   0.05),)))
    teal = (0.1, 0.55, 0.55, 1)
    car = [_box(0.06, 0.03, 0.012, z0=0.012, rgba=teal),
           _box(0.03, 0.025, 0.012, -0.01, 0, 0.036, rgba=(0.7, 0.85, 0.9, 1))]
    for x in (-0.04, 0.04):
        for y in (-0.032, 0.032):
            car.append(Geom("cylinder", (0.014, 0.005), (x, y, 0.014), _q([1, 0, 0], np.pi / 2), (0.05, 0.05, 0.05, 1)))
    add(ObjectSpec("toy_car", "teal toy car", tuple(car), 0.12, 0.9, grasp_axis="y"))
    lime = (0.6, 0.85, 0.2, 1)
    add(ObjectSpec("lime_jar", "lime-green jar", (_cyl(0.04, 0, 0.09, lime), _cyl(0.042, 0.09, 0.02, W)), 0.40, 0.7))
    brown = (0.55, 0.4, 0.25, 1)
    add(ObjectSpec("tape_roll", "roll of brown tape", tuple(_ring(16, 0.04, 0.025, (0.007, 0.0085, 0.025), brown)),
                   0.15, 0.8))
    return {o.id: o for o in objs}


OBJECTS: dict[str, ObjectSpec] = _build()


def object_ids() -> list[str]:
    """Library ids in a fixed order."""
    return list(OBJECTS)


def get_object(obj_id: str) -> ObjectSpec:
    """The library object ``obj_id``; unknown ids raise ``KeyError`` naming the choices."""
    if obj_id not in OBJECTS:
        raise KeyError(f"unknown object '{obj_id}' (available: {', '.join(OBJECTS)})")
    return OBJECTS[obj_id]
