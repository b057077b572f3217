"""Static hover loads: thrust and servo torque with the payload held, and the refusal past the margins."""

import numpy as np
import pytest

from tasks.errors import ConfigError
from tasks.robot import load_robot
from tasks.sim.statics import check_static_margins, static_hover


def test_a_centred_load_is_shared_by_the_four_rotors():
    robot = load_robot("tarot650")
    # Arm straight down under the mount: the centre of mass is ahead of the base only by the mount's offset.
    s = static_hover(robot, joint_angles=[np.pi / 2, 0.0, 0.0], payload_kg=0.0)
    assert np.isclose(s.rotor_thrust_n.sum(), s.mass_kg * 9.81)
    front, rear = s.rotor_thrust_n[[0, 2]], s.rotor_thrust_n[[1, 3]]
    assert np.allclose(front, front[0]) and np.allclose(rear, rear[0]) and front[0] > rear[0]
    # The pitch moment balance: the front pair's surplus times its lever is the weight times the offset.
    x_rotor = robot.base.rotor_arm_m * np.cos(np.pi / 4)
    assert np.isclose((front.sum() - rear.sum()) * x_rotor, s.mass_kg * 9.81 * s.com_base_m[0])


def test_reaching_out_with_the_payload_loads_the_front_rotors_and_the_shoulder():
    robot = load_robot("tarot650_reach")
    light = static_hover(robot, payload_kg=0.0)
    heavy = static_hover(robot)  # limits.max_payload_kg at the EE
    assert heavy.thrust_share > light.thrust_share
    assert abs(heavy.servo_torque_nm[0]) - abs(light.servo_torque_nm[0]) == pytest.approx(
        robot.limits.max_payload_kg * 9.81 * 0.62, rel=0.02)  # the payload at the arm's 0.62 m (wrist pointing down)
    assert check_static_margins(robot).thrust_share < 0.7  # the shipped reach robot passes


def test_a_robot_past_its_thrust_margin_is_refused_with_the_figures():
    robot = load_robot("tarot650_reach")
    weak = robot.model_copy(update={"base": robot.base.model_copy(update={"max_thrust_per_rotor_n": 20.0})})
    with pytest.raises(ConfigError, match=r"a rotor needs 7\d% of its 20.0 N \(limit 70%"):
        check_static_margins(weak)
    heavy = robot.model_copy(update={"limits": robot.limits.model_copy(update={"max_payload_kg": 1.0})})
    with pytest.raises(ConfigError, match=r"an arm servo needs 9\d% of its torque \(limit 80%"):
        check_static_margins(heavy, max_thrust_share=1.0)
    # Far beyond: the rear rotors would have to pull down.
    heavier = robot.model_copy(update={"limits": robot.limits.model_copy(update={"max_payload_kg": 1.5})})
    with pytest.raises(ConfigError, match="would need negative thrust"):
        check_static_margins(heavier, max_thrust_share=1.0)


def test_every_posture_a_flow_may_fly_is_checked_and_a_bad_one_refused():
    """The margins hold at the reach robot's other arm postures too. tarot650 carrying 0.8 kg passes at its
    nominal posture (servos 62 %), but listing the arm stretched straight forward as a posture it may fly
    (servos 93 %) is refused, naming that posture."""
    reach = load_robot("tarot650_reach")
    assert len(reach.arm.postures) >= 1
    for q in reach.arm.postures:
        assert static_hover(reach, q).thrust_share < 0.7
    robot = load_robot("tarot650")
    heavy = robot.model_copy(update={"limits": robot.limits.model_copy(update={"max_payload_kg": 0.8})})
    assert check_static_margins(heavy).torque_share < 0.8
    stretched = heavy.model_copy(update={"arm": heavy.arm.model_copy(update={"postures": [[0.0, 0.0, 1.5708]]})})
    with pytest.raises(ConfigError, match=r"0.8 kg at the arm posture \[0.0, 0.0, 1.57\], an arm servo needs 9\d%"):
        check_static_margins(stretched)


def test_a_posture_outside_the_joint_limits_is_refused_naming_the_field(tmp_path):
    import shutil

    from tasks.robot import CONFIG_DIR

    (tmp_path / "robot").mkdir()
    src = (CONFIG_DIR / "robot" / "tarot650_reach.yaml").read_text()
    assert "    - [0.35, -0.35, 1.5708]" in src
    bad = src.replace("    - [0.35, -0.35, 1.5708]", "    - [3.0, -0.35, 1.5708]")
    bad = bad.replace("name: tarot650_reach", "name: bad")
    (tmp_path / "robot" / "bad.yaml").write_text(bad)
    with pytest.raises(ConfigError, match=r"bad.yaml: field 'arm.postures.0'"):
        load_robot("bad", tmp_path)
    shutil.rmtree(tmp_path / "robot")
