"""The report's PNGs: a CPE histogram per class and the Fig. 4 panels of one task's row.

Everything is drawn from stored arrays (``<run>/<stage>/arrays.npz``) and the execute stage's chase-camera
preview; nothing is recomputed. Images are (H, W, 3) uint8 RGB; the point clouds are (N, 3) in the world
frame, and ``K`` / ``T_world_cam`` are the scene camera's intrinsics and pose as the load_task stage stored them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from artifacts import previews as pv
from artifacts.store import atomic_write_bytes
from flows.report_data import SweepData, stage_ran
from flows.report_tables import cpe_counted
from flows.sweep import CLASSES

__all__ = ["THUMB", "CAM_SCALE", "histograms", "row_panels"]

THUMB = 180
"""Width of a Fig. 4 thumbnail on the page, pixels (the six panels of a row fit a 1400-pixel window)."""
CAM_SCALE = 2
"""Camera-image panels are stored at this multiple of THUMB (sharp outlines when opened or zoomed)."""


def _png(path: Path, img: np.ndarray) -> None:
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(np.asarray(img, np.uint8)[..., ::-1]))
    if not ok:
        raise ValueError(f"{path}: could not encode PNG")
    atomic_write_bytes(path, buf.tobytes())


def _hist_edges(values: list[float]) -> np.ndarray:
    top = float(np.percentile(values, 95)) if values else 5.0
    width = 1.0 if top <= 12 else 2.0 if top <= 24 else 5.0
    n = int(np.clip(np.ceil(max(top, 4.0) / width) + 1, 5, 13))
    return np.arange(n + 1) * width  # the last bin holds everything above its left edge


def histograms(data: SweepData, img_dir: Path) -> list[tuple[str, str]]:
    """A CPE histogram PNG per class and overall (the tasks counted in Table II's CPE); [(label, file name)]."""
    if data.results is None:
        return []
    counted = [r for r in data.results if cpe_counted(r)]
    edges = _hist_edges([r["cpe_cm"] for r in counted])
    out = []
    for label in [*CLASSES, "overall"]:
        sub = [r["cpe_cm"] for r in counted if label == "overall" or r.get("class") == label]
        if label != "overall" and not any(r.get("class") == label for r in data.results):
            continue
        med = f", median {np.median(sub):.1f} cm" if sub else ""
        img = pv.histogram(sub, edges, f"{label}: n={len(sub)}{med}", "CPE (cm)", (262, 170), pv.BLUE)
        name = f"cpe_hist_{label}.png"
        _png(img_dir / name, img)
        out.append((label, name))
    return out


def _arrays(r: dict, stage: str, *keys: str) -> dict[str, np.ndarray] | None:
    """Stored arrays ``keys`` of ``stage`` in ``r``'s run folder, if that stage ran in this result."""
    if not r.get("_run_dir") or not stage_ran(r, stage):
        return None
    f = Path(r["_run_dir"]) / stage / "arrays.npz"
    try:
        with np.load(f, allow_pickle=False) as z:
            got = {k: z[k] for k in keys if k in z.files}
    except (OSError, ValueError):
        return None
    return got if len(got) == len(keys) else None


def _true_goal_points(r: dict) -> np.ndarray | None:
    """(N, 3) the object's true surface at its true goal (benchmark tasks; the scorers' ground truth)."""
    try:
        from artifacts.geometry import transform_points
        from tasks.bench.scoring import load_ground_truth
        from tasks.sim.objects import get_object, sample_surface_points

        gt = load_ground_truth(r["task_dir"])
        S = sample_surface_points(get_object(gt.object), 800, np.random.default_rng(0))
        return transform_points(gt.T_world_obj_goal, S)
    except Exception:  # noqa: BLE001 - a user's task, or a moved dataset: the row just lacks the true outline
        return None


def _on_camera(rgb: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, placed, truth) -> np.ndarray:
    """``rgb`` at thumbnail width with the placed object's outline (orange) and the true goal's (green, dashed)."""
    small = pv.fit(np.asarray(rgb, np.uint8), THUMB * CAM_SCALE)
    Ks = np.asarray(K, np.float64).copy()
    Ks[:2] *= small.shape[1] / rgb.shape[1]
    if truth is not None:
        small = pv.hull_outline(small, truth, Ks, T_world_cam, pv.GREEN, 2 * CAM_SCALE - 1, dashed=True)
    if placed is not None:
        small = pv.hull_outline(small, placed, Ks, T_world_cam, pv.ORANGE, 2 * CAM_SCALE - 1)
    return small


def _around(P: np.ndarray, half: float = 0.15) -> np.ndarray:
    c = np.median(P, axis=0)
    return c + half * np.array([[-1, -1, -1], [1, 1, 1]], float)


def row_panels(r: dict, img_dir: Path) -> list[tuple[str, str | None, int, list[tuple[str, tuple]]]]:
    """The Fig. 4 panels of one task: [(title, PNG name or None when the stage was not reached, width on the
    page, legend)]."""
    tid = r.get("task_id", "task")
    lt = _arrays(r, "load_task", "K", "object_view.rgb", "scene_view.rgb", "scene_view.T_world_cam")
    seg = _arrays(r, "segment", "obj_rgb", "obj_mask", "goal_rgb", "goal_mask")
    cl = _arrays(r, "lift_clouds", "P_world", "P_obj_gen")
    fp = _arrays(r, "footprint", "P_contact")
    pl = _arrays(r, "place_object", "P_obj_goal", "P_contact")
    fl = _arrays(r, "refine_flow", "P", "Ts_world_obj", "p_seed", "P_world_preview")
    placed = pl["P_obj_goal"] if pl else None
    truth = _true_goal_points(r) if lt else None
    out: list[tuple[str, str | None, int, list]] = []

    def put(title: str, img: np.ndarray | None, legend: list, scale: int = 1) -> None:
        name, width = None, THUMB
        if img is not None:
            name, width = f"{tid}_{len(out)}.png", img.shape[1] // scale
            _png(img_dir / name, img)
        out.append((title, name, width, legend))

    outl = [("placed object", pv.ORANGE)] * (placed is not None) + \
        [("true goal (dashed)", pv.GREEN)] * (truth is not None)
    obj = None
    if seg:
        obj = pv.fit(pv.mask_outline(seg["obj_rgb"], seg["obj_mask"], pv.GREEN, 3), THUMB * CAM_SCALE)
    elif lt:
        obj = pv.fit(lt["object_view.rgb"], THUMB * CAM_SCALE)
    put("object view", obj, [("object mask", pv.GREEN)] if seg else [], CAM_SCALE)
    put("scene view", _on_camera(lt["scene_view.rgb"], lt["K"], lt["scene_view.T_world_cam"], placed, truth)
        if lt else None, outl, CAM_SCALE)
    goal, legend = None, []
    if seg and lt:
        g = pv.mask_outline(seg["goal_rgb"], seg["goal_mask"], pv.BLUE, 3, fill_alpha=0.0)
        goal, legend = _on_camera(g, lt["K"], lt["scene_view.T_world_cam"], placed, truth), \
            [("goal mask", pv.BLUE), *outl]
    else:
        fo = _arrays(r, "foresight", "rgb")
        goal = pv.fit(fo["rgb"], THUMB * CAM_SCALE) if fo else None
    put("goal image (on the scene grid)" if seg else "goal image", goal, legend, CAM_SCALE)
    size = (THUMB, int(THUMB * 0.8))
    if cl:
        layers = [(cl["P_world"], pv.GREY), (cl["P_obj_gen"], pv.BLUE)] + ([(fp["P_contact"], pv.GREEN)] if fp else [])
        put("clouds + footprint", pv.scatter_render(layers, size, frame=_around(cl["P_obj_gen"]), legend=False),
            [("scene", pv.GREY), ("goal object", pv.BLUE)] + [("footprint", pv.GREEN)] * bool(fp))
    else:
        put("clouds + footprint", None, [])
    if pl and cl:
        layers = [(cl["P_world"], pv.GREY), (pl["P_contact"], pv.GREEN), (pl["P_obj_goal"], pv.ORANGE)]
        put("placement", pv.scatter_render(layers, size, frame=_around(pl["P_obj_goal"]), legend=False),
            [("placed object", pv.ORANGE), ("footprint", pv.GREEN)])
    else:
        put("placement", None, [])
    if fl:
        views = pv.path_views(fl["P_world_preview"], [(fl["p_seed"], pv.BLUE), (fl["Ts_world_obj"][:, :3, 3], pv.RED)],
                              [(fl["P"][0], pv.PURPLE, ""), (fl["P"][-1], pv.ORANGE, "")], size=THUMB, legend=False,
                              margin_m=0.3)
        put("object flow (front, top)", views, [("seed", pv.BLUE), ("flow", pv.RED), ("object start", pv.PURPLE),
                                                ("end", pv.ORANGE)])
    else:
        put("object flow", None, [])
    chase = Path(r["_run_dir"]) / "execute" / "preview_chase_end.png" if r.get("_run_dir") else None
    if chase is not None and stage_ran(r, "execute") and chase.is_file():
        import cv2

        put("execution (end)", pv.fit(cv2.imread(str(chase))[..., ::-1], THUMB * CAM_SCALE), [], CAM_SCALE)
    return out
