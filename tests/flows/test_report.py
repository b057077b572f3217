"""``aeroplace report``: a 4-task sweep with one task made to fail, reported as the paper's tables (counts
checked against the sweep's summary), its failure under its stage, Fig. 4 rows, a comparison with a changed
sweep, Prefect artifacts inside a flow, and bad input refused with exit 2."""

from __future__ import annotations

import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from flows.cli import main
from flows.report import publish_report_artifacts, write_report
from flows.sweep import find_tasks, sweep


class _Page(HTMLParser):
    """The tables of a report page (by id, or by data-stage for the failure tables), as rows of cell texts."""

    def __init__(self, text: str):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.imgs: list[str] = []
        self._cur = self._row = self._cell = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._cur = a.get("id") or f"stage:{a.get('data-stage')}"
            self.tables[self._cur] = []
        elif tag == "tr" and self._cur:
            self._row = []
            self.tables[self._cur].append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.imgs.append(a["src"])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._cur = self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def swept(small_bench, tmp_path_factory, prefect_harness):
    """(root, the sweep's summary, the failed task's id): the small benchmark swept through place_object with
    the goal images of one task replaced by flat grey ones (no features: it fails at a stage, with a reason)."""
    import cv2

    from tasks.config import load_config

    out, _ = small_bench
    root = tmp_path_factory.mktemp("report")
    ds = root / "ds"
    shutil.copytree(out, ds)
    bad = find_tasks(ds)[0]
    for p in (bad / "sim").glob("goal_[0-9].png"):
        h, w = cv2.imread(str(p)).shape[:2]
        cv2.imwrite(str(p), np.full((h, w, 3), 128, np.uint8))
    cfg = load_config().model_dump(mode="json")
    summary = sweep(ds, root / "summary.json", root / "runs", cfg, workers=1, runner="thread", until="place_object",
                    live=False)
    return root, summary, bad.name


def _results(runs: Path) -> dict[str, dict]:
    return {d.name: json.loads((d / "result.json").read_text()) for d in sorted(runs.iterdir())}


def _row(table: list[list[str]], first: str) -> list[str]:
    return next(r for r in table if r and r[0].startswith(first))


def test_report_holds_the_three_tables_with_the_sweeps_counts(swept, tmp_path):
    root, summary, bad = swept
    results = _results(root / "runs")
    assert results[bad].get("failed_stage"), results[bad]  # the flat goal images made it fail
    page_path = write_report(root / "runs", tmp_path / "rep", rows=4)
    text = page_path.read_text()
    page = _Page(text)
    o, n = summary["overall"], summary["n_tasks"]
    # Table I: foresight outcomes, over all tasks.
    t1 = page.tables["table-i-foresight"]
    row = _row(t1, "overall")
    assert row[0] == f"overall ({n})"
    assert [c.split(" ")[0] for c in row[1:4]] == [f"{o[k]}/{n}" for k in
                                                    ("foresight_success", "incorrect_placement", "hallucination")]
    assert int(row[4]) == n - o["foresight_success"] - o["incorrect_placement"] - o["hallucination"]
    assert row[5] == "sim"  # the foresight backend, read from the GoalImage artifacts
    for c, b in summary["classes"].items():
        assert _row(t1, c)[0] == f"{c} ({b['n']})"
    # Table II: CPE over the tasks whose goal image succeeded and that reached the placement.
    t2 = _row(page.tables["table-ii-flow"], "overall")
    counted = [r for r in results.values() if r.get("foresight_outcome") in ("success", None)
               and r.get("cpe_cm") is not None]
    assert t2[5] == str(len(counted)) and bad not in {r["task_id"] for r in counted}
    if counted:
        assert t2[2] == f"{o['cpe_cm_mean']:.2f}" and t2[3] == f"{o['cpe_cm_median']:.2f}"
    assert t2[1] == "not run"  # the sweep stopped at place_object
    # Table III: chained; the placement did not run either.
    t3 = _row(page.tables["table-iii-end-to-end"], "overall")
    assert t3[1].startswith(f"{o['foresight_success']}/{n}") and t3[2] == t3[3] == "not run"
    # The failure, under its stage, with its one-line reason.
    stage, reason = results[bad]["failed_stage"], results[bad]["error"].splitlines()[0]
    fails = page.tables[f"stage:{stage}"]
    assert [bad, results[bad]["class"], reason] in fails[1:]
    # Fig. 4 rows: the failure first; its later panels not reached; every image on disk beside the page.
    first_row = text.index('<div class="row">')
    assert text.index(bad, first_row) < text.index("</h3>", first_row)
    assert "not reached" in text[first_row:text.index('<div class="row">', first_row + 1)]
    assert page.imgs and all((page_path.parent / src).is_file() for src in page.imgs)
    assert any("cpe_hist_overall" in s for s in page.imgs)
    assert "http://" not in text and "https://" not in text and "<script" not in text  # opens offline
    # The page's numbers are the sweep's: its summary.json matches the one the sweep wrote.
    mine = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert mine["overall"] == json.loads(json.dumps(o)) and mine["classes"].keys() == summary["classes"].keys()
    assert (tmp_path / "rep" / "tables.md").read_text().count("### Table") == 3
    assert not list((tmp_path / "rep").glob(".*.tmp"))  # atomic writes leave no temporaries


def test_compare_lists_changed_outcomes_and_cpe_deltas(swept, tmp_path):
    root, _, bad = swept
    other = tmp_path / "runs_other"
    shutil.copytree(root / "runs", other)
    results = _results(root / "runs")
    # In the other sweep the failed task had succeeded, and one placed task was 2.5 cm further off.
    r = results[bad]
    fixed = {k: v for k, v in r.items() if k not in ("failed_stage", "error")} | {"placed_in_goal_region": True,
                                                                                   "exit_code": 0}
    (other / bad / "result.json").write_text(json.dumps(fixed))
    placed = [t for t, x in results.items() if x.get("cpe_cm") is not None]
    assert placed, "the small benchmark has a task that reaches the placement"
    moved = placed[0]
    y = dict(results[moved], cpe_cm=results[moved]["cpe_cm"] + 2.5)
    (other / moved / "result.json").write_text(json.dumps(y))
    page = _Page(write_report(root / "runs", tmp_path / "rep", compare=other).read_text())
    changes = page.tables["outcome-changes"]
    assert [row[0] for row in changes[1:]] == [bad]
    assert changes[1][2] == "in goal region" and changes[1][3].startswith("failed at")
    deltas = page.tables["cpe-deltas"]
    assert deltas[1][0] == moved and deltas[1][4] == "-2.50"  # this − other, largest change first
    assert all(abs(float(d[4])) <= 2.5 for d in deltas[1:])
    assert _row(page.tables["class-deltas"], "overall")


def test_summary_input_cli_and_bad_input_exit_2(swept, tmp_path, capsys):
    root, summary, _ = swept
    assert main(["report", str(root / "summary.json"), "--out", str(tmp_path / "s")]) == 0
    page = _Page((tmp_path / "s" / "index.html").read_text())
    row = _row(page.tables["table-i-foresight"], "overall")
    assert row[1].startswith(f"{summary['overall']['foresight_success']}/{summary['n_tasks']}")
    capsys.readouterr()
    not_summary = tmp_path / "x.json"
    not_summary.write_text('{"a": 1}')
    (tmp_path / "empty").mkdir()
    for bad in (tmp_path / "missing", not_summary, tmp_path / "empty"):
        assert main(["report", str(bad), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(bad) in err and err.startswith("error: report:"), err
    assert main(["report", str(root / "runs"), "--compare", str(tmp_path / "missing"), "--out",
                 str(tmp_path / "o")]) == 2


def test_tables_published_as_prefect_artifacts_inside_a_flow(swept):
    from prefect import flow
    from prefect.artifacts import Artifact

    root, _, _ = swept
    results = list(_results(root / "runs").values())
    assert publish_report_artifacts(results) is False  # outside a flow run: nothing to attach them to

    @flow(name="report-artifacts-test", persist_result=False)
    def publish() -> bool:
        return publish_report_artifacts(results, [root / "runs" / r["task_id"] for r in results])

    assert publish() is True
    md = Artifact.get("aeroplace-report")
    assert md is not None and md.type == "markdown" and "Table I." in md.data and "Table III." in md.data
    table = Artifact.get("aeroplace-table-i-foresight")
    assert table is not None and table.type == "table" and "overall" in str(table.data)
