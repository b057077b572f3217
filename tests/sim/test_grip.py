"""The contact grip: pad contact parameters, coupled fingers, a heavy object held with the arm out through
a manoeuvre and a slow set-down, and a release that opens only a little."""

from __future__ import annotations

import numpy as np
from am_support import level_base, line

from artifacts.geometry import matrix_from_quat_wxyz
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.am_model import FINGER_JOINTS, AMModelConfig, compose_world, tiny_world_xml
from tasks.sim.controllers import ControllerConfig
from tasks.sim.flight import AMSim, FlightConfig, RealismConfig, fly_placement

ROBOT = load_robot("tarot650")
Q0 = np.array(ROBOT.arm.nominal_joint_angles)
TABLE = 0.8
BOX = (0.03, 0.03, 0.06)  # half extents: 6 x 6 x 12 cm
MASS = 0.4  # kg, as heavy as the library's heaviest objects (jar, bottle)


def _world(Tb, T_box):
    import mujoco

    xml = tiny_world_xml(table_top_z=TABLE, box_half=BOX, box_pose=T_box, box_mass=MASS)
    return mujoco.MjModel.from_xml_string(compose_world(xml, ROBOT, AMModelConfig(), Tb))


def _start(q0):
    """Base, EE and box: the box gripped 3 cm below its top, the arm at ``q0``, 0.6 m above the table."""
    Tb = level_base([-0.65, -0.2, TABLE + 0.65], 0.0)
    T_ee = T_world_ee_from_joints(Tb, q0, ROBOT)
    T_box = np.eye(4)
    T_box[:3, 3] = T_ee[:3, 3] - [0, 0, 2 * BOX[2] - 0.03]
    return Tb, T_ee, T_box


def test_pad_contacts_keep_the_pads_stiff_parameters():
    import mujoco

    Tb, _, T_box = _start(Q0)
    m = _world(Tb, T_box)
    sim = AMSim(m, ROBOT, ControllerConfig(), RealismConfig(enabled=False))
    sim.set_state(Tb, Q0)
    sim.close_fingers_on_object()
    mujoco.mj_forward(m, sim.d)
    pads = {m.body(f).id for f in FINGER_JOINTS}
    c = [c for c in sim.d.contact[:sim.d.ncon] if {m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]} & pads]
    assert len(c) >= 2
    # Not the average with the object's soft defaults (0.012 s): the pads' own 4 ms.
    assert all(abs(k.solref[0] - 0.004) < 1e-9 and k.dim == 4 for k in c)


def test_heavy_box_keeps_its_offset_through_manoeuvre_and_set_down():
    # The arm starts away from its nominal pose (the settle moves the base under a still EE), carries the
    # box 0.42 m sideways at up to ~1 m/s^2 and sets it down with a slow last 5 cm.
    q0 = Q0 + np.array([0.12, -0.1, -0.02])
    Tb, T_ee, T_box = _start(q0)
    T1 = T_ee.copy()
    T1[:2, 3] += [0.3, 0.3]
    T2 = T1.copy()
    T2[2, 3] -= (T_box[2, 3] - TABLE) - 0.05  # box bottom 5 cm above the table
    T3 = T1.copy()
    T3[2, 3] -= (T_box[2, 3] - TABLE)  # box resting on the table
    t1, P1 = line(T_ee, T1, 2.0, n=40)
    t2, P2 = line(T1, T2, 1.5, n=30)
    t3, P3 = line(T2, T3, 1.0, n=20)
    t = np.r_[t1, t1[-1] + t2[1:], t1[-1] + t2[-1] + t3[1:]]
    Ts = np.concatenate([P1, P2[1:], P3[1:]])
    m = _world(Tb, T_box)
    sim = AMSim(m, ROBOT, ControllerConfig(), RealismConfig())  # noise, rotor lag, wind
    fc = FlightConfig(video=False, settle_min_s=1.0, after_release_s=1.5)
    tel = fly_placement(sim, t, Ts, Tb, q0, fc)
    A = tel.arrays()
    held = A["phase"] <= 2
    tilt = np.degrees([np.arccos(matrix_from_quat_wxyz(q)[2, 2]) for q in A["base_pose"][held, 3:]])
    print(f"held box: slip {1e3 * tel.max_slip_m:.1f} mm, base tilt max {tilt.max():.1f} deg")
    assert not tel.diverged
    assert tel.max_slip_m < 0.005, tel.max_slip_m  # was 10-100 mm before the pads' priority and the damping
    assert tilt.max() < 10.0
    # Set down where it was carried: upright, at rest, on the table, near the planned spot.
    o = A["obj_pose"][-1]
    goal_xy = T3[:2, 3]
    assert "table/0" in tel.final_contacts
    assert np.linalg.norm(o[:2] - goal_xy) < 0.02 and abs(o[2] - TABLE) < 0.005
    assert tel.obj_speed_final_mps < 0.01 and matrix_from_quat_wxyz(o[3:])[2, 2] > np.cos(np.radians(5))


def test_release_opens_only_a_little():
    Tb, T_ee, T_box = _start(Q0)
    T1 = T_ee.copy()
    T1[2, 3] -= (T_box[2, 3] - TABLE) - 0.003
    t, Ts = line(T_ee, T1, 2.0)
    sim = AMSim(_world(Tb, T_box), ROBOT, ControllerConfig(), RealismConfig(enabled=False))
    fc = FlightConfig(video=False, settle_min_s=1.0, after_release_s=1.0, open_s=0.3)
    tel = fly_placement(sim, t, Ts, Tb, Q0, fc)
    A = tel.arrays()
    held = A["gripper_opening"][A["phase"] == 2][-1]
    opened = A["gripper_opening"][A["phase"] == 4][0]
    assert abs(held - 2 * BOX[1]) < 0.002
    assert abs(opened - (held + fc.release_open_m)) < 0.003  # not the gripper's full 14 cm
    # The coupled fingers open symmetrically about the box.
    q = sim.d.qpos[sim.qadr_fing]
    assert abs(q[0] - q[1]) < 1e-3


def test_weld_option_holds_the_object_where_it_starts():
    import mujoco

    q0 = Q0 + np.array([0.12, -0.1, -0.02])  # arm away from 0: MuJoCo's default weld pose (qpos0) is wrong
    Tb, T_ee, T_box = _start(q0)
    xml = tiny_world_xml(table_top_z=TABLE, box_half=BOX, box_pose=T_box, box_mass=MASS)
    m = mujoco.MjModel.from_xml_string(compose_world(xml, ROBOT, AMModelConfig(grip="weld"), Tb))
    sim = AMSim(m, ROBOT, ControllerConfig(), RealismConfig(enabled=False), grip="weld")
    T1 = T_ee.copy()
    T1[:2, 3] += [0.2, 0.1]
    fc = FlightConfig(video=False, settle_min_s=1.0, hold_s=0.1, open_s=0.1, after_release_s=0.2)
    tel = fly_placement(sim, *line(T_ee, T1, 1.5), Tb, q0, fc)
    assert tel.max_slip_m < 0.002, tel.max_slip_m
