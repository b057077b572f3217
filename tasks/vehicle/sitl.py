"""``aeroplace sitl``: the MuJoCo AM behind a PX4-like MAVLink 2 interface (no PX4 SITL installs here).

The vehicle (system 1, component 1) is ``tasks.vehicle.sitl_fc.VehicleSim``: the executor's physics
and controller, driven by what arrives on the link. It speaks PX4's dialect:

- streams, on the sim clock (``time_boot_ms`` is sim time): HEARTBEAT (MAV_TYPE_QUADROTOR,
  MAV_AUTOPILOT_PX4, custom mode per ``tasks.vehicle.px4``), LOCAL_POSITION_NED and
  ATTITUDE_QUATERNION (the noisy estimate, FRD in NED via ``tasks.vehicle.ned``), ATTITUDE, SYS_STATUS
  and BATTERY_STATUS (``sitl_config``'s battery model), EXTENDED_SYS_STATE (landed state), built by
  ``tasks.vehicle.sitl_messages``;
- COMMAND_LONG / COMMAND_INT, each ACKed: ARM_DISARM (a disarm in the air is DENIED unless forced
  with 21196), DO_SET_MODE (also the SET_MODE message; OFFBOARD only after a 1 s setpoint stream, else
  TEMPORARILY_REJECTED), DO_SET_ACTUATOR (arm joints), DO_GRIPPER, NAV_LAND, REQUEST_MESSAGE,
  REQUEST_AUTOPILOT_CAPABILITIES, SET_MESSAGE_INTERVAL; any other command is UNSUPPORTED;
- SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED), offboard loss after COM_OF_LOSS_T: Hold;
- what a ground station asks at connect: PARAM_REQUEST_LIST / _READ / PARAM_SET, MISSION_REQUEST_LIST
  (no mission: count 0), AUTOPILOT_VERSION; STATUSTEXT for arming, mode changes and failsafes.

Pacing: sim time runs ``speed_factor`` times the wall clock; when the machine cannot keep up it runs
flat out (the client follows ``time_boot_ms``). Faults (loss, latency, a cut at a sim time) act at
the vehicle's end of the link, on the sim clock.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from tasks.vehicle import px4
from tasks.vehicle.link import Link, mavutil
from tasks.vehicle.sitl_config import SitlConfig
from tasks.vehicle.sitl_fc import ON_GROUND, WARNING, Setpoint, VehicleSim
from tasks.vehicle.sitl_messages import BUILDERS

__all__ = ["Sitl", "SitlConfig", "command_id", "SYSTEM_ID", "COMPONENT_ID"]

M = mavutil.mavlink
SYSTEM_ID, COMPONENT_ID = 1, 1
PARAMS = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_LAND_SPEED", "BAT1_N_CELLS", "BAT1_CAPACITY", "MAV_SYS_ID",
          "MAV_TYPE")
"""The parameters a ground station sees (all REAL32); COM_OF_LOSS_T and MPC_LAND_SPEED can be set."""
# Stream name -> (message id, rate field of StreamRates).
STREAMS = {"HEARTBEAT": (0, "heartbeat_hz"), "LOCAL_POSITION_NED": (32, "local_position_hz"),
           "ATTITUDE_QUATERNION": (31, "attitude_quaternion_hz"), "ATTITUDE": (30, "attitude_hz"),
           "SYS_STATUS": (1, "sys_status_hz"), "BATTERY_STATUS": (147, "battery_status_hz"),
           "EXTENDED_SYS_STATE": (245, "extended_sys_state_hz")}


def command_id(name_or_id: str | int) -> int:
    """MAV_CMD id of ``400``, ``MAV_CMD_COMPONENT_ARM_DISARM`` or ``COMPONENT_ARM_DISARM``; ValueError if unknown."""
    s = str(name_or_id).strip()
    if s.isdigit():
        return int(s)
    name = s.upper()
    name = name if name.startswith("MAV_CMD_") else "MAV_CMD_" + name
    value = getattr(M, name, None)
    if not isinstance(value, int):
        raise ValueError(f"unknown MAV_CMD '{name_or_id}' (a number, or a name such as MAV_CMD_DO_GRIPPER)")
    return value


class Sitl:
    """The MAVLink vehicle over the task's world (module docstring): ``start``/``stop`` a background
    thread, or ``run`` blocking. The link is bound when this is built."""

    def __init__(self, world_dir: Path, listen: str = "udp:127.0.0.1:14540", cfg: SitlConfig = SitlConfig()):
        self.cfg = cfg
        self.world_dir = Path(world_dir)
        self.fc = VehicleSim(world_dir, cfg)
        self.link = Link(listen, source_system=SYSTEM_ID, source_component=COMPONENT_ID, faults=cfg.faults,
                         clock=lambda: self.fc.t)
        self.statustexts: list[tuple[float, int, str]] = []
        """(sim time, MAV_SEVERITY, text) of every STATUSTEXT the vehicle sent (or meant to: the link may
        have dropped it)."""
        self._n_events = 0
        self._period = {name: 1.0 / getattr(cfg.rates, f) for name, (_, f) in STREAMS.items()}
        self._due = dict.fromkeys(STREAMS, 0.0)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None
        """What ended the background thread, if it failed."""
        self.wall_s = self.sim_s = self.busy_s = 0.0

    # -- state for tests and callers -----------------------------------------------------------------
    @property
    def sim_time(self) -> float:
        return self.fc.t

    @property
    def mode(self) -> str:
        """PX4 mode name (``tasks.vehicle.px4.mode_name``): LOITER, OFFBOARD, LAND, ..."""
        return self.fc.mode

    @property
    def armed(self) -> bool:
        return self.fc.armed

    @property
    def speed_factor_achieved(self) -> float:
        """Sim seconds per wall second over the ``run`` calls so far."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("nan")

    def telemetry(self):
        """The truth so far as ``fly_placement`` records it (``tasks.sim.flight.Telemetry``)."""
        return self.fc.telemetry()

    # -- running -------------------------------------------------------------------------------------
    def start(self) -> None:
        """Run in a background thread until ``stop``."""
        if self._thread is not None:
            raise RuntimeError("SITL already started")
        self._stop.clear()

        def body():
            try:
                self.run(self._stop)
            except BaseException as e:  # kept for stop() to raise in the caller's thread
                self.error = e

        self._thread = threading.Thread(target=body, name="sitl", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread, join it and close the link; re-raises what ended it, if anything."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self.link.close()
        if self.error is not None:
            raise self.error

    def __enter__(self) -> Sitl:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def run(self, stop_event: threading.Event | None = None, duration_s: float | None = None) -> None:
        """Run (blocking) until ``stop_event`` is set or ``duration_s`` sim seconds have passed."""
        stop_event = stop_event or self._stop
        fc, speed = self.fc, self.cfg.speed_factor
        t_end = None if duration_s is None else fc.t + duration_s
        wall0 = anchor_wall = time.monotonic()
        sim0 = anchor_sim = fc.t
        busy = 0.0
        try:
            while not stop_event.is_set() and (t_end is None or fc.t < t_end - 1e-9):
                self._poll()
                now = time.monotonic()
                due = anchor_wall + (fc.t - anchor_sim) / speed
                if now < due:
                    time.sleep(min(due - now, 0.002))
                    continue
                if now - due > 0.25:  # cannot keep up: flat out from here, never a burst to catch up
                    anchor_wall, anchor_sim = now, fc.t
                fc.step()
                self._send_streams()
                self._send_events()
                busy += time.monotonic() - now
        finally:
            self.wall_s += time.monotonic() - wall0
            self.sim_s += fc.t - sim0
            self.busy_s += busy

    # -- incoming ------------------------------------------------------------------------------------
    def _poll(self) -> None:
        for _ in range(64):
            msg = self.link.recv(0.0)
            if msg is None:
                return
            ts = getattr(msg, "target_system", 0)
            if ts not in (0, SYSTEM_ID):
                continue
            handler = getattr(self, "_on_" + msg.get_type().lower(), None)
            if handler is not None:
                handler(msg)

    def _ack(self, msg, command: int, result: int) -> None:
        self.link.send(self.link.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                        msg.get_srcComponent()))

    def _on_command_long(self, msg) -> None:
        self._command(msg, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7])

    def _on_command_int(self, msg) -> None:
        self._command(msg, [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z])

    def _command(self, msg, p: list[float]) -> None:
        if getattr(msg, "target_component", 0) not in (0, COMPONENT_ID):
            return
        cmd, fc = msg.command, self.fc
        if self.cfg.reject_command is not None and cmd == self.cfg.reject_command:
            return self._ack(msg, cmd, M.MAV_RESULT_DENIED)
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                ok, why = fc.arm()
            else:
                ok, why = fc.disarm(force=int(round(p[1])) == px4.FORCE_DISARM_MAGIC)
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        elif cmd == M.MAV_CMD_DO_SET_MODE:
            result, why = self._set_mode(int(p[0]), int(p[1]), int(p[2]))
        elif cmd == M.MAV_CMD_NAV_LAND:
            ok, why = fc.request_mode("LAND")
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        elif cmd == M.MAV_CMD_DO_SET_ACTUATOR:
            ok, why = fc.set_arm_targets(p)
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        elif cmd == M.MAV_CMD_DO_GRIPPER:
            veh = fc.robot.vehicle
            if veh is not None and int(round(p[0])) not in (0, veh.gripper_instance):
                ok, why = False, f"gripper instance {p[0]:g} unknown"
            else:
                ok, why = fc.gripper(int(round(p[1])))
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        elif cmd in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            mid = 148 if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else int(p[0])
            builder = self._builder(mid)
            self._ack(msg, cmd, M.MAV_RESULT_ACCEPTED if builder else M.MAV_RESULT_DENIED)
            if builder:
                self.link.send(builder())
            return
        elif cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            result, why = self._set_interval(int(p[0]), p[1]), ""
        else:
            result, why = M.MAV_RESULT_UNSUPPORTED, ""
        self._ack(msg, cmd, result)
        if why:
            fc.events.append((fc.t, WARNING, why))

    def _set_mode(self, base_mode: int, main: int, sub: int) -> tuple[int, str]:
        if not base_mode & px4.BASE_MODE_CUSTOM:
            return M.MAV_RESULT_UNSUPPORTED, "Only PX4 custom modes are supported"
        ok, why = self.fc.request_mode(px4.mode_name(px4.custom_mode(main, sub)))
        return {True: M.MAV_RESULT_ACCEPTED, None: M.MAV_RESULT_TEMPORARILY_REJECTED,
                False: M.MAV_RESULT_DENIED}[ok], why

    def _on_set_mode(self, msg) -> None:
        c = msg.custom_mode
        result, why = self._set_mode(msg.base_mode, (c >> 16) & 0xFF, (c >> 24) & 0xFF)
        self._ack(msg, M.MAV_CMD_DO_SET_MODE, result)
        if why:
            self.fc.events.append((self.fc.t, WARNING, why))

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        name = next((n for n, (i, _) in STREAMS.items() if i == msg_id), None)
        if name is None:
            return M.MAV_RESULT_DENIED
        rate = getattr(self.cfg.rates, STREAMS[name][1])
        self._period[name] = (np.inf if interval_us < 0 else 1.0 / rate if interval_us == 0
                              else max(interval_us * 1e-6, self.fc.period))
        self._due[name] = self.fc.t
        return M.MAV_RESULT_ACCEPTED

    def _on_set_position_target_local_ned(self, msg) -> None:
        if msg.coordinate_frame != M.MAV_FRAME_LOCAL_NED:
            return  # PX4 takes LOCAL_NED and BODY_NED; the flow speaks LOCAL_NED only
        m, nan = msg.type_mask, float("nan")

        def axes(vals, bits):
            return [nan if m & b else v for v, b in zip(vals, bits)]

        T = M
        p = axes((msg.x, msg.y, msg.z), (T.POSITION_TARGET_TYPEMASK_X_IGNORE, T.POSITION_TARGET_TYPEMASK_Y_IGNORE,
                                         T.POSITION_TARGET_TYPEMASK_Z_IGNORE))
        v = axes((msg.vx, msg.vy, msg.vz), (T.POSITION_TARGET_TYPEMASK_VX_IGNORE,
                                            T.POSITION_TARGET_TYPEMASK_VY_IGNORE, T.POSITION_TARGET_TYPEMASK_VZ_IGNORE))
        a = axes((msg.afx, msg.afy, msg.afz), (T.POSITION_TARGET_TYPEMASK_AX_IGNORE,
                                               T.POSITION_TARGET_TYPEMASK_AY_IGNORE,
                                               T.POSITION_TARGET_TYPEMASK_AZ_IGNORE))
        yaw = nan if m & T.POSITION_TARGET_TYPEMASK_YAW_IGNORE else msg.yaw
        yaw_rate = nan if m & T.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE else msg.yaw_rate
        self.fc.on_setpoint(Setpoint(self.fc.t, p, v, a, yaw, yaw_rate, msg.time_boot_ms / 1000.0))

    def _param_value(self, name: str) -> float:
        fc, b = self.fc, self.cfg.battery
        return float({"COM_OF_LOSS_T": fc.loss_timeout_s, "COM_OBL_RC_ACT": 5, "MPC_LAND_SPEED": fc.land_speed_mps,
                      "BAT1_N_CELLS": b.cells, "BAT1_CAPACITY": b.capacity_mah, "MAV_SYS_ID": SYSTEM_ID,
                      "MAV_TYPE": M.MAV_TYPE_QUADROTOR}[name])

    def _send_param(self, i: int) -> None:
        name = PARAMS[i]
        self.link.send(self.link.mav.param_value_encode(name.encode(), self._param_value(name),
                                                        M.MAV_PARAM_TYPE_REAL32, len(PARAMS), i))

    def _on_param_request_list(self, msg) -> None:
        for i in range(len(PARAMS)):
            self._send_param(i)

    def _on_param_request_read(self, msg) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
        if msg.param_index >= 0 and msg.param_index < len(PARAMS):
            self._send_param(msg.param_index)
        elif name in PARAMS:
            self._send_param(PARAMS.index(name))

    def _on_param_set(self, msg) -> None:
        name = msg.param_id.rstrip("\x00")
        if name not in PARAMS:
            return
        if name == "COM_OF_LOSS_T" and msg.param_value > 0:
            self.fc.loss_timeout_s = float(msg.param_value)
        elif name == "MPC_LAND_SPEED" and msg.param_value > 0:
            self.fc.land_speed_mps = float(msg.param_value)
        self._send_param(PARAMS.index(name))  # the value now (unchanged for a read-only parameter)

    def _on_mission_request_list(self, msg) -> None:
        self.link.send(self.link.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                          getattr(msg, "mission_type", 0)))

    # -- outgoing ------------------------------------------------------------------------------------
    def _send_streams(self) -> None:
        t = self.fc.t
        for name in STREAMS:
            if t + 1e-9 >= self._due[name]:
                self.link.send(self._builder(STREAMS[name][0])())
                nxt = self._due[name] + self._period[name]
                self._due[name] = nxt if nxt > t else t + self._period[name]

    def _send_events(self) -> None:
        events = self.fc.events
        while self._n_events < len(events):
            t, severity, text = events[self._n_events]
            self._n_events += 1
            self.statustexts.append((t, severity, text))
            self.link.send(self.link.mav.statustext_encode(severity, text.encode()[:50]))

    def _builder(self, msg_id: int):
        """A function building message ``msg_id`` now, or None if the vehicle does not produce it."""
        build = BUILDERS.get(msg_id)
        return None if build is None else (lambda: build(self))

    # -- the truth file ------------------------------------------------------------------------------
    def write_truth(self, path) -> Path:
        """Write the ground-truth record: ``path`` (.npz, the telemetry arrays) and its sibling ``.json``
        (events, contacts, release, the link's counts), each atomically; returns the .npz path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tel = self.telemetry()
        fc = self.fc
        info = {"task_dir": str(fc.task_dir), "world": str(self.world_dir), "t_release": _finite(tel.t_release),
                "contact_t": list(map(float, tel.contact_t)), "contact_pairs": tel.contact_pairs,
                "final_contacts": tel.final_contacts, "diverged": tel.diverged, "max_slip_m": tel.max_slip_m,
                "obj_speed_final_mps": _finite(tel.obj_speed_final_mps), "sim_time_s": tel.sim_time_s,
                "history": [{"t": t, "event": e} for t, e in fc.history],
                "statustexts": [{"t": t, "severity": s, "text": x} for t, s, x in self.statustexts],
                "mode": fc.mode, "armed": fc.armed, "landed": fc.landed_state() == ON_GROUND,
                "battery_remaining": fc.battery.remaining, "speed_factor": self.cfg.speed_factor,
                "speed_factor_achieved": _finite(self.speed_factor_achieved),
                "link": {"sent": self.link.n_sent, "received": self.link.n_recv, "dropped": self.link.n_dropped}}
        json_path = path.with_suffix(".json")
        _atomic_write(path, lambda f: np.savez(f, **tel.arrays()))
        _atomic_write(json_path, lambda f: f.write(json.dumps(info, indent=1, default=_nan_safe).encode()))
        return path


def _finite(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def _nan_safe(o):
    return float(o) if isinstance(o, np.floating) else str(o)


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
