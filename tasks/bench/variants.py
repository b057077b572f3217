"""How a sweep did per scene variant (``ground_truth.variant``, tasks.bench.tasks_gen.draw_variant).

``python -m tasks.bench.variants RUNS_DIR DATASET_DIR`` reads the sweep's per-task result.json files
(``aeroplace sweep DATASET --runs RUNS_DIR --until place_object``) and each task's variant from the
dataset's ``dataset.json``, and prints for every variant value the rows of tasks.bench.grounding_table
(good goal images, placed, refused by stage, CPE mean / median / p95 / max, placements over 10 cm), so a
weak variant stands out.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

from tasks.bench.grounding_table import group_row, print_table

__all__ = ["by_variant", "main"]


def by_variant(results: dict[str, dict], variants: dict[str, dict]) -> list[dict]:
    """One grounding_table row per (variant key, value), named ``key=value``, over the tasks in both maps
    (task id -> result.json content / variant dict)."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for tid, v in variants.items():
        if tid in results:
            for key, val in v.items():
                groups[f"{key}={val}"].append(results[tid])
    return [group_row(name, rs) for name, rs in sorted(groups.items())]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tasks.bench.variants", description=__doc__.splitlines()[0])
    ap.add_argument("runs_dir", type=Path)
    ap.add_argument("dataset", type=Path)
    a = ap.parse_args(argv)
    variants = {t["id"]: t["variant"] for t in json.loads((a.dataset / "dataset.json").read_text())["tasks"]
                if "variant" in t}
    results = {p.parent.name: json.loads(p.read_text()) for p in a.runs_dir.glob("*/result.json")}
    if not set(results) & set(variants):
        print(f"{a.runs_dir}: no result of a task with a variant in {a.dataset}")
        return 1
    print_table(f"{a.runs_dir} by variant", by_variant(results, variants))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
