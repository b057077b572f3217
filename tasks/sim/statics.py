"""Can the AM hover holding its heaviest object? The rotor thrusts and servo torques of a level hover.

An arm reaching forward moves the centre of mass ahead of the rotors' centre: the front rotors carry
more than a quarter of the weight, and the shoulder servo holds the arm and the object at its length.
``static_hover`` computes both from the AM's own MuJoCo model (tasks.sim.am_model: the masses the
simulator flies), with a payload of ``payload_kg`` at the end effector, the base level and still:

- rotor thrusts ``f`` (4,) N from the allocation matrix ``A`` (tasks.sim.am_model.allocation_matrix):
  ``A f = [W, y W, -x W, 0]`` with ``W`` the total weight and ``(x, y)`` the centre of mass in the base
  frame (the rotors' moment cancels gravity's ``r x (0, 0, -W)``);
- servo torques ``tau`` (J,) N m: gravity's generalised force on each arm joint (MuJoCo's bias force at
  rest), plus the payload's through the EE point's Jacobian.

``check_static_margins`` refuses a robot whose busiest rotor needs more than ``max_thrust_share`` of its
maximum, or whose busiest servo more than ``max_torque_share`` of its limit, at its nominal posture (the
one it flies in) with ``limits.max_payload_kg`` held. ``python -m tasks.sim.statics ROBOT`` prints them.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from tasks.errors import ConfigError

__all__ = ["StaticLoad", "static_hover", "check_static_margins", "main"]

G = 9.81


@dataclass(frozen=True)
class StaticLoad:
    rotor_thrust_n: np.ndarray
    """(4,) each rotor's thrust, N (order of tasks.sim.am_model.ROTORS)."""
    thrust_share: float
    """The busiest rotor's thrust over its maximum."""
    servo_torque_nm: np.ndarray
    """(J,) the torque each arm servo holds, N m (signed, about the joint axis)."""
    torque_share: float
    """The busiest servo's torque over the servo limit."""
    com_base_m: np.ndarray
    """(3,) the centre of mass, AM and payload, in the base frame, metres."""
    mass_kg: float
    """AM and payload, kg."""


def static_hover(robot, joint_angles=None, payload_kg: float | None = None, cfg=None) -> StaticLoad:
    """The level hover's loads with the arm at ``joint_angles`` (J,) rad (None: nominal) and ``payload_kg``
    at the EE (None: ``robot.limits.max_payload_kg``)."""
    import mujoco

    from tasks.sim.am_model import (
        AM_BASE,
        AM_EE,
        ARM_JOINTS,
        AMModelConfig,
        allocation_matrix,
        compose_world,
        servo_torque_limit,
        tiny_world_xml,
    )

    cfg = cfg or AMModelConfig()
    q = np.asarray(robot.arm.nominal_joint_angles if joint_angles is None else joint_angles, float)
    m_pay = float(robot.limits.max_payload_kg if payload_kg is None else payload_kg)
    m = mujoco.MjModel.from_xml_string(compose_world(tiny_world_xml(table_top_z=None), robot, cfg, np.eye(4)))
    d = mujoco.MjData(m)
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in ARM_JOINTS[:len(q)]]
    for name, qi in zip(ARM_JOINTS, q):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = qi
    mujoco.mj_forward(m, d)
    base, ee = m.body(AM_BASE).id, m.body(AM_EE).id
    m_am = float(m.body_subtreemass[base])
    p_ee = d.xpos[ee].copy()
    com = (m_am * d.subtree_com[base] + m_pay * p_ee) / (m_am + m_pay) - d.xpos[base]  # the base is level at 0
    W = (m_am + m_pay) * G
    f = np.linalg.solve(allocation_matrix(robot), np.array([W, com[1] * W, -com[0] * W, 0.0]))
    jac = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jac, None, p_ee, ee)
    tau = d.qfrc_bias[dofs] + jac[:, dofs].T @ np.array([0.0, 0.0, m_pay * G])
    return StaticLoad(rotor_thrust_n=f, thrust_share=float(f.max() / robot.base.max_thrust_per_rotor_n),
                      servo_torque_nm=tau, torque_share=float(np.abs(tau).max() / servo_torque_limit(robot, cfg)),
                      com_base_m=com, mass_kg=m_am + m_pay)


def check_static_margins(robot, max_thrust_share: float = 0.7, max_torque_share: float = 0.8, cfg=None) -> StaticLoad:
    """``static_hover`` at every posture a flow may fly (``arm_postures``) with the robot's payload; returns the
    nominal posture's. ``ConfigError`` (with the figures) past either share: the vehicle would have no thrust
    left to manoeuvre, or the arm would sag."""
    from tasks.robot import arm_postures

    out = None
    for k, q in enumerate(arm_postures(robot)):
        s = static_hover(robot, q, cfg=cfg)
        out = out or s
        at = "" if k == 0 else f" at the arm posture {np.round(q, 2).tolist()}"
        if s.rotor_thrust_n.min() < 0:
            raise ConfigError(f"robot '{robot.name}': hovering with {robot.limits.max_payload_kg} kg held{at}, a rotor "
                              f"would need negative thrust (thrusts {np.round(s.rotor_thrust_n, 1).tolist()} N): the "
                              f"centre of mass {np.round(s.com_base_m, 3).tolist()} m is beyond the rotors")
        if s.thrust_share > max_thrust_share:
            raise ConfigError(f"robot '{robot.name}': hovering with {robot.limits.max_payload_kg} kg held{at}, a rotor "
                              f"needs {s.thrust_share:.0%} of its {robot.base.max_thrust_per_rotor_n} N (limit "
                              f"{max_thrust_share:.0%}; thrusts {np.round(s.rotor_thrust_n, 1).tolist()} N, centre of "
                              f"mass {np.round(s.com_base_m, 3).tolist()} m)")
        if s.torque_share > max_torque_share:
            raise ConfigError(f"robot '{robot.name}': holding {robot.limits.max_payload_kg} kg{at}, an arm servo needs "
                              f"{s.torque_share:.0%} of its torque (limit {max_torque_share:.0%}; torques "
                              f"{np.round(s.servo_torque_nm, 2).tolist()} N m)")
    return out


def main(argv: list[str] | None = None) -> int:
    from tasks.robot import arm_postures, list_robots, load_robot

    names = (argv if argv is not None else sys.argv[1:]) or list_robots()
    for name in names:
        r = load_robot(name)
        for k, q in enumerate(arm_postures(r)):
            s = static_hover(r, q)
            at = "the nominal posture" if k == 0 else f"the posture {np.round(q, 2).tolist()}"
            print(f"{name}: {s.mass_kg:.2f} kg with {r.limits.max_payload_kg} kg held at {at}; "
                  f"centre of mass {np.round(s.com_base_m, 3).tolist()} m; rotors "
                  f"{np.round(s.rotor_thrust_n, 2).tolist()} N = {s.thrust_share:.1%} of "
                  f"{r.base.max_thrust_per_rotor_n} N at most; servos "
                  f"{np.round(s.servo_torque_nm, 2).tolist()} N m = {s.torque_share:.1%} of the limit at most")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
