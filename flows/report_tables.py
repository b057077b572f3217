"""The report's counting: outcome labels, Tables I-III of the paper, the failures grouped by stage.

Each table is a ``Table`` of strings, so the HTML page, ``tables.md`` and the Prefect table artifacts show
the same cells. Counts come from the sweep summary (``flows.sweep.summarise``) where a runs folder is not
at hand; with one, the chained counts of Tables II and III are made from the per-task results.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from flows.report_data import SweepData, stage_ran
from flows.stage_names import STAGE_ORDER
from flows.sweep import CLASSES

__all__ = ["GOOD", "Table", "tables", "outcome_label", "failure_groups", "pick_rows", "md_table", "md_tables",
           "cpe_counted", "ran_in_sweep", "fmt_n", "fmt_pct", "fmt_cm"]

GOOD = ("placed", "flow ok", "in goal region", "ok")
"""Outcome labels (``outcome_label``) that are not failures."""


@dataclass
class Table:
    """A table of the report: rendered as HTML, as markdown and as a Prefect table artifact."""

    key: str
    """Prefect artifact key (lowercase letters, digits, dashes)."""
    title: str
    columns: list[str]
    rows: list[list[str]]
    note: str = ""


def outcome_label(r: dict) -> str:
    """One word or two for how far a task got: ``failed at <stage>``, ``goal image: <outcome>``, ``placed`` /
    ``placement failed``, ``flow ok`` / ``flow failed``, ``in goal region`` / ``outside goal region``, ``ok``."""
    if r.get("failed_stage"):
        return f"failed at {r['failed_stage']}"
    fo = r.get("foresight_outcome")
    if fo not in (None, "success"):
        return f"goal image: {str(fo).replace('_', ' ')}"
    if r.get("placement_success") is not None:
        return "placed" if r["placement_success"] else "placement failed"
    if r.get("flow_success") is not None:
        return "flow ok" if r["flow_success"] else "flow failed"
    if r.get("placed_in_goal_region") is not None:
        return "in goal region" if r["placed_in_goal_region"] else "outside goal region"
    return "ok"


def _foresight_ok(r: dict) -> bool:
    """The goal image succeeded (or, outside the benchmark, foresight ran and nothing scores it)."""
    fo = r.get("foresight_outcome")
    return fo == "success" or (fo is None and stage_ran(r, "foresight"))


def cpe_counted(r: dict) -> bool:
    """The sweep summary's rule for CPE (flows/sweep.py): goal image succeeded or not scored, placement reached."""
    return r.get("foresight_outcome") in ("success", None) and r.get("cpe_cm") is not None


def fmt_n(x: Any) -> str:
    return "—" if x is None else str(x)


def fmt_pct(k: int | None, n: int | None) -> str:
    if k is None:
        return "not run"
    return f"{k}/{n} ({100 * k / n:.0f}%)" if n else "—"


def fmt_cm(x: float | None) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.2f}"


def _groups(data: SweepData) -> list[tuple[str, list[dict] | None, dict, int]]:
    """(label, that group's results or None, its summary block, n) per class present, then overall."""
    s, out = data.summary, []
    for c in [*CLASSES, *sorted(set(s["classes"]) - set(CLASSES))]:
        if c in s["classes"]:
            sub = [r for r in data.results if r.get("class") == c] if data.results is not None else None
            out.append((c, sub, s["classes"][c], s["classes"][c].get("n", len(sub or []))))
    out.append(("overall", data.results, s["overall"], s["n_tasks"]))
    return out


def ran_in_sweep(data: SweepData, stage: str, key: str) -> bool:
    if data.results is not None:
        return any(r.get(key) is not None for r in data.results)
    return stage in data.summary.get("timing_s", {})


def tables(data: SweepData) -> list[Table]:
    """Tables I, II and III of the paper for this sweep."""
    t1, t2, t3 = [], [], []
    flow_ran = ran_in_sweep(data, "refine_flow", "flow_success")
    exec_ran = ran_in_sweep(data, "execute", "placement_success")
    for label, rs, b, n in _groups(data):
        name = f"{label} ({n})"
        se, ip, ha = b["foresight_success"], b["incorrect_placement"], b["hallucination"]
        backend = lat = "—"
        if rs is not None:
            backs = sorted({str(r["_backend"]) for r in rs if r.get("_backend")})
            backend = ", ".join(backs) or "—"
            la = [float(r["_latency_s"]) for r in rs if r.get("_latency_s") is not None]
            lat = f"{np.mean(la):.2f} / {np.percentile(la, 95):.2f}" if la else "—"
        t1.append([name, fmt_pct(se, n), fmt_pct(ip, n), fmt_pct(ha, n), str(n - se - ip - ha), backend, lat])
        if rs is not None:
            fs = [r for r in rs if _foresight_ok(r)]
            n_fs = len(fs)
            flow = sum(1 for r in fs if r.get("flow_success")) if flow_ran else None
            cpe_n = sum(1 for r in rs if cpe_counted(r))
            placed = sum(1 for r in fs if r.get("flow_success") and r.get("placement_success")) if exec_ran else None
        else:
            n_fs, cpe_n = se, None
            flow = b["flow_success"] if flow_ran else None
            placed = b["placement_success"]
        region = b["placed_in_goal_region"]
        t2.append([f"{label} ({n_fs})", fmt_pct(flow, n_fs), fmt_cm(b["cpe_cm_mean"]), fmt_cm(b["cpe_cm_median"]),
                   fmt_cm(b["cpe_cm_p95"]), "—" if cpe_n is None else str(cpe_n),
                   fmt_pct(region, cpe_n) if cpe_n is not None else str(region), fmt_cm(b["grounding_error_cm_mean"])])
        t3.append([name, fmt_pct(se, n), fmt_pct(flow, n_fs), fmt_pct(placed, n)])
    return [
        Table("table-i-foresight", "Table I. Visual foresight outcomes per class",
              ["scenario (n)", "success ↑", "incorrect placement ↓", "hallucination ↓", "not scored",
               "backend", "latency mean / p95 (s)"], t1,
              "Counts over all tasks. Not scored: the task failed before a goal image was made, or it is not a "
              "benchmark task. Latency: the editor's request time (0 for the file and sim backends)."),
        Table("table-ii-flow", "Table II. Object flow success and centroid pose error (CPE) per class",
              ["scenario (foresight successes)", "flow success ↑", "CPE mean (cm) ↓", "CPE median (cm)",
               "CPE p95 (cm)", "CPE n", "placed in goal region", "grounding error mean (cm)"], t2,
              "Flow success over the tasks whose goal image succeeded (collision-free against the true scene and "
              "ending in the goal region). CPE over the tasks whose goal image succeeded and that reached the "
              "placement: a failure never improves it."),
        Table("table-iii-end-to-end", "Table III. Foresight, flow and placement per class (chained, as the paper)",
              ["scenario (n)", "image gen success", "flow extraction success (of image successes)",
               "placement success (end to end, of n)"], t3,
              "A task counts at a step only if it passed the steps before it. Placement: executed in MuJoCo, "
              "released within 5 cm of the goal, no collision, at rest 2 s after release."),
    ]


def failure_groups(results: list[dict]) -> list[tuple[str, list[tuple[str, str, str]]]]:
    """[(stage heading, [(task id, class, one-line reason)])] in stage order: stage failures, then the scored
    failures of a task that ran (a wrong goal image, a flow or a placement that failed, a placement outside the
    goal region)."""
    groups: dict[str, list] = {}

    def add(key: str, r: dict, reason: str) -> None:
        groups.setdefault(key, []).append((r.get("task_id", "?"), r.get("class") or "—",
                                           (reason or "").splitlines()[0] if reason else ""))

    for r in results:
        label = outcome_label(r)
        if r.get("failed_stage"):
            add(r["failed_stage"], r, r.get("error", ""))
        elif label.startswith("goal image"):
            what = {"incorrect_placement": "the object at a wrong position or orientation",
                    "hallucination": "the scene altered (objects added, removed or moved)"}
            fo = r["foresight_outcome"]
            add("foresight|scored", r, f"the goal image shows {what.get(fo, fo)}")
        elif label == "flow failed":
            add("refine_flow|scored", r, r.get("flow_reason", ""))
        elif label == "placement failed":
            add("execute|scored", r, r.get("placement_reason", ""))
        elif label == "outside goal region":
            add("place_object|scored", r, f"placement outside the goal region, CPE {fmt_cm(r.get('cpe_cm'))} cm")
    order = [*STAGE_ORDER, "orchestration"]
    keys = sorted(groups, key=lambda k: (order.index(k.split("|")[0]) if k.split("|")[0] in order else len(order),
                                         k.endswith("|scored"), k))
    return [(k.replace("|scored", " (scored, the stage ran)"), groups[k]) for k in keys]


def _stage_index(r: dict) -> int:
    s = r.get("failed_stage")
    return STAGE_ORDER.index(s) if s in STAGE_ORDER else len(STAGE_ORDER)


def pick_rows(results: list[dict], n: int) -> list[dict]:
    """The failures first (in stage order), then the worst CPEs; at most ``n``."""
    bad = sorted((r for r in results if outcome_label(r) not in GOOD),
                 key=lambda r: (_stage_index(r), -(r.get("cpe_cm") or 0.0)))
    rest = sorted((r for r in results if outcome_label(r) in GOOD), key=lambda r: -(r.get("cpe_cm") or -1.0))
    return (bad + rest)[:max(n, 0)]


def md_table(t: Table) -> str:
    lines = [f"### {t.title}", "", "| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(row) + " |" for row in t.rows]
    return "\n".join(lines + (["", f"_{t.note}_"] if t.note else []))


def md_tables(ts: list[Table]) -> str:
    """``ts`` as markdown, one after the other (``tables.md`` and the Prefect markdown artifact)."""
    return "\n\n".join(md_table(t) for t in ts)
