"""The report's Tables I-III as Prefect artifacts (one markdown artifact, one table artifact each).

Called by the sweep flow at its end; outside a flow or task run there is nothing to attach them to.
"""

from __future__ import annotations

from pathlib import Path

from flows.report_data import SweepData, sweep_from_results
from flows.report_tables import md_tables, tables

__all__ = ["publish_report_artifacts"]


def publish_report_artifacts(results_or_summary: list[dict] | dict, run_dirs: list | None = None) -> bool:
    """Publish Tables I-III as Prefect artifacts (one markdown, one table each) when called inside a flow or
    task run; else do nothing. ``results_or_summary``: the sweep's per-task results (with their ``run_dirs``,
    for the foresight backend and latency) or a summary. Returns whether it published; never raises."""
    try:
        from prefect.artifacts import create_markdown_artifact, create_table_artifact
        from prefect.context import FlowRunContext, TaskRunContext

        if FlowRunContext.get() is None and TaskRunContext.get() is None:
            return False
        if isinstance(results_or_summary, dict):
            data = SweepData(Path(""), results_or_summary, None)
        else:
            data = sweep_from_results(list(results_or_summary), "", run_dirs)
        ts = tables(data)
        create_markdown_artifact(markdown=md_tables(ts), key="aeroplace-report",
                                 description=f"AeroPlace-Flow: Tables I-III of {data.summary['n_tasks']} tasks")
        for t in ts:
            create_table_artifact(table=[dict(zip(t.columns, row)) for row in t.rows], key=f"aeroplace-{t.key}",
                                  description=t.title)
        return True
    except Exception as e:  # noqa: BLE001 - a report must never fail the sweep it describes
        import logging

        # the logger of the entry module, as before the split (its name is what a user filters on)
        logging.getLogger("flows.report").warning("report artifacts not published: %s", e)
        return False
