"""How well ``check_goal`` sorts the simulated editor's goal images (issue #25's acceptance; not a test).

Run ``python -m tasks.bench.foresight_check DATASET [DATASET ...] [--max-tasks N]`` on generated benchmarks.
Every candidate goal image of every task (not only the first) is registered (``register_goal``), segmented
with the weight-free segmentation and checked (``check_goal``), and the verdict compared with what the image
shows (``tasks.bench.scoring.foresight_outcome``, the scorers' side: ``ground_truth`` and ``sim/record.json``).
Per dataset: hallucinations caught by kind (added / removed / moved), wrong placements caught by kind
(wrong_region, wrong_orientation, and the editor's jitter out of the region), good images (success) wrongly
rejected, registration failures, and the rejection reasons' counts. For a good image rejected, the table
also says how often the goal mask ``segment_goal`` found missed the true object (IoU < 0.3 with the
benchmark's true goal mask): there the image is fine but the pipeline would have placed by the wrong region.
``--json`` writes one row per candidate; ``--set FIELD=VALUE`` overrides a ``GoalCheckConfig`` field.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

__all__ = ["check_candidates", "summarise", "print_summary", "main"]

WRONG_MASK_IOU = 0.3
"""A goal mask with less IoU than this with the true goal mask is on the wrong region."""


def _kind(outcome: str, rec: dict) -> str:
    if outcome == "hallucination":
        return rec.get("hallucination", {}).get("kind", "?")
    if outcome == "incorrect_placement":
        # A success the editor's jitter moved out of the goal region has no ``incorrect`` record.
        return rec.get("incorrect", {}).get("kind", "jitter_out_of_region")
    return "success"


def _reason_key(reason: str) -> str:
    """The reason's kind, without its numbers: the text before the first colon."""
    key = reason.split(":", 1)[0]
    return key + (" (goal mask on a recoloured surface)" if "lies on a recoloured surface" in reason else "")


def check_candidates(task_dir: Path, cfg, seg_cfg, reg_cfg) -> list[dict]:
    """One row per candidate of the benchmark task ``task_dir``: outcome, kind, verdict, reason, figures."""
    import cv2

    from artifacts.grounding import GoalImage, Masks
    from tasks.bench.scoring import foresight_outcome, load_ground_truth, load_record
    from tasks.errors import RegistrationFailed, SegmentationFailed
    from tasks.goal_check import check_goal
    from tasks.load_task import load_task
    from tasks.register_goal import register_goal
    from tasks.segment_goal import expected_area_m2, segment_goal
    from tasks.segment_object import segment_object_view

    task = load_task(task_dir)
    gt, record = load_ground_truth(task_dir), load_record(task_dir)
    obj_mask = segment_object_view(task, seg_cfg)[0]
    area = expected_area_m2(task, obj_mask)
    f_px = float(np.sqrt(task.K[0, 0] * task.K[1, 1]))
    rows = []
    for k, cand in enumerate(task.sim_candidates):
        outcome = foresight_outcome(gt, record, k)
        kind = _kind(outcome, record["candidates"][k])
        row = {"task": task.task_id, "candidate": k, "outcome": outcome, "kind": kind}
        goal = GoalImage(rgb=cand.image, backend="sim", prompt="", attempt=k, qa_passed=True, qa_reason="")
        try:
            reg = register_goal(goal, task, reg_cfg)
        except RegistrationFailed as e:
            rows.append({**row, "registered": False, "ok": False, "reason": f"registration failed: {e}", "figures": {}})
            continue
        masks, iou = None, None
        try:
            goal_mask = segment_goal(reg, task.object_view.rgb, obj_mask, task.scene_view.rgb, seg_cfg, area_m2=area,
                                     scene_depth=task.scene_view.depth, f_px=f_px)[0]
            masks = Masks(obj_mask=obj_mask, goal_mask=goal_mask, obj_confidence=1.0, goal_confidence=1.0,
                          method="weight-free", obj_rgb=task.object_view.rgb, goal_rgb=reg.rgb)
            true = cv2.imread(str(task_dir / "sim" / record["candidates"][k]["goal_mask"]), cv2.IMREAD_GRAYSCALE) > 0
            true = cv2.warpPerspective(true.astype(np.uint8), reg.H_scene_goal, (task.width, task.height),
                                       flags=cv2.INTER_NEAREST) > 0
            iou = float((goal_mask & true).sum() / max((goal_mask | true).sum(), 1))
        except SegmentationFailed:
            pass  # check_goal runs the segmentation again and says why
        verdict = check_goal(reg, task, cfg, seg_cfg, masks=masks)
        rows.append({**row, "registered": True, "ok": verdict.ok, "reason": verdict.reason,
                     "figures": verdict.figures, "goal_mask_iou": iou})
    return rows


def _frac(n: int, d: int) -> str:
    return f"{n}/{d}" + (f" ({100.0 * n / d:.1f} %)" if d else "")


def summarise(rows: list[dict]) -> dict:
    """Counts of one dataset's rows (``check_candidates``): per outcome and kind, caught / rejected, and reasons."""
    out: dict = {"candidates": len(rows), "by_kind": {}, "reasons": Counter()}
    for r in rows:
        key = f"{r['outcome']}/{r['kind']}"
        s = out["by_kind"].setdefault(key, {"n": 0, "registered": 0, "rejected": 0, "registration_failed": 0,
                                           "rejected_wrong_mask": 0})
        s["n"] += 1
        if not r["registered"]:
            s["registration_failed"] += 1
            continue
        s["registered"] += 1
        if not r["ok"]:
            s["rejected"] += 1
            out["reasons"][_reason_key(r["reason"])] += 1
            iou = r.get("goal_mask_iou")
            s["rejected_wrong_mask"] += int(iou is None or iou < WRONG_MASK_IOU)
    out["reasons"] = dict(out["reasons"].most_common())
    return out


def print_summary(title: str, summary: dict) -> None:
    """The fixed-width table of one dataset (the module docstring says what it holds)."""
    bk = summary["by_kind"]

    def group(outcome: str, kinds: list[str]) -> tuple[int, int, int, int]:
        ss = [bk.get(f"{outcome}/{k}", {}) for k in kinds]
        return tuple(sum(s.get(f, 0) for s in ss) for f in ("n", "registered", "rejected", "registration_failed"))

    print(f"{title}: {summary['candidates']} candidate goal images")
    for outcome, label, kinds in (("hallucination", "hallucinations caught", ["added", "removed", "moved"]),
                                  ("incorrect_placement", "wrong placements caught",
                                   ["wrong_region", "wrong_orientation", "jitter_out_of_region"])):
        n, reg, rej, rf = group(outcome, kinds)
        print(f"  {label:<34} {_frac(rej + rf, n):<18} (check {rej}/{reg} registered, registration failed {rf})")
        for k in kinds:
            n, reg, rej, rf = group(outcome, [k])
            if n:
                print(f"    {k:<32} {_frac(rej + rf, n):<18} (check {rej}/{reg}, registration failed {rf})")
    s = bk.get("success/success", {"n": 0, "registered": 0, "rejected": 0, "registration_failed": 0,
                                   "rejected_wrong_mask": 0})
    print(f"  {'good images wrongly rejected':<34} {_frac(s['rejected'], s['registered']):<18} by the check, of the "
          f"registered; {s['rejected_wrong_mask']} of them with the goal mask off the object (IoU < "
          f"{WRONG_MASK_IOU}) or none")
    print(f"    {'registration failures':<32} {_frac(s['registration_failed'], s['n'])} of the good images")
    rf = {k: v["registration_failed"] for k, v in bk.items() if v["registration_failed"]}
    listed = ", ".join(f"{k} {v}" for k, v in sorted(rf.items())) or "-"
    print(f"  registration failures, all: {sum(rf.values())} ({listed})")
    print("  rejection reasons: " + (", ".join(f"{k} {v}" for k, v in summary["reasons"].items()) or "-"))


def main(argv: list[str] | None = None) -> int:
    from tasks.bench.replay_place import parse_sets, with_overrides
    from tasks.config import PipelineConfig

    ap = argparse.ArgumentParser(prog="python -m tasks.bench.foresight_check", description=__doc__.split("\n")[0])
    ap.add_argument("datasets", nargs="+", type=Path, help="benchmark folders (aeroplace bench generate --out)")
    ap.add_argument("--max-tasks", type=int, default=None, help="only the first N tasks of each dataset")
    ap.add_argument("--json", type=Path, default=None, help="write every candidate's row here")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a goal_check field (YAML value; SECTION.FIELD another section's), repeatable")
    args = ap.parse_args(argv)
    try:
        pipe = with_overrides(PipelineConfig(), parse_sets(args.overrides, "goal_check"))
    except ValueError as e:
        ap.error(f"--set: {e}")
    cfg, seg_cfg, reg_cfg = pipe.goal_check, pipe.segment, pipe.register_goal
    all_rows = []
    for ds in args.datasets:
        index_file = ds / "dataset.json"
        if not index_file.is_file():
            print(f"error: {index_file} not found (not a generated benchmark, or not complete yet)", file=sys.stderr)
            return 2
        index = json.loads(index_file.read_text())
        ids = [t["id"] for t in index["tasks"]][: args.max_tasks]
        rows = []
        for tid in ids:
            rows += [{**r, "dataset": str(ds)} for r in check_candidates(ds / tid, cfg, seg_cfg, reg_cfg)]
        print_summary(f"{ds} ({index.get('noise', '?')}, seed {index.get('seed', '?')}, {len(ids)} tasks)",
                      summarise(rows))
        all_rows += rows
    if args.json:
        args.json.write_text(json.dumps(all_rows, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
