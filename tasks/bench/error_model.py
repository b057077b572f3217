"""The position estimators' errors along and across the line of sight, per sweep (not a test).

Run ``python -m tasks.bench.error_model RUNS_DIR [RUNS_DIR ...]`` on sweeps' runs folders (``--until
place_object`` or later, place_object version 21 or later: its ``Placement.estimates``). For each placed
task with a good goal image, the placement's error against the depicted pose is split along the scene
camera's line of sight (projected on the support) and across it; each estimator's error is that plus its
offset from the placement (``Placement.estimates``). Printed per estimator: the robust spread (1.4826 x
median absolute deviation) and the RMS, per metre of camera distance too (errors that grow with the
distance), and how the estimators' errors correlate. An error model with these spreads is what a single
weighted estimate of the position needs (issue #27, point 2).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

__all__ = ["estimator_errors", "main"]


def estimator_errors(run_dir: Path) -> dict | None:
    """{estimate name: signed error, m} of one run, plus ``distance_m``; None without a fit or a truth."""
    from artifacts.geometry import inv_T
    from artifacts.store import RunStore
    from tasks.bench import scoring

    result = json.loads((run_dir / "result.json").read_text())
    if result.get("cpe_cm") is None or result.get("foresight_outcome") != "success":
        return None
    store = RunStore(run_dir)
    pl = store.load("place_object", verify=False)
    if not pl.estimates:
        return None
    task_dir = Path(result["task_dir"])
    gt, record = scoring.load_ground_truth(task_dir), scoring.load_record(task_dir)
    attempt = store.load("foresight", verify=False).attempt
    motion = pl.T_world_obj_goal @ inv_T(pl.T_world_obj_grip)
    e = scoring.centroid_after(motion, gt) - scoring.depicted_centroid(gt, record, attempt)
    cam = store.load("load_task", verify=False).scene_view.T_world_cam[:3, 3]
    n = pl.support_normal
    ray = pl.T_world_obj_goal[:3, 3] - cam
    r = ray - (ray @ n) * n
    r /= np.linalg.norm(r)
    across = np.cross(n, r)
    out = {"task": run_dir.name, "distance_m": float(np.linalg.norm(ray)),
           "final_along_m": float(e @ r), "final_across_m": float(e @ across)}
    for key, v in pl.estimates.items():
        axis = "along" if key.endswith("_along_m") else "across"
        out[key] = out[f"final_{axis}_m"] + v
    return out


def _spread(v: np.ndarray) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return 1.4826 * float(np.median(np.abs(v - np.median(v)))), float(np.sqrt(np.mean(v ** 2)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tasks.bench.error_model", description=__doc__.split("\n")[0])
    p.add_argument("runs_dirs", type=Path, nargs="+")
    args = p.parse_args(argv)
    for d in args.runs_dirs:
        rows = [r for q in sorted(d.iterdir()) if (q / "result.json").is_file() for r in [estimator_errors(q)] if r]
        if not rows:
            print(f"{d}: no placed task with estimates")
            continue
        keys = sorted({k for r in rows for k in r if k.endswith("_m") and k != "distance_m"})
        dist = np.array([r["distance_m"] for r in rows])
        print(f"{d}: {len(rows)} placements, camera distance {dist.min():.2f}-{dist.max():.2f} m")
        print(f"  {'estimate':<22} {'n':>4} {'median':>8} {'robust sd':>10} {'rms':>8} {'sd per m':>9} (cm)")
        cols = {}
        for k in keys:
            v = np.array([r.get(k, np.nan) for r in rows], float)
            cols[k] = v
            sd, rms = _spread(v)
            sd_m, _ = _spread(v / dist)
            print(f"  {k:<22} {np.isfinite(v).sum():>4} {100 * np.nanmedian(v):8.2f} {100 * sd:10.2f} {100 * rms:8.2f} "
                  f"{100 * sd_m:9.2f}")
        along = [k for k in keys if k.endswith("_along_m")]
        ok = np.all([np.isfinite(cols[k]) for k in along], axis=0)
        if ok.sum() > 3:
            C = np.corrcoef(np.array([cols[k][ok] for k in along]))
            print("  correlation of the along errors: " + "; ".join(
                f"{a[:-8]}~{b[:-8]} {C[i, j]:.2f}" for i, a in enumerate(along) for j, b in enumerate(along) if j > i))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
