"""How a sweep did per scene variant (``ground_truth.variant``, tasks.bench.tasks_gen.draw_variant).

``python -m tasks.bench.variants SUMMARY_JSON DATASET_DIR [--runs RUNS]`` reads the sweep's summary
(``aeroplace sweep DATASET --summary S.json --runs RUNS --until place_object``), the per-task
``RUNS/<task>/result.json`` it wrote (the summary holds only aggregates) and each task's variant from
the dataset's ``dataset.json``, and prints per variant value: tasks, failures by stage (a wrong goal image
counts as ``foresight``, as in flows.sweep) and CPE (cm) mean / median / p95 / max over the accepted
placements (goal image a success and a CPE measured; their count in brackets), so a weak variant stands out.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

__all__ = ["per_variant", "main"]


def _failed(r: dict) -> str | None:
    return r.get("failed_stage") or ("foresight" if r.get("foresight_outcome") not in ("success", None) else None)


def per_variant(results: dict[str, dict], variants: dict[str, dict]) -> dict[tuple[str, str], dict]:
    """(variant key, value) -> {n, failures {stage: n}, cpe_cm [accepted CPEs]} over the tasks in both maps
    (task id -> result.json content / variant dict)."""
    out: dict = defaultdict(lambda: {"n": 0, "failures": defaultdict(int), "cpe_cm": []})
    for tid, v in variants.items():
        r = results.get(tid)
        if r is None:
            continue
        for key, val in v.items():
            b = out[(key, str(val))]
            b["n"] += 1
            if (stage := _failed(r)) is not None:
                b["failures"][stage] += 1
            if r.get("foresight_outcome") in ("success", None) and r.get("cpe_cm") is not None:
                b["cpe_cm"].append(float(r["cpe_cm"]))
    return dict(sorted(out.items()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tasks.bench.variants", description=__doc__.splitlines()[0])
    ap.add_argument("summary", type=Path)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--runs", type=Path, default=Path("runs"), help="the sweep's --runs folder (default: runs)")
    a = ap.parse_args(argv)
    summary = json.loads(a.summary.read_text())
    variants = {t["id"]: t["variant"] for t in json.loads((a.dataset / "dataset.json").read_text())["tasks"]
                if "variant" in t}
    results = {p.parent.name: json.loads(p.read_text()) for p in a.runs.glob("*/result.json")}
    found = len(set(results) & set(variants))
    print(f"{found} tasks with a variant and a result (summary: {summary['n_tasks']} tasks, "
          f"failures {summary['overall']['failures'] or 'none'})")
    head = f"{'variant':<18}{'value':<14}{'n':>3}  {'CPE cm mean':>11} {'median':>7} {'p95':>7} {'max':>7}"
    print(head + " (k)  failures")
    for (key, val), b in per_variant(results, variants).items():
        c = np.asarray(b["cpe_cm"])
        st = (f"{c.mean():>11.2f} {np.median(c):>7.2f} {np.percentile(c, 95):>7.2f} {c.max():>7.2f}" if len(c)
              else f"{'-':>11} {'-':>7} {'-':>7} {'-':>7}")
        fails = ", ".join(f"{s}:{n}" for s, n in sorted(b["failures"].items())) or "none"
        print(f"{key:<18}{val:<14}{b['n']:>3}  {st} ({len(c)})  {fails}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
