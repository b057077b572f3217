"""The figures a placement self-check would judge, per task of a sweep, against its grounding error (not a test).

Run ``python -m tasks.bench.self_checks RUNS_DIR`` on a sweep's runs folder (``--until place_object`` or
later). For each task whose goal image the benchmark calls a success and that reached ``place_object``:
the grounding error, the placed real object's projected outline against the goal mask (IoU at the real
size; ``explained``: the share of the mask it covers; ``inside``: the share of it inside the mask), the
size the editor drew it at, the along-the-line-of-sight disagreement of the silhouette fit and the
visible alignment, and the goal mask's connected parts (the second largest over the largest). Issue
#27 asks for checks that refuse a placement the evidence does not explain; these are their inputs,
measured before any threshold is chosen.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

__all__ = ["check_figures", "main"]


def _projected(P_world, shape, K, T_world_cam, depth) -> tuple[np.ndarray, np.ndarray]:
    """(outline, hidden): the convex hull of ``P_world`` projected (H, W) bool, and the scene pixels nearer
    than the object's nearest point (which hide it in the goal image)."""
    import cv2

    from artifacts.geometry import inv_T, pixels_from_points, transform_points

    P = transform_points(inv_T(T_world_cam), P_world)
    P = P[P[:, 2] > 1e-3]
    uv, _ = pixels_from_points(P, K)
    pred = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(pred, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return pred > 0, (depth > 0) & (depth < float(P[:, 2].min()) - 0.02)


def check_figures(run_dir: Path) -> dict | None:
    """The self-check figures of one run (module docstring); None if it has no placement or a bad image."""
    import cv2

    from artifacts.store import RunStore
    from tasks.silhouette import hull_outline

    result = json.loads((run_dir / "result.json").read_text())
    if result.get("failed_stage") or result.get("foresight_outcome") != "success":
        return None
    store = RunStore(run_dir)
    pl, clouds, task = (store.load(s, verify=False) for s in ("place_object", "lift_clouds", "load_task"))
    mask = clouds.goal_mask if clouds.goal_mask is not None else store.load("segment", verify=False).goal_mask
    n = pl.support_normal if pl.support_normal is not None else np.array([0.0, 0.0, 1.0])
    view = task.scene_view
    pred, hidden = _projected(hull_outline(pl.P_obj_goal, n), mask.shape, task.K, view.T_world_cam, view.depth)
    pred &= ~hidden | mask
    both = np.count_nonzero(pred & mask)
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    areas = sorted(stats[1:, cv2.CC_STAT_AREA].tolist(), reverse=True)
    return {"task": run_dir.name, "grounding_error_cm": result.get("grounding_error_cm"),
            "iou": float(pl.silhouette_iou), "explained": both / max(np.count_nonzero(mask), 1),
            "inside": both / max(np.count_nonzero(pred), 1), "drawn_scale": float(pl.drawn_scale),
            "along_cm": 100 * float(pl.along_disagreement_m), "mask_px": int(mask.sum()),
            "second_part": areas[1] / areas[0] if len(areas) > 1 else 0.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tasks.bench.self_checks", description=__doc__.split("\n")[0])
    p.add_argument("runs_dir", type=Path)
    p.add_argument("--worst", type=int, default=10, help="rows printed, largest grounding error first")
    args = p.parse_args(argv)
    rows = [r for d in sorted(args.runs_dir.iterdir()) if (d / "result.json").is_file()
            for r in [check_figures(d)] if r is not None]
    if not rows:
        print(f"{args.runs_dir}: no placed task with a good goal image")
        return 1
    for r in sorted(rows, key=lambda r: -(r["grounding_error_cm"] or 0.0))[:args.worst]:
        print(f"{r['task']:<16} error {r['grounding_error_cm']:6.2f} cm  iou {r['iou']:.2f}  explained "
              f"{r['explained']:.2f}  inside {r['inside']:.2f}  scale {r['drawn_scale']:.2f}  along "
              f"{r['along_cm']:6.2f} cm  second part {r['second_part']:.2f}")
    print(f"{len(rows)} placed tasks with a good goal image; percentiles 0 / 5 / 50:")
    for key in ("iou", "explained", "inside", "drawn_scale", "along_cm", "second_part"):
        v = np.array([r[key] for r in rows], float)
        print(f"  {key:<12} " + " / ".join(f"{x:.3f}" for x in np.nanpercentile(v, [0, 5, 50]))
              + (f"  (|along| max {np.nanmax(np.abs(v)):.2f})" if key == "along_cm" else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
