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
"""

from __future__ import annotations

import datetime
import html
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from artifacts import previews as pv
from artifacts.store import atomic_write_bytes, atomic_write_json
from flows.stage_names import STAGE_ORDER
from flows.sweep import CLASSES, summarise

__all__ = ["ReportInputError", "SweepData", "Table", "load_sweep", "sweep_from_results", "tables", "outcome_label",
           "failure_groups", "write_report", "publish_report_artifacts"]

GOOD = ("placed", "flow ok", "in goal region", "ok")
"""Outcome labels (``outcome_label``) that are not failures."""
THUMB = 180
"""Width of a Fig. 4 thumbnail on the page, pixels (the six panels of a row fit a 1400-pixel window)."""
CAM_SCALE = 2
"""Camera-image panels are stored at this multiple of THUMB (sharp outlines when opened or zoomed)."""


class ReportInputError(ValueError):
    """The report's input is missing or is neither a runs folder nor a sweep summary (exit 2)."""


@dataclass
class SweepData:
    """One sweep as the report reads it."""

    source: Path
    """What was given: a runs folder or a summary JSON."""
    summary: dict
    """The sweep summary (DESIGN.md section 6): the file's, or ``summarise`` of the runs."""
    results: list[dict] | None
    """Each task's ``result.json`` plus ``_run_dir``, ``_backend``, ``_latency_s``, ``_instruction``; None for a
    summary without its run folders."""


@dataclass
class Table:
    """A table of the report: rendered as HTML, as markdown and as a Prefect table artifact."""

    key: str
    """Prefect artifact key (lowercase letters, digits, dashes)."""
    title: str
    columns: list[str]
    rows: list[list[str]]
    note: str = ""


# --- input -----------------------------------------------------------------------------------------------------

def _fields(stage_dir: Path) -> dict:
    try:
        return json.loads((stage_dir / "artifact.json").read_text()).get("fields", {})
    except (OSError, ValueError):
        return {}


def _ran(r: dict, stage: str) -> bool:
    return r.get("stages", {}).get(stage, {}).get("status") in ("completed", "cached")


def _with_run(r: dict, run_dir: Path | None) -> dict:
    """``r`` plus what the report reads from its run folder: the foresight backend and latency, the instruction."""
    r = dict(r)
    r["_run_dir"] = str(run_dir) if run_dir is not None else None
    if run_dir is not None and _ran(r, "foresight"):
        f = _fields(run_dir / "foresight")
        r["_backend"], r["_latency_s"] = f.get("backend"), f.get("latency_s", 0.0)  # latency_s: GoalImage schema 2
    if run_dir is not None and _ran(r, "load_task"):
        r["_instruction"] = _fields(run_dir / "load_task").get("instruction")
    return r


def _read_runs(runs: Path) -> list[dict]:
    dirs = [runs] if (runs / "result.json").is_file() else sorted(
        d for d in runs.iterdir() if d.is_dir() and not d.name.startswith(".") and (d / "result.json").is_file())
    if not dirs:
        raise ReportInputError(f"{runs}: not a runs folder (no <task>/result.json in it)")
    out = []
    for d in dirs:
        try:
            r = json.loads((d / "result.json").read_text())
        except (OSError, ValueError) as e:
            raise ReportInputError(f"{d / 'result.json'}: unreadable ({e})") from None
        if not isinstance(r, dict) or "stages" not in r:
            raise ReportInputError(f"{d / 'result.json'}: not a run result (no 'stages')")
        out.append(_with_run(r, d))
    return out


def sweep_from_results(results: list[dict], source: Path | str = "", run_dirs: list | None = None) -> SweepData:
    """A ``SweepData`` of per-task results (as the sweep flow returns them), their run folders if known."""
    dirs = list(run_dirs) if run_dirs is not None else [r.get("_run_dir") for r in results]
    rs = [r if "_run_dir" in r and run_dirs is None else _with_run(r, Path(d) if d else None)
          for r, d in zip(results, dirs)]
    return SweepData(Path(source), summarise(rs, None), rs)


def load_sweep(path: Path | str) -> SweepData:
    """Read a runs folder or a sweep summary JSON; ``ReportInputError`` naming the path when it is neither."""
    path = Path(path)
    if not path.exists():
        raise ReportInputError(f"{path}: no such file or folder")
    if path.is_dir():
        return sweep_from_results(_read_runs(path), path)
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        raise ReportInputError(f"{path}: not a sweep summary (not JSON)") from None
    if not isinstance(summary, dict) or not {"n_tasks", "overall", "classes"} <= set(summary):
        raise ReportInputError(f"{path}: not a sweep summary (no n_tasks / overall / classes)")
    runs = next((summary[k] for k in ("runs", "runs_root", "runs_dir") if isinstance(summary.get(k), str)), None)
    if runs and Path(runs).is_dir():
        return SweepData(path, summary, _read_runs(Path(runs)))
    return SweepData(path, summary, None)


# --- outcomes and tables ---------------------------------------------------------------------------------------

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
    return fo == "success" or (fo is None and _ran(r, "foresight"))


def _cpe_counted(r: dict) -> bool:
    """The sweep summary's rule for CPE (flows/sweep.py): goal image succeeded or not scored, placement reached."""
    return r.get("foresight_outcome") in ("success", None) and r.get("cpe_cm") is not None


def _n(x: Any) -> str:
    return "—" if x is None else str(x)


def _pct(k: int | None, n: int | None) -> str:
    if k is None:
        return "not run"
    return f"{k}/{n} ({100 * k / n:.0f}%)" if n else "—"


def _cm(x: float | None) -> str:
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


def _ran_in_sweep(data: SweepData, stage: str, key: str) -> bool:
    if data.results is not None:
        return any(r.get(key) is not None for r in data.results)
    return stage in data.summary.get("timing_s", {})


def tables(data: SweepData) -> list[Table]:
    """Tables I, II and III of the paper for this sweep."""
    t1, t2, t3 = [], [], []
    flow_ran = _ran_in_sweep(data, "refine_flow", "flow_success")
    exec_ran = _ran_in_sweep(data, "execute", "placement_success")
    for label, rs, b, n in _groups(data):
        name = f"{label} ({n})"
        se, ip, ha = b["foresight_success"], b["incorrect_placement"], b["hallucination"]
        backend = lat = "—"
        if rs is not None:
            backs = sorted({str(r["_backend"]) for r in rs if r.get("_backend")})
            backend = ", ".join(backs) or "—"
            la = [float(r["_latency_s"]) for r in rs if r.get("_latency_s") is not None]
            lat = f"{np.mean(la):.2f} / {np.percentile(la, 95):.2f}" if la else "—"
        t1.append([name, _pct(se, n), _pct(ip, n), _pct(ha, n), str(n - se - ip - ha), backend, lat])
        if rs is not None:
            fs = [r for r in rs if _foresight_ok(r)]
            n_fs = len(fs)
            flow = sum(1 for r in fs if r.get("flow_success")) if flow_ran else None
            cpe_n = sum(1 for r in rs if _cpe_counted(r))
            placed = sum(1 for r in fs if r.get("flow_success") and r.get("placement_success")) if exec_ran else None
        else:
            n_fs, cpe_n = se, None
            flow = b["flow_success"] if flow_ran else None
            placed = b["placement_success"]
        region = b["placed_in_goal_region"]
        t2.append([f"{label} ({n_fs})", _pct(flow, n_fs), _cm(b["cpe_cm_mean"]), _cm(b["cpe_cm_median"]),
                   _cm(b["cpe_cm_p95"]), "—" if cpe_n is None else str(cpe_n),
                   _pct(region, cpe_n) if cpe_n is not None else str(region), _cm(b["grounding_error_cm_mean"])])
        t3.append([name, _pct(se, n), _pct(flow, n_fs), _pct(placed, n)])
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
            add("place_object|scored", r, f"placement outside the goal region, CPE {_cm(r.get('cpe_cm'))} cm")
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


# --- figures ---------------------------------------------------------------------------------------------------

def _png(path: Path, img: np.ndarray) -> None:
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(np.asarray(img, np.uint8)[..., ::-1]))
    if not ok:
        raise ValueError(f"{path}: could not encode PNG")
    atomic_write_bytes(path, buf.tobytes())


def _hist_edges(values: list[float]) -> np.ndarray:
    top = float(np.percentile(values, 95)) if values else 5.0
    width = 1.0 if top <= 12 else 2.0 if top <= 24 else 5.0
    n = int(np.clip(np.ceil(max(top, 4.0) / width) + 1, 5, 13))
    return np.arange(n + 1) * width  # the last bin holds everything above its left edge


def _histograms(data: SweepData, img_dir: Path) -> list[tuple[str, str]]:
    """A CPE histogram PNG per class and overall (the tasks counted in Table II's CPE); [(label, file name)]."""
    if data.results is None:
        return []
    counted = [r for r in data.results if _cpe_counted(r)]
    edges = _hist_edges([r["cpe_cm"] for r in counted])
    out = []
    for label in [*CLASSES, "overall"]:
        sub = [r["cpe_cm"] for r in counted if label == "overall" or r.get("class") == label]
        if label != "overall" and not any(r.get("class") == label for r in data.results):
            continue
        med = f", median {np.median(sub):.1f} cm" if sub else ""
        img = pv.histogram(sub, edges, f"{label}: n={len(sub)}{med}", "CPE (cm)", (262, 170), pv.BLUE)
        name = f"cpe_hist_{label}.png"
        _png(img_dir / name, img)
        out.append((label, name))
    return out


def _arrays(r: dict, stage: str, *keys: str) -> dict[str, np.ndarray] | None:
    """Stored arrays ``keys`` of ``stage`` in ``r``'s run folder, if that stage ran in this result."""
    if not r.get("_run_dir") or not _ran(r, stage):
        return None
    f = Path(r["_run_dir"]) / stage / "arrays.npz"
    try:
        with np.load(f, allow_pickle=False) as z:
            got = {k: z[k] for k in keys if k in z.files}
    except (OSError, ValueError):
        return None
    return got if len(got) == len(keys) else None


def _true_goal_points(r: dict) -> np.ndarray | None:
    """(N, 3) the object's true surface at its true goal (benchmark tasks; the scorers' ground truth)."""
    try:
        from artifacts.geometry import transform_points
        from tasks.bench.scoring import load_ground_truth
        from tasks.sim.objects import get_object, sample_surface_points

        gt = load_ground_truth(r["task_dir"])
        S = sample_surface_points(get_object(gt.object), 800, np.random.default_rng(0))
        return transform_points(gt.T_world_obj_goal, S)
    except Exception:  # noqa: BLE001 - a user's task, or a moved dataset: the row just lacks the true outline
        return None


def _on_camera(rgb: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, placed, truth) -> np.ndarray:
    """``rgb`` at thumbnail width with the placed object's outline (orange) and the true goal's (green, dashed)."""
    small = pv.fit(np.asarray(rgb, np.uint8), THUMB * CAM_SCALE)
    Ks = np.asarray(K, np.float64).copy()
    Ks[:2] *= small.shape[1] / rgb.shape[1]
    if truth is not None:
        small = pv.hull_outline(small, truth, Ks, T_world_cam, pv.GREEN, 2 * CAM_SCALE - 1, dashed=True)
    if placed is not None:
        small = pv.hull_outline(small, placed, Ks, T_world_cam, pv.ORANGE, 2 * CAM_SCALE - 1)
    return small


def _around(P: np.ndarray, half: float = 0.15) -> np.ndarray:
    c = np.median(P, axis=0)
    return c + half * np.array([[-1, -1, -1], [1, 1, 1]], float)


def _row_panels(r: dict, img_dir: Path) -> list[tuple[str, str | None, int, list[tuple[str, tuple]]]]:
    """The Fig. 4 panels of one task: [(title, PNG name or None when the stage was not reached, width on the
    page, legend)]."""
    tid = r.get("task_id", "task")
    lt = _arrays(r, "load_task", "K", "object_view.rgb", "scene_view.rgb", "scene_view.T_world_cam")
    seg = _arrays(r, "segment", "obj_rgb", "obj_mask", "goal_rgb", "goal_mask")
    cl = _arrays(r, "lift_clouds", "P_world", "P_obj_gen")
    fp = _arrays(r, "footprint", "P_contact")
    pl = _arrays(r, "place_object", "P_obj_goal", "P_contact")
    fl = _arrays(r, "refine_flow", "P", "Ts_world_obj", "p_seed", "P_world_preview")
    placed = pl["P_obj_goal"] if pl else None
    truth = _true_goal_points(r) if lt else None
    out: list[tuple[str, str | None, int, list]] = []

    def put(title: str, img: np.ndarray | None, legend: list, scale: int = 1) -> None:
        name, width = None, THUMB
        if img is not None:
            name, width = f"{tid}_{len(out)}.png", img.shape[1] // scale
            _png(img_dir / name, img)
        out.append((title, name, width, legend))

    outl = [("placed object", pv.ORANGE)] * (placed is not None) + \
        [("true goal (dashed)", pv.GREEN)] * (truth is not None)
    obj = None
    if seg:
        obj = pv.fit(pv.mask_outline(seg["obj_rgb"], seg["obj_mask"], pv.GREEN, 3), THUMB * CAM_SCALE)
    elif lt:
        obj = pv.fit(lt["object_view.rgb"], THUMB * CAM_SCALE)
    put("object view", obj, [("object mask", pv.GREEN)] if seg else [], CAM_SCALE)
    put("scene view", _on_camera(lt["scene_view.rgb"], lt["K"], lt["scene_view.T_world_cam"], placed, truth)
        if lt else None, outl, CAM_SCALE)
    goal, legend = None, []
    if seg and lt:
        g = pv.mask_outline(seg["goal_rgb"], seg["goal_mask"], pv.BLUE, 3, fill_alpha=0.0)
        goal, legend = _on_camera(g, lt["K"], lt["scene_view.T_world_cam"], placed, truth), \
            [("goal mask", pv.BLUE), *outl]
    else:
        fo = _arrays(r, "foresight", "rgb")
        goal = pv.fit(fo["rgb"], THUMB * CAM_SCALE) if fo else None
    put("goal image (on the scene grid)" if seg else "goal image", goal, legend, CAM_SCALE)
    size = (THUMB, int(THUMB * 0.8))
    if cl:
        layers = [(cl["P_world"], pv.GREY), (cl["P_obj_gen"], pv.BLUE)] + ([(fp["P_contact"], pv.GREEN)] if fp else [])
        put("clouds + footprint", pv.scatter_render(layers, size, frame=_around(cl["P_obj_gen"]), legend=False),
            [("scene", pv.GREY), ("goal object", pv.BLUE)] + [("footprint", pv.GREEN)] * bool(fp))
    else:
        put("clouds + footprint", None, [])
    if pl and cl:
        layers = [(cl["P_world"], pv.GREY), (pl["P_contact"], pv.GREEN), (pl["P_obj_goal"], pv.ORANGE)]
        put("placement", pv.scatter_render(layers, size, frame=_around(pl["P_obj_goal"]), legend=False),
            [("placed object", pv.ORANGE), ("footprint", pv.GREEN)])
    else:
        put("placement", None, [])
    if fl:
        views = pv.path_views(fl["P_world_preview"], [(fl["p_seed"], pv.BLUE), (fl["Ts_world_obj"][:, :3, 3], pv.RED)],
                              [(fl["P"][0], pv.PURPLE, ""), (fl["P"][-1], pv.ORANGE, "")], size=THUMB, legend=False,
                              margin_m=0.3)
        put("object flow (front, top)", views, [("seed", pv.BLUE), ("flow", pv.RED), ("object start", pv.PURPLE),
                                                ("end", pv.ORANGE)])
    else:
        put("object flow", None, [])
    chase = Path(r["_run_dir"]) / "execute" / "preview_chase_end.png" if r.get("_run_dir") else None
    if chase is not None and _ran(r, "execute") and chase.is_file():
        import cv2

        put("execution (end)", pv.fit(cv2.imread(str(chase))[..., ::-1], THUMB * CAM_SCALE), [], CAM_SCALE)
    return out


# --- HTML and markdown -----------------------------------------------------------------------------------------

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


def _md_table(t: Table) -> str:
    lines = [f"### {t.title}", "", "| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(row) + " |" for row in t.rows]
    return "\n".join(lines + (["", f"_{t.note}_"] if t.note else []))


def _swatches(legend: list[tuple[str, tuple]]) -> str:
    return "".join(f'<span class="sw" style="background:rgb{tuple(c)}"></span>{_e(lab)}' for lab, c in legend)


def _outcome_html(r: dict) -> str:
    lab = outcome_label(r)
    return f'<span class="{"ok" if lab in GOOD else "bad"}">{_e(lab)}</span>'


def _tiles(data: SweepData) -> str:
    s, o = data.summary, data.summary["overall"]
    n = s["n_tasks"]
    t = [(str(n), "tasks"), (_pct(o["foresight_success"], n), "goal image success"),
         (_cm(o["cpe_cm_median"]) + " cm", "CPE median")]
    if _ran_in_sweep(data, "refine_flow", "flow_success"):
        t.append((_pct(o["flow_success"], n), "flow success (all tasks)"))
    if o.get("placement_success") is not None:
        t.append((_pct(o["placement_success"], n), "placement success"))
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
        scores = [f"{k} {_cm(r[f])} cm" for k, f in (("CPE", "cpe_cm"), ("grounding error", "grounding_error_cm"))
                  if r.get(f) is not None]
        head = " · ".join([_e(r.get("task_id")), _e(r.get("class") or "—"), _outcome_html(r), *scores])
        why = f'<div class="note">{_e(r["failed_stage"])}: {_e(r.get("error", ""))}</div>' if r.get("failed_stage") \
            else ""
        instr = f'<div class="note">“{_e(r["_instruction"])}”</div>' if r.get("_instruction") else ""
        panels = []
        for title, name, width, legend in _row_panels(r, img_dir):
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
                       f"<td>{_cm(rb[t].get('cpe_cm'))}</td><td>{_cm(ra[t].get('cpe_cm'))}</td></tr>"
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
                       f"<td>{_cm(rb[t]['cpe_cm'])}</td><td>{_cm(ra[t]['cpe_cm'])}</td><td>{d:+.2f}</td></tr>"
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
            cells.append(f"{_cm(y)} → {_cm(x)} ({d})")
        for k in ("foresight_success", "flow_success", "placement_success"):
            cells.append(f"{_n(bb.get(k))} → {_n(ba.get(k))}")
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
                   f"{_outcome_html(r)}</td><td>{_cm(r.get('cpe_cm'))}</td><td>{_cm(r.get('grounding_error_cm'))}</td>"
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
    hists = _histograms(data, img_dir)
    hist_html = ("<h2>CPE per class (cm; the tasks Table II counts)</h2><div class=hists>" +
                 "".join(f'<img src="img/{_e(n)}" alt="CPE histogram {_e(c)}">' for c, n in hists) + "</div>") \
        if hists else ""
    backends = sorted({r["_backend"] for r in data.results or [] if r.get("_backend")})
    now = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    meta = (f"{_e(data.source)} · {data.summary['n_tasks']} tasks · foresight backend "
            f"{_e(', '.join(backends) or 'unknown')} · written {now}")
    page = (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>AeroPlace-Flow report</title>'
            f"<style>{_CSS}</style></head><body><h1>AeroPlace-Flow sweep report</h1><p class=meta>{meta}</p>"
            f"{_tiles(data)}{''.join(_html_table(t) for t in ts)}{hist_html}"
            f"{_compare_html(data, other) if other is not None else ''}{_failures_html(data)}"
            f"{_rows_html(data, rows, img_dir)}{_all_tasks_html(data)}{_timing_html(data)}</body></html>\n")
    atomic_write_bytes(out / "tables.md", ("\n\n".join(_md_table(t) for t in ts) + "\n").encode())
    atomic_write_json(out / "summary.json", data.summary)
    atomic_write_bytes(out / "index.html", page.encode())
    return out / "index.html"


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
        create_markdown_artifact(markdown="\n\n".join(_md_table(t) for t in ts), key="aeroplace-report",
                                 description=f"AeroPlace-Flow: Tables I-III of {data.summary['n_tasks']} tasks")
        for t in ts:
            create_table_artifact(table=[dict(zip(t.columns, row)) for row in t.rows], key=f"aeroplace-{t.key}",
                                  description=t.title)
        return True
    except Exception as e:  # noqa: BLE001 - a report must never fail the sweep it describes
        import logging

        logging.getLogger(__name__).warning("report artifacts not published: %s", e)
        return False
