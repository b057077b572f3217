"""``aeroplace report``: a sweep's results as the paper reports them (DESIGN.md sections 6 and 7).

One HTML page (``index.html``, no script, no network) with PNGs beside it in ``img/``: Table I (foresight
outcomes per class, the backend and its latency), Table II (flow success and CPE per class), Table III (image,
flow and placement success per class, chained as in the paper), a CPE histogram per class, per-task rows like
the paper's Fig. 4 for the failures and the worst CPEs, the failures grouped by stage with their reasons, and,
with ``--compare``, which tasks changed outcome between two sweeps and by how much their CPE moved.

Input: a runs folder (one sub-folder per task holding ``result.json`` and a folder per stage artifact), or a
sweep summary JSON (tables only, unless it names its runs folder under ``runs``). Nothing here recomputes a
stage: it reads ``result.json``, ``artifact.json`` fields and stored arrays. The counts come from
``flows.sweep.summarise``, so the page and the sweep's summary cannot disagree.

The parts, one module each: ``report_data`` (reading the input), ``report_tables`` (outcomes, Tables I-III,
failure groups), ``report_figures`` (the PNGs), ``report_html`` (the page) and ``report_prefect`` (the Prefect
artifacts). This module writes the files; every public name of the report is importable from it.
"""

from __future__ import annotations

from pathlib import Path

from artifacts.store import atomic_write_bytes, atomic_write_json
from flows.report_data import ReportInputError, SweepData, load_sweep, sweep_from_results
from flows.report_figures import CAM_SCALE as CAM_SCALE  # also importable from here, as before the split
from flows.report_figures import THUMB as THUMB
from flows.report_figures import histograms
from flows.report_html import render_page
from flows.report_prefect import publish_report_artifacts
from flows.report_tables import GOOD as GOOD
from flows.report_tables import Table, failure_groups, md_tables, outcome_label, tables
from flows.report_tables import pick_rows as pick_rows

__all__ = ["ReportInputError", "SweepData", "Table", "load_sweep", "sweep_from_results", "tables", "outcome_label",
           "failure_groups", "write_report", "publish_report_artifacts"]


def write_report(source: Path | str, out: Path | str, compare: Path | str | None = None, rows: int = 8) -> Path:
    """Write ``out/index.html``, its PNGs in ``out/img/``, ``tables.md`` and ``summary.json``; return the page.
    Every file is written atomically (temporary name, then rename), the page last."""
    data = load_sweep(source)
    other = load_sweep(compare) if compare is not None else None
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ReportInputError(f"{out}: exists and is not a folder")
    img_dir = out / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    ts = tables(data)
    hists = histograms(data, img_dir)
    page = render_page(data, other, ts, hists, rows, img_dir)
    atomic_write_bytes(out / "tables.md", (md_tables(ts) + "\n").encode())
    atomic_write_json(out / "summary.json", data.summary)
    atomic_write_bytes(out / "index.html", page.encode())
    return out / "index.html"
