"""Grounding figures of sweeps, per class: what issue #27's acceptance table reports (not a test).

Run ``python -m tasks.bench.grounding_table RUNS_DIR [RUNS_DIR ...]`` on sweeps' runs folders (``aeroplace
sweep DATASET --runs RUNS_DIR --until place_object`` or later). Over the tasks whose goal image the
benchmark calls a success: how many were placed and how many refused (by stage), the CPE mean / median /
p95 / max of the placed ones, how many of those lie more than 10 cm from the depicted pose (the gross
errors a self-check must not let through), and the goal-region rate. ``--json`` writes the rows.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

__all__ = ["group_row", "rows_of", "table_rows", "print_table", "main"]

GROSS_CM = 10.0


def group_row(name: str, results: list[dict]) -> dict:
    """The table's row (a dict) over ``results`` (result.json-like dicts), named ``name``."""
    good = [r for r in results if r.get("foresight_outcome") == "success"]
    placed = [r for r in good if r.get("cpe_cm") is not None]
    refused = Counter(r.get("failed_stage") or "?" for r in good if r.get("cpe_cm") is None)
    cpe = np.array([r["cpe_cm"] for r in placed], float)
    grounding = np.array([r.get("grounding_error_cm") or np.nan for r in placed], float)

    def stat(f) -> float:
        return float(f(cpe)) if len(cpe) else float("nan")

    return {"class": name, "tasks": len(results), "good": len(good), "placed": len(placed),
            "refused": int(sum(refused.values())), "refused_by_stage": dict(refused),
            "refused_pct": 100.0 * sum(refused.values()) / max(len(good), 1),
            "cpe_mean": stat(np.mean), "cpe_median": stat(np.median),
            "cpe_p95": stat(lambda v: np.percentile(v, 95)), "cpe_max": stat(np.max),
            "gross": int(np.sum(np.where(np.isnan(grounding), cpe, grounding) > GROSS_CM)),
            "in_region": int(sum(bool(r.get("placed_in_goal_region")) for r in placed))}


def rows_of(results: list[dict]) -> list[dict]:
    """Per-class rows, then ``all``, of result.json-like dicts."""
    classes = sorted({r.get("class") or "?" for r in results})
    rows = [group_row(c, [r for r in results if (r.get("class") or "?") == c]) for c in classes]
    return rows + [group_row("all", results)]


def table_rows(runs_dir: Path) -> list[dict]:
    """``rows_of`` one runs folder's result.json files."""
    return rows_of([json.loads(p.read_text()) for p in sorted(Path(runs_dir).glob("*/result.json"))])


def print_table(title: str, rows: list[dict]) -> None:
    """The rows as the fixed-width table the module docstring describes."""
    w = max([10] + [len(r["class"]) for r in rows])
    print(f"{title}:")
    print(f"  {'class':<{w}} {'good':>4} {'placed':>6} {'refused':>11}  CPE mean / median / p95 / max (cm)  "
          f">{GROSS_CM:.0f} cm  in region  refusals by stage")
    for r in rows:
        print(f"  {r['class']:<{w}} {r['good']:>4} {r['placed']:>6} {r['refused']:>4} ({r['refused_pct']:4.1f} %)  "
              f"{r['cpe_mean']:6.2f} / {r['cpe_median']:5.2f} / {r['cpe_p95']:5.2f} / {r['cpe_max']:6.2f}      "
              f"{r['gross']:>3}  {r['in_region']:>3}/{r['placed']:<3}  "
              + ", ".join(f"{k} {v}" for k, v in sorted(r["refused_by_stage"].items())))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tasks.bench.grounding_table", description=__doc__.split("\n")[0])
    p.add_argument("runs_dirs", type=Path, nargs="+")
    p.add_argument("--json", type=Path, help="also write the rows here")
    args = p.parse_args(argv)
    out = {}
    for d in args.runs_dirs:
        out[str(d)] = rows = table_rows(d)
        print_table(str(d), rows)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
