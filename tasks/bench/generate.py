"""Write the synthetic benchmark: one task folder per task, ``dataset.json`` and ``contact_sheet.png``.

Per task (DESIGN.md section 5): ``task.yaml`` (with ``ground_truth``), ``obj_rgb.png``,
``obj_depth.png``, ``scene_rgb.png``, ``scene_depth.png`` (16-bit, mm) and ``sim/``: the simulated
editor's candidate goal images ``goal_<k>.png`` with their simulated monocular depth ``depth_<k>.npy``,
``candidates.json``, ``record.json`` (scorers only), ``world.json`` (to rebuild the true world with
``tasks.sim.world.build_world``) and the masks ``obj_mask.png`` / ``goal_mask_<k>.png`` (scorers only).

Output is byte-identical for the same seed: every draw comes from per-task generators, PNGs use a
fixed encoder setting, JSON/YAML are written with sorted keys and no timestamps. Each task is
written to a temporary folder and renamed into place when complete.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from artifacts.geometry import make_T, rotation_about_axis
from tasks.bench.profiles import NoiseProfile, load_profile
from tasks.bench.regions import in_shape, sample_in_shape
from tasks.bench.tasks_gen import FOVY_DEG, apply_scene_variant, draw_variant, object_radius, plan_tasks, sample_task
from tasks.sim.objects import get_object, object_ids, sample_surface_points
from tasks.sim.render import K_from_fovy, apply_sensor, depth_png_bytes, png_bytes, render_views
from tasks.sim.scenes import N_SCENES, N_TABLE_SCENES, footprints_on, make_scene
from tasks.sim.sensor import expose
from tasks.sim.world import OBJECT_BODY, build_world

__all__ = ["generate_benchmark", "write_task", "DEPTH_SCALE"]

DEPTH_SCALE = 0.001


def _L(T) -> list:
    return np.asarray(T, dtype=np.float64).round(9).tolist()


def _specular_px(model, spec: dict, geom: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose geom is marked specular in the spec."""
    flags = np.zeros(model.ngeom + 1, bool)
    bodies = {b["name"]: b for b in spec["scene"]["bodies"]}
    obj = get_object(spec["object"]["id"])
    for i in range(model.ngeom):
        name = model.geom(i).name
        if "/" not in name:
            continue
        body, k = name.rsplit("/", 1)
        if body == OBJECT_BODY:
            flags[i] = obj.geoms[int(k)].specular
        elif body in bodies:
            flags[i] = bool(bodies[body]["geoms"][int(k)].get("specular"))
    return flags[np.where(geom >= 0, geom, model.ngeom)]


def _object_mask(model, geom: np.ndarray, body: str = OBJECT_BODY) -> np.ndarray:
    ids = [i for i in range(model.ngeom) if model.geom(i).name.startswith(body + "/")]
    return np.isin(geom, ids)


def _lying_pose(rng, obj, T_goal, z):
    """The object on its side or upside down near the goal, resting on height ``z`` (wrong orientation)."""
    ax = np.array([1.0, 0, 0]) if rng.random() < 0.5 else np.array([0, 1.0, 0])
    ang = float(rng.choice([np.pi / 2, -np.pi / 2, np.pi]))
    R = T_goal[:3, :3] @ rotation_about_axis(ax, ang)
    P = sample_surface_points(obj, 400, np.random.default_rng(0)) @ R.T
    return make_T(R, [T_goal[0, 3], T_goal[1, 3], z - P[:, 2].min()])


def _draw_candidate(rng, tk: dict, sc: dict, es) -> tuple[dict, dict]:
    """Editor scene errors for one candidate: (world_xml kwargs, record)."""
    obj = get_object(tk["object"])
    sup = sc["supports"][tk["support"]]
    u = rng.random()
    outcome = ("incorrect_placement" if u < es.incorrect_placement_rate else
               "hallucination" if u < es.incorrect_placement_rate + es.hallucination_rate else "success")
    scale = float(rng.uniform(1 - es.object_scale_error, 1 + es.object_scale_error))
    r, a = es.placement_jitter_m * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
    jit = np.array([r * np.cos(a), r * np.sin(a)])
    yaw = float(rng.uniform(-es.yaw_jitter_deg, es.yaw_jitter_deg))
    T = tk["T_world_obj_goal"].copy()
    T[:3, :3] = rotation_about_axis(np.array([0, 0, 1.0]), np.deg2rad(yaw)) @ T[:3, :3]
    T[:2, 3] += jit
    rec = {"outcome": outcome, "scale": scale, "jitter_xy_m": jit.tolist(), "yaw_jitter_deg": yaw}
    kw: dict = {"hidden": (), "moved": {}, "extra_objects": []}
    movable = [b for b in sc["bodies"] if b["kind"] in ("ref", "stack", "tray", "mat")]
    if outcome == "incorrect_placement":
        if rng.random() < 0.5:  # wrong region: somewhere on the support (or the table) outside the goal region
            target = tk["support"] if tk["support"] != "stack_top" else "table"
            s = sc["supports"][target]
            x0, x1, y0, y1 = s["rect"]
            rr = object_radius(obj)
            lo, hi = np.array([x0 + rr, y0 + rr]), np.array([x1 - rr, y1 - rr])
            narrow = hi < lo  # a support too shallow for the object that way: its middle line
            lo[narrow] = hi[narrow] = np.array([(x0 + x1) / 2, (y0 + y1) / 2])[narrow]
            for _ in range(200):
                xy = rng.uniform(lo, hi) if x1 - x0 > 2 * rr else np.array([(x0 + x1) / 2, (y0 + y1) / 2])
                far = np.linalg.norm(xy - tk["T_world_obj_goal"][:2, 3]) > 0.15
                if far and not in_shape(xy, tk["goal_region"]["shape"]) and all(
                        np.hypot(*(xy - f[:2])) > rr + f[2] for f in footprints_on(sc, target)):
                    break
            T[:2, 3], T[2, 3] = xy, s["z"]
            rec["incorrect"] = {"kind": "wrong_region", "support": target}
        else:
            T = _lying_pose(rng, obj, T, sup["z"])
            rec["incorrect"] = {"kind": "wrong_orientation"}
    elif outcome == "hallucination":
        mode = str(rng.choice(["added", "removed", "moved"])) if movable else "added"
        if mode == "added":
            oid = str(rng.choice([o for o in object_ids() if o != obj.id]))
            s = sc["supports"]["table" if "table" in sc["supports"] else tk["support"]]
            xy = sample_in_shape(rng, {"type": "polygon", "xy": [
                [s["rect"][0] + .1, s["rect"][2] + .1], [s["rect"][1] - .1, s["rect"][2] + .1],
                [s["rect"][1] - .1, s["rect"][3] - .1], [s["rect"][0] + .1, s["rect"][3] - .1]]})[0]
            Te = make_T(rotation_about_axis(np.array([0, 0, 1.0]), rng.uniform(-np.pi, np.pi)), [xy[0], xy[1], s["z"]])
            kw["extra_objects"] = [(oid, Te)]
            rec["hallucination"] = {"kind": "added", "object": oid, "T_world_obj": _L(Te)}
        else:
            b = movable[int(rng.integers(len(movable)))]
            if mode == "removed":
                kw["hidden"] = (b["name"],)
                rec["hallucination"] = {"kind": "removed", "body": b["name"]}
            else:
                a2, d = rng.uniform(0, 2 * np.pi), rng.uniform(0.08, 0.2)
                kw["moved"] = {b["name"]: (float(d * np.cos(a2)), float(d * np.sin(a2)))}
                rec["hallucination"] = {"kind": "moved", "body": b["name"], "offset_xy_m": list(kw["moved"][b["name"]])}
    changes = {}
    for b in movable:
        if rng.random() < es.texture_change_rate:
            changes[b["name"]] = [float(v) for v in rng.uniform(0.2, 1.0, 3)] + [1.0]
    kw["rgba_overrides"] = changes
    rec["texture_changes"] = changes
    kw["object_scale"] = scale
    rec["T_world_obj_depicted"] = _L(T)  # the real object resting where the image shows it (scaled about its origin)
    return {"object_pose": T, **kw}, rec


def write_task(out_root: Path, seed: int, plan: dict, profile: NoiseProfile, width: int, height: int,
               robot: str = "tarot650") -> dict | None:
    """Sample, render and write one task folder atomically; returns its dataset entry (None if infeasible)."""
    import cv2

    from tasks.bench.editor_image import apply_image_errors
    from tasks.bench.mono_depth import simulate_mono_depth

    kind_lo, kind_hi = (N_TABLE_SCENES, N_SCENES) if plan["class"] == "shelf" else (0, N_TABLE_SCENES)
    variant = draw_variant(seed, plan["index"], profile.variety)
    for attempt in range(kind_hi - kind_lo):  # an infeasible pairing moves on to the next scene of its kind
        p = dict(plan, scene=kind_lo + (plan["scene"] - kind_lo + attempt) % (kind_hi - kind_lo))
        sc = make_scene(seed, p["scene"])
        apply_scene_variant(seed, p, sc, variant)
        tk = sample_task(seed, p, sc, robot_name=robot, look=variant, variety=profile.variety)
        if tk is not None:
            break
    else:
        return None
    rng = np.random.default_rng([int(seed), 2, int(plan["index"])])
    K = K_from_fovy(FOVY_DEG, width, height)
    cams = {"object_view": {"T_world_cam": _L(tk["T_world_cam_obj"]), "fovy_deg": FOVY_DEG},
            "scene_view": {"T_world_cam": _L(tk["T_world_cam_scene"]), "fovy_deg": FOVY_DEG}}
    spec = {"version": 1, "scene": sc, "object": {"id": tk["object"]}, "T_world_obj_goal": _L(tk["T_world_obj_goal"]),
            "T_world_obj_view": _L(tk["T_world_obj_view"]), "T_world_obj_start": _L(tk["T_world_obj_start"]),
            "cameras": cams}
    files: dict[str, bytes] = {}
    # One model for both real views: the object stands on the stand, out of the scene camera's field.
    m = build_world(spec, tk["T_world_obj_view"], free_object=False, offscreen=(width, height))
    views = render_views(m, ["object_view", "scene_view"], width, height)
    sensor_rec = {}
    for cam, stem in (("object_view", "obj"), ("scene_view", "scene")):
        v = views[cam]
        rgb, depth, info = apply_sensor(v["rgb"], v["depth"], _specular_px(m, spec, v["geom"]), profile.sensor, rng, K)
        files[f"{stem}_rgb.png"], files[f"{stem}_depth.png"] = png_bytes(rgb), depth_png_bytes(depth, DEPTH_SCALE)
        sensor_rec[cam] = info
    files["sim/obj_mask.png"] = png_bytes(_object_mask(m, views["object_view"]["geom"]).astype(np.uint8) * 255)

    cands, records = [], []
    for k in range(profile.n_candidates):
        crng = np.random.default_rng([int(seed), 3, int(plan["index"]), k])
        kw, rec = _draw_candidate(crng, tk, sc, profile.editor_scene)
        mk = build_world(dict(spec, cameras={"scene_view": cams["scene_view"]}), free_object=False,
                         offscreen=(width, height), **kw)
        g = render_views(mk, ["scene_view"], width, height)["scene_view"]
        mask = _object_mask(mk, g["geom"])
        # The editor edits the photo the camera took: with its exposure.
        img, H, iinfo = apply_image_errors(expose(g["rgb"], sensor_rec["scene_view"]["exposure_gain"]), mask, crng,
                                           profile.editor_image)
        hg, wg = img.shape[:2]
        dep, dinfo = simulate_mono_depth(g["depth"], H, (wg, hg), crng, profile.mono_depth)
        gmask = cv2.warpPerspective(mask.astype(np.uint8) * 255, H, (wg, hg), flags=cv2.INTER_NEAREST)
        files[f"sim/goal_{k}.png"], files[f"sim/goal_mask_{k}.png"] = png_bytes(img), png_bytes(gmask)
        import io

        buf = io.BytesIO()
        np.save(buf, dep.astype(np.float32), allow_pickle=False)
        files[f"sim/depth_{k}.npy"] = buf.getvalue()
        cands.append({"image": f"goal_{k}.png", "depth": f"depth_{k}.npy", "depth_kind": profile.mono_depth.kind})
        records.append({**rec, "image": iinfo, "depth": dinfo, "object_pixels_scene": int(mask.sum()),
                        "goal_mask": f"goal_mask_{k}.png"})
    dumps = lambda o: (json.dumps(o, indent=1, sort_keys=True, default=lambda v: v.item()) + "\n").encode()  # noqa: E731
    files["sim/candidates.json"] = dumps({"candidates": cands})
    files["sim/record.json"] = dumps({"profile": profile.name, "candidates": records, "sensor": sensor_rec})
    files["sim/world.json"] = dumps(spec)
    task_yaml = {
        "id": tk["id"], "instruction": tk["instruction"], "object": tk["object_name"], "scene": tk["scene"],
        "robot": tk["robot"], "K": _L(K), "width": width, "height": height, "depth_scale": DEPTH_SCALE,
        "object_view": {"rgb": "obj_rgb.png", "depth": "obj_depth.png",
                        "T_world_cam": cams["object_view"]["T_world_cam"]},
        "scene_view": {"rgb": "scene_rgb.png", "depth": "scene_depth.png",
                       "T_world_cam": cams["scene_view"]["T_world_cam"]},
        "gripper": {"T_world_base": _L(tk["T_world_base_start"]), "joint_angles": _L(tk["q_start"]),
                    "T_world_ee_grasp": _L(tk["T_world_ee_grasp"])},
        "ground_truth": {"class": tk["class"], "object": tk["object"], "support": tk["support"],
                         "support_label": sc["supports"][tk["support"]]["label"], "goal_region": tk["goal_region"],
                         "T_world_obj_goal": _L(tk["T_world_obj_goal"]), "T_world_obj_view": _L(tk["T_world_obj_view"]),
                         "true_centroid_obj": _L(tk["true_centroid_obj"]),
                         "T_world_obj_start": _L(tk["T_world_obj_start"]),
                         "T_world_ee_start": _L(tk["T_world_ee_start"]), "T_world_ee_grasp": _L(tk["T_world_ee_grasp"]),
                         "T_world_base_grasp": _L(tk["T_world_base_grasp"]), "q_grasp": _L(tk["q_grasp"]),
                         "scene_index": p["scene"], "variant": tk["variant"]}}
    import yaml

    # JSON round trip: numpy scalars (np.str_ from rng.choice, np.float64) become plain Python types.
    task_yaml = json.loads(json.dumps(task_yaml, default=lambda o: o.item()))
    files["task.yaml"] = yaml.safe_dump(task_yaml, sort_keys=False, default_flow_style=None, width=140).encode()
    final = Path(out_root) / tk["id"]
    tmp = Path(out_root) / f".tmp-{tk['id']}"
    shutil.rmtree(tmp, ignore_errors=True)
    for name, data in files.items():
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_bytes(data)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return {"id": tk["id"], "class": tk["class"], "object": tk["object"], "object_name": tk["object_name"],
            "scene": tk["scene"], "support": str(tk["support"]), "instruction": tk["instruction"],
            "variant": tk["variant"]}


def _scene_tile(args) -> bytes:
    seed, i, w, h = args
    import cv2

    from artifacts.geometry import look_at

    sc = make_scene(seed, i)
    cam = {"T_world_cam": _L(look_at(sc["camera"]["eye"], sc["camera"]["target"])), "fovy_deg": FOVY_DEG}
    spec = {"scene": sc, "object": {"id": "green_cube"}, "cameras": {"view": cam}}
    img = render_views(build_world(spec, include_object=False, offscreen=(w, h)), ["view"], w, h,
                       seg=False)["view"]["rgb"]
    img = np.ascontiguousarray(img)
    cv2.rectangle(img, (0, 0), (w, 22), (0, 0, 0), -1)
    cv2.putText(img, f"{sc['name']} ({sc['kind']})", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                cv2.LINE_AA)
    return img.tobytes()


def _task_job(args):
    out, seed, plan, noise, w, h, robot = args
    return write_task(Path(out), seed, plan, load_profile(noise), w, h, robot)


def generate_benchmark(out_dir, seed: int = 0, n_tasks: int = 100, noise: str = "realistic", width: int = 640,
                       height: int = 480, workers: int = 2, contact_sheet: bool = True, robot: str = "tarot650",
                       classes: list[str] | None = None) -> dict:
    """Write ``n_tasks`` task folders, ``dataset.json`` and ``contact_sheet.png`` under ``out_dir``, for the
    robot ``configs/robot/<robot>.yaml`` (its grasps, and the shelf goals it can serve). ``classes``: only
    the tasks of these classes out of the ``n_tasks`` planned (the same task ids as the whole set).

    Returns the dataset index (what ``dataset.json`` holds) plus ``seconds`` (wall time, not written).
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from tasks.robot import load_robot
    from tasks.sim.statics import check_static_margins

    # Fail before writing: a bad profile name, an unknown robot, or one that cannot hover with its payload.
    load_profile(noise)
    check_static_margins(load_robot(robot))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = [(str(out), seed, p, noise, width, height, robot) for p in plan_tasks(seed, n_tasks)
            if classes is None or p["class"] in classes]
    tiles = [(seed, i, 320, 240) for i in range(N_SCENES)] if contact_sheet else []
    if workers > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            entries = pool.map(_task_job, jobs, chunksize=1)
            imgs = pool.map(_scene_tile, tiles, chunksize=1)
    else:
        entries, imgs = [_task_job(j) for j in jobs], [_scene_tile(t) for t in tiles]
    failed = [j[2]["index"] for j, e in zip(jobs, entries) if e is None]
    if failed:
        raise RuntimeError(f"tasks {failed} could not be sampled in any scene of their kind")
    if imgs:
        import cv2

        rows = [np.concatenate([np.frombuffer(b, np.uint8).reshape(240, 320, 3) for b in imgs[r * 5:(r + 1) * 5]], 1)
                for r in range(4)]
        (out / "contact_sheet.png").write_bytes(png_bytes(np.concatenate(rows, 0)))
        del cv2
    index = {"seed": seed, "noise": noise, "robot": robot, "n_tasks": len(jobs), "width": width, "height": height,
             "tasks": entries}
    if classes is not None:  # a part of the plan: which, and of how many
        index.update(classes=sorted(classes), planned_tasks=n_tasks)
    (out / "dataset.json").write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    return {**index, "seconds": time.perf_counter() - t0}
