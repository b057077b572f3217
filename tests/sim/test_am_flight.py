"""AM flight: hover, steps in yaw and position, a grasped box through a manoeuvre, release verdicts.

The real-time factor is a speed figure, so it is measured by ``aeroplace bench perf``, not asserted here."""

from __future__ import annotations

import numpy as np
from am_support import am_world, hold, level_base, line

from artifacts.geometry import matrix_from_quat_wxyz
from tasks.robot import T_world_ee_from_joints, load_robot
from tasks.sim.controllers import ControllerConfig, yaw_of
from tasks.sim.flight import AMSim, FlightConfig, RealismConfig, fly_placement
from tasks.sim.verdict import Goal, judge_placement

ROBOT = load_robot("tarot650")
Q0 = np.array(ROBOT.arm.nominal_joint_angles)
FC = FlightConfig(video=False, settle_min_s=1.0, after_release_s=0.5, open_s=0.1, hold_s=0.2)


def _fly(model, t, Ts, Tb, realism=RealismConfig(), fc=FC):
    sim = AMSim(model, ROBOT, ControllerConfig(), realism)
    return fly_placement(sim, t, Ts, Tb, Q0, fc)


def test_hover_holds_within_1cm_for_5s():
    Tb = level_base([0, 0, 2.0], 0.3)
    T0 = T_world_ee_from_joints(Tb, Q0, ROBOT)
    tel = _fly(am_world(ROBOT, Tb), *hold(T0, 5.0), Tb)  # default realism: noise, rotor lag, wind
    A = tel.arrays()
    sel = A["phase"] == 1
    assert A["t"][sel][-1] - A["t"][sel][0] >= 4.9
    base_err = np.linalg.norm(A["base_pose"][sel, :3] - Tb[:3, 3], axis=1)
    ee_err = np.linalg.norm(A["ee_pose"][sel, :3] - T0[:3, 3], axis=1)
    print(f"hover: base max {1e3 * base_err.max():.1f} mm, EE max {1e3 * ee_err.max():.1f} mm")
    assert base_err.max() < 0.01
    assert ee_err.max() < 0.02 and np.sqrt((ee_err ** 2).mean()) < 0.006


def test_step_in_position_and_yaw_bounded_overshoot():
    Tb = level_base([0, 0, 2.0], 0.0)
    Tb1 = level_base([0.5, 0.3, 2.2], 0.6)
    T1 = T_world_ee_from_joints(Tb1, Q0, ROBOT)
    # The reference jumps to T1 when tracking starts (a true step, no feed-forward).
    tel = _fly(am_world(ROBOT, Tb), *hold(T1, 6.0), Tb, RealismConfig(enabled=False))
    A = tel.arrays()
    sel = (A["phase"] >= 1) & (A["phase"] <= 2)  # tracking and hold, not the retreat
    P = A["base_pose"][sel, :3]
    step = Tb1[:3, 3] - Tb[:3, 3]
    prog = (P - Tb[:3, 3]) @ step / (step @ step)
    yaw = np.array([yaw_of(matrix_from_quat_wxyz(q)) for q in A["base_pose"][sel, 3:]])
    print(f"step: overshoot {100 * (prog.max() - 1):.1f} % of 0.62 m, "
          f"yaw overshoot {np.degrees(yaw.max() - 0.6):.2f} deg")
    assert prog.max() < 1.10  # position overshoot bound: 10 % of the step
    assert yaw.max() < 0.6 + np.radians(3)  # yaw overshoot bound: 3 degrees
    ee_final = np.linalg.norm(A["ee_pose"][sel][-1, :3] - T1[:3, 3])
    print(f"step: final EE error {1e3 * ee_final:.1f} mm, base {1e3 * np.linalg.norm(P[-1] - Tb1[:3, 3]):.1f} mm")
    assert ee_final < 0.01 and np.linalg.norm(P[-1] - Tb1[:3, 3]) < 0.01 and abs(yaw[-1] - 0.6) < 0.02


def _box_start(table_z):
    """Base, EE and box poses with the box gripped (box 6x5x8 cm, EE 3 cm below its top)."""
    Tb = level_base([0, 0, table_z + 0.55], 0.0)
    T_ee = T_world_ee_from_joints(Tb, Q0, ROBOT)
    T_box = np.eye(4)
    T_box[:3, 3] = T_ee[:3, 3] - [0, 0, 0.05]
    return Tb, T_ee, T_box


def test_grasped_box_survives_1mps2_manoeuvre():
    Tb, T_ee, T_box = _box_start(0.8)
    m = am_world(ROBOT, Tb, table_top_z=None, box_pose=T_box)
    T1 = T_ee.copy()
    T1[0, 3] += 1.0  # min-jerk over 1 m in 2.3 s: peak acceleration 5.77 / 2.3^2 = 1.09 m/s^2
    t, Ts = line(T_ee, T1, 2.3)
    tel = _fly(m, t, Ts, Tb, fc=FC.model_copy(update={"after_release_s": 0.1, "open_s": 0.05}))
    A = tel.arrays()
    acc = np.gradient(np.gradient(A["ee_target"][:, 0], A["t"]), A["t"])
    assert np.abs(acc).max() > 1.0
    # The pads' stiff contact (priority over the box's soft defaults) and the coupled fingers hold it to
    # about a millimetre; with the averaged soft contact it crept and swung about the finger axis.
    assert tel.max_slip_m < 0.004, tel.max_slip_m
    assert not tel.diverged


def _release(height):
    table = 0.8
    Tb, T_ee, T_box = _box_start(table)
    m = am_world(ROBOT, Tb, table_top_z=table, box_pose=T_box)
    T1 = T_ee.copy()
    T1[2, 3] -= (T_box[2, 3] - table) - height  # bring the box bottom to `height` above the table
    t, Ts = line(T_ee, T1, 2.0)
    tel = _fly(m, t, Ts, Tb, fc=FC.model_copy(update={"after_release_s": 2.0, "open_s": 0.3}))
    goal = Goal(np.array([[1, 0, 0, T1[0, 3]], [0, 1, 0, T1[1, 3]], [0, 0, 1, table], [0, 0, 0, 1.0]]),
                np.array([0, 0, 0.04]))

    class R:  # the report's judged fields
        pass

    r = R()
    for k, v in tel.arrays().items():
        setattr(r, k, v)
    for k in ("contact_pairs", "final_contacts", "t_release", "diverged", "max_slip_m", "obj_speed_final_mps"):
        setattr(r, k, getattr(tel, k))
    return judge_placement(r, goal), tel


def test_release_above_table_is_success():
    (ok, reason), tel = _release(0.004)
    assert (ok, reason) == (True, "ok"), (reason, tel.contact_pairs)


def test_release_in_mid_air_is_dropped():
    (ok, reason), _ = _release(0.25)
    assert (ok, reason) == (False, "dropped")


def _turn_in_place(fc):
    """The EE holds its position while turning 90 deg about world z in 2.5 s (0.63 rad/s): the base must
    swing around it on the arm's lever. EE position errors while tracking (m)."""
    from artifacts.geometry import rotation_about_axis

    Tb = level_base([0, 0, 2.0], 0.0)
    T0 = T_world_ee_from_joints(Tb, Q0, ROBOT)
    t = np.linspace(0.0, 2.5, 26)
    Ts = np.stack([T0] * len(t))
    for k, tk in enumerate(t):
        Ts[k, :3, :3] = rotation_about_axis(np.array([0, 0, 1.0]), np.pi / 2 * tk / 2.5) @ T0[:3, :3]
    A = _fly(am_world(ROBOT, Tb), t, Ts, Tb, RealismConfig(enabled=False), fc).arrays()
    sel = A["phase"] == 1
    return np.linalg.norm(A["ee_pose"][sel, :3] - A["ee_target"][sel, :3], axis=1)


def test_turn_about_the_gripper_keeps_it_in_place():
    """Yaw-rate feed-forward: the heading follows the turn instead of lagging it, so the (pitch-only) arm
    is not pulled sideways by a base swung short of its place."""
    err = _turn_in_place(FC)
    off = _turn_in_place(FC.model_copy(update={"yaw_rate_feedforward": False}))
    print(f"turn in place: EE max {100 * err.max():.1f} cm (without the feed-forward: {100 * off.max():.1f} cm)")
    assert err.max() < 0.065  # measured 5.5 cm
    assert off.max() > 2 * err.max()  # measured 15.1 cm
