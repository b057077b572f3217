"""Helpers for the SITL tests: a free port, a plain-pymavlink ground station, a placement flown over MAVLink."""

from __future__ import annotations

import bisect
import socket
import threading
import time

import numpy as np

from tasks.vehicle.link import mavutil

M = mavutil.mavlink
SPEED = 4.0
"""Speed factor of the test SITLs."""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Gcs:
    """A ground station of plain pymavlink: a reader thread keeps every message; an optional setpoint
    function is called on every second LOCAL_POSITION_NED (25 Hz of the vehicle's clock) and sent."""

    def __init__(self, port: int, system: int = 245, component: int = 190):
        self.c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system,
                                            source_component=component)
        self.msgs: list = []  # (wall time received, message), in order
        self.times: list = []
        self.trimmed = 0  # messages dropped from the front (global index = local index + trimmed)
        self.cv = threading.Condition()
        self.setpoint_fn = None
        """Called with the vehicle time (s) and the last LOCAL_POSITION_NED; returns a setpoint message."""
        self.n_lpn = 0
        self._stop = threading.Event()
        self.c.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            msg = self.c.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_type() == "LOCAL_POSITION_NED":
                self.n_lpn += 1
                fn = self.setpoint_fn
                if fn is not None and self.n_lpn % 2 == 0:
                    self.c.mav.send(fn(msg.time_boot_ms / 1000.0, msg))
            with self.cv:
                if len(self.msgs) > 40000:
                    del self.msgs[:20000], self.times[:20000]
                    self.trimmed += 20000
                now = time.monotonic()
                self.msgs.append((now, msg))
                self.times.append(now)
                self.cv.notify_all()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.c.close()

    def wait(self, type_: str, cond=None, timeout: float = 5.0, after: float | None = None):
        """The first message of ``type_`` (received after wall time ``after``, default now) meeting
        ``cond``; None after ``timeout`` wall seconds."""
        after = time.monotonic() if after is None else after
        end = time.monotonic() + timeout
        with self.cv:
            g = bisect.bisect_left(self.times, after) + self.trimmed  # global index of the next to look at
            while True:
                for _, m in self.msgs[max(0, g - self.trimmed):]:
                    g += 1
                    if m.get_type() == type_ and (cond is None or cond(m)):
                        return m
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self.cv.wait(left)

    def last(self, type_: str):
        with self.cv:
            return next((m for _, m in reversed(self.msgs) if m.get_type() == type_), None)

    def command(self, cmd: int, *params: float, timeout: float = 2.0, retries: int = 0) -> int | None:
        """Send COMMAND_LONG ``cmd`` (params padded to 7) and return its ACK's result (None: no ACK)."""
        p = list(params) + [0.0] * (7 - len(params))
        for k in range(retries + 1):
            t0 = time.monotonic()
            self.c.mav.command_long_send(1, 1, cmd, k, *p)
            ack = self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout, after=t0)
            if ack is not None:
                return ack.result
        return None

    def set_mode(self, name: str, **kw) -> int | None:
        from tasks.vehicle import px4

        main, sub = px4.mode_of_name(name)
        return self.command(M.MAV_CMD_DO_SET_MODE, px4.BASE_MODE_CUSTOM, main, sub, **kw)

    def setpoint_msg(self, p_ned, yaw_ned: float, v_ned=(0, 0, 0), a_ned=(0, 0, 0), t_s: float = 0.0,
                     yaw_rate_ned: float | None = None):
        """SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration, yaw and (if given) yaw rate."""
        mask = M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE if yaw_rate_ned is None else 0
        return self.c.mav.set_position_target_local_ned_encode(
            int(t_s * 1000), 1, 1, M.MAV_FRAME_LOCAL_NED, mask, *map(float, p_ned), *map(float, v_ned),
            *map(float, a_ned), float(yaw_ned), float(yaw_rate_ned or 0.0))

    def hold_here(self, p_ned, yaw_ned: float) -> None:
        """Stream a fixed setpoint from now on."""
        self.setpoint_fn = lambda t, _m: self.setpoint_msg(p_ned, yaw_ned, t_s=t)

    def vehicle_time(self) -> float:
        m = self.last("LOCAL_POSITION_NED")
        return -1.0 if m is None else m.time_boot_ms / 1000.0

    def wait_vehicle_time(self, t_s: float, timeout: float = 20.0) -> bool:
        """Wait until the vehicle's clock reads ``t_s`` seconds."""
        return self.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 1000 * t_s, timeout,
                         after=0.0) is not None


def start_offboard(gcs: Gcs, sitl, p_ned=None, yaw_ned=None) -> None:
    """Stream a hold setpoint (default: where the vehicle is), switch to OFFBOARD after 1.2 s and arm."""
    from tasks.vehicle.px4 import mode_name

    lpn = gcs.wait("LOCAL_POSITION_NED", after=0.0)
    assert lpn is not None, "no LOCAL_POSITION_NED"
    if p_ned is None:
        p_ned = (lpn.x, lpn.y, lpn.z)
    gcs.hold_here(p_ned, start_yaw_ned(sitl) if yaw_ned is None else yaw_ned)
    assert gcs.wait_vehicle_time(gcs.vehicle_time() + 1.2)
    assert gcs.set_mode("OFFBOARD", retries=2) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, retries=2) == M.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", lambda m: m.base_mode & 128 and mode_name(m.custom_mode) == "OFFBOARD")


def start_yaw_ned(sitl) -> float:
    """The PX4 heading of the vehicle's start pose."""
    from tasks.sim.controllers import yaw_of
    from tasks.vehicle.ned import yaw_ned_from_world

    return yaw_ned_from_world(yaw_of(sitl.fc.T_base0[:3, :3]), sitl.cfg.local_frame)


def true_base_position(sitl) -> np.ndarray:
    return np.asarray(sitl.telemetry().base_pose[-1][:3])


def hand_flow(gt, up: float = 0.12, speed: float = 0.3, n: int = 40):
    """(t (T,), Ts_world_ee (T, 4, 4)) of ``tests_support.hand_ee_path`` (as tests/tasks/test_execute.py flies)."""
    from tests_support import hand_ee_path

    return hand_ee_path(gt, up, speed, n)


class PlacementDriver:
    """Flies ``fly_placement``'s sequence (settle, track, hold, release, retreat, wait: ``VehiclePlan``) over
    MAVLink, on the vehicle's clock: base setpoints (position, velocity, acceleration, yaw) and the arm's IK joints as
    DO_SET_ACTUATOR on every second LOCAL_POSITION_NED (25 Hz), IK on the vehicle's estimated pose."""

    def __init__(self, gcs: Gcs, sitl, t_ref, Ts_world_ee, fc, settle_s: float = 2.0, send_yaw_rate: bool = True):
        from tasks.robot import T_world_ee_from_joints
        from tasks.vehicle.plan import VehiclePlan

        self.gcs, self.sitl, self.fc, self.settle_s, self.send_yaw_rate = gcs, sitl, fc, settle_s, send_yaw_rate
        self.robot = sitl.fc.robot
        T_b0 = sitl.fc.T_base0
        self.T_ee0 = T_world_ee_from_joints(T_b0, sitl.fc.q0, self.robot)
        self.plan = VehiclePlan(np.asarray(t_ref, float), np.asarray(Ts_world_ee, float), T_b0, self.T_ee0,
                                self.robot, fc)
        self.q = np.asarray(sitl.fc.q0, float).copy()
        self.t_off = None
        self.t_release = None
        self.done = threading.Event()

    def _base_pose_est(self, lpn) -> np.ndarray:
        from tasks.vehicle.ned import R_world_flu_from_q_ned_frd, world_from_ned

        fr = self.sitl.cfg.local_frame
        aq = self.gcs.last("ATTITUDE_QUATERNION")
        T = np.eye(4)
        T[:3, :3] = R_world_flu_from_q_ned_frd([aq.q1, aq.q2, aq.q3, aq.q4], fr)
        T[:3, 3] = world_from_ned([lpn.x, lpn.y, lpn.z], fr)
        return T

    def _reference(self, tau: float):
        """``VehiclePlan``'s sequence on the driver's clock ``tau`` (seconds since OFFBOARD): the settle lasts
        ``settle_s``; the gripper opens as the release begins; done ``after_release_s`` after it."""
        from tasks.vehicle.plan import RELEASE

        plan, tp = self.plan, tau - self.settle_s
        sp = plan.settle(tau) if tp < 0 else plan.sample(tp)
        if sp.phase >= RELEASE and self.t_release is None:
            self.t_release = tau
            self.gcs.c.mav.command_long_send(1, 1, M.MAV_CMD_DO_GRIPPER, 0, 1, 0, 0, 0, 0, 0, 0)
        if tp >= plan.t_release + self.fc.after_release_s:
            self.done.set()
        return sp.T_world_ee, sp.p_world, sp.v_world, sp.a_world, sp.yaw, sp.yaw_rate

    def __call__(self, t: float, lpn):
        from tasks.sim.controllers import arm_ik
        from tasks.vehicle.arm_map import actuator_params_from_joints
        from tasks.vehicle.ned import ned_from_world, vec_ned_from_world, yaw_ned_from_world

        fr = self.sitl.cfg.local_frame
        T_ee, p, v, a, yaw, yaw_rate = self._reference(0.0 if self.t_off is None else t - self.t_off)
        if self.t_off is not None:
            self.q = arm_ik(self._base_pose_est(lpn), self.q, T_ee, self.robot, self.sitl.cfg.controller)
            params = actuator_params_from_joints(self.q, self.robot)
            self.gcs.c.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_ACTUATOR, 0, *params)
        return self.gcs.setpoint_msg(ned_from_world(p, fr), yaw_ned_from_world(yaw, fr), vec_ned_from_world(v, fr),
                                     vec_ned_from_world(a, fr), t_s=t,
                                     yaw_rate_ned=-yaw_rate if self.send_yaw_rate else None)

    def fly(self, timeout_s: float = 120.0) -> None:
        """Stream, switch to OFFBOARD, arm, fly the sequence; returns when it is done."""
        self.gcs.setpoint_fn = self
        assert self.gcs.wait_vehicle_time(self.gcs.vehicle_time() + 1.2)
        assert self.gcs.set_mode("OFFBOARD", retries=2) == M.MAV_RESULT_ACCEPTED
        assert self.gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, retries=2) == M.MAV_RESULT_ACCEPTED
        self.t_off = self.gcs.vehicle_time()
        assert self.done.wait(timeout_s), "the placement did not finish"
        self.gcs.setpoint_fn = None


def object_flow(gt, t, Ts_world_ee):
    """The ``ObjectFlow`` of EE poses ``Ts_world_ee`` (T, 4, 4) at ``t`` carrying the true object (for ``execute``)."""
    import dataclasses
    import typing

    from artifacts.flow import ObjectFlow
    from artifacts.geometry import inv_T

    To0 = gt.T_world_ee_start @ inv_T(gt.T_world_ee_grasp) @ gt.T_world_obj_view
    Tobj = Ts_world_ee @ inv_T(gt.T_world_ee_start) @ To0
    kw = dict(P=Tobj[:, None, :3, 3].copy(), Ts_world_obj=Tobj, Ts_world_ee=Ts_world_ee, t=t, min_clearance_m=0.1,
              smoothness_cost=0.0, n_iterations=0, solver="hand", converged=True, flow_valid=True)
    hints = typing.get_type_hints(ObjectFlow)
    for f in dataclasses.fields(ObjectFlow):  # fields later stages add get neutral values
        if f.name not in kw and f.default is dataclasses.MISSING:
            kw[f.name] = np.zeros((0, 3)) if hints[f.name] is np.ndarray else hints[f.name]()
    return ObjectFlow(**kw)
