"""Where the grounding error comes from: the placement re-run with true goal inputs (a benchmark, not a test).

For each task of a sweep's runs folder (its stored artifacts up to ``place_object``), the goal mask, the
goal depth or both are replaced by the truth, rendered in the scene camera at the pose the chosen goal
image depicts (``sim/record.json``: ``T_world_obj_depicted`` and the editor's ``scale``; the editor's
scene hallucinations are left out), and ``lift_clouds`` -> ``footprint`` -> ``place_object`` are run
again with the stored configuration (the object's and the scene's clouds are the stored ones: they do
not depend on the goal). The grounding error of each variant (DESIGN.md section 7) then
splits the error between segmentation, depth and the placement model itself:

- ``pipeline``: the stored placement (reproduces ``result.json``);
- ``true_mask``: the pipeline's aligned depth inside the true mask;
- ``true_depth``: the true depth inside the pipeline's mask;
- ``true_both``: what is left is the placement model's own error (the one-sided object cloud, the
  editor's size and turn, the box/hull models) under the task's depth sensor;
- ``true_obj_mask``: ``true_both`` with the object view's true mask (``sim/obj_mask.png``) over its stored,
  sensed depth: the object-view segmentation's share;
- ``clean_object``: ``true_obj_mask`` with the object view's depth rendered again without the sensor model,
  so ``lift_clouds`` lifts the object from a perfect sensor;
- ``clean_sensor``: ``clean_object`` with the scene view's clean depth as well: the placement model's
  error with every input true. ``true_both`` less ``clean_sensor`` is what the sensor costs.

Each error is also split along the scene camera's line of sight (projected on the floor; positive:
placed farther from the camera) and across it.

``python -m tasks.bench.error_budget RUNS_DIR [--out budget.json] [--limit N]`` prints a table per
variant and class. Scorer side: it reads ``ground_truth`` and ``sim/record.json``, as scorers may.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from artifacts.geometry import inv_T
from tasks.bench.scoring import centroid_after, depicted_centroid, load_ground_truth, load_record

__all__ = ["VARIANTS", "TrueGoal", "render_true_goal", "budget_task", "summarise", "main"]

VARIANTS = ("pipeline", "true_mask", "true_depth", "true_both", "true_obj_mask", "clean_object", "clean_sensor")


@dataclasses.dataclass(frozen=True)
class TrueGoal:
    """The depicted goal as the scene camera would see it: depth (H, W) metres (0: nothing hit) and the
    object's mask (H, W) bool, on the scene image's pixel grid."""

    depth: np.ndarray
    mask: np.ndarray
    obj_depth: np.ndarray | None = None
    """(H, W) the object view's depth without the sensor model (None: not rendered)."""
    scene_depth: np.ndarray | None = None
    """(H, W) the scene view's depth without the sensor model, the object not in it."""


def render_true_goal(task_dir: Path, candidate: int, width: int, height: int) -> TrueGoal:
    """Render the task's world with the object at candidate ``candidate``'s depicted pose and size."""
    from tasks.sim.render import render_views
    from tasks.sim.world import OBJECT_BODY, build_world, load_world_spec

    rec = load_record(task_dir)["candidates"][candidate]
    spec = load_world_spec(task_dir)
    spec = dict(spec, cameras={"scene_view": spec["cameras"]["scene_view"]})
    model = build_world(spec, np.asarray(rec["T_world_obj_depicted"], float), free_object=False,
                        offscreen=(width, height), object_scale=float(rec.get("scale", 1.0)))
    view = render_views(model, ["scene_view"], width, height)["scene_view"]
    obj_geoms = np.flatnonzero(model.geom_bodyid == model.body(OBJECT_BODY).id)
    # The real views as the generator rendered them before its sensor model: the object on its stand.
    real = build_world(load_world_spec(task_dir), np.asarray(spec["T_world_obj_view"], float), free_object=False,
                       offscreen=(width, height))
    views = render_views(real, ["object_view", "scene_view"], width, height, seg=False)
    return TrueGoal(depth=view["depth"].astype(np.float32), mask=np.isin(view["geom"], obj_geoms),
                    obj_depth=views["object_view"]["depth"].astype(np.float32),
                    scene_depth=views["scene_view"]["depth"].astype(np.float32))


def _errors(T_world_motion: np.ndarray, gt, c_dep: np.ndarray, cam_xyz: np.ndarray) -> dict:
    """Grounding error (cm) of a planned motion against the depicted centroid ``c_dep`` (3,), and its split
    along / across the line of sight from ``cam_xyz`` (cm)."""
    e = 100.0 * (centroid_after(T_world_motion, gt) - c_dep)
    ray = (c_dep - cam_xyz)[:2]
    along = ray / max(np.linalg.norm(ray), 1e-12)
    across = np.array([-along[1], along[0]])
    return {"error_cm": float(np.linalg.norm(e)), "along_cm": float(e[:2] @ along), "across_cm": float(e[:2] @ across)}


def budget_task(task_dir: Path, arts: dict, config, candidate: int, truth: TrueGoal | None = None,
                variants: tuple[str, ...] = VARIANTS) -> dict:
    """Grounding errors of every variant for one task.

    Args:
        task_dir: the benchmark task folder (ground truth and sim record).
        arts: the stored artifacts by stage name: ``load_task``, ``segment``, ``align_depth``,
            ``lift_clouds``, ``place_object``.
        config: the run's ``PipelineConfig``.
        candidate: the goal image the pipeline used (``foresight.attempt``).
        truth: the rendered true goal (rendered here when None).
        variants: the variants to run (``pipeline`` always is).

    Returns:
        {variant: {"error_cm", "along_cm", "across_cm"} or {"failed": "<stage>: <reason>"}}.
    """
    from tasks.errors import AeroplaceError
    from tasks.footprint import footprint
    from tasks.lift_clouds import goal_clouds, lift_clouds
    from tasks.place_object import place_object

    task = arts["load_task"]
    gt = load_ground_truth(task_dir)
    c_dep = depicted_centroid(gt, load_record(task_dir), candidate)
    cam = task.scene_view.T_world_cam[:3, 3]
    truth = truth if truth is not None else render_true_goal(task_dir, candidate, task.width, task.height)
    pl = arts["place_object"]
    out = {"pipeline": _errors(pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip), gt, c_dep, cam)}
    masks, aligned = arts["segment"], arts["align_depth"]
    true_masks = dataclasses.replace(masks, goal_mask=truth.mask)
    true_aligned = dataclasses.replace(aligned, depth_gen=truth.depth)
    for name, m, a in (("true_mask", true_masks, aligned), ("true_depth", masks, true_aligned),
                       ("true_both", true_masks, true_aligned)):
        if name not in variants:
            continue
        stage = "lift_clouds"
        try:
            clouds = dataclasses.replace(arts["lift_clouds"], **goal_clouds(a, m, task, config.lift_clouds))
            stage = "footprint"
            fp = footprint(clouds, task, config.footprint)
            stage = "place_object"
            p = place_object(fp, clouds, task, m, config.place_object, config.grounding)
        except AeroplaceError as exc:  # a stage refusing a variant's input is a finding, not a crash
            out[name] = {"failed": f"{stage}: {type(exc).__name__}: {exc}"[:200]}
            continue
        out[name] = _errors(p.T_world_obj_goal @ inv_T(p.T_world_obj_grip), gt, c_dep, cam)
    if truth.obj_depth is None:
        return out
    import cv2

    obj_mask = cv2.imread(str(task_dir / "sim" / "obj_mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    clean_obj = dataclasses.replace(task.object_view, depth=truth.obj_depth)
    clean_scene = dataclasses.replace(task.scene_view, depth=truth.scene_depth)
    clean_masks = dataclasses.replace(true_masks, obj_mask=obj_mask)
    for name, t in (("true_obj_mask", task), ("clean_object", dataclasses.replace(task, object_view=clean_obj)),
                    ("clean_sensor", dataclasses.replace(task, object_view=clean_obj, scene_view=clean_scene))):
        if name not in variants:
            continue
        stage = "lift_clouds"
        try:
            clouds = lift_clouds(true_aligned, clean_masks, t, config.lift_clouds)
            stage = "footprint"
            fp = footprint(clouds, t, config.footprint)
            stage = "place_object"
            p = place_object(fp, clouds, t, clean_masks, config.place_object, config.grounding)
        except AeroplaceError as exc:
            out[name] = {"failed": f"{stage}: {type(exc).__name__}: {exc}"[:200]}
            continue
        out[name] = _errors(p.T_world_obj_goal @ inv_T(p.T_world_obj_grip), gt, c_dep, cam)
    return out


def _stats(v: list[float]) -> str:
    if not v:
        return "n=0"
    a = np.asarray(v)
    return f"{a.mean():.2f} / {np.median(a):.2f} / {np.percentile(a, 95):.2f}"


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt((x ** 2).mean())) if len(x) else float("nan")


def summarise(rows: list[dict]) -> str:
    """A text table: per variant and class, n, failures, error mean / median / p95 and the along /
    across split (RMS; mean along)."""
    lines = ["variant      class      n  failed  error mean / median / p95 (cm)  along RMS (mean)  across RMS"]
    classes = sorted({r["class"] for r in rows}) + ["overall"]
    for v in VARIANTS:
        for cls in classes:
            rs = [r[v] for r in rows if cls in ("overall", r["class"]) and v in r]
            ok = [r for r in rs if "error_cm" in r]
            if not rs:
                continue
            al = np.array([r["along_cm"] for r in ok])
            ac = np.array([r["across_cm"] for r in ok])
            mean_al = al.mean() if len(al) else float("nan")
            err = _stats([r["error_cm"] for r in ok])
            lines.append(f"{v:12s} {cls:9s} {len(rs):3d} {len(rs) - len(ok):6d}  {err:30s}  "
                         f"{_rms(al):5.2f} ({mean_al:+.2f})    {_rms(ac):5.2f}")
    return "\n".join(lines)


def _load_run(run_dir: Path) -> tuple[dict, dict] | None:
    """(result.json, artifacts) of a run whose goal image succeeded and which reached ``place_object``."""
    from artifacts.store import load_artifact

    try:
        result = json.loads((run_dir / "result.json").read_text())
    except (OSError, ValueError):
        return None
    if result.get("foresight_outcome") != "success" or result.get("grounding_error_cm") is None:
        return None
    stages = ("load_task", "foresight", "segment", "align_depth", "lift_clouds", "place_object")
    return result, {s: load_artifact(run_dir / s) for s in stages}


def main(argv: list[str] | None = None) -> int:
    import os

    from tasks.config import PipelineConfig

    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering, before MuJoCo is first imported

    ap = argparse.ArgumentParser(prog="python -m tasks.bench.error_budget", description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="a sweep's runs folder (one sub-folder per task)")
    ap.add_argument("--out", type=Path, help="write every task's errors here (JSON)")
    ap.add_argument("--limit", type=int, help="only the first N tasks")
    ap.add_argument("--variants", default=",".join(VARIANTS[1:]),
                    help=f"comma-separated, of {', '.join(VARIANTS[1:])} (default: all)")
    args = ap.parse_args(argv)
    if not args.runs.is_dir():
        print(f"error: {args.runs}: not a folder", file=sys.stderr)
        return 2
    variants = tuple(v.strip() for v in args.variants.split(","))
    if unknown := set(variants) - set(VARIANTS):
        print(f"error: --variants: unknown {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    rows = []
    for run_dir in sorted(p for p in args.runs.iterdir() if p.is_dir())[:args.limit]:
        loaded = _load_run(run_dir)
        if loaded is None:
            continue
        result, arts = loaded
        config = PipelineConfig.model_validate(json.loads((run_dir / "config.json").read_text()))
        row = budget_task(Path(result["task_dir"]), arts, config, arts["foresight"].attempt, variants=variants)
        rows.append({"task_id": result["task_id"], "class": result["class"], **row})
        print(result["task_id"], {k: round(v["error_cm"], 2) if "error_cm" in v else v["failed"][:40]
                                  for k, v in row.items()}, flush=True)
    if not rows:
        print(f"error: {args.runs}: no run with a successful goal image and a placement", file=sys.stderr)
        return 2
    print(summarise(rows))
    if args.out:
        tmp = args.out.with_suffix(args.out.suffix + ".tmp")
        tmp.write_text(json.dumps(rows, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
