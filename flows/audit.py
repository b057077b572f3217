"""``aeroplace audit FLIGHT.mcap``: a short human summary of one recorded flight and a verdict exit status."""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["audit_exit_code", "audit_main", "format_audit"]


def audit_exit_code(summary: dict) -> int:
    """1 if the file is truncated, a safety event or an abort happened, or the outcome is not "ok"; else 0."""
    return 1 if summary["truncated"] or summary["safety_events"] > 0 or summary["outcome"] != "ok" else 0


def format_audit(summary: dict, name: str = "flight") -> str:
    """The printed summary of ``summarize_mcap``'s dict: header, timeline, setpoint rate, tracking, counts."""
    s = summary
    lines = [f"{name}: {s['duration_s']:.2f} s, outcome {s['outcome']}, {s['safety_events']} safety event(s)"
             + (", TRUNCATED (no footer: read up to the last complete chunk)" if s["truncated"] else "")]
    if s["metadata"]:
        lines.append("metadata: " + ", ".join(f"{k}={v}" for k, v in sorted(s["metadata"].items())
                                               if len(v) <= 80))
    lines.append(f"events ({len(s['events'])}):")
    lines += [f"  {e['t']:9.3f} s  {e['level']:<7} {e['kind']:<8} {e['text']}" for e in s["events"]]
    rate = s["setpoint_rate_hz"]
    sp = s["mavlink_counts"].get("out", {}).get("SET_POSITION_TARGET_LOCAL_NED", 0)
    lines.append(f"setpoint rate: {rate:.1f} Hz ({sp} SET_POSITION_TARGET_LOCAL_NED out)" if rate is not None
                 else "setpoint rate: none sent")
    if s["tracking_rms_m"] is not None:
        lines.append(f"tracking error: RMS {1e3 * s['tracking_rms_m']:.1f} mm, max {1e3 * s['tracking_max_m']:.1f} mm")
    else:
        lines.append("tracking error: not recorded")
    lines.append("messages:")
    lines += [f"  {topic:<18} {s['schemas'].get(topic, ''):<26} {n}" for topic, n in sorted(s["messages"].items())]
    for direction in ("in", "out"):
        for mtype, n in sorted(s["mavlink_counts"].get(direction, {}).items()):
            lines.append(f"  mavlink {direction:<3} {mtype:<32} {n}")
    return "\n".join(lines)


def audit_main(path) -> int:
    """Print the audit of the flight MCAP at ``path``; 0 ok, 1 truncated / unsafe / not ok, 2 unreadable."""
    from artifacts.mcap_log import summarize_mcap

    p = Path(path)
    try:
        summary = summarize_mcap(p)
    except FileNotFoundError:
        return _refuse(p, "no such file")
    except OSError as e:  # a folder, no permission
        return _refuse(p, e.strerror or str(e))
    except ValueError as e:  # not an MCAP
        return _refuse(p, str(e))
    print(format_audit(summary, p.name))
    return audit_exit_code(summary)


def _refuse(p: Path, reason: str) -> int:
    print(f"error: audit: {p}: {reason}", file=sys.stderr)
    return 2
