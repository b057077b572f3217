"""Task sampling: class, object, scene, instruction, goal pose, goal region, views and gripper state.

Everything is drawn from ``np.random.default_rng([seed, 1, task_index])`` so tasks are independent and
reproducible; the task's look (``draw_variant``: lighting, plain surfaces, a far scene camera, a stand of
the object's colour, a distractor of its colour) from ``[seed, 4, ...]`` streams, so it leaves every other
draw as it was. Poses: ``T_world_obj`` with the object frame of tasks.sim.objects (origin bottom-centre,
z up), so an upright rest on a support at height z is ``[Rz(yaw) | (x, y, z)]``; it is then verified
collision-free in MuJoCo (``contacts_ok``) before it is accepted. Shelf goals must also be ones the AM
can serve (``SHELF_REACH_CLEARANCE_M``, checked with its own model): a benchmark task the robot cannot
physically do would measure the robot, not the method.
"""

from __future__ import annotations

import numpy as np

from artifacts.geometry import inv_T, look_at, make_T, rotation_about_axis
from tasks.bench.regions import in_shape, make_region, relative_shape, sample_in_shape, tabletop_shape
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim import scenes as scn
from tasks.sim.objects import get_object, object_ids
from tasks.sim.scenes import N_SCENES, N_TABLE_SCENES, footprints_on
from tasks.sim.world import OBJECT_BODY, build_world

__all__ = ["CLASSES", "plan_tasks", "sample_task", "contacts_ok", "FOVY_DEG", "object_radius", "draw_variant",
           "apply_scene_variant", "object_colour", "visible_fraction", "DEFAULT_VARIANT"]

CLASSES = ("tabletop", "relative", "stacking", "shelf")
FOVY_DEG = 55.0
"""Vertical field of view shared by the object and scene views (one K per task)."""

_SPOT_WORDS = {"centre": ["centre", "middle"], "left_third": ["left third", "left side", "left-hand part"],
               "right_third": ["right third", "right side", "right-hand part"],
               "front_half": ["front half", "near half", "front part"],
               "back_half": ["back half", "far half", "rear part"],
               "front_left": ["front-left corner", "near left corner"],
               "front_right": ["front-right corner", "near right corner"],
               "back_left": ["back-left corner", "far left corner"],
               "back_right": ["back-right corner", "far right corner"]}
_REL_WORDS = {"left_of": ["to the left of", "left of", "on the left side of"],
              "right_of": ["to the right of", "right of", "on the right side of"],
              "in_front_of": ["in front of", "just in front of"], "behind": ["behind", "just behind", "at the back of"],
              "next_to": ["next to", "beside", "close to"]}
_VERBS = ["Place", "Put", "Set"]


def object_radius(obj) -> float:
    """Largest horizontal distance (m) of the object's geometry from its origin (any yaw)."""
    lo, hi = obj.bounds()
    return float(np.hypot(np.maximum(-lo[:2], hi[:2])[0], np.maximum(-lo[:2], hi[:2])[1]))


def plan_tasks(seed: int, n_tasks: int) -> list[dict]:
    """Balanced class / object / scene pairings: ``[{"index", "class", "object", "scene"}]``."""
    rng = np.random.default_rng([int(seed), 0])
    classes = [CLASSES[i % 4] for i in range(n_tasks)]
    classes = [classes[i] for i in rng.permutation(n_tasks)]
    objs = np.concatenate([rng.permutation(object_ids()) for _ in range(n_tasks // 20 + 1)])[:n_tasks]
    table = np.concatenate([rng.permutation(N_TABLE_SCENES) for _ in range(n_tasks // 6 + 1)])
    shelf = np.concatenate([rng.permutation(np.arange(N_TABLE_SCENES, N_SCENES)) for _ in range(n_tasks // 4 + 1)])
    it, ish, out = 0, 0, []
    for i, (c, o) in enumerate(zip(classes, objs)):
        if c == "shelf":
            s, ish = int(shelf[ish]), ish + 1
        else:
            s, it = int(table[it]), it + 1
        out.append({"index": i, "class": c, "object": str(o), "scene": s})
    return out


def contacts_ok(spec: dict, T_world_obj: np.ndarray, allow_touch: bool = True, tol: float = 1e-3) -> bool:
    """Whether the object at ``T_world_obj`` penetrates nothing (contact distance > -tol, metres).

    With ``allow_touch`` False any contact at all (within the default zero margin) fails.
    """
    import mujoco

    m = build_world(spec, T_world_obj, free_object=True)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = m.body(OBJECT_BODY).id
    for c in d.contact[: d.ncon]:
        if body in (m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]):
            if c.dist < -tol or not allow_touch:
                return False
    return True


def _region_variants(rng, cls: str, sc: dict, r_obj: float, obj_h: float) -> list[tuple]:
    """Candidate (support, shape, description, instruction) tuples for a class, in random order."""
    sup = sc["supports"]
    out = []
    if cls == "tabletop":
        for spot in rng.permutation(list(_SPOT_WORDS)):
            w = str(rng.choice(_SPOT_WORDS[spot]))
            instr = str(rng.choice(["{v} the {o} on the {w} of the table.", "Move the {o} to the {w} of the table.",
                                    "{v} the {o} on the table, in the {w}.",
                                    "Could you {vl} the {o} on the {w} of the table?"])).replace("{w}", w)
            out.append(("table", tabletop_shape(sup["table"]["rect"], spot, r_obj), f"the {w} of the table", instr))
        for name in ("mat", "tray"):
            if name in sup and rng.random() < 0.6:
                lab = sup[name]["label"]
                instr = str(rng.choice([f"{{v}} the {{o}} on {lab}.", f"{{v}} the {{o}} onto {lab}.",
                                        f"{{v}} the {{o}} {'inside' if name == 'tray' else 'on top of'} {lab}."]))
                out.insert(0, (name, tabletop_shape(sup[name]["rect"], "whole", 0.01), lab, instr))
    elif cls == "relative":
        refs = list(sc["refs"].items())
        rels = [(r, n) for r in _REL_WORDS for n, _ in refs]
        if len(refs) >= 2:
            rels += [("between", None)] * 3
        for k in rng.permutation(len(rels)):
            rel, name = rels[k]
            if rel == "between":
                (_n1, a), (_n2, b) = refs[0], refs[1]
                both = "the two cans" if a["label"].endswith("can") and b["label"].endswith("can") else None
                phrase = f"between {both}" if both and rng.random() < 0.5 else f"between {a['label']} and {b['label']}"
                shape = relative_shape("between", a, r_obj, b)
            else:
                ref = sc["refs"][name]
                phrase = f"{rng.choice(_REL_WORDS[rel])} {ref['label']}"
                shape = relative_shape(rel, ref, r_obj)
            instr = str(rng.choice(["{v} the {o} " + phrase + ".", "{v} the {o} on the table " + phrase + ".",
                                    "Could you {vl} the {o} " + phrase + "?",
                                    "Move the {o} so that it stands " + phrase + "."]))
            out.append(("table", shape, phrase, instr))
    elif cls == "stacking":
        top = sup["stack_top"]
        x0, x1, y0, y1 = top["rect"]
        shape = {"type": "polygon",
                 "xy": [[x0 + .01, y0 + .01], [x1 - .01, y0 + .01], [x1 - .01, y1 - .01], [x0 + .01, y1 - .01]]}
        forms = [f"Stack the {{o}} on top of {top['label']}.", f"{{v}} the {{o}} on {top['label']}.",
                 f"{{v}} the {{o}} on top of {top['label']}."]
        if top["n_boxes"] > 1:
            forms += ["Stack the {o} on top of the stack of boxes.", "{v} the {o} on the top box of the stack."]
        out.append(("stack_top", shape, f"the top of {top['label']}", str(rng.choice(forms))))
    else:
        levels = [k for k, v in sup.items() if v["kind"] == "shelf" and v["clearance"] > obj_h + 0.04]
        for name in rng.permutation(levels):
            s = sup[name]
            side = str(rng.choice(["whole", "whole", "left_third", "right_third"]))
            where = {"whole": "", "left_third": ", on the left side", "right_third": ", on the right side"}[side]
            instr = str(rng.choice([f"{{v}} the {{o}} on {s['label']}{where}.",
                                    f"Store the {{o}} on {s['label']}{where}.",
                                    f"{{v}} the {{o}} onto {s['label']}{where}.",
                                    f"Move the {{o}} to {s['label']}{where}."]))
            out.append((name, tabletop_shape(s["rect"], side, r_obj * 0.5), s["label"] + where, instr))
    return out


def _sample_goal(rng, spec, sc, obj, support, shape, tries=60, reachable=None, max_unreachable=8):
    """An upright rest pose whose centroid lies in ``shape`` and whose footprint fits the support, or None.

    ``reachable(T_world_obj) -> bool``, when given, must also accept it (the AM can serve it); after
    ``max_unreachable`` refusals the support is given up (a board the rotors cannot get under stays so).
    """
    s = sc["supports"][support]
    c = obj.true_centroid_obj()
    lo, hi = obj.bounds()
    corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    r = object_radius(obj)
    others = footprints_on(sc, support)
    x0, x1, y0, y1 = s["rect"]
    for _ in range(tries):
        yaw = float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.7 else float(rng.choice([0, np.pi / 2, np.pi]))
        R2 = rotation_about_axis(np.array([0, 0, 1.0]), yaw)[:2, :2]
        cxy = sample_in_shape(rng, shape, 1)[0]
        oxy = cxy - R2 @ c[:2]
        cw = corners @ R2.T + oxy
        if (cw[:, 0].min() < x0 + 0.005 or cw[:, 0].max() > x1 - 0.005
                or cw[:, 1].min() < y0 + 0.005 or cw[:, 1].max() > y1 - 0.005):
            continue
        if any(np.hypot(*(oxy - f[:2])) < r + f[2] + 0.02 for f in others):
            continue
        T = make_T(rotation_about_axis(np.array([0, 0, 1.0]), yaw), [oxy[0], oxy[1], s["z"]])
        if contacts_ok(spec, T):
            if reachable is None or reachable(T):
                return T
            max_unreachable -= 1
            if max_unreachable <= 0:
                return None
    return None


SHELF_REACH_CLEARANCE_M = 0.08
"""Shelf goals are drawn where the AM's frame (body, rotor arms, rotors; the arm at its nominal posture)
stays this far from the scene, and its manipulator 3 cm, at the goal and on the descent above it, at
some turn the planner may take (tasks.bench.feasibility). The planner keeps its sampled envelope 7 cm
from the scene cloud (3 cm clearance, the samples' gaps and the rotor slab), and its goal carries the
grounding error: at 5 cm for every part, 4 of 23 seed-0 top-shelf goals with good images were refused
by the planner although the true AM cleared them."""


def grasp_point_obj(obj) -> np.ndarray:
    """(3,) object-frame point the EE centres on for a top grasp: over ``obj.grasp_xy`` (default the
    centroid), 3 cm below the top (at least 60% of the height up)."""
    xy = obj.true_centroid_obj()[:2] if obj.grasp_xy is None else np.asarray(obj.grasp_xy, float)
    h = obj.height
    return np.array([xy[0], xy[1], max(0.6 * h, h - 0.03)])


def _top_grasp(rng, obj, T_world_obj, robot):
    """A top grasp: (T_world_ee, T_world_base, q) with FK(T_world_base, q) == T_world_ee; the shoulder and
    elbow within 0.25 rad of the robot's nominal posture, the last link pointing straight down."""
    lo = np.asarray(robot.arm.nominal_joint_angles[:2], float) - 0.25
    q = np.array([rng.uniform(lo[0], lo[0] + 0.5), rng.uniform(lo[1], lo[1] + 0.5), 0.0])
    q[2] = np.pi / 2 - q[0] - q[1]  # the last link points straight down: the gripper approaches from above
    p_obj = grasp_point_obj(obj)
    axis = 0 if obj.grasp_axis == "y" else 1  # the base x axis runs along the object axis the fingers do not close on
    x_dir = T_world_obj[:3, axis] * rng.choice([-1.0, 1.0])
    yaw = float(np.arctan2(x_dir[1], x_dir[0]))
    T_base_ee = T_world_ee_from_joints(np.eye(4), q, robot)
    # Level base with that yaw; the EE pose follows from the FK, its position is then fixed by the base.
    R_base = rotation_about_axis(np.array([0, 0, 1.0]), yaw)
    p_ee = T_world_obj[:3, :3] @ p_obj + T_world_obj[:3, 3]
    T_world_base = make_T(R_base, p_ee - R_base @ T_base_ee[:3, 3])
    return T_world_ee_from_joints(T_world_base, q, robot), T_world_base, q


def _scene_tops(sc) -> list[tuple[float, float, float, float, float]]:
    """(xmin, xmax, ymin, ymax, ztop) of every scene body, a coarse envelope for the AM's clearance."""
    out = []
    for b in sc["bodies"]:
        P = []
        for g in b["geoms"]:
            e = max(g["size"]) if g["type"] == "box" else g["size"][0] + g["size"][1]
            P += [np.asarray(g["pos"]) + b["pos"] - e, np.asarray(g["pos"]) + b["pos"] + e]
        P = np.asarray(P)
        out.append((P[:, 0].min(), P[:, 0].max(), P[:, 1].min(), P[:, 1].max(), P[:, 2].max()))
    return out


HELD_START_GROW_M = 0.15
"""A scene body whose footprint comes this close to the held object's at the start counts as beside it."""
HELD_START_ABOVE_M = 0.10
"""The held object starts at least this far above the top of every body beside it (``held_object_lift``)."""


def held_object_lift(tops, T_world_obj: np.ndarray, obj) -> float:
    """How far (metres, >= 0) the AM must rise so that the object it holds at ``T_world_obj`` (4, 4) starts
    ``HELD_START_ABOVE_M`` above every scene body of ``tops`` (``_scene_tops``) whose footprint comes within
    ``HELD_START_GROW_M`` of the object's.

    The start is drawn above the bodies near the *base*. The reach arm holds the object 0.8 m ahead of it,
    next to a shelf unit that neighbourhood misses: 4 cm in front of the unit's face, under the front edge of
    the board above, a start the planner refuses (in contact, and no rise frees it)."""
    lo, hi = obj.bounds()
    C = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    P = C @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]
    (x0, y0, z0), (x1, y1, _) = P.min(axis=0), P.max(axis=0)
    g = HELD_START_GROW_M
    need = [zt + HELD_START_ABOVE_M - z0 for (a0, a1, b0, b1, zt) in tops
            if a0 - g < x1 and x0 < a1 + g and b0 - g < y1 and y0 < b1 + g]
    return max([0.0] + need)


def sample_task(seed: int, plan: dict, sc: dict, robot_name: str = "tarot650", look: dict | None = None,
                variety=None) -> dict | None:
    """Draw task ``plan`` in scene ``sc``: instruction, poses, region, cameras, gripper; None if infeasible.

    ``look`` (``draw_variant``; its scene part already applied to ``sc``) with ``variety`` (the profile's
    SceneVariety) also backs the scene camera off and adds the distractor to ``sc``; the returned task's
    ``variant`` says which were realised."""
    rng = np.random.default_rng([int(seed), 1, int(plan["index"])])
    robot = load_robot(robot_name)
    obj = get_object(plan["object"])
    r_obj = object_radius(obj)
    spec = {"version": 1, "scene": sc, "object": {"id": obj.id}}
    am = reachable = None
    if plan["class"] == "shelf":
        from tasks.bench.feasibility import AMClearance

        # Boards the rotors cannot get under are common: only goals the AM can serve are drawn. The grasp
        # is drawn later (checked again below); which way it faces the object is one of the checked turns.
        T_ee_g, _, _ = _top_grasp(np.random.default_rng(0), obj, np.eye(4), robot)
        am = AMClearance(spec, robot, T_ee_g, obj.true_centroid_obj(), frame_clearance_m=SHELF_REACH_CLEARANCE_M)
        reachable = lambda T: am.check(T).feasible  # noqa: E731
    T_goal = variant = None
    for variant in _region_variants(rng, plan["class"], sc, r_obj, obj.height):
        T_goal = _sample_goal(rng, spec, sc, obj, variant[0], variant[1], reachable=reachable)
        if T_goal is not None:
            break
    if T_goal is None:
        return None
    support, shape, desc, form = variant
    verb = str(rng.choice(_VERBS))
    instruction = form.format(v=verb, vl=verb.lower(), o=obj.name)
    region = make_region(support, sc["supports"][support], shape, desc)
    c = obj.true_centroid_obj()
    assert in_shape((T_goal[:3, :3] @ c + T_goal[:3, 3])[:2], shape)

    # Object view: the object on the stand, seen by the AM camera from the +x side, before grasping.
    st = sc["stand"]
    yaw_v = float(rng.uniform(-np.pi, np.pi))
    T_view = make_T(rotation_about_axis(np.array([0, 0, 1.0]), yaw_v),
                    [st["xy"][0] + rng.uniform(-0.03, 0.03), st["xy"][1] + rng.uniform(-0.03, 0.03), st["z"]])
    c_view = T_view[:3, :3] @ c + T_view[:3, 3]
    az, dist = float(rng.uniform(-0.8, 0.8)), float(rng.uniform(0.3, 0.4)) + 0.6 * obj.height
    eye_o = c_view + [dist * np.cos(az), dist * np.sin(az), float(rng.uniform(0.2, 0.32)) + 0.5 * obj.height]
    T_cam_obj = look_at(eye_o, c_view + rng.uniform(-0.02, 0.02, 3))
    cam = sc["camera"]
    T_cam_scene = look_at(np.asarray(cam["eye"]) + rng.uniform(-0.06, 0.06, 3),
                          np.asarray(cam["target"]) + rng.uniform(-0.04, 0.04, 3))

    T_ee_grasp, T_base_grasp, q_grasp = _top_grasp(rng, obj, T_view, robot)
    if am is not None and not am.check(T_goal, T_obj_ee=inv_T(T_view) @ T_ee_grasp).feasible:
        return None
    # Start: hovering 0.6-1.2 m from the goal on the viewer's side, facing it, above everything near it.
    tops = _scene_tops(sc)
    g = T_goal[:3, 3]
    lims = np.array([j.limits_rad for j in robot.arm.joints])
    for _ in range(50):
        th = -np.pi / 2 + float(rng.uniform(-0.6, 0.6))
        d = float(rng.uniform(0.6, 1.2))
        xy = g[:2] + d * np.array([np.cos(th), np.sin(th)])
        near_base = [t[0] - 0.6 < xy[0] < t[1] + 0.6 and t[2] - 0.6 < xy[1] < t[3] + 0.6 for t in tops]
        near = [t[4] for t, nb in zip(tops, near_base) if nb]
        z = max([g[2] + 0.5] + [zt + 0.55 for zt in near]) + float(rng.uniform(0.0, 0.2))
        yaw = float(np.arctan2(g[1] - xy[1], g[0] - xy[0]) + rng.uniform(-0.3, 0.3))
        T_base_start = make_T(rotation_about_axis(np.array([0, 0, 1.0]), yaw), [xy[0], xy[1], z])
        q_start = np.clip(q_grasp + rng.uniform(-0.1, 0.1, 3), lims[:, 0], lims[:, 1])
        T_ee_start = T_world_ee_from_joints(T_base_start, q_start, robot)
        T_obj_start = T_ee_start @ inv_T(T_ee_grasp) @ T_view
        lift = held_object_lift([t for t, nb in zip(tops, near_base) if not nb], T_obj_start, obj)
        if lift > 0:
            T_base_start[2, 3] += lift
            T_ee_start = T_world_ee_from_joints(T_base_start, q_start, robot)
            T_obj_start = T_ee_start @ inv_T(T_ee_grasp) @ T_view
        if contacts_ok(spec, T_obj_start, allow_touch=False):
            break
    else:
        return None
    tk = {"plan": plan, "id": f"t{plan['index']:03d}_{plan['class']}", "instruction": instruction,
            "object": obj.id, "object_name": obj.name, "scene": sc["name"], "class": plan["class"],
            "support": support, "goal_region": region, "T_world_obj_goal": T_goal, "T_world_obj_view": T_view,
            "T_world_obj_start": T_obj_start, "T_world_cam_obj": T_cam_obj, "T_world_cam_scene": T_cam_scene,
            "T_world_ee_grasp": T_ee_grasp, "T_world_base_grasp": T_base_grasp, "q_grasp": q_grasp,
            "T_world_base_start": T_base_start, "q_start": q_start, "T_world_ee_start": T_ee_start,
            "true_centroid_obj": c, "robot": robot_name, "variant": dict(look or DEFAULT_VARIANT)}
    if look is not None:
        _task_variant(np.random.default_rng([int(seed), 4, int(plan["index"]), 1]), tk, spec, obj, robot, variety)
    return tk


# -- the task's look ---------------------------------------------------------------------------------------

DEFAULT_VARIANT = {"lighting": "default", "surface": "textured", "far": False, "pedestal_like": False,
                   "colour_distractor": False}
"""Today's look: what the ``clean`` profile (no ``variety`` section) draws for every task."""


_WEYL = np.sqrt([2.0, 3.0, 5.0, 7.0, 11.0]) % 1.0
"""Steps of the variant draws: task ``i``'s uniform for draw ``k`` is ``frac(o_k + i * _WEYL[k])`` (``o`` from
the seed), rationally independent, so any run of n tasks meets each rate to within about 1-2 tasks."""


def draw_variant(seed: int, index: int, variety) -> dict:
    """The look of task ``index`` (keys of ``DEFAULT_VARIANT``) from the profile's ``SceneVariety``: lighting
    by its weights, then each variety with its rate (stratified over task indices, see ``_WEYL``)."""
    u = (np.random.default_rng([int(seed), 4]).random(5) + int(index) * _WEYL) % 1.0
    w = np.array([variety.lighting_weights.get(k, 0.0) for k in scn.LIGHTINGS], float)
    light = int(np.searchsorted(np.cumsum(w) / w.sum(), u[0], side="right"))
    return {"lighting": scn.LIGHTINGS[min(light, len(w) - 1)],
            "surface": "untextured" if u[1] < variety.untextured_rate else "textured",
            "far": bool(u[2] < variety.far_rate),
            "pedestal_like": bool(u[3] < variety.pedestal_like_colour_rate),
            "colour_distractor": bool(u[4] < variety.colour_distractor_rate)}


def object_colour(obj) -> np.ndarray:
    """(3,) colour (0-1) of the object's largest geom (by volume): its rgba, or its material's mean colour."""
    from tasks.sim.objects import geom_volume

    g = max(obj.geoms, key=geom_volume)
    mats = {m["name"]: m for m in obj.materials}
    return np.asarray(scn.material_rgb(mats[g.material]) if g.material else g.rgba[:3], float)


def apply_scene_variant(seed: int, plan: dict, sc: dict, variant: dict) -> None:
    """Apply the scene part of ``variant`` to ``sc`` in place: lighting, plain surfaces, the stand's colour."""
    rng = np.random.default_rng([int(seed), 4, int(plan["index"]), 0])
    scn.set_lighting(rng, sc, variant["lighting"])
    if variant["surface"] == "untextured":
        scn.untexture_surfaces(sc)
    if variant["pedestal_like"]:
        scn.colour_stand(rng, sc, object_colour(get_object(plan["object"])))


def visible_fraction(spec: dict, T_world_obj: np.ndarray, eye, n: int = 150) -> float:
    """Share of rays from ``eye`` (3,) to points on the object at ``T_world_obj`` that hit it first (world m)."""
    import mujoco

    from tasks.sim.objects import sample_surface_points

    m = build_world(spec, T_world_obj, free_object=False)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    P = sample_surface_points(get_object(spec["object"]["id"]), n, np.random.default_rng(0))
    P = P @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]
    body, gid, eye = m.body(OBJECT_BODY).id, np.zeros(1, np.int32), np.asarray(eye, float)
    hits = 0
    for p in P:
        v = p - eye
        if mujoco.mj_ray(m, d, eye, v / np.linalg.norm(v), None, 1, -1, gid) >= 0 and gid[0] >= 0:
            hits += int(m.geom_bodyid[gid[0]] == body)
    return hits / len(P)


def _similar_kinds(sc: dict, rgb) -> set[str]:
    """Kinds (box, can, jar, vase) of the named references and stack boxes coloured like ``rgb``: a
    distractor of such a kind would make the instruction's reference ambiguous."""
    mats = {m["name"]: m for m in sc["materials"]}
    out = set()
    for b in sc["bodies"]:
        if b["kind"] in ("ref", "stack") and not b["name"].startswith(("clutter", "distractor")):
            g = b["geoms"][0]
            col = scn.material_rgb(mats[g["material"]]) if g.get("material") else g["rgba"][:3]
            if np.linalg.norm(np.subtract(col, rgb)) < 0.35:
                out.add("box" if b["kind"] == "stack" else b["label"].split()[-1])
    return out


FAR_MIN_GAIN_M = 0.3
"""A far scene camera is at least this much farther from the goal than the default one, metres (shelf
views, already 2.2-2.4 m from their goals, seldom can be within ``far_distance_m``)."""


def _task_variant(rng, tk: dict, spec: dict, obj, robot, variety) -> None:
    """Realise ``tk["variant"]``'s far camera and distractor (in ``spec["scene"]``); unrealisable parts become
    False. Either must keep at least 80% of the goal object's visibility from the scene camera."""
    from tasks.bench.feasibility import AMClearance

    v, sc = tk["variant"], spec["scene"]
    T_goal = tk["T_world_obj_goal"]
    c = T_goal[:3, :3] @ obj.true_centroid_obj() + T_goal[:3, 3]
    if v["far"]:
        v["far"] = False
        vis0 = visible_fraction(spec, T_goal, tk["T_world_cam_scene"][:3, 3])
        T = tk["T_world_cam_scene"]
        z, w = T[:3, 2], T[:3, 3] - c
        lo, hi = max(variety.far_distance_m[0], float(np.linalg.norm(w)) + FAR_MIN_GAIN_M), variety.far_distance_m[1]
        for _ in range(4 if lo < hi else 0):  # back off along the optical axis: the goal moves to the centre
            dist = float(rng.uniform(lo, hi))
            zw, disc = float(z @ w), float((z @ w) ** 2 - w @ w + dist ** 2)
            s = zw + np.sqrt(max(disc, 0.0))
            if s > 0 and visible_fraction(spec, T_goal, T[:3, 3] - s * z) >= 0.8 * vis0:
                tk["T_world_cam_scene"] = make_T(T[:3, :3], T[:3, 3] - s * z)
                v["far"] = True
                break
    if v["colour_distractor"]:
        sup = tk["support"] if tk["support"] in ("table",) or tk["support"].startswith("shelf") else "table"
        rgb = object_colour(obj)
        kinds = [k for k in ("box", "jar", "can") if k not in _similar_kinds(sc, rgb)]
        T_obj_ee, eye = inv_T(tk["T_world_obj_view"]) @ tk["T_world_ee_grasp"], tk["T_world_cam_scene"][:3, 3]
        vis1 = visible_fraction(spec, T_goal, eye)

        def reject(b) -> bool:  # b is in the scene: it must not block the AM, the goal, the start or the view
            am = AMClearance(spec, robot, T_obj_ee, obj.true_centroid_obj(), frame_clearance_m=SHELF_REACH_CLEARANCE_M)
            return (any("|distractor/" in p for p in am.blocked(T_goal)) or not contacts_ok(spec, T_goal)
                    or not contacts_ok(spec, tk["T_world_obj_start"], allow_touch=False)
                    or visible_fraction(spec, T_goal, eye) < 0.8 * vis1)

        near = (*T_goal[:2, 3], object_radius(obj) + 0.06, object_radius(obj) + 0.35)
        b = scn.add_distractor(rng, sc, sup, rgb, near, kinds, tries=40, reject=reject,
                           max_h=sc["supports"][sup].get("clearance", 1.0) - 0.04) if kinds else None
        v["colour_distractor"] = b is not None
