"""One placement flight over MAVLink: safety gate, take-over, the sequence, the monitor, hold on abort.

Order (module ``client`` for the link): the flow's checks; connect and the vehicle's checks; the arm
to its start angles and the gripper closed (each ACKed); setpoints of the start pose stream for
``pre_offboard_s``; arm (unless armed) and OFFBOARD, each confirmed in the HEARTBEAT; settle, track,
hold, release (``MAV_CMD_DO_GRIPPER``), retreat, hover; then Hold (AUTO.LOITER). Any violation in the
air asks for Hold (or Land, ``safety.on_violation``) and ends the flight with the reason.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from artifacts.geometry import make_T
from tasks.errors import TransientError
from tasks.robot import T_world_ee_from_joints
from tasks.sim.controllers import ControllerConfig, arm_ik
from tasks.vehicle import safety
from tasks.vehicle.arm_map import actuator_params_from_joints
from tasks.vehicle.client import CommandFailed, LinkLost, M, VehicleClient
from tasks.vehicle.config import VehicleConfig
from tasks.vehicle.plan import PHASE_NAMES, SETTLE, TRACK, Setpoint, VehiclePlan

__all__ = ["FlightOutcome", "SafetyRefusal", "preflight", "fly_plan"]


class SafetyRefusal(Exception):
    """A check before take-off failed: nothing was sent that moves the vehicle."""


@dataclass
class FlightOutcome:
    """How a MAVLink flight went, from the client's side (the object itself is not observed)."""

    ok: bool = False
    """The whole sequence was flown with no violation."""
    reason: str = ""
    """``ok``, or the violation / failure in one line."""
    checks: list = field(default_factory=list)
    """The pre-flight ``safety.Check`` list."""
    tracking_err_m: list = field(default_factory=list)
    """Base distance from its setpoint at each setpoint sent while in OFFBOARD, metres."""
    setpoint_rate_hz: float = 0.0
    """Setpoints per vehicle second over the flight."""
    t_release_vehicle: float = float("nan")
    """Vehicle-clock time of the gripper release, seconds; NaN if not released."""
    duration_s: float = 0.0
    """Vehicle seconds from the first setpoint to the end."""


def preflight(client: VehicleClient, plan: VehiclePlan, flow_valid: bool, min_clearance_m: float,
              cfg: VehicleConfig) -> list[safety.Check]:
    """Every check before take-off (the flow's, then the vehicle's reported state)."""
    t, p, yaw = plan.base_path()
    checks = safety.flow_checks(t, p, yaw, flow_valid, min_clearance_m, cfg.safety)
    return checks + safety.vehicle_checks(client.snapshot(), plan.p_b0, cfg.safety, cfg.speed_factor,
                                          client.clock_rate())


def fly_plan(client: VehicleClient, plan: VehiclePlan, q0, robot, cfg: VehicleConfig, *, flow_valid: bool,
             min_clearance_m: float, abort: threading.Event | None = None, recorder=None,
             ctrl: ControllerConfig = ControllerConfig(), dry_run: bool = False, say=print) -> FlightOutcome:
    """Fly ``plan`` on a connected client (``start()`` and ``wait_connected()`` done); see the module docstring.

    Raises ``SafetyRefusal`` when a pre-flight check fails. Returns the outcome otherwise (``ok`` False
    with the reason after an in-flight abort, a refused command or link loss).
    """
    abort = abort or threading.Event()
    out = FlightOutcome()
    out.checks = preflight(client, plan, flow_valid, min_clearance_m, cfg)
    for c in out.checks:
        say(f"  check {c.name:<13} {'ok  ' if c.ok else 'FAIL'} {c.detail}")
        if recorder is not None:
            recorder.event(0.0 if client.vehicle_time() is None else client.vehicle_time(), "safety",
                           f"{c.name}: {'ok' if c.ok else 'FAIL'}: {c.detail}", "info" if c.ok else "error")
    bad = safety.first_failure(out.checks)
    if bad is not None:
        raise SafetyRefusal(f"{bad.name}: {bad.detail}")
    if dry_run:
        for k, tau in enumerate(np.linspace(0.0, min(1.0, plan.t_end), 4)):
            sp = plan.settle(tau) if k < 2 else plan.sample(tau)
            say(f"  setpoint {PHASE_NAMES[sp.phase]:<8} p_world {np.round(sp.p_world, 3).tolist()} yaw {sp.yaw:.3f}"
                " (not sent)")
        out.ok, out.reason = True, "dry_run"
        return out
    sc = cfg.safety
    q_cmd = np.asarray(q0, float).copy()
    mode = {"sp_fn": lambda t: plan.settle(0.0)}

    def arm_fn(t, st):
        nonlocal q_cmd
        if st.p_world is None or st.R_world_base is None:
            return
        sp = mode["last"]
        # The IK aims from where the base will be when the servo reaches the command (the SITL, like a
        # servo, ramps to it over one arm period), not where the last report put it.
        q_cmd = arm_ik(predicted_base(st, t + 1.0 / cfg.arm_hz), q_cmd if sp.q_warm is None else sp.q_warm,
                       sp.T_world_ee, robot, ctrl, q_rest=plan.q_rest)
        client.command_nowait(M.MAV_CMD_DO_SET_ACTUATOR, actuator_params_from_joints(q_cmd, robot))
        if recorder is not None:  # the vehicle reports no servo angles: the command is what is known
            recorder.joints(t, q_cmd.tolist(), q_cmd.tolist(), gripper="open" if released else "closed")

    def sp_fn(t):
        sp = mode["sp_fn"](t)
        mode["last"] = sp
        return sp

    def on_setpoint(t, sp):
        st = client.snapshot()
        if st.p_world is not None and st.mode == "OFFBOARD":
            out.tracking_err_m.append(float(np.linalg.norm(st.p_world - sp.p_world)))
        if recorder is not None:
            recorder.setpoint(t, sp.p_world, sp.v_world, sp.yaw, a_world=sp.a_world)
            if st.p_world is not None and st.R_world_base is not None:
                T_b = make_T(st.R_world_base, st.p_world)
                recorder.vehicle_pose(t, T_b)
                recorder.tf(t, T_world_base=T_b, T_world_ee=T_world_ee_from_joints(T_b, q_cmd, robot))
                if st.mode == "OFFBOARD":
                    recorder.tracking(t, out.tracking_err_m[-1])

    mode["last"] = plan.settle(0.0)
    released = False
    t_first = None
    try:
        client.command(M.MAV_CMD_DO_SET_ACTUATOR, actuator_params_from_joints(q_cmd, robot), "arm joints")
        client.gripper(True, robot.vehicle.gripper_instance)
        client.setpoint_fn, client.arm_fn, client.on_setpoint = sp_fn, arm_fn, on_setpoint
        client.stream()
        t_first = _wait_vehicle_time(client)
        _wait_until(client, t_first + cfg.pre_offboard_s, abort)
        if not client.snapshot().armed:
            client.arm(True)
        client.set_mode("OFFBOARD")
        t_settle0 = client.vehicle_time()
        mode["sp_fn"] = lambda t: plan.settle(t - t_settle0)
        phase, t_track0 = SETTLE, None
        while True:
            t = client.vehicle_time()
            _monitor(client, mode["last"], sc, abort, in_offboard=True, since=t - t_first)
            if phase == SETTLE:
                el = t - t_settle0
                st = client.snapshot()
                settled = (st.p_world is not None and np.linalg.norm(st.p_world - mode["last"].p_world)
                           < plan.fc.settle_tol_m and np.linalg.norm(st.v_world) < 0.02)
                if (el >= plan.fc.settle_min_s and settled) or el >= plan.fc.settle_max_s:
                    t_track0 = t
                    mode["sp_fn"] = lambda tv, t0=t: plan.sample(tv - t0)
                    phase = TRACK
                    _event(recorder, t, "phase", "track")
            else:
                tau = t - t_track0
                if not released and tau >= plan.t_release:
                    # The sequence waits at the release pose for the gripper (a lost command or ACK costs a
                    # resend): going on to the retreat with the object still held would lift it off again.
                    mode["sp_fn"] = lambda tv, sp=plan.sample(plan.t_release): sp
                    client.gripper(False, robot.vehicle.gripper_instance)
                    out.t_release_vehicle, released = client.vehicle_time(), True
                    t_track0 += out.t_release_vehicle - t - (tau - plan.t_release)
                    mode["sp_fn"] = lambda tv, t0=t_track0: plan.sample(tv - t0)
                if tau >= plan.t_end:
                    break
            time.sleep(0.002)
        client.set_mode("LOITER")
        out.ok, out.reason = True, "ok"
    except (_Abort, CommandFailed, LinkLost, TransientError) as e:
        out.reason = str(e) if isinstance(e, _Abort) else f"{type(e).__name__}: {e}"
        # Until the vehicle shows Hold, the stream holds it where it is instead of flying on along the plan.
        mode["sp_fn"] = _stay(client.snapshot(), mode["last"])
        _hold(client, sc.on_violation, recorder, out.reason)
    finally:
        client.stop_stream()
        t_end = client.vehicle_time()
        if t_first is not None and t_end is not None:
            out.duration_s = t_end - t_first
            out.setpoint_rate_hz = len([s for s in client.sent_setpoints if s >= t_first]) / max(out.duration_s, 1e-9)
        _event(recorder, t_end or 0.0, "verdict", out.reason)
    return out


def predicted_base(st, t: float, max_lead_s: float = 0.1) -> np.ndarray:
    """(4, 4) the base pose at vehicle time ``t`` from the last reports (``VehicleState``): the position moved on
    at the reported velocity from its report's time (at most ``max_lead_s``: a stale report is not run far).

    The attitude is taken as reported: turned on at the reported body rates it overshot the base's 2 Hz
    pitch swings, and the arm, chasing them, shook the base (tracking error 3 -> 6 cm on t002)."""
    lead = float(np.clip(t - (t if st.t_pos_s is None else st.t_pos_s), 0.0, max_lead_s))
    p = st.p_world + (0.0 if st.v_world is None else st.v_world * lead)
    return make_T(st.R_world_base, p)


def _stay(st, last: Setpoint):
    """A setpoint function that keeps the base where it was last reported (else at ``last``), at rest."""
    z = np.zeros(3)
    p = last.p_world if st.p_world is None else st.p_world.copy()
    sp = Setpoint(last.phase, last.T_world_ee, p, z, z, last.yaw)
    return lambda t: sp


class _Abort(Exception):
    """An in-flight violation (safety gate) or the operator's abort."""


def _event(recorder, t, kind, text, level="info"):
    if recorder is not None:
        recorder.event(t, kind, text, level)


def _wait_vehicle_time(client: VehicleClient) -> float:
    end = time.monotonic() + client.cfg.connect_timeout_s
    while time.monotonic() < end:
        t = client.vehicle_time()
        if t is not None:
            return t
        time.sleep(0.005)
    raise LinkLost("the vehicle's clock is not reported")


def _wait_until(client: VehicleClient, t_target: float, abort: threading.Event) -> None:
    while (client.vehicle_time() or 0.0) < t_target:
        _monitor(client, None, client.cfg.safety, abort, in_offboard=False, since=0.0)
        time.sleep(0.002)


def _monitor(client: VehicleClient, sp, sc, abort: threading.Event, in_offboard: bool, since: float) -> None:
    """Raise ``_Abort`` with the reason on any in-flight violation."""
    if abort.is_set():
        raise _Abort("operator abort")
    if client.stream_error:
        raise _Abort(client.stream_error)
    quiet, hb_age = client.silence_s()
    if quiet > sc.link_timeout_s:
        raise _Abort(f"link lost: no message from the vehicle for {quiet:.2f} s (limit {sc.link_timeout_s:g} s)")
    if hb_age > sc.heartbeat_timeout_s:
        raise _Abort(f"link lost: no vehicle HEARTBEAT for {hb_age:.1f} s (limit {sc.heartbeat_timeout_s:g} s)")
    st = client.snapshot()
    if st.battery_frac is not None and st.battery_frac < sc.min_battery_frac:
        raise _Abort(f"battery {100 * st.battery_frac:.0f} % below {100 * sc.min_battery_frac:.0f} %")
    if since > sc.rate_window_s:
        rate = client.setpoint_rate(sc.rate_window_s)
        if rate < sc.min_setpoint_hz:
            raise _Abort(f"setpoint rate {rate:.1f} Hz below {sc.min_setpoint_hz:g} Hz")
    if not in_offboard or sp is None:
        return
    if st.mode != "OFFBOARD":
        raise _Abort(f"the vehicle left OFFBOARD (now {st.mode})")
    if st.p_world is not None:
        err = float(np.linalg.norm(st.p_world - sp.p_world))
        if err > sc.max_tracking_error_m:
            raise _Abort(f"tracking error {100 * err:.1f} cm above {100 * sc.max_tracking_error_m:.1f} cm")


def _hold(client: VehicleClient, on_violation: str, recorder, reason: str) -> None:
    """After a violation: ask for Hold (or Land), keep the stream going until the vehicle shows it."""
    t = client.vehicle_time() or 0.0
    _event(recorder, t, "abort", reason, "error")
    target = "LAND" if on_violation == "land" else "LOITER"
    try:
        client.set_mode(target)
        _event(recorder, client.vehicle_time() or t, "safety", f"vehicle in {target} after: {reason}", "warning")
    except (CommandFailed, LinkLost) as e:
        _event(recorder, client.vehicle_time() or t, "safety", f"{target} not confirmed ({e}); the vehicle's own "
               "offboard-loss failsafe takes over once setpoints stop", "error")
