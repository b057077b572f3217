"""A sweep's progress, read from its runs folders while it runs (any runner: threads, processes, Dask).

Each stage writes ``<run>/<stage>/artifact.json`` when it completes and the task writes ``result.json`` when
it ends, so the folders say, for every task, whether it is waiting, in which stage it is (the stage after
the last one written since the sweep began) or how it ended. ``SweepProgress`` polls them once a second
in a thread: on a terminal it draws a live Rich panel (done / failed / cached, each running task's stage,
the ETA); elsewhere (CI, a Prefect worker's log) it prints one line per finished task.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

__all__ = ["task_state", "state_of_result", "SweepProgress"]


def state_of_result(r: dict) -> dict:
    """``task_state``'s answer for an ended task from its result (result.json's content)."""
    ran = [v for v in r.get("stages", {}).values() if v.get("status") != "not_run"]
    return {"state": "done" if r.get("exit_code") == 0 else "failed", "stage": r.get("failed_stage"),
            "error": r.get("error"), "cached": bool(ran) and all(v.get("status") == "cached" for v in ran),
            "seconds": sum(float(v.get("seconds") or 0.0) for v in ran)}


def task_state(run_dir: Path, since: float, stages: list[str]) -> dict:
    """``{"state": waiting | running | done | failed, "stage": ..., "cached": bool, "seconds": ...}`` of one
    run folder, counting only what was written at or after ``since`` (a time.time() stamp)."""
    result = run_dir / "result.json"
    if result.is_file() and result.stat().st_mtime >= since:
        try:
            return state_of_result(json.loads(result.read_text()))
        except ValueError:  # being replaced right now: read it next time
            return {"state": "running", "stage": stages[-1]}
    written = [s for s in stages if (run_dir / s / "artifact.json").is_file()
               and (run_dir / s / "artifact.json").stat().st_mtime >= since]
    if not written:
        return {"state": "waiting", "stage": None}
    nxt = stages.index(written[-1]) + 1
    return {"state": "running", "stage": stages[nxt] if nxt < len(stages) else written[-1]}


class SweepProgress:
    """Polls ``run_dirs`` (Path list) in a thread between ``start()`` and ``stop()``; ``stages``: the
    pipeline's stage names in order. ``live``: a Rich panel (default: when stdout is a terminal)."""

    def __init__(self, run_dirs: list[Path], stages: list[str], live: bool | None = None, out=None,
                 period_s: float = 1.0):
        self.run_dirs, self.stages, self.period_s = list(run_dirs), list(stages), period_s
        self.out = out or sys.stdout
        self.live = self.out.isatty() if live is None else live
        self.since = time.time()
        self._reported: set[int] = set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def poll(self) -> list[dict]:
        """Every task's state now; prints a line for each task that ended since the last poll (not live)."""
        states = [task_state(d, self.since, self.stages) for d in self.run_dirs]
        if not self.live:
            for i, s in enumerate(states):
                if s["state"] in ("done", "failed") and i not in self._reported:
                    self._reported.add(i)
                    print(self._line(i, s, states), file=self.out, flush=True)
        return states

    def _line(self, i: int, s: dict, states: list[dict]) -> str:
        n_end = len(self._reported)
        how = ("ok" + (", all cached" if s.get("cached") else "") if s["state"] == "done"
               else f"failed at {s['stage']}: {s.get('error') or ''}")
        return f"[{n_end}/{len(states)}] {self.run_dirs[i].name} {how} ({s.get('seconds', 0.0):.1f} s)"

    def render(self, states: list[dict]):
        """The Rich renderable of ``states``: counts, ETA, and the running tasks' stages."""
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        done = sum(s["state"] == "done" for s in states)
        failed = sum(s["state"] == "failed" for s in states)
        cached = sum(bool(s.get("cached")) for s in states)
        ended = done + failed
        elapsed = time.time() - self.since
        eta = f"{elapsed / ended * (len(states) - ended):.0f} s" if ended else "-"
        t = Table("running task", "stage")
        for d, s in zip(self.run_dirs, states):
            if s["state"] == "running":
                t.add_row(d.name, s["stage"] or "")
        return Group(Text(f"sweep: {ended}/{len(states)} ended, {done} ok, {failed} failed, {cached} all cached, "
                          f"{elapsed:.0f} s, ETA {eta}"), t)

    def _loop(self) -> None:
        if self.live:
            from rich.live import Live

            with Live(self.render(self.poll()), refresh_per_second=2, transient=False) as live:
                while not self._stop.wait(self.period_s):
                    live.update(self.render(self.poll()))
                live.update(self.render(self.poll()))
        else:
            while not self._stop.wait(self.period_s):
                self.poll()
            self.poll()

    def start(self) -> SweepProgress:
        self._thread = threading.Thread(target=self._loop, name="sweep-progress", daemon=True)
        self._thread.start()
        return self

    def stop(self, results: list[dict] | None = None) -> None:
        """Stop polling; with the sweep's ``results`` (one per run folder), also report the tasks whose
        folder never showed their end (bad input leaves no run folder behind)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        if results is not None and not self.live:
            states = [state_of_result(r) for r in results]
            for i, st in enumerate(states):
                if i not in self._reported:
                    self._reported.add(i)
                    print(self._line(i, st, states), file=self.out, flush=True)
