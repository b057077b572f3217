"""Offboard client of a PX4 vehicle over MAVLink 2 (pymavlink): state, commands with ACKs, setpoint stream.

Threads: a reader (every message in: state, COMMAND_ACKs, STATUSTEXTs; the link's tap records it),
our HEARTBEAT at ``heartbeat_hz``, and the setpoint streamer (``SET_POSITION_TARGET_LOCAL_NED`` of the
base at ``setpoint_hz`` and the arm's ``MAV_CMD_DO_SET_ACTUATOR`` at ``arm_hz``, both on the
vehicle's clock). Commands (mode, arming, gripper) are sent from the caller's thread and wait for
their COMMAND_ACK, resent with a rising confirmation count; a mode or arming change counts only once
the vehicle's HEARTBEAT shows it. The vehicle's clock is its ``time_boot_ms``, so a SITL run N times
faster than the wall clock is followed at its own pace.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tasks.errors import TransientError
from tasks.vehicle import px4
from tasks.vehicle.config import VehicleConfig
from tasks.vehicle.link import Link, mavutil
from tasks.vehicle.ned import (
    R_world_flu_from_q_ned_frd,
    ned_from_world,
    vec_ned_from_world,
    vec_world_from_ned,
    world_from_ned,
    yaw_ned_from_world,
    yaw_rate_ned_from_world,
)

__all__ = ["VehicleState", "VehicleClient", "CommandFailed", "LinkLost"]

M = mavutil.mavlink
# Position, velocity, acceleration (not force: FORCE_SET stays clear), yaw and yaw rate are all used: without
# the turn's rate the vehicle's yaw loop lags a turn and, integrated, keeps a heading offset at the set-down.
TYPE_MASK = 0
RESULTS = {getattr(M, k): k[len("MAV_RESULT_"):] for k in dir(M)
           if k.startswith("MAV_RESULT_") and k != "MAV_RESULT_ENUM_END"}


class CommandFailed(Exception):
    """A command was refused by the vehicle, or its effect never showed in the HEARTBEAT."""


class LinkLost(TransientError):
    """No answer from the vehicle: no HEARTBEAT in time, or no COMMAND_ACK after every resend."""


@dataclass
class VehicleState:
    """What the vehicle last reported (world frame, converted at the link boundary)."""

    autopilot: int = -1
    """HEARTBEAT.autopilot (MAV_AUTOPILOT_PX4 is 12)."""
    armed: bool = False
    """HEARTBEAT base_mode's armed flag."""
    mode: str = "UNKNOWN"
    """PX4 mode name from HEARTBEAT.custom_mode."""
    heartbeat_wall: float = 0.0
    """Wall (monotonic) time of the last vehicle HEARTBEAT; 0 before the first."""
    p_world: np.ndarray | None = None
    """(3,) base position from LOCAL_POSITION_NED, metres; None before the first."""
    v_world: np.ndarray | None = None
    """(3,) base velocity, m/s."""
    t_pos_s: float | None = None
    """The vehicle's clock at that LOCAL_POSITION_NED, seconds."""
    R_world_base: np.ndarray | None = None
    """(3, 3) base attitude (FLU axes in the world) from ATTITUDE_QUATERNION; None before the first."""
    battery_frac: float | None = None
    """SYS_STATUS.battery_remaining / 100; None when not reported."""
    landed_state: int = 0
    """EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
    time_boot_s: float | None = None
    """The vehicle's clock at its last timestamped message, seconds."""
    time_boot_wall: float = 0.0
    """Wall (monotonic) time that message arrived."""
    last_msg_wall: float = 0.0
    """Wall (monotonic) time of the last message of any kind from the vehicle; 0 before the first."""

    @property
    def autopilot_px4(self) -> bool:
        return self.autopilot == M.MAV_AUTOPILOT_PX4


class VehicleClient:
    """One connection to one vehicle (system ``target_system``); see the module docstring."""

    def __init__(self, url: str, cfg: VehicleConfig, tap: Callable[[str, object, bytes], None] | None = None,
                 on_event: Callable[[str, str, str], None] | None = None):
        self.cfg = cfg
        self.link = Link(url, source_system=cfg.system_id, source_component=cfg.component_id, tap=tap)
        self.on_event = on_event or (lambda kind, text, level: None)
        self.state = VehicleState()
        self.target_system, self.target_component = 1, 1
        self._lock = threading.Lock()
        self._acks: dict[int, tuple[int, float]] = {}
        self._ack_cv = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._clock_samples: deque = deque(maxlen=400)
        self.sent_setpoints: deque = deque(maxlen=4000)
        """Vehicle-clock times of the setpoints sent (the rate check reads them)."""
        self.statustexts: list[str] = []
        self.setpoint_fn: Callable[[float], object] | None = None
        self.arm_fn: Callable[[float, VehicleState], np.ndarray | None] | None = None
        self.on_setpoint: Callable[[float, object], None] | None = None
        self.stream_error: str | None = None
        """Why the setpoint streamer stopped on its own (an exception in it), or None."""

    # -- threads -----------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the reader and our heartbeat (setpoints stream once ``stream()`` is called)."""
        for fn, name in ((self._reader, "mavlink-reader"), (self._heartbeat, "mavlink-heartbeat")):
            th = threading.Thread(target=fn, name=name, daemon=True)
            th.start()
            self._threads.append(th)

    def close(self) -> None:
        """Stop every thread and close the link."""
        self._stop.set()
        for th in self._threads:
            th.join(timeout=2.0)
        self.link.close()

    def _heartbeat(self) -> None:
        while not self._stop.is_set():
            self.link.send(self.link.mav.heartbeat_encode(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID,
                                                          0, 0, M.MAV_STATE_ACTIVE))
            self._stop.wait(1.0 / self.cfg.heartbeat_hz)

    def _reader(self) -> None:
        while not self._stop.is_set():
            msg = self.link.recv(timeout=0.05)
            if msg is not None and msg.get_srcSystem() == self.target_system:
                self._handle(msg)

    def _handle(self, msg) -> None:
        now = time.monotonic()
        typ = msg.get_type()
        st, lf = self.state, self.cfg.local_frame
        tb = getattr(msg, "time_boot_ms", None)
        with self._lock:
            st.last_msg_wall = now
            if tb is not None:
                st.time_boot_s, st.time_boot_wall = tb / 1000.0, now
                self._clock_samples.append((now, tb / 1000.0))
            if typ == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
                st.autopilot, st.heartbeat_wall = msg.autopilot, now
                st.armed = bool(msg.base_mode & px4.BASE_MODE_ARMED)
                st.mode = px4.mode_name(msg.custom_mode)
            elif typ == "LOCAL_POSITION_NED":
                st.p_world = world_from_ned([msg.x, msg.y, msg.z], lf)
                st.v_world = vec_world_from_ned([msg.vx, msg.vy, msg.vz], lf)
                st.t_pos_s = msg.time_boot_ms / 1000.0
            elif typ == "ATTITUDE_QUATERNION":
                st.R_world_base = R_world_flu_from_q_ned_frd([msg.q1, msg.q2, msg.q3, msg.q4], lf)
            elif typ == "SYS_STATUS":
                st.battery_frac = None if msg.battery_remaining < 0 else msg.battery_remaining / 100.0
            elif typ == "EXTENDED_SYS_STATE":
                st.landed_state = msg.landed_state
            elif typ == "COMMAND_ACK":
                self._acks[msg.command] = (msg.result, now)
                self._ack_cv.notify_all()
        if typ == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.statustexts.append(text)
            self.on_event("vehicle", text.rstrip("\x00"), "warning" if msg.severity <= M.MAV_SEVERITY_WARNING
                          else "info")

    # -- clock and state -----------------------------------------------------------------------------
    def snapshot(self) -> VehicleState:
        """A copy of the vehicle's last reported state."""
        with self._lock:
            return VehicleState(**vars(self.state))

    def vehicle_time(self) -> float | None:
        """The vehicle's clock now, seconds: its last ``time_boot_ms`` plus the wall time since, at the
        configured speed factor (at most 0.1 s ahead: a stalled vehicle clock is not run past)."""
        with self._lock:
            tb, w = self.state.time_boot_s, self.state.time_boot_wall
        if tb is None:
            return None
        return tb + min((time.monotonic() - w) * self.cfg.speed_factor, 0.1)

    def clock_rate(self) -> float | None:
        """How fast the vehicle's clock ran against the wall clock over the samples kept (None if it did not)."""
        with self._lock:
            s = list(self._clock_samples)
        if len(s) < 2 or s[-1][0] - s[0][0] < 0.2:
            return None
        w, tb = np.array(s).T
        rate = float(np.polyfit(w - w[0], tb, 1)[0])
        return rate if rate > 0 else None

    def silence_s(self) -> tuple[float, float]:
        """Wall seconds since the vehicle's last message and since its last HEARTBEAT.

        Wall time, not the vehicle's: a SITL N times faster streams N times more often, so its silences
        are shorter still, and on a loaded machine it slows down with its own clock; a real vehicle runs
        at 1x, where the two are the same."""
        with self._lock:
            last, hb = self.state.last_msg_wall, self.state.heartbeat_wall
        now = time.monotonic()
        return tuple(float("inf") if w == 0 else now - w for w in (last, hb))

    def wait_connected(self) -> VehicleState:
        """Wait for a PX4 HEARTBEAT, a position estimate and the battery level; LinkLost after the timeout."""
        end = time.monotonic() + self.cfg.connect_timeout_s
        while time.monotonic() < end:
            st = self.snapshot()
            if st.heartbeat_wall and st.p_world is not None and st.battery_frac is not None and self.clock_rate():
                return st
            time.sleep(0.02)
        st = self.snapshot()
        what = ("no HEARTBEAT" if not st.heartbeat_wall else "no LOCAL_POSITION_NED" if st.p_world is None
                else "no SYS_STATUS battery" if st.battery_frac is None else "its clock did not advance")
        raise LinkLost(f"{self.link.url}: {what} from the vehicle within {self.cfg.connect_timeout_s:g} s")

    # -- commands ------------------------------------------------------------------------------------
    def command(self, command: int, params: list[float], what: str) -> None:
        """Send a COMMAND_LONG and wait for its ACK, resending up to ``command_retries`` times.
        CommandFailed if refused, LinkLost if never answered."""
        p = (list(params) + [0.0] * 7)[:7]
        for confirmation in range(self.cfg.command_retries + 1):
            with self._lock:
                self._acks.pop(command, None)
            self.link.send(self.link.mav.command_long_encode(self.target_system, self.target_component, command,
                                                             min(confirmation, 255), *p))
            end = time.monotonic() + self.cfg.command_timeout_s
            with self._lock:
                while command not in self._acks and time.monotonic() < end:
                    self._ack_cv.wait(timeout=max(end - time.monotonic(), 0.001))
                ack = self._acks.get(command)
            if ack is None:
                continue
            if ack[0] == M.MAV_RESULT_IN_PROGRESS:
                continue
            if ack[0] != M.MAV_RESULT_ACCEPTED:
                raise CommandFailed(f"{what}: the vehicle answered {RESULTS.get(ack[0], ack[0])}")
            return
        raise LinkLost(f"{what}: no COMMAND_ACK after {self.cfg.command_retries + 1} tries")

    def command_nowait(self, command: int, params: list[float]) -> None:
        """Send a COMMAND_LONG without waiting (a stream: the next one supersedes a lost one)."""
        p = (list(params) + [0.0] * 7)[:7]
        self.link.send(self.link.mav.command_long_encode(self.target_system, self.target_component, command, 0, *p))

    def _confirm(self, ok: Callable[[VehicleState], bool], what: str) -> None:
        end = time.monotonic() + self.cfg.mode_confirm_s
        while time.monotonic() < end:
            if ok(self.snapshot()):
                return
            time.sleep(0.01)
        st = self.snapshot()
        raise CommandFailed(f"{what}: accepted, but the vehicle's HEARTBEAT still says {st.mode}, "
                            f"{'armed' if st.armed else 'disarmed'}")

    def set_mode(self, name: str) -> None:
        """Request a PX4 mode and wait until the vehicle's HEARTBEAT shows it."""
        main, sub = px4.mode_of_name(name)
        self.command(M.MAV_CMD_DO_SET_MODE, [px4.BASE_MODE_CUSTOM, main, sub], f"mode {name}")
        want = "LOITER" if name.upper() == "HOLD" else name.upper()
        self._confirm(lambda s: s.mode == want, f"mode {name}")
        self.on_event("mode", want, "info")

    def arm(self, arm: bool = True, force: bool = False) -> None:
        """Arm (or disarm) and wait until the HEARTBEAT shows it."""
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1.0 if arm else 0.0, px4.FORCE_DISARM_MAGIC if force else 0],
                     "arm" if arm else "disarm")
        self._confirm(lambda s: s.armed == arm, "arm" if arm else "disarm")
        self.on_event("arm", "armed" if arm else "disarmed", "info")

    def gripper(self, grab: bool, instance: int, wait: bool = True) -> None:
        """``MAV_CMD_DO_GRIPPER``: grab or release."""
        params = [float(instance), float(px4.GRIPPER_GRAB if grab else px4.GRIPPER_RELEASE)]
        if wait:
            self.command(M.MAV_CMD_DO_GRIPPER, params, "gripper " + ("grab" if grab else "release"))
        else:
            self.command_nowait(M.MAV_CMD_DO_GRIPPER, params)
        self.on_event("gripper", "grab" if grab else "release", "info")

    # -- setpoints ------------------------------------------------------------------------------------
    def send_setpoint(self, t_vehicle: float, p_world, v_world, a_world, yaw_world: float,
                      yaw_rate_world: float = 0.0) -> None:
        """One ``SET_POSITION_TARGET_LOCAL_NED`` of the base (world frame in, NED on the wire)."""
        lf = self.cfg.local_frame
        p, v, a = ned_from_world(p_world, lf), vec_ned_from_world(v_world, lf), vec_ned_from_world(a_world, lf)
        self.link.send(self.link.mav.set_position_target_local_ned_encode(
            int(t_vehicle * 1000) & 0xFFFFFFFF, self.target_system, self.target_component, M.MAV_FRAME_LOCAL_NED,
            TYPE_MASK, *map(float, p), *map(float, v), *map(float, a), yaw_ned_from_world(yaw_world, lf),
            yaw_rate_ned_from_world(yaw_rate_world)))
        self.sent_setpoints.append(t_vehicle)

    def stream(self) -> None:
        """Start the setpoint streamer: ``setpoint_fn(t_vehicle)`` gives a ``plan.Setpoint`` each tick, and
        ``arm_fn(t_vehicle, state)`` the arm's joint command (or None) each arm tick."""
        th = threading.Thread(target=self._streamer, name="mavlink-setpoints", daemon=True)
        th.start()
        self._threads.append(th)

    def stop_stream(self) -> None:
        """Stop sending setpoints (the streamer thread ends on its next tick)."""
        self.setpoint_fn = None

    def _streamer(self) -> None:
        try:
            self._stream_loop()
        except Exception as e:  # noqa: BLE001 -- the flight loop reads it and aborts with it
            self.stream_error = f"setpoint streamer stopped: {type(e).__name__}: {e}"

    def _stream_loop(self) -> None:
        dt_sp, dt_arm = 1.0 / self.cfg.setpoint_hz, 1.0 / self.cfg.arm_hz
        next_sp = next_arm = None
        while not self._stop.is_set():
            fn = self.setpoint_fn
            if fn is None:
                return
            t = self.vehicle_time()
            if t is None:
                time.sleep(0.005)
                continue
            if next_sp is None:
                next_sp = next_arm = t
            if t >= next_sp:
                sp = fn(t)
                self.send_setpoint(t, sp.p_world, sp.v_world, sp.a_world, sp.yaw, sp.yaw_rate)
                if self.on_setpoint is not None:
                    self.on_setpoint(t, sp)
                # No burst to catch up after a stall: the next setpoint is one period from now.
                next_sp = max(next_sp + dt_sp, t)
            if self.arm_fn is not None and t >= next_arm:
                self.arm_fn(t, self.snapshot())
                next_arm = max(next_arm + dt_arm, t)
            time.sleep(min(dt_sp, dt_arm) / self.cfg.speed_factor / 4)

    def setpoint_rate(self, window_s: float) -> float:
        """Setpoints per vehicle second over the last ``window_s`` vehicle seconds."""
        t = self.vehicle_time()
        if t is None:
            return 0.0
        sent = list(self.sent_setpoints)
        return sum(1 for s in sent if s > t - window_s) / window_s
