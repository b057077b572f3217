"""The AM in a composed MuJoCo model, as its flight controller sees it: state access, a noisy
motion-capture estimate, actuation through the rotors with noise and gusts (``RealismConfig``), the
gripper, contacts with the scene. ``tasks.sim.flight.fly_placement`` flies it through a placement."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydantic import Field

from artifacts.geometry import make_T, matrix_from_quat_wxyz, quat_wxyz_from_matrix
from tasks.config_io import Section
from tasks.sim.am_model import AM_BASE, AM_EE, ARM_JOINTS, FINGER_COUPLING, FINGER_JOINTS, allocation_matrix
from tasks.sim.controllers import ControllerConfig, SE3Controller, tuned_for

if TYPE_CHECKING:
    from tasks.sim.flight import FlightConfig

__all__ = ["RealismConfig", "AMSim", "obj_rel"]


class RealismConfig(Section):
    enabled: bool = True
    """Master switch of the knobs below (False: perfect state, ideal rotors, no wind)."""
    seed: int = 0
    """Seed of every random draw of the flight."""
    pos_sigma_m: float = Field(0.001, ge=0)
    """Motion-capture position noise (white, per control step), metres."""
    att_sigma_rad: float = Field(0.003, ge=0)
    """Motion-capture attitude noise (small rotation about a random axis), radians."""
    vel_sigma_mps: float = Field(0.005, ge=0)
    """Velocity-estimate noise, m/s."""
    gyro_sigma_radps: float = Field(0.02, ge=0)
    """Gyro noise, rad/s."""
    thrust_noise_frac: float = Field(0.02, ge=0)
    """Relative thrust noise of each rotor (white, per control step)."""
    wind_sigma_n: float = Field(0.1, ge=0)
    """Standard deviation of the gust force on the base (Ornstein-Uhlenbeck), newtons."""
    wind_tau_s: float = Field(2.0, gt=0)
    """Correlation time of the gusts, seconds."""


class AMSim:
    """The AM in a composed MuJoCo model: state access, noisy estimate, actuation with noise and wind."""

    def __init__(self, model, robot, ctrl_cfg: ControllerConfig, realism: RealismConfig, grip: str = "contact"):
        import mujoco

        ctrl_cfg = tuned_for(robot, ctrl_cfg)
        self.mj, self.m, self.robot, self.cfg, self.real = mujoco, model, robot, ctrl_cfg, realism
        self.d = mujoco.MjData(model)
        self.grip = grip
        self.rng = np.random.default_rng(realism.seed)
        self.base = model.body(AM_BASE).id
        self.ee = model.body(AM_EE).id
        self.qadr_base = model.jnt_qposadr[model.joint("am_free").id]
        self.vadr_base = model.jnt_dofadr[model.joint("am_free").id]
        self.qadr_arm = np.array([model.jnt_qposadr[model.joint(j).id] for j in ARM_JOINTS])
        self.qadr_fing = np.array([model.jnt_qposadr[model.joint(j).id] for j in FINGER_JOINTS])
        self.act_rotor = np.array([model.actuator(f"am_rotor{i}").id for i in range(4)])
        self.act_arm = np.array([model.actuator(j).id for j in ARM_JOINTS])
        self.act_fing = np.array([model.actuator(j).id for j in FINGER_JOINTS])
        self.obj = model.body("object").id if "object" in [model.body(i).name for i in range(model.nbody)] else -1
        self.vadr_obj = (model.jnt_dofadr[model.body_jntadr[self.obj]]
                         if self.obj >= 0 and model.body_jntnum[self.obj] else -1)
        # Geom categories: 1 AM, 2 object, 0 scene.
        root = model.body_rootid[model.geom_bodyid]
        self.geom_kind = np.where(root == self.base, 1, 0)
        if self.obj >= 0:
            self.geom_kind[model.geom_bodyid == self.obj] = 2
        self.geom_names = [model.geom(i).name or f"geom{i}" for i in range(model.ngeom)]
        self.A_inv = np.linalg.inv(allocation_matrix(robot))
        self.fmax = robot.base.max_thrust_per_rotor_n
        self.mass = float(model.body_subtreemass[self.base])  # the controller knows its own AM, not the object
        self.ctrl = SE3Controller(self.mass, robot.base.inertia_kgm2, ctrl_cfg)
        self.wind = np.zeros(3)
        self.arm_root = model.body("am_mount").id
        self.arm_mass = float(model.body_subtreemass[self.arm_root])
        self.coupling = model.equality(FINGER_COUPLING).id
        self.weld = -1
        if grip == "weld":
            self.weld = model.equality("am_grip_weld").id

    # -- state --------------------------------------------------------------------------------------
    def set_state(self, T_world_base: np.ndarray, q: np.ndarray) -> None:
        a = self.qadr_base
        self.d.qpos[a:a + 3] = T_world_base[:3, 3]
        self.d.qpos[a + 3:a + 7] = quat_wxyz_from_matrix(T_world_base[:3, :3])
        self.d.qpos[self.qadr_arm] = q
        self.d.ctrl[self.act_arm] = q
        self.d.qpos[self.qadr_fing] = self.robot.gripper.max_opening_m / 2
        self.m.eq_data[self.coupling, 0] = 0.0
        self.mj.mj_forward(self.m, self.d)
        if self.weld >= 0:
            # The weld holds the object where it is now (MuJoCo's default would be the pose at qpos0, with
            # the arm's joints at 0: the object was dragged half a metre to it). eq_data: anchor (3, in the
            # object), relpose = T_ee_obj (position, quaternion wxyz), torque scale.
            R_e, p_e = self.d.xmat[self.ee].reshape(3, 3), self.d.xpos[self.ee]
            R_o, p_o = self.d.xmat[self.obj].reshape(3, 3), self.d.xpos[self.obj]
            self.m.eq_data[self.weld, 0:3] = 0.0
            self.m.eq_data[self.weld, 3:6] = R_e.T @ (p_o - p_e)
            self.m.eq_data[self.weld, 6:10] = quat_wxyz_from_matrix(R_e.T @ R_o)
            self.d.eq_active[self.weld] = 1
        self.spin_rotors_to_hover()

    def spin_rotors_to_hover(self) -> None:
        """Hover thrust (the AM with the object) already spun up: the rotors' filter state and command."""
        hover = self.m.body_subtreemass[self.base] * 9.81 / 4 + (self._obj_mass() * 9.81 / 4)
        if self.m.na:
            self.d.act[:] = 0.0
            for i in self.act_rotor:
                if self.m.actuator_dyntype[i] != 0:
                    self.d.act[self.m.actuator_actadr[i]] = hover
        self.d.ctrl[self.act_rotor] = hover

    def _obj_mass(self) -> float:
        return float(self.m.body_subtreemass[self.obj]) if self.obj >= 0 else 0.0

    def close_fingers_on_object(self, squeeze_m: float = 0.0005) -> float:
        """Put each finger just onto the object (ray casts along the closing axis); returns the opening, m."""
        R, p = self.d.xmat[self.ee].reshape(3, 3), self.d.xpos[self.ee]
        gid = np.zeros(1, dtype=np.int32)
        qs = []
        for k, sgn in enumerate((1.0, -1.0)):
            best = None
            for x in (-0.035, -0.02, -0.005, 0.008):
                for z in (-0.01, 0.0, 0.01):
                    y0 = 0.09
                    pnt = p + R @ np.array([x, sgn * y0, z])
                    vec = R @ np.array([0.0, -sgn, 0.0])
                    dist = self.mj.mj_ray(self.m, self.d, pnt, vec, None, 1, self.m.body(FINGER_JOINTS[k]).id, gid)
                    if dist >= 0 and self.geom_kind[gid[0]] == 2:
                        yc = y0 - dist
                        best = yc if best is None else max(best, yc)
            qs.append(0.0 if best is None else max(best - squeeze_m, 0.0))
        self.d.qpos[self.qadr_fing] = qs
        # The coupled fingers keep this grasp's offset from the centre: q_l = (q_l0 - q_r0) + q_r.
        self.m.eq_data[self.coupling, 0] = qs[0] - qs[1]
        self.mj.mj_forward(self.m, self.d)
        return float(sum(qs))

    def true_state(self):
        a, v = self.qadr_base, self.vadr_base
        x = self.d.qpos[a:a + 3].copy()
        R = matrix_from_quat_wxyz(self.d.qpos[a + 3:a + 7])
        return x, self.d.qvel[v:v + 3].copy(), R, self.d.qvel[v + 3:v + 6].copy()  # ang. vel. is body frame

    def estimate(self):
        """Motion-capture-like estimate (x, v, R, W body) of the base."""
        x, v, R, W = self.true_state()
        r = self.real
        if not r.enabled:
            return x, v, R, W
        from artifacts.geometry import rotation_about_axis

        ax = self.rng.standard_normal(3)
        dR = rotation_about_axis(ax / np.linalg.norm(ax), self.rng.normal(0, r.att_sigma_rad))
        return (x + self.rng.normal(0, r.pos_sigma_m, 3), v + self.rng.normal(0, r.vel_sigma_mps, 3), dR @ R,
                W + self.rng.normal(0, r.gyro_sigma_radps, 3))

    def T_world_base_est(self, x, R) -> np.ndarray:
        return make_T(R, x)

    def T_world_ee(self) -> np.ndarray:
        return make_T(self.d.xmat[self.ee].reshape(3, 3), self.d.xpos[self.ee])

    def arm_gravity_moment(self, R: np.ndarray) -> np.ndarray:
        """Body-frame moment (3,) of the arm's own gravity about the base origin, N m, for the base
        attitude ``R`` (3, 3): the controller knows its AM and reads its joint encoders; the unknown
        object is left to the integrators."""
        c_arm = self.d.subtree_com[self.arm_root] - self.d.xpos[self.base]
        return R.T @ np.cross(c_arm, np.array([0, 0, self.arm_mass * 9.81]))

    def scene_contact_pairs(self) -> set[tuple[int, int]]:
        """Current contacts of the AM or the object with the scene: {(mover geom, scene geom)}."""
        d = self.d
        pairs = set()
        if d.ncon:
            g1, g2 = d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]
            k1, k2 = self.geom_kind[g1], self.geom_kind[g2]
            for a_, b_, ka, kb in zip(g1, g2, k1, k2):
                if (ka == 0) != (kb == 0):  # exactly one side is the scene
                    mover, scene = (b_, a_) if ka == 0 else (a_, b_)
                    pairs.add((int(mover), int(scene)))
        return pairs

    def object_scene_contacts(self) -> list[str]:
        """Sorted names of the scene geoms the object touches now."""
        d = self.d
        out = []
        for i in range(d.ncon):
            c = d.contact[i]
            for a_, b_ in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if self.geom_kind[a_] == 2 and self.geom_kind[b_] == 0:
                    out.append(self.geom_names[b_])
        return sorted(set(out))

    def open_for_release(self, open_m: float) -> None:
        """Open the fingers ``open_m`` wider than they hold the object now (up to the gripper's largest
        opening), and switch the idealised weld off."""
        gmax = self.robot.gripper.max_opening_m / 2
        self.d.ctrl[self.act_fing] = np.minimum(self.d.qpos[self.qadr_fing] + open_m / 2, gmax)
        if self.weld >= 0:
            self.d.eq_active[self.weld] = 0

    def diverged(self, p_d: np.ndarray, fc: FlightConfig) -> bool:
        """True if the true state is non-finite, tilted past ``fc.max_tilt_rad`` or farther than
        ``fc.max_error_m`` from the base reference ``p_d`` (3,)."""
        xt, _, Rt, _ = self.true_state()
        return bool(not np.all(np.isfinite(self.d.qpos)) or np.arccos(np.clip(Rt[2, 2], -1, 1)) > fc.max_tilt_rad
                    or np.linalg.norm(xt - p_d) > fc.max_error_m)

    # -- actuation ----------------------------------------------------------------------------------
    def apply(self, f: float, M: np.ndarray, dt: float) -> np.ndarray:
        # Saturation priority: thrust and roll/pitch first; the yaw moment is scaled down until the
        # rotors fit their range (a saturated yaw must never cost attitude).
        base = self.A_inv @ np.r_[f, M[0], M[1], 0.0]
        col = self.A_inv[:, 3] * M[2]
        s = 1.0
        for b_, c_ in zip(base, col):
            if c_ > 1e-12:
                s = min(s, max(0.0, (self.fmax - b_) / c_))
            elif c_ < -1e-12:
                s = min(s, max(0.0, b_ / -c_))
        thrusts = np.clip(base + s * col, 0.0, self.fmax)
        cmd = thrusts.copy()
        r = self.real
        if r.enabled:
            thrusts = np.clip(thrusts * (1 + self.rng.normal(0, r.thrust_noise_frac, 4)), 0.0, self.fmax)
            a = np.exp(-dt / r.wind_tau_s)
            self.wind = a * self.wind + np.sqrt(1 - a * a) * self.rng.normal(0, r.wind_sigma_n, 3)
            self.d.xfrc_applied[self.base, :3] = self.wind
        self.d.ctrl[self.act_rotor] = thrusts
        return cmd


def obj_rel(sim: AMSim) -> np.ndarray:
    """The object's origin in the EE frame (3,), metres: its drift from the grasp is the slip."""
    T_ee = sim.T_world_ee()
    p_obj = sim.d.xpos[sim.obj]
    return T_ee[:3, :3].T @ (p_obj - T_ee[:3, 3])
