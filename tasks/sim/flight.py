"""The AM flight in MuJoCo: noisy estimation, rotor lag and noise, wind, the placement sequence, telemetry.

Sequence: hover at the start (the object gripped) until settled, track the reference EE trajectory,
hold at its end, open the gripper (the *release*), back out along the path, and let ``after_release_s`` pass.
Control runs at ``control_hz`` (SE(3) base controller), the arm IK at ``arm_hz``, telemetry at
``telemetry_hz``. Contacts of the AM or the object with the scene are logged as events (pair start
times); ``tasks.sim.verdict.judge_placement`` turns the telemetry into a verdict (DESIGN.md section 7).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from artifacts.geometry import make_T, quat_wxyz_from_matrix
from tasks.config_io import Section
from tasks.sim.am_sim import AMSim, RealismConfig, obj_rel
from tasks.sim.controllers import AttitudeLowPass, ReferenceTrajectory, arm_ik, base_target_from_ee

__all__ = ["RealismConfig", "FlightConfig", "AMSim", "Telemetry", "fly_placement", "obj_rel", "PHASES", "min_jerk"]

PHASES = ("settle", "track", "hold", "release", "retreat")


class FlightConfig(Section):
    control_hz: float = Field(250.0, gt=0)
    """Base controller rate, Hz (a multiple of the physics step is used)."""
    arm_hz: float = Field(50.0, gt=0)
    """Arm IK rate, Hz."""
    arm_ramp: bool = True
    """Ramp the arm servo command from one IK solution to the next over an arm period, at the control
    rate (False: a step every arm period, which kicks the held object at ``arm_hz``)."""
    telemetry_hz: float = Field(50.0, gt=0)
    """Telemetry sample rate, Hz."""
    settle_min_s: float = Field(1.5, ge=0)
    """Shortest hover before tracking starts, seconds."""
    settle_max_s: float = Field(5.0, gt=0)
    """Longest hover waiting to settle, seconds."""
    settle_tol_m: float = Field(0.01, gt=0)
    """Settled: EE error below this (and base speed below 2 cm/s), metres."""
    hold_s: float = Field(0.6, ge=0)
    """Hold at the trajectory's end before opening, seconds."""
    open_s: float = Field(0.4, ge=0)
    """Time for the fingers to open before the retreat, seconds."""
    release_open_m: float = Field(0.03, gt=0)
    """At the release the fingers open this much wider than they hold the object (up to the gripper's
    largest opening), metres."""
    release_clearance_m: float = Field(0.003, ge=0)
    """During the hold the EE aims this far above the trajectory's end (no pressing on the support), metres."""
    retreat_m: float = Field(0.15, ge=0)
    """Retreat of the EE after the release, metres: back along the flow's path (``ReferenceTrajectory.back_out``),
    timed within the robot's limits (``retreat_reference``: about 1.5 s for 0.15 m with a corner)."""
    after_release_s: float = Field(2.5, gt=0)
    """Simulated time after the release; the object's rest is judged then, seconds."""
    max_tilt_rad: float = Field(1.0, gt=0)
    """Base tilt beyond this aborts the flight: controller_diverged."""
    max_error_m: float = Field(1.0, gt=0)
    """Base position error beyond this aborts the flight: controller_diverged."""
    yaw_rate_feedforward: bool = True
    """Feed the reference's yaw rate to the attitude loop, so a turn is flown without a standing lag."""
    video: Literal["full", "keyframes", "none"] = "full"
    """The chase camera: ``full`` renders the MP4 video and its keyframes (start, release, end);
    ``keyframes`` those three frames alone, no video (a tenth of the rendering: ``aeroplace sweep``'s
    default); ``none`` nothing. ``true`` / ``false`` read as full / none."""
    video_fps: float = Field(10.0, gt=0)
    """Video frame rate, Hz."""
    video_size: tuple[int, int] = (320, 240)
    """Video width, height, pixels."""

    @field_validator("video", mode="before")
    @classmethod
    def _video_bool(cls, v):
        return {True: "full", False: "none"}.get(v, v) if isinstance(v, bool) else v


@dataclass
class Telemetry:
    """Flight record (arrays stacked at the end); see ``artifacts.execution.ExecutionReport``."""

    t: list = field(default_factory=list)
    base_pose: list = field(default_factory=list)
    joints: list = field(default_factory=list)
    ee_pose: list = field(default_factory=list)
    ee_target: list = field(default_factory=list)
    obj_pose: list = field(default_factory=list)
    thrust_cmd: list = field(default_factory=list)
    joint_cmd: list = field(default_factory=list)
    gripper_opening: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    contact_t: list = field(default_factory=list)
    contact_pairs: list = field(default_factory=list)
    final_contacts: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    keyframes: list = field(default_factory=list)
    t_release: float = float("nan")
    diverged: bool = False
    obj_speed_final_mps: float = float("nan")
    max_slip_m: float = 0.0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(getattr(self, k), dtype=np.float64) for k in
                ("t", "base_pose", "joints", "ee_pose", "ee_target", "obj_pose", "thrust_cmd", "joint_cmd",
                 "gripper_opening", "contact_t")} | {"phase": np.asarray(self.phase, dtype=np.int8)}

    def sample(self, sim: AMSim, t: float, T_world_ee_d: np.ndarray, thrust_cmd: np.ndarray, q_cmd: np.ndarray,
               phase: int) -> None:
        """Append one sample of the true state at time ``t`` with the commands (EE target (4, 4), rotor
        thrusts (4,), joint commands (J,)) and the phase."""
        d = sim.d
        xt, _, Rt, _ = sim.true_state()
        T_ee = sim.T_world_ee()
        self.t.append(float(t))
        self.base_pose.append(_pose7(xt, Rt))
        self.joints.append(d.qpos[sim.qadr_arm].copy())
        self.ee_pose.append(_pose7(T_ee[:3, 3], T_ee[:3, :3]))
        self.ee_target.append(_pose7(T_world_ee_d[:3, 3], T_world_ee_d[:3, :3]))
        self.obj_pose.append(np.r_[d.xpos[sim.obj], d.xquat[sim.obj]] if sim.obj >= 0
                             else np.r_[np.zeros(3), 1, 0, 0, 0])
        self.thrust_cmd.append(thrust_cmd.copy())
        self.joint_cmd.append(q_cmd.copy())
        self.gripper_opening.append(float(d.qpos[sim.qadr_fing].sum()))
        self.phase.append(phase)

    def log_contacts(self, sim: AMSim, t: float, pairs: set, active_pairs: set) -> None:
        """Log the start (time ``t``) of each pair of ``pairs`` (``AMSim.scene_contact_pairs``) not yet active."""
        for pr in pairs - active_pairs:
            self.contact_t.append(float(t))
            self.contact_pairs.append(f"{sim.geom_names[pr[0]]}|{sim.geom_names[pr[1]]}")

    def finish(self, sim: AMSim) -> None:
        """Record the end of the flight: sim time, the object's speed and the scene geoms it rests on."""
        d = sim.d
        self.sim_time_s = float(d.time)
        if sim.obj >= 0 and sim.vadr_obj >= 0:
            self.obj_speed_final_mps = float(np.linalg.norm(d.qvel[sim.vadr_obj:sim.vadr_obj + 3]))
            self.final_contacts = sim.object_scene_contacts()


def _pose7(p, R) -> np.ndarray:
    return np.r_[p, quat_wxyz_from_matrix(R)]


def min_jerk(s: float) -> float:
    """The min-jerk blend of progress ``s`` (clipped to [0, 1]): 0 -> 0, 1 -> 1, zero speed and acceleration at
    both ends. The settle and retreat phases move along it, in MuJoCo and on a vehicle (tasks/vehicle/plan.py)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def tilt_for(a: np.ndarray, yaw: float, g: float = 9.81) -> np.ndarray:
    """(3, 3) the level-flight attitude of heading ``yaw`` tilted so its thrust axis gives the world
    acceleration ``a`` (3,) against gravity ``g``."""
    b3 = np.asarray(a, float) + np.array([0.0, 0.0, g])
    b3 /= np.linalg.norm(b3)
    b2 = np.cross(b3, [np.cos(yaw), np.sin(yaw), 0.0])
    b2 /= np.linalg.norm(b2)
    return np.stack([np.cross(b2, b3), b2, b3], axis=1)


def retreat_reference(ref: ReferenceTrajectory, fc: FlightConfig, limits, step_m: float = 0.005) -> ReferenceTrajectory:
    """The retreat after the release as a reference of its own (time from its start): the EE ``retreat_m``
    back along the flow's path (``ref.back_out``), ``release_clearance_m`` up, timed within the robot's
    ``limits`` like the flow (``time_stamps``: rest to rest, slow at the corner where the way up out of the
    descent turns back along the entry), with the base's velocity and acceleration feed-forward.

    Timed by one min-jerk blend over the path's length, with no feed-forward, the reference turned that corner
    at full speed, the base lagged and overshot it, and the reach arm's forearm met the board above: with this
    and the IK's tilt feed-forward 3 of the 6 placement failures of a 50-task shelf sweep (seed 0) went."""
    from tasks.time_param import time_stamps

    d = np.linspace(0.0, fc.retreat_m, max(2, int(np.ceil(fc.retreat_m / step_m)) + 1))
    Ts = np.stack([ref.back_out(x) for x in d])
    Ts[:, 2, 3] += fc.release_clearance_m
    yaw = np.unwrap([base_target_from_ee(T, ref.T_base_ee)[1] for T in Ts])
    t = time_stamps(Ts[:, :3, 3], yaw, limits.max_speed_mps, limits.max_accel_mps2, limits.max_yaw_rate_radps)
    return ReferenceTrajectory(t, Ts, ref.T_base_ee)


def fly_placement(sim: AMSim, t_ref: np.ndarray, Ts_world_ee_ref: np.ndarray, T_world_base0: np.ndarray,
                  q0: np.ndarray, fc: FlightConfig, renderer=None, joint_angles_ref: np.ndarray | None = None
                  ) -> Telemetry:
    """Run the whole placement sequence (module docstring) and return its telemetry.

    ``joint_angles_ref`` (T, J): the flow's arm posture at each waypoint (``ObjectFlow.joint_angles``; None:
    the nominal posture). The base flies level at that posture's offset from the EE reference; the settle
    phase takes the arm there from ``q0``, the IK warm-started on the joint blend, so it reaches the
    planned branch (from a straight arm the IK alone may bend the elbow either way)."""
    import time

    m, d, robot = sim.m, sim.d, sim.robot
    wall0 = time.perf_counter()
    sim.set_state(T_world_base0, q0)
    if sim.obj >= 0 and sim.grip == "contact":
        sim.close_fingers_on_object()
    d.ctrl[sim.act_fing] = -0.05 if sim.obj >= 0 else 0.0
    dt = m.opt.timestep
    n_ctrl = max(1, int(round(1.0 / (fc.control_hz * dt))))
    n_arm = max(n_ctrl, int(round(1.0 / (fc.arm_hz * dt)) // n_ctrl * n_ctrl))
    n_tel = max(1, int(round(1.0 / (fc.telemetry_hz * dt))))
    n_vid = max(1, int(round(1.0 / (fc.video_fps * dt))))
    from tasks.robot import posture_offsets

    q_post, T_base_ee = posture_offsets(robot, joint_angles_ref)
    q_rest = np.asarray(robot.arm.nominal_joint_angles, float) if q_post is None else q_post
    ref = ReferenceTrajectory(t_ref, Ts_world_ee_ref, T_base_ee)
    T_ee_start = sim.T_world_ee()
    p_b_nom, yaw_nom = base_target_from_ee(T_ee_start, T_base_ee)
    from tasks.sim.controllers import yaw_of

    p_b0, yaw0 = T_world_base0[:3, 3].copy(), yaw_of(T_world_base0[:3, :3])
    tel = Telemetry()
    q_cmd = q_cmd0 = np.asarray(q0, float).copy()
    q_int = np.zeros_like(q_cmd)
    q_prev = q_new = q_cmd.copy()
    rel0 = obj_rel(sim) if sim.obj >= 0 else None
    phase, t_phase = 0, 0.0
    T_ee_d, p_d, v_d, a_d, yaw_d = T_ee_start, p_b0, np.zeros(3), np.zeros(3), yaw0
    active_pairs: set = set()
    step = 0
    step_release = -1
    every_frame = fc.video == "full"
    thr = np.zeros(4)
    R_for_ik = AttitudeLowPass(sim.cfg.ik_base_tau_s)
    while True:
        t = d.time
        if step % n_ctrl == 0:
            x, v, R, W = sim.estimate()
            # -- phase machine and reference --
            if phase == 0:
                s = min_jerk((t - 0.0) / max(fc.settle_min_s, 1e-6))
                T_ee_d = T_ee_start
                p_d = (1 - s) * p_b0 + s * p_b_nom
                yaw_d = yaw0 + s * (yaw_nom - yaw0)
                v_d = a_d = np.zeros(3)
                err = np.linalg.norm(sim.T_world_ee()[:3, 3] - T_ee_start[:3, 3])
                xt, vt, _, _ = sim.true_state()
                if ((t >= fc.settle_min_s and err < fc.settle_tol_m and np.linalg.norm(vt) < 0.02)
                        or t >= fc.settle_max_s):
                    phase, t_phase = 1, t
            if phase == 1:
                tau = t - t_phase + ref.t0
                T_ee_d, p_d, v_d, a_d, yaw_d = ref.sample(tau)
                yaw_rate_d = ref.yaw_rate_at(tau) if fc.yaw_rate_feedforward else 0.0
                if tau >= ref.t1:
                    phase, t_phase = 2, t
            elif phase == 2:
                T_ee_d, p_d, v_d, a_d, yaw_d = ref.sample(ref.t1)
                yaw_rate_d = 0.0
                # Hover just clear of the support instead of pressing the object into it.
                T_ee_d = T_ee_d.copy()
                T_ee_d[2, 3] += fc.release_clearance_m
                p_d = p_d + np.array([0.0, 0.0, fc.release_clearance_m])
                if t - t_phase >= fc.hold_s:
                    phase, t_phase = 3, t
                    tel.t_release = float(t)
                    step_release = step
                    # Open only a little wider than the object: a wall or a neighbour may stand beside it.
                    sim.open_for_release(fc.release_open_m)
            elif phase == 3 and t - t_phase >= fc.open_s:
                phase, t_phase = 4, t
                back = retreat_reference(ref, fc, robot.limits)
            if phase == 4:
                # With the base's feed-forward along the retreat: without it the base lags the EE target by
                # centimetres and the IK makes that up by folding the arm, its forearm up into the board above.
                T_ee_d, p_d, v_d, a_d, yaw_d = back.sample(t - t_phase)
            # -- base control --
            # Feed-forward of the arm's own gravity moment about the base origin.
            M_ff = sim.arm_gravity_moment(R)
            # Integrators freeze once the object meets its support (contact would wind them up).
            sim.ctrl.freeze = phase >= 2
            if phase != 1:
                yaw_rate_d = 0.0
            f, M, _ = sim.ctrl.update(x, v, R, W, p_d, v_d, a_d, yaw_d, n_ctrl * dt, M_ff, yaw_rate_d)
            thr = sim.apply(f, M, n_ctrl * dt)
            if step % n_arm == 0:
                q_prev = q_new
                q_ws = q_cmd
                if phase == 0 and q_post is not None:  # the settle takes the arm to the flow's posture
                    q_ws = q_cmd0 + min_jerk(t / max(fc.settle_min_s, 1e-6)) * (q_post - q_cmd0)
                # The IK works from the tilt the reference's acceleration calls for (the base leans into each
                # acceleration: 0.6 m/s^2 swings a 0.8 m arm's gripper 5 cm) times the low-passed rest.
                R_ff = tilt_for(a_d, yaw_d, sim.ctrl.g)
                R_ik = R_ff @ R_for_ik.update(R_ff.T @ R, n_arm * dt)
                # Pulled towards the flow's posture from the track on (in the settle the arm is on its way there,
                # and pulled it let the held object drift 1.5 cm into a wall beside the start).
                q_cmd = arm_ik(make_T(R_ik, x), q_ws, T_ee_d, robot, sim.cfg, q_rest=q_rest if phase else None)
                # Servo integrator on the encoder error: removes the gravity sag of the stiff servos.
                # It freezes with the base's once the object may meet its support (contact would wind it up).
                if phase < 2:
                    q_int = np.clip(q_int + sim.cfg.arm_ki * (q_cmd - d.qpos[sim.qadr_arm]) * n_arm * dt, -0.15, 0.15)
                q_new = q_cmd + q_int
            s_arm = ((step % n_arm) + n_ctrl) / n_arm if fc.arm_ramp else 1.0
            d.ctrl[sim.act_arm] = q_prev + s_arm * (q_new - q_prev)
            # -- divergence --
            if sim.diverged(p_d, fc):
                tel.diverged = True
            # -- contacts with the scene (pair start events) --
            pairs = sim.scene_contact_pairs()
            tel.log_contacts(sim, t, pairs, active_pairs)
            active_pairs = pairs
        if step % n_tel == 0 or tel.diverged:
            tel.sample(sim, t, T_ee_d, thr, q_cmd, phase)
            if rel0 is not None and phase < 3:
                tel.max_slip_m = max(tel.max_slip_m, float(np.linalg.norm(obj_rel(sim) - rel0)))
        if renderer is not None and (step % n_vid == 0 if every_frame else step == 0 or step == step_release):
            renderer.update_scene(d, camera="chase")
            (tel.frames if every_frame else tel.keyframes).append(renderer.render().copy())
        if tel.diverged:
            break
        if phase >= 3 and t - tel.t_release >= fc.after_release_s:
            break
        sim.mj.mj_step(m, d)
        step += 1
    tel.finish(sim)
    if renderer is not None and not every_frame:  # the end state; the release's frame when it never came
        renderer.update_scene(d, camera="chase")
        last = renderer.render().copy()
        if len(tel.keyframes) < 2:  # no release: its frame is the end's, as in a full video
            tel.keyframes.append(last)
        tel.keyframes.append(last)
    if tel.frames:
        tr = tel.t_release
        i_rel = len(tel.frames) - 1 if not np.isfinite(tr) else min(len(tel.frames) - 1, int(tr / (n_vid * dt)))
        tel.keyframes = [tel.frames[0], tel.frames[i_rel], tel.frames[-1]]
    tel.wall_time_s = time.perf_counter() - wall0
    return tel
