"""The SITL's vehicle: the task's true MuJoCo world with the AM, and a PX4-like flight controller on it.

The physics is the executor's (``tasks.execute``): the same composed model, ``AMSim`` (noisy estimate,
rotor noise and lag, wind), the same ``SE3Controller`` at ``flight.control_hz`` with the arm's gravity
feed-forward, the same start (the task's gripper state, the object gripped at ``T_world_obj_start``).
What ``fly_placement`` computes itself arrives here as commands:

- the base reference from the latest ``SET_POSITION_TARGET_LOCAL_NED`` (OFFBOARD), moved on with its
  velocity and acceleration for up to ``setpoint_extrapolate_s``, with its yaw rate (or, if the type
  mask ignores it, the yaw setpoints' own rate) as the turn's feed-forward; or the position where a
  hold mode was entered (LOITER, POSCTL, ALTCTL, ...); or a descent at ``land_speed_mps`` (LAND);
- the arm's joint angles from ``MAV_CMD_DO_SET_ACTUATOR``, ramped from one command to the next over
  the interval between them (at most ``arm_ramp_max_s``), plus ``fly_placement``'s servo integrator
  on the encoder error (at ``flight.arm_hz``), which removes the stiff servos' gravity sag;
- the gripper from ``MAV_CMD_DO_GRIPPER``: a release opens the fingers as ``fly_placement`` does.

Land detector: while the AM, or the object it still holds, touches the scene, the base and arm
integrators freeze (contact would wind them up, as PX4 freezes its integrators on ground contact);
``fly_placement`` freezes them for good from its hold phase instead. Disarmed on its stand (within
``stand_radius_m`` of the start position) the AM is held still: the physics is frozen while the clock
and the telemetry run. A tilt beyond ``flight.max_tilt_rad`` while armed is a failure: the rotors stop.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np

from tasks.errors import TaskFormatError
from tasks.sim.controllers import yaw_of
from tasks.sim.flight import AMSim, Telemetry, obj_rel
from tasks.vehicle import px4
from tasks.vehicle.arm_map import joints_from_actuator_params
from tasks.vehicle.ned import ned_from_world, vec_world_from_ned, world_from_ned, yaw_world_from_ned
from tasks.vehicle.sitl_config import Battery, SitlConfig

__all__ = ["resolve_world", "VehicleSim", "Setpoint", "ON_GROUND", "IN_AIR", "LANDING", "INFO", "WARNING",
           "CRITICAL"]

ON_GROUND, IN_AIR, LANDING = 1, 2, 4  # MAV_LANDED_STATE
CRITICAL, WARNING, NOTICE, INFO = 2, 4, 5, 6  # MAV_SEVERITY
HOLD_MODES = (set(px4.MAIN) - {"AUTO", "OFFBOARD"}) | (set(px4.AUTO_SUB) - {"LAND"})
"""Every other known PX4 mode holds the position where it was entered (no RC, no mission here)."""
FINGERS_CLOSED = -0.05  # below the fingers' closed stop: the force-limited servos squeeze


def resolve_world(path) -> tuple[Path, dict | None]:
    """(task folder, the run's merged config or None) of a task folder or a run folder (``result.json``
    with ``task_dir``); TaskFormatError if it is neither."""
    p = Path(path)
    if (p / "result.json").is_file():
        result = json.loads((p / "result.json").read_text())
        if "task_dir" not in result:
            raise TaskFormatError(f"{p / 'result.json'}: no 'task_dir'")
        config = p / "config.json"
        return Path(result["task_dir"]), (json.loads(config.read_text()) if config.is_file() else None)
    if (p / "sim" / "world.json").is_file() and (p / "task.yaml").is_file():
        return p, None
    raise TaskFormatError(f"{p}: neither a benchmark task folder (task.yaml, sim/world.json) nor a run folder "
                          "(result.json)")


class Setpoint:
    """One SET_POSITION_TARGET_LOCAL_NED in NED, with NaN for what its type_mask ignores."""

    def __init__(self, t: float, p_ned, v_ned, a_ned, yaw_ned: float, yaw_rate_ned: float, time_boot_s: float = 0.0):
        self.t = t
        """Sim time it arrived, seconds."""
        self.time_boot_s = time_boot_s
        """Its own time stamp (the sender's idea of the vehicle clock; 0: none), seconds."""
        self.p, self.v, self.a = (np.asarray(x, float) for x in (p_ned, v_ned, a_ned))
        self.yaw, self.yaw_rate = float(yaw_ned), float(yaw_rate_ned)


class VehicleSim:
    """The AM world of one task and its flight controller (module docstring); ``step`` advances one
    control period. Not thread-safe except ``telemetry()``."""

    def __init__(self, world_dir, cfg: SitlConfig):
        import mujoco

        from tasks.load_task import load_task
        from tasks.robot import T_world_ee_from_joints, load_robot
        from tasks.sim.am_model import compose_world
        from tasks.sim.world import load_world_spec, world_xml

        self.task_dir, _ = resolve_world(world_dir)
        self.cfg, fc = cfg, cfg.flight
        task = load_task(self.task_dir)
        self.robot = robot = load_robot(task.robot)
        spec = load_world_spec(self.task_dir)
        T_obj0 = np.asarray(spec["T_world_obj_start"], float)
        xml, assets = world_xml(spec, T_obj0, free_object=True)
        self.T_base0 = np.asarray(task.gripper.T_world_base, float)
        self.q0 = np.asarray(task.gripper.joint_angles, float)
        model = mujoco.MjModel.from_xml_string(compose_world(xml, robot, cfg.model, self.T_base0), assets)
        # As tasks.execute / fly_placement start: the state, the fingers on the object, the squeeze.
        self.sim = sim = AMSim(model, robot, cfg.controller, cfg.realism, grip=cfg.model.grip)
        sim.set_state(self.T_base0, self.q0)
        if sim.obj >= 0 and sim.grip == "contact":
            sim.close_fingers_on_object()
        sim.d.ctrl[sim.act_fing] = FINGERS_CLOSED if sim.obj >= 0 else 0.0
        self._fk = T_world_ee_from_joints
        dt = model.opt.timestep
        self.n_ctrl = max(1, int(round(1.0 / (fc.control_hz * dt))))
        n_arm = max(self.n_ctrl, int(round(1.0 / (fc.arm_hz * dt)) // self.n_ctrl * self.n_ctrl))
        self.k_arm = n_arm // self.n_ctrl
        self.k_tel = max(1, int(round(1.0 / (fc.telemetry_hz * dt * self.n_ctrl))))
        self.period = self.n_ctrl * dt
        """Control period, sim seconds."""
        self.k = 0
        self.est = sim.estimate()
        self.p_start = self.T_base0[:3, 3].copy()
        # Vehicle state.
        self.armed, self.frozen, self.broken = False, True, False
        self.mode = "LOITER"
        self.hold_p, self.hold_yaw, self.t_mode = self.p_start.copy(), yaw_of(self.T_base0[:3, :3]), 0.0
        self.loss_timeout_s = cfg.offboard_loss_timeout_s
        self.land_speed_mps = cfg.land_speed_mps
        self.setpoint: Setpoint | None = None
        self.stream_t0 = None
        self.ever_offboard = False
        self.yaw_d = self.hold_yaw
        self.t_touch = None
        # Arm servos: ramp from q_from to q_to over [t0, t0 + T], integrator on the encoder error.
        self.q_from, self.q_to, self.ramp_t0, self.ramp_T = self.q0.copy(), self.q0.copy(), 0.0, 0.0
        self.t_last_arm_cmd = -np.inf
        self.q_int = np.zeros_like(self.q0)
        self.T_ee_target = sim.T_world_ee()
        # Gripper and the truth record.
        self.released, self.t_release, self.ever_released = False, float("nan"), False
        self.rel0 = obj_rel(sim) if sim.obj >= 0 else None
        self.thr = np.zeros(4)
        self.pairs: set = set()
        self.touching = self.resting = False
        self.battery = Battery(cfg.battery, robot.base.rotor_radius_m)
        self.events: list[tuple[float, int, str]] = []
        """(sim time, MAV_SEVERITY, text) of every event, in order (the SITL sends them as STATUSTEXT)."""
        self.history: list[tuple[float, str]] = [(0.0, "mode:LOITER")]
        self._lock = threading.Lock()
        self._tel = Telemetry()
        self._final: tuple[float, list] = (float("nan"), [])
        self._sample()

    # -- clock and state ----------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Sim time, seconds."""
        return float(self.sim.d.time)

    def _event(self, severity: int, text: str) -> None:
        self.events.append((self.t, severity, text))

    def _set_mode(self, name: str) -> None:
        if name != self.mode:
            self.mode = name
            self.history.append((self.t, f"mode:{name}"))
            self._event(INFO, f"Mode: {name}")
        x, _, R, _ = self.est
        self.hold_p, self.hold_yaw, self.t_mode = x.copy(), yaw_of(R), self.t
        self.yaw_d = self.hold_yaw
        if name == "OFFBOARD":
            self.ever_offboard = True

    def stand_distance(self) -> float:
        """Distance of the base (estimate) from its start position on the stand, metres."""
        return float(np.linalg.norm(self.est[0] - self.p_start))

    def landed_state(self) -> int:
        """MAV_LANDED_STATE: on the stand or resting on the scene, landing, or in the air."""
        if self.stand_distance() <= self.cfg.stand_radius_m or (not self.armed and self.resting):
            return ON_GROUND
        return LANDING if self.armed and self.mode == "LAND" else IN_AIR

    # -- commands (each returns (accepted, why not)) -----------------------------------------------
    def arm(self) -> tuple[bool, str]:
        if self.broken:
            return False, "Arming denied: simulation diverged"
        if self.est is None:
            return False, "Arming denied: no position estimate"
        if not self.armed:
            self.armed = True
            self.sim.ctrl.ei[:] = 0.0
            self.sim.ctrl.eiR[:] = 0.0
            if self.frozen:  # lifted off the stand with the rotors already at hover thrust
                self.frozen = False
                self.sim.spin_rotors_to_hover()
            self._set_mode(self.mode)  # hold where we are now (or track the setpoints)
            self.history.append((self.t, "armed"))
            self._event(INFO, "Armed by external command")
        return True, ""

    def disarm(self, force: bool = False) -> tuple[bool, str]:
        if not self.armed:
            return True, ""
        if not force and self.landed_state() != ON_GROUND:
            return False, "Disarming denied: not landed"
        self._disarm("Disarmed by external command" + (" (forced)" if force else ""))
        return True, ""

    def _disarm(self, text: str, severity: int = INFO) -> None:
        d = self.sim.d
        self.armed = False
        d.ctrl[self.sim.act_rotor] = 0.0
        d.xfrc_applied[self.sim.base, :3] = 0.0
        if self.stand_distance() <= self.cfg.stand_radius_m:
            self.frozen = True  # back on the stand: it holds the AM still
            d.qvel[:] = 0.0
        self.history.append((self.t, "disarmed"))
        self._event(severity, text)

    def offboard_ready(self) -> bool:
        """Setpoints have streamed for ``min_offboard_stream_s`` and the last is fresh."""
        sp, t = self.setpoint, self.t
        return (sp is not None and self.stream_t0 is not None and t - sp.t <= self.loss_timeout_s
                and t - self.stream_t0 >= self.cfg.min_offboard_stream_s)

    def request_mode(self, name: str) -> tuple[bool | None, str]:
        """Switch to PX4 mode ``name`` (``px4.mode_name``); (True, ""), (None, why: temporarily
        rejected) or (False, why: denied)."""
        if name == "OFFBOARD":
            if not self.offboard_ready():
                return None, "Offboard denied: no setpoint stream"
        elif name != "LAND" and name not in HOLD_MODES:
            return False, f"Mode {name} not supported"
        if name != self.mode:
            self._set_mode(name)
        return True, ""

    def on_setpoint(self, sp: Setpoint) -> None:
        prev = self.setpoint
        if prev is None or sp.t - prev.t > self.loss_timeout_s:
            self.stream_t0 = sp.t
        elif self.cfg.yaw_rate_from_setpoints and not np.isfinite(sp.yaw_rate) and np.isfinite(sp.yaw + prev.yaw):
            # The yaw's own rate as the turn's feed-forward (without it the yaw integrator winds up in a turn
            # and keeps the lag as a heading offset once it freezes at the set-down).
            dt = sp.time_boot_s - prev.time_boot_s
            if not (sp.time_boot_s > 0 and prev.time_boot_s > 0 and 0 < dt <= 0.5):
                dt = sp.t - prev.t
            if 0 < dt <= 0.5:
                lim = self.cfg.max_derived_yaw_rate_radps
                dyaw = (sp.yaw - prev.yaw + np.pi) % (2 * np.pi) - np.pi
                sp.yaw_rate = float(np.clip(dyaw / dt, -lim, lim))
        self.setpoint = sp

    def set_arm_targets(self, params) -> tuple[bool, str]:
        """MAV_CMD_DO_SET_ACTUATOR params (7,): new joint targets, ramped from where the servos are going."""
        veh = self.robot.vehicle
        if veh is None:
            return False, f"robot {self.robot.name}: no actuator mapping"
        if int(round(params[6])) != veh.actuator_set:
            return False, f"actuator set {params[6]:g} unknown (the arm is set {veh.actuator_set})"
        t = self.t
        q_now = self._q_ramp(t)
        self.q_to = joints_from_actuator_params(params, self.robot, self.q_to)
        self.q_from, self.ramp_t0 = q_now, t
        self.ramp_T = min(t - self.t_last_arm_cmd, self.cfg.arm_ramp_max_s) if self.cfg.flight.arm_ramp else 0.0
        self.t_last_arm_cmd = t
        # What the command asks of the EE: the joints on the base pose estimated when it came.
        x, _, R, _ = self.est
        T_b = np.eye(4)
        T_b[:3, :3], T_b[:3, 3] = R, x
        self.T_ee_target = self._fk(T_b, self.q_to, self.robot)
        return True, ""

    def gripper(self, action: int) -> tuple[bool, str]:
        sim = self.sim
        if action == px4.GRIPPER_RELEASE:
            if not self.released:
                sim.open_for_release(self.cfg.flight.release_open_m)
                self.released = self.ever_released = True
                self.t_release = self.t
                self.history.append((self.t, "release"))
                self._event(INFO, "Gripper released")
            return True, ""
        if action == px4.GRIPPER_GRAB:
            sim.d.ctrl[sim.act_fing] = FINGERS_CLOSED
            if self.released:
                self.released = False
                self.history.append((self.t, "grab"))
                self._event(INFO, "Gripper closed")
            return True, ""
        return False, f"gripper action {action} unknown"

    # -- the control period ------------------------------------------------------------------------
    def _q_ramp(self, t: float) -> np.ndarray:
        s = 1.0 if self.ramp_T <= 0 else min(max((t - self.ramp_t0) / self.ramp_T, 0.0), 1.0)
        return self.q_from + s * (self.q_to - self.q_from)

    def _reference(self, t: float, x: np.ndarray):
        """(p_d, v_d, a_d (3,) world, yaw_d, yaw_rate_d) of the current mode."""
        z3 = np.zeros(3)
        fr = self.cfg.local_frame
        sp = self.setpoint
        if self.mode == "OFFBOARD" and sp is not None:
            # From its own time stamp if that reads the vehicle's clock (the link's delay is then made up),
            # else from when it came.
            t_sp = sp.time_boot_s if sp.time_boot_s > 0 and abs(sp.t - sp.time_boot_s) <= 0.25 else sp.t
            tau = min(max(t - t_sp, 0.0), self.cfg.setpoint_extrapolate_s)
            v, a = np.nan_to_num(sp.v), np.nan_to_num(sp.a)
            x_ned = ned_from_world(x, fr)
            # An ignored position axis is flown by velocity alone: no position error on it.
            p_ned = np.where(np.isfinite(sp.p), np.nan_to_num(sp.p) + v * tau + 0.5 * a * tau * tau, x_ned)
            v_ned = v + a * tau
            yaw_rate = -sp.yaw_rate if np.isfinite(sp.yaw_rate) else 0.0  # NED heading turns about down
            if np.isfinite(sp.yaw):
                self.yaw_d = yaw_world_from_ned(sp.yaw, fr)
            else:
                self.yaw_d += yaw_rate * self.period
            ff = yaw_rate if self.cfg.flight.yaw_rate_feedforward else 0.0
            return world_from_ned(p_ned, fr), vec_world_from_ned(v_ned, fr), vec_world_from_ned(a, fr), self.yaw_d, ff
        if self.mode == "LAND":
            p = self.hold_p.copy()
            p[2] -= self.land_speed_mps * (t - self.t_mode)
            return p, np.array([0.0, 0.0, -self.land_speed_mps]), z3, self.hold_yaw, 0.0
        return self.hold_p, z3, z3, self.hold_yaw, 0.0

    def _supervise(self, t: float) -> None:
        if self.mode == "OFFBOARD" and (self.setpoint is None or t - self.setpoint.t > self.loss_timeout_s):
            self._set_mode("LOITER")
            self.history.append((t, "failsafe:offboard_lost"))
            self._event(WARNING, "Failsafe: offboard lost, holding")
        if self.armed and self.mode == "LAND":
            if self.stand_distance() <= self.cfg.stand_radius_m:
                self._disarm("Landing detected: disarmed")
            elif self.resting:
                self.t_touch = t if self.t_touch is None else self.t_touch
                if t - self.t_touch >= self.cfg.land_detect_s:
                    self._disarm("Landing detected: disarmed")
            else:
                self.t_touch = None

    def step(self) -> None:
        """One control period: supervise, control the base and the arm, step the physics."""
        sim, d = self.sim, self.sim.d
        t = self.t
        self.est = x, v, R, W = sim.estimate()
        self._supervise(t)
        running = not (self.frozen or self.broken)
        self.thr = np.zeros(4)
        if running and self.armed:
            p_d, v_d, a_d, yaw_d, yaw_rate_d = self._reference(t, x)
            sim.ctrl.freeze = self.touching
            f, M, _ = sim.ctrl.update(x, v, R, W, p_d, v_d, a_d, yaw_d, self.period, sim.arm_gravity_moment(R),
                                      yaw_rate_d)
            self.thr = sim.apply(f, M, self.period)
        if running:
            q_ref = self._q_ramp(t)
            if self.k % self.k_arm == 0 and not self.touching:
                # fly_placement's servo integrator on the encoder error (gravity sag of the stiff servos).
                self.q_int = np.clip(self.q_int + sim.cfg.arm_ki * (q_ref - d.qpos[sim.qadr_arm]) * self.k_arm
                                     * self.period, -0.15, 0.15)
            d.ctrl[sim.act_arm] = q_ref + self.q_int
            self._check_divergence()
            pairs = sim.scene_contact_pairs()
            with self._lock:
                self._tel.log_contacts(sim, t, pairs, self.pairs)
            self.pairs = pairs
            kinds = sim.geom_kind
            self.touching = any(kinds[m] == 1 or (kinds[m] == 2 and not self.released) for m, _ in self.pairs)
            self.resting = self.touching and float(np.linalg.norm(v)) < 0.1
        self.battery.update(self.thr, self.period)
        if self.k % self.k_tel == 0:
            self._sample()
        if running:
            for _ in range(self.n_ctrl):
                sim.mj.mj_step(sim.m, d)
        else:
            d.time += self.period
        self.k += 1

    def _check_divergence(self) -> None:
        d = self.sim.d
        if not np.all(np.isfinite(d.qpos)):
            self.broken = True
            self._tel.diverged = True
            if self.armed:
                self._disarm("Failsafe: simulation diverged, disarming", CRITICAL)
            return
        if self.armed:
            _, _, Rt, _ = self.sim.true_state()
            if np.arccos(np.clip(Rt[2, 2], -1, 1)) > self.cfg.flight.max_tilt_rad:
                self._tel.diverged = True
                self._disarm("Failsafe: attitude failure, disarming", CRITICAL)

    # -- truth ---------------------------------------------------------------------------------------
    def _phase(self) -> int:
        if self.ever_released:
            return 3 if self.t - self.t_release < self.cfg.flight.open_s else 4
        if not self.ever_offboard:
            return 0
        return 1 if self.mode == "OFFBOARD" else 2

    def _sample(self) -> None:
        sim = self.sim
        with self._lock:
            self._tel.sample(sim, self.t, self.T_ee_target, self.thr, self.q_to, self._phase())
            if self.rel0 is not None and not self.ever_released:
                self._tel.max_slip_m = max(self._tel.max_slip_m, float(np.linalg.norm(obj_rel(sim) - self.rel0)))
            self._tel.t_release = self.t_release
            if sim.obj >= 0 and sim.vadr_obj >= 0:
                self._final = (float(np.linalg.norm(sim.d.qvel[sim.vadr_obj:sim.vadr_obj + 3])),
                               sim.object_scene_contacts())

    def telemetry(self) -> Telemetry:
        """The truth so far (a copy), as ``fly_placement`` records it; the final fields are those of the
        last sample."""
        with self._lock:
            src = self._tel
            out = Telemetry(**{k: list(getattr(src, k)) for k in (
                "t", "base_pose", "joints", "ee_pose", "ee_target", "obj_pose", "thrust_cmd", "joint_cmd",
                "gripper_opening", "phase", "contact_t", "contact_pairs")})
            out.t_release, out.diverged, out.max_slip_m = src.t_release, src.diverged, src.max_slip_m
            out.obj_speed_final_mps, out.final_contacts = self._final[0], list(self._final[1])
            out.sim_time_s = self.t
        return out
