"""MJCF of the aerial manipulator (AM): Tarot 650 class quadrotor, 3-DOF pitch arm, two-finger gripper.

Frames (match ``tasks.robot``): ``am_base`` is the body FLU frame at the base origin (x forward, y
left, z up). The arm mount sits at ``arm.T_base_mount_xyz``; each joint body sits at the joint's
``origin_xyz`` in the previous link frame and turns about its ``axis``; ``am_ee`` is the end-effector
frame at ``arm.T_last_ee_xyz`` in the last link, so MuJoCo's ``xpos/xmat`` of ``am_ee`` equal
``T_world_ee_from_joints`` exactly (tested). At the nominal pose the EE x axis points down and the
fingers close along EE y.

Rotors (X layout, PX4 numbering, viewed from above): 0 front-right CCW, 1 rear-left CCW, 2 front-left
CW, 3 rear-right CW. A rotor spinning counter-clockwise drags the body clockwise, so its yaw torque
is ``-k f`` about +z (CW rotors ``+k f``); with two of each sign yaw is controllable (rank-4 allocation).
Each rotor is a ``general`` actuator on a site: force ``f`` along the site's +z and torque ``+-k f``
about it (6-vector gear), with first-order lag (``dyntype=filter``, time constant ``rotor_tau_s``).

Contact filtering: AM geoms have ``contype=2 conaffinity=1``: they collide with the scene and the
object (both ``contype=conaffinity=1``) but never with each other.

The object is held by contact and friction (force-limited position-controlled fingers, coupled like a
parallel-jaw gripper's by a joint equality ``am_finger_coupling``). The weld
constraint ``am_grip_weld`` (EE to object) exists only when ``grip="weld"``: a documented idealisation.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.geometry import quat_wxyz_from_matrix
from tasks.config_io import Section

__all__ = ["AMModelConfig", "ROTORS", "allocation_matrix", "arm_link_masses", "servo_torque_limit", "am_mjcf",
           "compose_world", "AM_BASE", "AM_EE", "FINGER_JOINTS", "FINGER_COUPLING", "ARM_JOINTS"]

AM_BASE = "am_base"
AM_EE = "am_ee"
ARM_JOINTS = ("am_j1", "am_j2", "am_j3")
FINGER_JOINTS = ("am_finger_l", "am_finger_r")
FINGER_COUPLING = "am_finger_coupling"

# (azimuth of the rotor arm in the body frame, spin: +1 CCW seen from above, -1 CW).
ROTORS = ((-np.pi / 4, +1), (3 * np.pi / 4, +1), (np.pi / 4, -1), (-3 * np.pi / 4, -1))



class AMModelConfig(Section):
    link_mass_kg: float = Field(0.06, gt=0)
    """Mass of each of the first two arm links (3D-printed), kg; taken out of the base mass."""
    wrist_mass_kg: float = Field(0.05, gt=0)
    """Mass of the wrist link, kg."""
    finger_mass_kg: float = Field(0.02, gt=0)
    """Mass of each finger, kg."""
    joint_kp: float = Field(120.0, gt=0)
    """Arm servo stiffness, N m/rad."""
    joint_kv: float = Field(2.0, ge=0)
    """Arm servo damping, N m s/rad."""
    joint_torque_nm: float = Field(4.0, gt=0)
    """Arm servo torque limit, N m."""
    finger_kp: float = Field(400.0, gt=0)
    """Finger servo stiffness, N/m."""
    finger_force_n: float = Field(8.0, gt=0)
    """Finger force limit (the squeeze of each finger when closed on an object), N."""
    finger_friction: float = Field(1.5, gt=0)
    """Sliding friction of the finger pads (the pads' contact parameters win over the object's: priority)."""
    grip: Literal["contact", "weld"] = "contact"
    """How the object is held: ``contact`` (friction of the fingers; default) or ``weld`` (an
    equality constraint, EE to object, switched off at release; an idealisation for debugging)."""
    rotor_tau_s: float = Field(0.03, ge=0)
    """First-order lag of the rotor thrust, seconds (0: none)."""
    camera_pitch_deg: float = Field(20.0, ge=0, le=90)
    """Downward tilt of the body-mounted ZED-like camera, degrees."""


def _f(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.atleast_1d(v))


def arm_link_masses(robot, cfg: AMModelConfig) -> list[float]:
    """Mass of each arm link, kg (the robot config's ``arm.link_masses_kg``, else ``cfg``'s defaults)."""
    if robot.arm.link_masses_kg is not None:
        return [float(v) for v in robot.arm.link_masses_kg]
    return [cfg.link_mass_kg] * (len(robot.arm.joints) - 1) + [cfg.wrist_mass_kg]


def servo_torque_limit(robot, cfg: AMModelConfig) -> float:
    """The arm servos' torque limit, N m (the robot config's ``arm.servo_torque_nm``, else ``cfg``'s)."""
    return float(robot.arm.servo_torque_nm or cfg.joint_torque_nm)


def rotor_positions(robot) -> np.ndarray:
    """(4, 3) rotor centres in the base frame, metres (order of ``ROTORS``)."""
    a, h = robot.base.rotor_arm_m, robot.base.rotor_height_m
    return np.array([[a * np.cos(az), a * np.sin(az), h] for az, _ in ROTORS])


def allocation_matrix(robot) -> np.ndarray:
    """(4, 4) map from rotor thrusts (N) to [total thrust F (N), Mx, My, Mz (N m)] in the base frame.

    A thrust ``f`` along +z at rotor position r gives the moment r x (0, 0, f) = (y f, -x f, 0) and
    the drag torque ``-spin * k * f`` about z (CCW rotors push the body CW).
    """
    P = rotor_positions(robot)
    k = robot.base.yaw_torque_per_thrust_m
    return np.array([np.ones(4), P[:, 1], -P[:, 0], [-s * k for _, s in ROTORS]])


def _cam_xyaxes(forward: np.ndarray, up: np.ndarray) -> str:
    # MuJoCo cameras look along -z with y up: x = forward x up.
    x = np.cross(forward, up)
    return _f(np.r_[x / np.linalg.norm(x), up / np.linalg.norm(up)])


def am_mjcf(robot, cfg: AMModelConfig, T_world_base: np.ndarray, chase_offset=(-1.3, -1.1, 0.8)) -> dict[str, str]:
    """MJCF fragments of the AM: ``body`` (goes in worldbody), ``actuator``, ``equality``, ``default``.

    The base is placed at ``T_world_base`` (4, 4); joints start at 0 (set qpos afterwards). The base
    inertial is the config mass minus the arm's parts, so the AM weighs ``base.mass_kg`` in total.
    """
    b, arm = robot.base, robot.arm
    masses = arm_link_masses(robot, cfg)
    m_arm = sum(masses) + 2 * cfg.finger_mass_kg
    m_base = b.mass_kg - m_arm
    if m_base <= 0:
        raise ValueError(f"arm parts ({m_arm:.3f} kg) outweigh the AM ({b.mass_kg} kg)")
    T = np.asarray(T_world_base, float)
    am = 'contype="2" conaffinity="1"'
    P = rotor_positions(robot)
    out = [f'<body name="{AM_BASE}" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz_from_matrix(T[:3, :3]))}">',
           '<freejoint name="am_free"/>',
           f'<inertial pos="0 0 0" mass="{m_base:.6g}" diaginertia="{_f(b.inertia_kgm2)}"/>',
           f'<geom name="am/body" type="cylinder" size="{b.body_radius_m:.4g} {b.body_height_m / 2:.4g}" '
           f'rgba="0.15 0.15 0.17 1" mass="0" {am}/>',
           '<site name="am_imu" pos="0 0 0" size="0.01"/>']
    for i, ((az, spin), p) in enumerate(zip(ROTORS, P)):
        mid = p / 2
        out.append(f'<geom name="am/arm{i}" type="box" size="{b.rotor_arm_m / 2:.4g} 0.012 0.008" '
                   f'pos="{_f([mid[0], mid[1], p[2] / 2])}" '
                   f'euler="0 0 {az:.6g}" rgba="0.2 0.2 0.2 1" mass="0" {am}/>')
        col = "0.85 0.3 0.2 0.35" if spin > 0 else "0.2 0.4 0.85 0.35"
        out.append(f'<geom name="am/rotor{i}" type="cylinder" size="{b.rotor_radius_m:.4g} 0.004" pos="{_f(p)}" '
                   f'rgba="{col}" mass="0" {am}/>')
        out.append(f'<site name="am_rotor{i}" pos="{_f(p)}" size="0.01"/>')
    # Landing legs would be a collision hazard near a shelf; this vehicle carries short skids only.
    a = np.deg2rad(cfg.camera_pitch_deg)
    fwd, up = np.array([np.cos(a), 0, -np.sin(a)]), np.array([np.sin(a), 0, np.cos(a)])
    out.append(f'<camera name="zed" pos="{b.body_radius_m + 0.02:.4g} 0 0.0" '
               f'xyaxes="{_cam_xyaxes(fwd, up)}" fovy="70"/>')
    off = np.asarray(chase_offset, float)
    look = -off / np.linalg.norm(off)
    up_c = np.array([0, 0, 1.0]) - look[2] * look
    out.append(f'<camera name="chase" mode="track" pos="{_f(off)}" xyaxes="{_cam_xyaxes(look, up_c)}" fovy="55"/>')
    # Arm: a mount frame (no rotation), then one body per joint.
    out.append(f'<body name="am_mount" pos="{_f(arm.T_base_mount_xyz)}">')
    out.append('<geom name="am/mount" type="box" size="0.02 0.02 0.02" pos="0 0 0.02" '
               f'rgba="0.3 0.3 0.3 1" mass="0" {am}/>')
    nxt = [j.origin_xyz for j in arm.joints[1:]] + [arm.T_last_ee_xyz]
    for k, (j, to, mk) in enumerate(zip(arm.joints, nxt, masses)):
        to = np.asarray(to, float)
        last = k == len(arm.joints) - 1
        # The wrist link stops short of the EE: the object's top is at most 3 cm above the EE.
        end = to * (0.45 if last else 1.0)
        r = 0.01 if last else 0.014
        out.append(f'<body name="am_link{k + 1}" pos="{_f(j.origin_xyz)}">')
        out.append(f'<joint name="{ARM_JOINTS[k]}" type="hinge" axis="{_f(j.axis)}" range="{_f(j.limits_rad)}" '
                   f'damping="0.05" armature="0.002"/>')
        out.append(f'<geom name="am/link{k + 1}" type="capsule" fromto="{_f(np.zeros(3))} {_f(end)}" size="{r}" '
                   f'rgba="0.9 0.9 0.92 1" mass="{mk:.6g}" {am}/>')
    # Stiff pad contacts: with MuJoCo's default soft contact the squeeze would sink the pads into a
    # light object by centimetres. ``priority`` makes MuJoCo use the pads' parameters as they are;
    # without it solref/solimp are averaged with the object's soft defaults (0.012 s instead of 0.004 s)
    # and a held object swings about the finger axis and creeps down in the fingers.
    fr = (f'friction="{cfg.finger_friction:.3g} 0.03 0.0001" condim="4" solref="0.004 1" '
          f'solimp="0.95 0.99 0.001" priority="1"')
    gmax = robot.gripper.max_opening_m / 2
    L = robot.gripper.finger_length_m
    # Finger pads span EE x in [-(L - 0.015), 0.015]: mostly above the EE origin (x points down at
    # the nominal pose), so a short object's support is not touched by the fingertips.
    cx = 0.015 - L / 2
    out.append(f'<body name="{AM_EE}" pos="{_f(arm.T_last_ee_xyz)}">')
    out.append('<site name="am_ee_site" pos="0 0 0" size="0.008" rgba="0 1 0 0.6"/>')
    out.append(f'<geom name="am/palm" type="box" size="0.005 {gmax + 0.01:.4g} 0.015" '
               f'pos="{cx - L / 2 - 0.005:.4g} 0 0" '
               f'rgba="0.25 0.25 0.28 1" mass="0" {am}/>')
    for name, sgn in zip(FINGER_JOINTS, (1, -1)):
        out.append(f'<body name="{name}">')
        out.append(f'<joint name="{name}" type="slide" axis="0 {sgn} 0" range="0 {gmax:.4g}" damping="2"/>')
        out.append(f'<geom name="am/{name}" type="box" size="{L / 2:.4g} 0.004 0.02" pos="{cx:.4g} {sgn * 0.004} 0" '
                   f'rgba="0.1 0.1 0.1 1" mass="{cfg.finger_mass_kg:.6g}" {fr} {am}/>')
        out.append('</body>')
    out.append('</body>')
    out += ['</body>'] * len(arm.joints) + ['</body>', '</body>']
    act = []
    k_yaw = b.yaw_torque_per_thrust_m
    dyn = f'dyntype="filter" dynprm="{cfg.rotor_tau_s:.6g}"' if cfg.rotor_tau_s > 0 else ""
    for i, (_, spin) in enumerate(ROTORS):
        act.append(f'<general name="am_rotor{i}" site="am_rotor{i}" gear="0 0 1 0 0 {-spin * k_yaw:.6g}" '
                   f'ctrlrange="0 {b.max_thrust_per_rotor_n:.6g}" {dyn}/>')
    tau = servo_torque_limit(robot, cfg)
    for k, j in enumerate(arm.joints):
        act.append(f'<position name="{ARM_JOINTS[k]}" joint="{ARM_JOINTS[k]}" '
                   f'kp="{cfg.joint_kp:.6g}" kv="{cfg.joint_kv:.6g}" ctrlrange="{_f(j.limits_rad)}" '
                   f'forcerange="{-tau:.6g} {tau:.6g}"/>')
    for name in FINGER_JOINTS:
        # Commanding below 0 (the joint's closed stop) saturates the force: a constant squeeze.
        act.append(f'<position name="{name}" joint="{name}" kp="{cfg.finger_kp:.6g}" kv="3" '
                   f'ctrlrange="-0.05 {gmax:.4g}" '
                   f'forcerange="{-cfg.finger_force_n:.6g} {cfg.finger_force_n:.6g}"/>')
    # A parallel-jaw gripper: the fingers move together (a rack and pinion), so a held object cannot
    # drift along the closing axis with the pair. The constant term (an off-centre grasp) is set when the
    # fingers close on the object (``tasks.sim.flight.AMSim.close_fingers_on_object``).
    fl, fr_ = FINGER_JOINTS
    eq = f'<joint name="{FINGER_COUPLING}" joint1="{fl}" joint2="{fr_}" polycoef="0 1 0 0 0"/>'
    if cfg.grip == "weld":
        eq += f'<weld name="am_grip_weld" body1="{AM_EE}" body2="object"/>'
    eq = f"<equality>{eq}</equality>"
    return {"body": "\n".join(out), "actuator": "<actuator>" + "\n".join(act) + "</actuator>", "equality": eq}


def compose_world(world_xml: str, robot, cfg: AMModelConfig, T_world_base: np.ndarray) -> str:
    """Insert the AM into a world's MJCF text (one ``<worldbody>``; the object body named ``object``)."""
    parts = am_mjcf(robot, cfg, T_world_base)
    i = world_xml.rfind("</worldbody>")
    j = world_xml.rfind("</mujoco>")
    if i < 0 or j < i:
        raise ValueError("world MJCF needs a <worldbody> and a closing </mujoco>")
    # implicitfast: the stiff arm and finger servos' damping is integrated implicitly.
    if "integrator=" not in world_xml:
        world_xml = world_xml.replace("<option ", '<option integrator="implicitfast" ', 1)
        i, j = world_xml.rfind("</worldbody>"), world_xml.rfind("</mujoco>")
    return (world_xml[:i] + parts["body"] + "\n</worldbody>\n" + parts["actuator"] + "\n" + parts["equality"]
            + "\n" + world_xml[i + len("</worldbody>"):j] + "</mujoco>")


def tiny_world_xml(table_top_z: float | None = 0.8, box_half=(0.03, 0.025, 0.04), box_pose: np.ndarray | None = None,
                   box_mass: float = 0.15) -> str:
    """A tiny world for tests: floor, an optional table (top at ``table_top_z``) and an optional box ``object``
    (body frame at its bottom centre, as in the object library)."""
    out = ['<mujoco model="am_test"><compiler angle="radian" autolimits="true"/>',
           '<option timestep="0.002" cone="elliptic" impratio="10"/>',
           '<visual><global offwidth="640" offheight="480"/></visual>',
           '<worldbody><light directional="true" dir="0 0 -1" pos="0 0 5"/>',
           '<geom name="floor" type="plane" size="10 10 0.1" rgba="0.6 0.6 0.6 1"/>']
    if table_top_z is not None:
        out.append(f'<body name="table" pos="0 0 {table_top_z / 2:.6g}"><geom name="table/0" type="box" '
                   f'size="0.4 0.4 {table_top_z / 2:.6g}" rgba="0.6 0.45 0.3 1"/></body>')
    if box_pose is not None:
        T = np.asarray(box_pose, float)
        out.append(f'<body name="object" pos="{_f(T[:3, 3])}" quat="{_f(quat_wxyz_from_matrix(T[:3, :3]))}">'
                   f'<freejoint name="object_free"/><geom name="object/0" type="box" size="{_f(box_half)}" '
                   f'pos="0 0 {box_half[2]:.6g}" mass="{box_mass:.6g}" '
                   'friction="0.8 0.005 0.0001" rgba="0.2 0.3 0.8 1"/></body>')
    out += ['</worldbody>', '</mujoco>']
    return "\n".join(out)
