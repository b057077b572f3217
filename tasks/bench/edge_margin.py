"""Flow success against how near the goal region's edge the goal image put the object (a benchmark).

``python -m tasks.bench.edge_margin RUNS_DIR``

For each task of a sweep whose goal image succeeded, the depicted rest pose's centroid (what the image
shows; ``scoring.depicted_centroid``) is measured against the task's goal region: its distance inside the
nearest edge (``regions.region_margin``). A placement within the pipeline's grounding error of the
depicted pose then leaves the region about half the time when that margin is under the error, so the
table below tells a near-edge miss from a gross one. The margin is also given in scene-camera pixels
(``margin_px``): a placement grounded in that image cannot resolve an edge less than a pixel away.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["margins", "margin_px", "main"]

BINS_M = (0.005, 0.01, 0.02)


def margin_px(c_world: np.ndarray, margin_m: float, K: np.ndarray, T_world_cam: np.ndarray) -> float:
    """``margin_m`` at the world point ``c_world`` (3,) in pixels of the camera (K (3, 3), ``T_world_cam``
    (4, 4), OpenCV axes): the length a segment that long, facing the camera there, spans in the image."""
    from artifacts.geometry import inv_T, transform_points

    z = float(transform_points(inv_T(T_world_cam), np.asarray(c_world, float)[None])[0, 2])
    return float(margin_m * 0.5 * (K[0, 0] + K[1, 1]) / z)


def margins(runs: Path) -> list[dict]:
    """Per good-image task: ``task``, ``depicted_margin_m``, ``depicted_margin_px`` (``margin_px`` in the
    scene camera), ``true_margin_m``, ``flow_success``."""
    from artifacts.store import load_artifact
    from tasks.bench import scoring
    from tasks.bench.regions import region_margin

    rows = []
    for f in sorted(Path(runs).glob("*/result.json")):
        r = json.loads(f.read_text())
        if r.get("foresight_outcome") != "success":
            continue
        gt = scoring.load_ground_truth(r["task_dir"])
        record = scoring.load_record(r["task_dir"])
        attempt = json.loads((f.parent / "foresight" / "artifact.json").read_text())["fields"]["attempt"]
        c = scoring.depicted_centroid(gt, record, attempt)
        m = region_margin(c[:2], gt.goal_region)
        task = load_artifact(f.parent / "load_task")
        rows.append({"task": r["task_id"], "flow_success": bool(r.get("flow_success")), "depicted_margin_m": m,
                     "depicted_margin_px": margin_px(c, m, task.K, task.scene_view.T_world_cam),
                     "true_margin_m": region_margin(gt.c_goal_world[:2], gt.goal_region)})
    return rows


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not Path(args[0]).is_dir():
        print(f"error: {args[0] if args else 'RUNS_DIR'}: not a folder (usage: python -m tasks.bench.edge_margin "
              "RUNS_DIR)", file=sys.stderr)
        return 2
    rows = margins(Path(args[0]))
    if not rows:
        print(f"error: {args[0]}: no task there has a scored good goal image", file=sys.stderr)
        return 2
    m = np.array([r["depicted_margin_m"] for r in rows])
    ok = np.array([r["flow_success"] for r in rows])
    edges = (-np.inf, *BINS_M, np.inf)
    print(f"{len(rows)} tasks whose goal image succeeded; flow success by the depicted pose's margin inside its region")
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (m >= lo) & (m < hi)
        label = f"< {100 * hi:.1f} cm" if lo == -np.inf else f">= {100 * lo:.1f} cm" if hi == np.inf \
            else f"{100 * lo:.1f}-{100 * hi:.1f} cm"
        print(f"  {label:>12}: {int(sel.sum()):3d} tasks, {int(ok[sel].sum()):3d} flow successes")
    sub = np.array([r["depicted_margin_px"] for r in rows]) < 1.0
    print(f"  within one scene-camera pixel of the edge: {int(sub.sum())} tasks, {int(ok[sub].sum())} flow successes")
    for r in rows:
        if not r["flow_success"]:
            print(f"  failed {r['task']}: depicted {100 * r['depicted_margin_m']:.2f} cm "
                  f"({r['depicted_margin_px']:.2f} px), "
                  f"true goal {100 * r['true_margin_m']:.2f} cm inside")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
