"""The report's HTML: one page (``index.html``, no script, no network) of tables, figures and task rows.

``render_page`` assembles it from the sections below; the Fig. 4 rows write their PNGs into ``img_dir`` as
they are rendered (``flows.report_figures.row_panels``), and the page links them as ``img/<name>``.
"""

from __future__ import annotations

import datetime
import html
from pathlib import Path
from typing import Any

from flows.report_data import SweepData
from flows.report_figures import row_panels
from flows.report_tables import (
    GOOD,
    Table,
    failure_groups,
    fmt_cm,
    fmt_n,
    fmt_pct,
    outcome_label,
    pick_rows,
    ran_in_sweep,
)
from flows.stage_names import STAGE_ORDER
from flows.sweep import CLASSES

__all__ = ["render_page"]

_CSS = """
body{font:14px/1.35 system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;color:#1b1b1b;margin:16px 18px;
max-width:1400px}
h1{font-size:22px;margin:0 0 4px}h2{font-size:17px;margin:22px 0 6px;border-bottom:1px solid #ddd;padding-bottom:3px}
.meta{color:#555;margin:0 0 10px}.tiles{display:flex;gap:10px;flex-wrap:wrap;margin:8px 0 4px}
.tile{border:1px solid #ddd;border-radius:6px;padding:6px 12px;min-width:120px;background:#fafafa}
.tile b{display:block;font-size:20px}.tile span{color:#555;font-size:12px}
table{border-collapse:collapse;margin:4px 0}th,td{border:1px solid #d6d6d6;padding:3px 8px;text-align:right}
th{background:#eef1f6;font-weight:600;text-align:center}td:first-child,th:first-child{text-align:left}
tr.total td{font-weight:600;background:#f6f6f6}td.l{text-align:left}.note{color:#555;font-size:12px;max-width:1100px}
.ok{color:#17803d;font-weight:600}.bad{color:#c0262d;font-weight:600}
.row{border:1px solid #ddd;border-radius:6px;padding:6px 8px;margin:8px 0}.row h3{font-size:14px;margin:0 0 4px}
.panels{display:flex;gap:6px;flex-wrap:wrap;align-items:flex-start}.panel{font-size:11px;color:#444}
.panel img{display:block;border:1px solid #ccc}.missing{width:178px;height:120px;border:1px dashed #bbb;
display:flex;align-items:center;justify-content:center;color:#999}.sw{display:inline-block;width:9px;height:9px;
margin:0 3px 0 6px;border:1px solid #0003}.hists{display:flex;gap:8px;flex-wrap:wrap}
"""


def _e(s: Any) -> str:
    return html.escape(str(s))


def _html_table(t: Table, total_last: bool = True) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in t.columns)
    body = []
    for i, row in enumerate(t.rows):
        cls = ' class="total"' if total_last and i == len(t.rows) - 1 and row[0].startswith("overall") else ""
        body.append(f"<tr{cls}>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>")
    note = f'<p class="note">{_e(t.note)}</p>' if t.note else ""
    return f'<h2>{_e(t.title)}</h2><table id="{_e(t.key)}"><tr>{head}</tr>{"".join(body)}</table>{note}'



def _swatches(legend: list[tuple[str, tuple]]) -> str:
    return "".join(f'<span class="sw" style="background:rgb{tuple(c)}"></span>{_e(lab)}' for lab, c in legend)


def _outcome_html(r: dict) -> str:
    lab = outcome_label(r)
    return f'<span class="{"ok" if lab in GOOD else "bad"}">{_e(lab)}</span>'


def _tiles(data: SweepData) -> str:
    s, o = data.summary, data.summary["overall"]
    n = s["n_tasks"]
    t = [(str(n), "tasks"), (fmt_pct(o["foresight_success"], n), "goal image success"),
         (fmt_cm(o["cpe_cm_median"]) + " cm", "CPE median")]
    if ran_in_sweep(data, "refine_flow", "flow_success"):
        t.append((fmt_pct(o["flow_success"], n), "flow success (all tasks)"))
    if o.get("placement_success") is not None:
        t.append((fmt_pct(o["placement_success"], n), "placement success"))
    nf = sum(o["failures"].values())
    t.append((str(nf), "failed (" + (", ".join(f"{k} {v}" for k, v in o["failures"].items()) or "none") + ")"))
    return '<div class="tiles">' + "".join(f'<div class="tile"><b>{_e(a)}</b><span>{_e(b)}</span></div>'
                                           for a, b in t) + "</div>"


def _rows_html(data: SweepData, rows: int, img_dir: Path) -> str:
    if data.results is None:
        return "<h2>Tasks</h2><p class=note>Per-task rows need the runs folder (give it instead of the summary).</p>"
    picked = pick_rows(data.results, rows)
    parts = [f"<h2>Tasks like the paper's Fig. 4: the failures first, then the worst CPE ({len(picked)} of "
             f"{len(data.results)})</h2>"]
    for r in picked:
        scores = [f"{k} {fmt_cm(r[f])} cm" for k, f in (("CPE", "cpe_cm"), ("grounding error", "grounding_error_cm"))
                  if r.get(f) is not None]
        head = " · ".join([_e(r.get("task_id")), _e(r.get("class") or "—"), _outcome_html(r), *scores])
        why = f'<div class="note">{_e(r["failed_stage"])}: {_e(r.get("error", ""))}</div>' if r.get("failed_stage") \
            else ""
        instr = f'<div class="note">“{_e(r["_instruction"])}”</div>' if r.get("_instruction") else ""
        panels = []
        for title, name, width, legend in row_panels(r, img_dir):
            body = f'<a href="img/{_e(name)}"><img src="img/{_e(name)}" width="{width}" alt="{_e(title)}"></a>' \
                if name else f'<div class="missing">{"not reached" if r.get("failed_stage") else "not run"}</div>'
            panels.append(f'<div class="panel" style="width:{width + 2}px">{body}<div>{_e(title)}</div>'
                          f"<div>{_swatches(legend)}</div></div>")
        parts.append(f'<div class="row"><h3>{head}</h3>{instr}{why}<div class="panels">{"".join(panels)}</div></div>')
    return "".join(parts)


def _failures_html(data: SweepData) -> str:
    if data.results is None:
        o = data.summary["overall"]["failures"]
        body = "".join(f"<tr><td>{_e(k)}</td><td>{v}</td></tr>" for k, v in o.items()) or "<tr><td>none</td></tr>"
        return f"<h2>Failures by stage</h2><table><tr><th>stage</th><th>tasks</th></tr>{body}</table>"
    parts = ["<h2>Failures by stage</h2>"]
    groups = failure_groups(data.results)
    if not groups:
        parts.append("<p>None.</p>")
    for stage, items in groups:
        rows = "".join(f"<tr><td>{_e(t)}</td><td class=l>{_e(c)}</td><td class=l>{_e(why)}</td></tr>"
                       for t, c, why in items)
        parts.append(f'<h3 class="stage">{_e(stage)}: {len(items)}</h3><table class="fail" data-stage="{_e(stage)}">'
                     f"<tr><th>task</th><th>class</th><th>reason</th></tr>{rows}</table>")
    return "".join(parts)


def _some(names: list[str], k: int = 12) -> str:
    return "none" if not names else ", ".join(names[:k]) + (f" … ({len(names) - k} more)" if len(names) > k else "")


def _compare_html(a: SweepData, b: SweepData) -> str:
    """``a`` (this sweep) against ``b`` (OTHER): outcome changes, CPE deltas per task and per class."""
    parts = [f"<h2>Compared with {_e(b.source)} (Δ = this − other; negative CPE Δ: better here)</h2>"]
    if a.results is not None and b.results is not None:
        ra, rb = {r.get("task_id"): r for r in a.results}, {r.get("task_id"): r for r in b.results}
        common = [t for t in ra if t in rb]
        changed = [t for t in common if outcome_label(ra[t]) != outcome_label(rb[t])]
        rows = "".join(f"<tr><td>{_e(t)}</td><td class=l>{_e(ra[t].get('class') or '—')}</td><td class=l>"
                       f"{_outcome_html(rb[t])}</td><td class=l>{_outcome_html(ra[t])}</td>"
                       f"<td>{fmt_cm(rb[t].get('cpe_cm'))}</td><td>{fmt_cm(ra[t].get('cpe_cm'))}</td></tr>"
                       for t in changed)
        rows = rows or '<tr><td class=l colspan="6">none</td></tr>'
        parts.append(f"<h3>Outcome changed: {len(changed)} of {len(common)} common tasks</h3>"
                     f'<table id="outcome-changes"><tr><th>task</th><th>class</th><th>other</th><th>this</th>'
                     f"<th>CPE other (cm)</th><th>CPE this (cm)</th></tr>{rows}</table>")
        only_a, only_b = sorted(set(ra) - set(rb)), sorted(set(rb) - set(ra))
        if only_a or only_b:
            parts.append(f'<p class="note">Only here: {_e(_some(only_a))}; only in other: {_e(_some(only_b))}.</p>')
        deltas = sorted(((t, ra[t]["cpe_cm"] - rb[t]["cpe_cm"]) for t in common
                         if ra[t].get("cpe_cm") is not None and rb[t].get("cpe_cm") is not None),
                        key=lambda x: -abs(x[1]))
        rows = "".join(f"<tr><td>{_e(t)}</td><td class=l>{_e(ra[t].get('class') or '—')}</td>"
                       f"<td>{fmt_cm(rb[t]['cpe_cm'])}</td><td>{fmt_cm(ra[t]['cpe_cm'])}</td><td>{d:+.2f}</td></tr>"
                       for t, d in deltas)
        rows = rows or '<tr><td class=l colspan="5">none</td></tr>'
        parts.append(f"<h3>CPE per task, largest change first ({len(deltas)} tasks with a CPE in both)</h3>"
                     f'<table id="cpe-deltas"><tr><th>task</th><th>class</th><th>other (cm)</th><th>this (cm)</th>'
                     f"<th>Δ (cm)</th></tr>{rows}</table>")
    else:
        parts.append('<p class="note">Per-task changes need both runs folders; per class only.</p>')
    rows = []
    for label in [*CLASSES, "overall"]:
        ba = a.summary["overall"] if label == "overall" else a.summary["classes"].get(label)
        bb = b.summary["overall"] if label == "overall" else b.summary["classes"].get(label)
        if ba is None or bb is None:
            continue
        cells = [label]
        for k in ("cpe_cm_mean", "cpe_cm_median", "cpe_cm_p95"):
            x, y = ba.get(k), bb.get(k)
            d = f"{x - y:+.2f}" if x is not None and y is not None else "—"
            cells.append(f"{fmt_cm(y)} → {fmt_cm(x)} ({d})")
        for k in ("foresight_success", "flow_success", "placement_success"):
            cells.append(f"{fmt_n(bb.get(k))} → {fmt_n(ba.get(k))}")
        cells.append(f"{sum(bb['failures'].values())} → {sum(ba['failures'].values())}")
        rows.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>")
    parts.append('<h3>Per class (other → this)</h3><table id="class-deltas"><tr><th>class</th><th>CPE mean (cm)</th>'
                 "<th>CPE median (cm)</th><th>CPE p95 (cm)</th><th>foresight success</th><th>flow success</th>"
                 f"<th>placement success</th><th>failures</th></tr>{''.join(rows)}</table>")
    return "".join(parts)


def _all_tasks_html(data: SweepData) -> str:
    if data.results is None:
        return ""
    rows = "".join(f"<tr><td>{_e(r.get('task_id'))}</td><td class=l>{_e(r.get('class') or '—')}</td><td class=l>"
                   f"{_outcome_html(r)}</td><td>{fmt_cm(r.get('cpe_cm'))}</td><td>{fmt_cm(r.get('grounding_error_cm'))}</td>"
                   f"<td class=l>{_e(r.get('_backend') or '—')}</td></tr>" for r in data.results)
    return ('<h2>All tasks</h2><table id="all-tasks"><tr><th>task</th><th>class</th><th>outcome</th><th>CPE (cm)</th>'
            f"<th>grounding error (cm)</th><th>foresight backend</th></tr>{rows}</table>")


def _timing_html(data: SweepData) -> str:
    t = data.summary.get("timing_s", {})
    rows = "".join(f"<tr><td>{_e(k)}</td><td>{v['p50']:.2f}</td><td>{v['p95']:.2f}</td></tr>"
                   for k, v in sorted(t.items(), key=lambda kv: STAGE_ORDER.index(kv[0]) if kv[0] in STAGE_ORDER
                                      else 99) if isinstance(v, dict))
    wall = t.get("wall")
    w = f'<p class="note">Sweep wall time {wall:.1f} s.</p>' if isinstance(wall, (int, float)) else ""
    return f"<h2>Stage times (s)</h2><table><tr><th>stage</th><th>p50</th><th>p95</th></tr>{rows}</table>{w}" \
        if rows else ""


def render_page(data: SweepData, other: SweepData | None, ts: list[Table], hists: list[tuple[str, str]], rows: int,
                img_dir: Path) -> str:
    """The whole page: ``ts`` (``tables(data)``), the histograms ``hists`` [(label, PNG name in img_dir)], the
    comparison with ``other`` if given, the failures, up to ``rows`` Fig. 4 rows (their PNGs written into
    ``img_dir`` now), every task and the stage times."""
    hist_html = ("<h2>CPE per class (cm; the tasks Table II counts)</h2><div class=hists>" +
                 "".join(f'<img src="img/{_e(n)}" alt="CPE histogram {_e(c)}">' for c, n in hists) + "</div>") \
        if hists else ""
    backends = sorted({r["_backend"] for r in data.results or [] if r.get("_backend")})
    now = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    meta = (f"{_e(data.source)} · {data.summary['n_tasks']} tasks · foresight backend "
            f"{_e(', '.join(backends) or 'unknown')} · written {now}")
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>AeroPlace-Flow report</title>'
            f"<style>{_CSS}</style></head><body><h1>AeroPlace-Flow sweep report</h1><p class=meta>{meta}</p>"
            f"{_tiles(data)}{''.join(_html_table(t) for t in ts)}{hist_html}"
            f"{_compare_html(data, other) if other is not None else ''}{_failures_html(data)}"
            f"{_rows_html(data, rows, img_dir)}{_all_tasks_html(data)}{_timing_html(data)}</body></html>\n")
