"""MJCF building: a benchmark world (scene + stand + the task object) as a ``mujoco.MjModel``.

The world spec is the JSON-able dict stored in a task's ``sim/world.json``::

    {"version": 1, "scene": <tasks.sim.scenes scene dict>, "object": {"id": <library id>},
     "T_world_obj_goal": 4x4, "T_world_obj_view": 4x4, "T_world_obj_start": 4x4,
     "cameras": {name: {"T_world_cam": 4x4 (OpenCV), "fovy_deg": float}}}

Geom names: scene geoms are ``<body>/<k>``, planes their own name, object geoms ``object/<k>``; the
object body is ``object`` (with a free joint when ``free_object``), so its qpos0 is the pose asked for.
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from artifacts.geometry import R_cv_mjcam, quat_wxyz_from_matrix
from tasks.errors import AeroplaceError
from tasks.sim.objects import Geom, ObjectSpec, get_object

__all__ = ["build_world", "world_xml", "procedural_texture_png", "load_world_spec", "NoTrueWorld",
           "object_geoms_scaled", "OBJECT_BODY"]

OBJECT_BODY = "object"


def _f(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.atleast_1d(v))


class NoTrueWorld(AeroplaceError):
    """The task has no true MuJoCo world to fly in (``sim/world.json``: benchmark tasks only)."""


def load_world_spec(task_dir_or_spec) -> dict:
    """The world spec from a task folder (``sim/world.json``), a path to the JSON, or a dict; ``NoTrueWorld``
    for a task folder without one (a user's capture)."""
    if isinstance(task_dir_or_spec, dict):
        return task_dir_or_spec
    p = Path(task_dir_or_spec)
    if p.is_dir():
        p = p / "sim" / "world.json"
        if not p.is_file():
            raise NoTrueWorld(f"{p} not found: the simulator flies in a task's true world, which only benchmark "
                              f"tasks hold; fly a vehicle with `aeroplace execute RUN --target mavlink://HOST:PORT`")
    return json.loads(p.read_text())


def object_geoms_scaled(obj: ObjectSpec, scale: float = 1.0) -> list[Geom]:
    """The object's geoms scaled by ``scale`` about its origin (the bottom centre stays on the support)."""
    if scale == 1.0:
        return list(obj.geoms)
    return [Geom(g.type, tuple(s * scale for s in g.size), tuple(p * scale for p in g.pos), g.quat, g.rgba,
                 g.material, g.specular) for g in obj.geoms]


def _geom_xml(name: str, g: dict, extra: str = "", rgba=None) -> str:
    rgba = g["rgba"] if rgba is None else rgba
    size = g["size"]
    mat = f' material="{g["material"]}"' if g.get("material") else ""
    return (f'<geom name="{name}" type="{g["type"]}" size="{_f(size)}" pos="{_f(g["pos"])}" quat="{_f(g["quat"])}" '
            f'rgba="{_f(rgba)}"{mat}{extra}/>')


def procedural_texture_png(seed: int, rgb1, rgb2, size: int = 256, speckle: float = 0.004) -> bytes:
    """A tileable 1/f-noise texture (PNG bytes) blending ``rgb1``/``rgb2`` (0-1), with dots.

    Periodic by construction (shaped in the Fourier domain), so repeated tiles show no seams; the
    dots and the multi-scale grain give SIFT stable features on tables and shelves.
    """
    import cv2

    rng = np.random.default_rng(int(seed))
    f = np.fft.fftfreq(size)
    fr = np.hypot(*np.meshgrid(f, f))
    fr[0, 0] = 1.0
    spec = np.fft.fft2(rng.standard_normal((size, size))) / fr ** 1.3
    spec[0, 0] = 0.0
    n = np.real(np.fft.ifft2(spec))
    n = (n - n.min()) / (np.ptp(n) + 1e-12)
    img = np.asarray(rgb1)[None, None] * n[..., None] + np.asarray(rgb2)[None, None] * (1 - n[..., None])
    img = (np.clip(img, 0, 1) * 255).astype(np.uint8)[..., ::-1].copy()  # RGB -> BGR for OpenCV
    for _ in range(int(speckle * size * size)):
        x, y = (int(v) for v in rng.integers(3, size - 3, 2))
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        cv2.circle(img, (x, y), int(rng.integers(1, 3)), c, -1, lineType=cv2.LINE_8)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    return buf.tobytes()


def _material_xml(m: dict, assets: dict) -> str:
    t = m["texture"]
    if t is None:  # plain single colour, no texture (``rgba``)
        return (f'<material name="{m["name"]}" rgba="{_f(m["rgba"])}" specular="{m.get("specular", 0.2):.3g}" '
                f'shininess="0.3"/>')
    if t.get("builtin") == "procedural":
        fname = f'proc_{m["name"]}.png'
        assets[fname] = procedural_texture_png(t["seed"], t["rgb1"], t["rgb2"], t["width"], t["random"])
        tex = f'<texture name="tex_{m["name"]}" type="2d" file="{fname}"/>'
    else:
        tex = (f'<texture name="tex_{m["name"]}" type="{t["type"]}" builtin="{t["builtin"]}" rgb1="{_f(t["rgb1"])}" '
               f'rgb2="{_f(t["rgb2"])}" mark="{t["mark"]}" markrgb="{_f(t["markrgb"])}" random="{t["random"]:.6g}" '
               f'width="{t["width"]}" height="{t["height"]}"/>')
    rep = m.get("texrepeat", [1, 1])
    # 2-D textures repeat per metre (texuniform); cube textures map at the object's true size
    # (texuniform false), which keeps builtin marks as dots instead of stretched streaks.
    uni = "false" if t["type"] == "cube" else "true"
    mat = (f'<material name="{m["name"]}" texture="tex_{m["name"]}" texrepeat="{_f(rep)}" texuniform="{uni}" '
           f'specular="{m.get("specular", 0.2):.3g}" shininess="0.3"/>')
    return tex + mat


def _lights_xml(light: dict, d: np.ndarray) -> list[str]:
    """The sun (directional, world unit direction ``d``) and an optional spot key light (scene ``light``:
    ``diffuse`` grey level or ``rgb``, ``specular``; ``spot``: world ``pos``, ``dir``, ``rgb``, ``cutoff_deg``,
    ``exponent``). Without the optional keys the sun is today's default light."""
    dl = light["diffuse"]
    rgb = light.get("rgb", [dl] * 3)
    sp = light.get("specular", 0.2)
    out = [f'<light name="sun" directional="true" castshadow="true" pos="{_f(-3 * d + np.array([0, 0, 0.5]))}" '
           f'dir="{_f(d)}" diffuse="{" ".join(f"{v:.3g}" for v in rgb)}" specular="{sp:.3g} {sp:.3g} {sp:.3g}"/>']
    if light.get("spot"):
        s = light["spot"]
        ds = np.asarray(s["dir"], float) / np.linalg.norm(s["dir"])
        out.append(f'<light name="key" directional="false" castshadow="true" pos="{_f(s["pos"])}" dir="{_f(ds)}" '
                   f'diffuse="{_f(s["rgb"])}" specular="0.3 0.3 0.3" cutoff="{s["cutoff_deg"]:.3g}" '
                   f'exponent="{s["exponent"]:.3g}"/>')
    return out


def _mjcam_quat(T_world_cam: np.ndarray) -> np.ndarray:
    # MuJoCo cameras look along -z with y up; the OpenCV pose's rotation times the pi-about-x flip
    # gives the MuJoCo camera frame (the flip is its own inverse, see artifacts.geometry).
    return quat_wxyz_from_matrix(np.asarray(T_world_cam)[:3, :3] @ R_cv_mjcam)


def world_xml(spec: dict, object_pose: np.ndarray | None = None, *, object_scale: float = 1.0,
              free_object: bool = True, include_object: bool = True, hidden: tuple[str, ...] = (),
              moved: dict | None = None, rgba_overrides: dict | None = None, extra_bodies: list | None = None,
              extra_objects: list | None = None, offscreen: tuple[int, int] = (1280, 720)) -> tuple[str, dict]:
    """MJCF text of the world of ``spec`` and its in-memory assets (texture PNGs by file name).

    Args:
        spec: world spec (module docstring).
        object_pose: (4, 4) ``T_world_obj`` of the task object; default the goal pose.
        object_scale: render a copy scaled about the object origin (editor scale error).
        free_object: give the object a free joint (for simulation); else it is welded to the world.
        include_object: leave the task object out entirely when False (scene-only views).
        hidden: scene body names left out (editor hallucination "removed").
        moved: body name -> (dx, dy) world offset, metres (editor hallucination "moved").
        rgba_overrides: body name -> rgba (4,) for all its geoms (editor texture changes).
        extra_bodies: scene-body dicts added (editor hallucination "added").
        extra_objects: list of (library id, T_world_obj (4, 4)) static library objects.
        offscreen: the largest (width, height) a renderer of this model may use, px.
    """
    sc = spec["scene"]
    moved = moved or {}
    rgba_overrides = rgba_overrides or {}
    obj = get_object(spec["object"]["id"])
    mats = list(sc["materials"]) + [m for m in obj.materials]
    for oid, _ in extra_objects or []:
        mats += [m for m in get_object(oid).materials if m["name"] not in {x["name"] for x in mats}]
    assets: dict[str, bytes] = {}
    light = sc["light"]
    d = np.asarray(light["dir"], float)
    d /= np.linalg.norm(d)
    hl = light.get("headlight", {"ambient": [0.35] * 3, "diffuse": [0.25] * 3, "specular": [0.05] * 3})
    out = [f'<mujoco model={quoteattr(sc["name"])}>',
           '<compiler angle="radian" autolimits="true"/>',
           '<option timestep="0.002" cone="elliptic" impratio="10"/>',
           # Fixed extent so that znear/zfar (fractions of it) are the same metres in every world.
           '<statistic extent="4" center="0 0 1"/>',
           f'<visual><global offwidth="{offscreen[0]}" offheight="{offscreen[1]}" fovy="50"/>'
           '<quality shadowsize="2048" offsamples="4"/><map znear="0.005" zfar="5"/>'
           f'<headlight ambient="{_f(hl["ambient"])}" diffuse="{_f(hl["diffuse"])}" specular="{_f(hl["specular"])}"/>'
           '</visual>',
           '<asset>'] + [_material_xml(m, assets) for m in mats] + ['</asset>', '<worldbody>']
    out += _lights_xml(light, d)
    for p in sc["planes"]:
        z = np.asarray(p["zaxis"], float)
        x = np.cross([0, 0, 1.0], z) if abs(z[2]) < 0.9 else np.array([1.0, 0, 0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], 1)
        out.append(f'<geom name="{p["name"]}" type="plane" size="{_f(p["size"])}" pos="{_f(p["pos"])}" '
                   f'quat="{_f(quat_wxyz_from_matrix(R))}" material="{p["material"]}"/>')
    for b in list(sc["bodies"]) + list(extra_bodies or []):
        if b["name"] in hidden:
            continue
        pos = np.asarray(b["pos"], float) + np.r_[moved.get(b["name"], (0.0, 0.0)), 0.0]
        out.append(f'<body name="{b["name"]}" pos="{_f(pos)}">')
        for k, g in enumerate(b["geoms"]):
            out.append(_geom_xml(f'{b["name"]}/{k}', g, rgba=rgba_overrides.get(b["name"])))
        out.append('</body>')
    for i, (oid, T) in enumerate(extra_objects or []):
        T = np.asarray(T, float)
        out.append(f'<body name="extra_{i}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz_from_matrix(T[:3, :3]))}">')
        for k, g in enumerate(get_object(oid).geoms):
            out.append(_geom_xml(f"extra_{i}/{k}", g.to_json()))
        out.append('</body>')
    if include_object:
        T = np.asarray(spec["T_world_obj_goal"] if object_pose is None else object_pose, float)
        out.append(f'<body name="{OBJECT_BODY}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz_from_matrix(T[:3, :3]))}">')
        if free_object:
            out.append('<freejoint name="object_free"/>')
        masses = [m * object_scale ** 3 for m in obj.geom_masses()]
        fr = f' friction="{obj.friction:.3g} 0.005 0.0001"'
        for k, (g, m) in enumerate(zip(object_geoms_scaled(obj, object_scale), masses)):
            out.append(_geom_xml(f"{OBJECT_BODY}/{k}", g.to_json(), extra=f' mass="{m:.6g}"{fr}'))
        out.append('</body>')
    for name, cam in (spec.get("cameras") or {}).items():
        T = np.asarray(cam["T_world_cam"], float)
        out.append(f'<camera name="{name}" pos="{_f(T[:3, 3])}" quat="{_f(_mjcam_quat(T))}" '
                   f'fovy="{cam["fovy_deg"]:.6g}"/>')
    out += ['</worldbody>', '</mujoco>']
    return "\n".join(out), assets


def build_world(task_dir_or_spec, object_pose: np.ndarray | None = None, **kwargs):
    """``mujoco.MjModel`` of the true world of a task (folder, ``world.json`` path or spec dict).

    ``object_pose`` (4, 4) places the task object (default: its ground-truth goal pose); keyword
    arguments are those of ``world_xml`` (``free_object``, ``object_scale``, ``hidden``, ...).
    """
    import mujoco

    spec = load_world_spec(task_dir_or_spec)
    xml, assets = world_xml(spec, object_pose, **kwargs)
    return mujoco.MjModel.from_xml_string(xml, assets)
