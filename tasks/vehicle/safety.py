"""The safety gate of a vehicle flight: checks before anything is sent, and the in-flight monitor.

Before: the timed base path of the whole sequence inside the geofence box, within the speed,
acceleration and yaw-rate limits; the flow valid and clear by its own check; the vehicle a PX4
reporting a position estimate near the flow's start, in a mode we may take over from, with its
battery above the floor, and its clock running at the configured speed factor. During: the base's
distance from its setpoint, the vehicle's HEARTBEAT age (link loss), our own achieved setpoint rate,
the battery, the vehicle still in OFFBOARD, and an operator's abort. A failed check is one line that
names the check and its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tasks.vehicle.config import SafetyConfig

__all__ = ["Check", "flow_checks", "vehicle_checks", "first_failure", "TAKEOVER_MODES"]

TAKEOVER_MODES = ("LOITER", "POSCTL", "ALTCTL", "OFFBOARD")
"""Modes a flight may start from: a vehicle landing, returning or in a mission is someone else's."""


@dataclass(frozen=True)
class Check:
    """One safety check's outcome."""

    name: str
    """Short name (``geofence``, ``speed``, ...)."""
    ok: bool
    """Whether it passed."""
    detail: str
    """The measured value against its limit, in words and units."""


def first_failure(checks: list[Check]) -> Check | None:
    """The first failed check, or None."""
    return next((c for c in checks if not c.ok), None)


def flow_checks(t: np.ndarray, p_world: np.ndarray, yaw: np.ndarray, flow_valid: bool, min_clearance_m: float,
                cfg: SafetyConfig) -> list[Check]:
    """Checks of the timed base path: times ``t`` (K,) s, positions ``p_world`` (K, 3) m, headings (K,) rad."""
    lo, hi = np.asarray(cfg.geofence_min_m), np.asarray(cfg.geofence_max_m)
    out = [(p_world < lo) | (p_world > hi)]
    bad = np.argwhere(out[0])
    if len(bad):
        k, ax = bad[0]
        fence = (lo if p_world[k, ax] < lo[ax] else hi)[ax]
        geo = Check("geofence", False, f"base setpoint {'xyz'[ax]}={p_world[k, ax]:.2f} m at t={t[k]:.2f} s is "
                    f"outside the fence's {fence:.2f} m")
    else:
        geo = Check("geofence", True, f"{len(p_world)} base setpoints inside [{lo.tolist()}, {hi.tolist()}] m")
    dt = np.maximum(np.diff(t), 1e-9)
    v = np.diff(p_world, axis=0) / dt[:, None]
    speed = float(np.linalg.norm(v, axis=1).max()) if len(v) else 0.0
    a = np.diff(v, axis=0) / dt[1:, None] if len(v) > 1 else np.zeros((0, 3))
    # A finite difference of a sampled path has corners that no controller flies; smooth over 0.2 s.
    if len(a) >= 5:
        a = np.stack([np.convolve(a[:, k], np.ones(5) / 5, mode="valid") for k in range(3)], axis=1)
    accel = float(np.linalg.norm(a, axis=1).max()) if len(a) else 0.0
    yaw_rate = float(np.abs(np.diff(yaw) / dt).max()) if len(yaw) > 1 else 0.0
    return [
        geo,
        Check("speed", speed <= cfg.max_speed_mps, f"largest base speed {speed:.3f} m/s (limit {cfg.max_speed_mps})"),
        Check("acceleration", accel <= cfg.max_accel_mps2,
              f"largest base acceleration {accel:.3f} m/s^2 (limit {cfg.max_accel_mps2})"),
        Check("yaw_rate", yaw_rate <= cfg.max_yaw_rate_radps,
              f"largest yaw rate {yaw_rate:.3f} rad/s (limit {cfg.max_yaw_rate_radps})"),
        Check("flow_valid", bool(flow_valid), "refine_flow's dense clearance re-check "
              + ("passed" if flow_valid else "failed: the flow is not collision-free")),
        Check("clearance", min_clearance_m >= cfg.min_clearance_m,
              f"flow clearance {100 * min_clearance_m:.1f} cm (floor {100 * cfg.min_clearance_m:.1f} cm)"),
    ]


def vehicle_checks(state, p_base_start_world: np.ndarray, cfg: SafetyConfig, speed_factor: float,
                   clock_rate: float | None) -> list[Check]:
    """Checks of the vehicle's reported state (``tasks.vehicle.client.VehicleState``) before take-off."""
    out = [Check("autopilot", state.autopilot_px4, "the vehicle's HEARTBEAT says "
                 + ("PX4" if state.autopilot_px4 else f"autopilot {state.autopilot}, not PX4"))]
    if state.p_world is None:
        out.append(Check("position", False, "no LOCAL_POSITION_NED from the vehicle: no position estimate"))
    else:
        off = float(np.linalg.norm(np.asarray(state.p_world) - p_base_start_world))
        out.append(Check("start_offset", off <= cfg.max_start_offset_m,
                         f"vehicle base {100 * off:.1f} cm from the flow's start (limit "
                         f"{100 * cfg.max_start_offset_m:.1f} cm)"))
    armed = "armed" if state.armed else "disarmed"
    out.append(Check("mode", state.mode in TAKEOVER_MODES,
                     f"vehicle in {state.mode}, {armed} (a flight starts from {', '.join(TAKEOVER_MODES)})"))
    if state.battery_frac is None:
        out.append(Check("battery", False, "no battery level in SYS_STATUS"))
    else:
        out.append(Check("battery", state.battery_frac >= cfg.min_battery_frac,
                         f"battery {100 * state.battery_frac:.0f} % (floor {100 * cfg.min_battery_frac:.0f} %)"))
    if clock_rate is None:
        out.append(Check("clock", False, "the vehicle's time_boot_ms did not advance"))
    else:
        ok = abs(clock_rate / speed_factor - 1.0) <= 0.25
        out.append(Check("clock", ok, f"vehicle clock runs {clock_rate:.2f}x the wall clock (speed factor "
                         f"{speed_factor:g})"))
    return out
