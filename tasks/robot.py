"""Robot configs (``configs/robot/<name>.yaml``) and the arm's forward kinematics."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from pydantic import Field, ValidationError

from artifacts.geometry import inv_T, make_T, rotation_about_axis, rotations_about_z
from tasks.config_io import CONFIG_DIR, Section, read_yaml
from tasks.errors import ConfigError

__all__ = ["RobotConfig", "list_robots", "load_robot", "robot_config_path", "T_world_ee_from_joints", "arm_chain",
           "T_base_ee_nominal", "T_base_ee_at", "arm_postures", "posture_offsets", "level_base_poses"]



class BaseParams(Section):
    mass_kg: float = Field(gt=0)
    """Take-off mass without the object, kg."""
    inertia_kgm2: tuple[float, float, float]
    """Principal inertia about body x, y, z, kg m^2."""
    rotor_arm_m: float = Field(gt=0)
    """Distance from the centre to each rotor axis, metres."""
    rotor_radius_m: float = Field(gt=0)
    """Propeller radius, metres (the rotor disc of the collision envelope)."""
    rotor_height_m: float
    """Height of the rotor plane above the base origin, metres."""
    body_radius_m: float = Field(gt=0)
    """Radius of the central body, metres."""
    body_height_m: float = Field(gt=0)
    """Height of the central body, metres."""
    max_thrust_per_rotor_n: float = Field(gt=0)
    """Largest thrust of one rotor, newtons."""
    yaw_torque_per_thrust_m: float = Field(gt=0)
    """Rotor drag torque per newton of thrust, metres."""


class JointParams(Section):
    name: str
    """Joint name."""
    axis: tuple[float, float, float]
    """Rotation axis in the previous link's frame."""
    origin_xyz: tuple[float, float, float]
    """Joint position in the previous link's frame, metres."""
    limits_rad: tuple[float, float]
    """Lower and upper joint limit, radians."""


class ArmParams(Section):
    T_base_mount_xyz: tuple[float, float, float]
    """Position of the arm mount (first joint frame) in the base frame, metres (no rotation)."""
    joints: list[JointParams]
    """Joints from base to wrist."""
    T_last_ee_xyz: tuple[float, float, float]
    """End-effector (gripper centre) position in the last link's frame, metres."""
    nominal_joint_angles: list[float]
    """Configuration used for the AM-body collision envelope and base/arm coordination, radians."""
    postures: list[list[float]] = []
    """Other arm postures (joint angles, radians) a flow may be flown at, in order of preference: where the
    nominal posture's AM meets the scene, ``seed_path`` tries them (e.g. the base raised over an obstacle in
    front of a shelf, the arm reaching down into the level). Empty: the nominal posture only."""
    link_masses_kg: list[float] | None = None
    """Mass of each link (one per joint, the last with the wrist), kg; None: the simulator's defaults
    (``AMModelConfig.link_mass_kg`` / ``wrist_mass_kg``). Taken out of ``base.mass_kg``."""
    servo_torque_nm: float | None = Field(None, gt=0)
    """Torque limit of the arm servos, N m; None: ``AMModelConfig.joint_torque_nm``."""


class GripperParams(Section):
    max_opening_m: float = Field(gt=0)
    """Largest finger opening, metres."""
    finger_length_m: float = Field(gt=0)
    """Finger length, metres."""


class LimitParams(Section):
    max_speed_mps: float = Field(gt=0)
    """Largest end-effector speed, m/s."""
    max_accel_mps2: float = Field(gt=0)
    """Largest end-effector acceleration, m/s^2."""
    max_yaw_rate_radps: float = Field(gt=0)
    """Largest yaw rate, rad/s."""
    max_payload_kg: float = Field(0.45, gt=0)
    """Heaviest object the AM is sized to carry, kg (the benchmark library's heaviest: 0.45 kg); the static
    hover check (tasks.sim.statics) holds it at the EE."""


class ActuatorParams(Section):
    joint: str
    """Arm joint name (``arm.joints[].name``)."""
    index: int = Field(ge=1, le=6)
    """Actuator of ``MAV_CMD_DO_SET_ACTUATOR`` (its param 1..6) that drives the joint's servo."""
    angle_at_minus1_rad: float
    """Joint angle at the normalised actuator value -1, radians."""
    angle_at_plus1_rad: float
    """Joint angle at the normalised actuator value +1, radians."""


class VehicleParams(Section):
    actuator_set: int = Field(0, ge=0)
    """Actuator set of ``MAV_CMD_DO_SET_ACTUATOR`` (its param 7)."""
    arm_actuators: list[ActuatorParams]
    """One per arm joint: how the flight controller drives its servo."""
    gripper_instance: int = Field(1, ge=1)
    """Gripper instance of ``MAV_CMD_DO_GRIPPER`` (its param 1)."""


class ControlParams(Section):
    """This airframe's own control tuning; each field set replaces ``ControllerConfig``'s generic value."""

    kR: tuple[float, float, float] | None = None
    """Attitude gains about body x, y, z, N m/rad."""
    kW: tuple[float, float, float] | None = None
    """Angular-rate gains about body x, y, z, N m s/rad."""
    ik_base_tau_s: float | None = Field(None, ge=0)
    """Low-pass of the base attitude the arm IK works from, s."""
    ik_rest_weight: float | None = Field(None, ge=0)
    """Pull of the arm IK towards the flow's arm posture, m/rad."""


class RobotConfig(Section):
    name: str
    """Config name (the file's stem)."""
    description: str = ""
    """One line about the vehicle."""
    base: BaseParams
    """Quadrotor parameters."""
    arm: ArmParams
    """Arm kinematics."""
    gripper: GripperParams
    """Gripper geometry."""
    limits: LimitParams
    """Motion limits of the end effector."""
    vehicle: VehicleParams | None = None
    """MAVLink actuator mapping of the arm and the gripper (needed to fly a real vehicle)."""
    control: ControlParams | None = None
    """Control tuning of this airframe (None: the generic gains, tuned on tarot650)."""


def list_robots(config_dir: Path = CONFIG_DIR) -> list[str]:
    """Names of the robot configs available."""
    return sorted(p.stem for p in (Path(config_dir) / "robot").glob("*.yaml"))


def robot_config_path(name: str, config_dir: Path = CONFIG_DIR) -> Path:
    """Path of ``configs/robot/<name>.yaml`` (it may not exist)."""
    return Path(config_dir) / "robot" / f"{name}.yaml"


@lru_cache(maxsize=16)
def load_robot(name: str, config_dir: Path = CONFIG_DIR) -> RobotConfig:
    """Load and validate ``configs/robot/<name>.yaml``; unknown names raise ``ConfigError``."""
    path = robot_config_path(name, config_dir)
    if not path.is_file():
        raise ConfigError(f"unknown robot '{name}' (available: {', '.join(list_robots(config_dir)) or 'none'})")
    try:
        robot = RobotConfig.model_validate(read_yaml(path))
    except ValidationError as e:
        err = e.errors()[0]
        raise ConfigError(f"{path}: field '{'.'.join(map(str, err['loc']))}': {err['msg']}") from None
    if len(robot.arm.nominal_joint_angles) != len(robot.arm.joints):
        raise ConfigError(f"{path}: field 'arm.nominal_joint_angles': needs {len(robot.arm.joints)} values")
    for k, q in enumerate(robot.arm.postures):
        lims = [j.limits_rad for j in robot.arm.joints]
        if len(q) != len(lims) or any(not lo <= v <= hi for v, (lo, hi) in zip(q, lims)):
            raise ConfigError(f"{path}: field 'arm.postures.{k}': needs {len(lims)} joint angles within the joint "
                              f"limits {lims}")
    if robot.arm.link_masses_kg is not None and len(robot.arm.link_masses_kg) != len(robot.arm.joints):
        raise ConfigError(f"{path}: field 'arm.link_masses_kg': needs {len(robot.arm.joints)} values")
    if robot.vehicle is not None:
        names = [j.name for j in robot.arm.joints]
        got = [a.joint for a in robot.vehicle.arm_actuators]
        if sorted(got) != sorted(names) or len({a.index for a in robot.vehicle.arm_actuators}) != len(got):
            raise ConfigError(f"{path}: field 'vehicle.arm_actuators': needs one distinct actuator index for each "
                              f"of the joints {names} (got {got})")
    return robot


def T_world_ee_from_joints(T_world_base: np.ndarray, joint_angles: np.ndarray, robot: RobotConfig) -> np.ndarray:
    """End-effector pose (4, 4) in the world from the base pose (4, 4) and joint angles (J,) radians."""
    q = np.asarray(joint_angles, dtype=np.float64).reshape(-1)
    if q.shape[0] != len(robot.arm.joints):
        raise ValueError(f"joint_angles has {q.shape[0]} values, robot '{robot.name}' "
                         f"has {len(robot.arm.joints)} joints")
    return arm_chain(T_world_base, q, robot)[0]


def T_base_ee_nominal(robot: RobotConfig) -> np.ndarray:
    """(4, 4) the EE in the base frame with the arm at its nominal joint angles (where the envelope, the planner's
    level base and the controller's base reference put the arm)."""
    return T_world_ee_from_joints(np.eye(4), np.array(robot.arm.nominal_joint_angles, np.float64), robot)


def arm_postures(robot: RobotConfig) -> np.ndarray:
    """(P, J) joint angles of the postures a flow may be flown at: the nominal one first, then ``arm.postures``."""
    return np.array([robot.arm.nominal_joint_angles, *robot.arm.postures], np.float64)


def T_base_ee_at(robot: RobotConfig, joint_angles) -> np.ndarray:
    """(4, 4) the EE in the base frame with the arm at ``joint_angles`` (J,) (None: the nominal posture)."""
    if joint_angles is None:
        return T_base_ee_nominal(robot)
    return T_world_ee_from_joints(np.eye(4), np.asarray(joint_angles, np.float64), robot)


def arm_chain(T_world_base: np.ndarray, q: np.ndarray,
              robot: RobotConfig) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """EE pose (4, 4) in the world, and each joint's world axis (3,) and origin (3,) (for the Jacobian)."""
    T = np.asarray(T_world_base, dtype=np.float64) @ make_T(t=robot.arm.T_base_mount_xyz)
    axes, origins = [], []
    for qi, joint in zip(q, robot.arm.joints):
        T = T @ make_T(t=joint.origin_xyz)
        axes.append(T[:3, :3] @ np.asarray(joint.axis, dtype=np.float64))
        origins.append(T[:3, 3].copy())
        T = T @ make_T(R=rotation_about_axis(np.asarray(joint.axis, dtype=np.float64), qi))
    return T @ make_T(t=robot.arm.T_last_ee_xyz), axes, origins


def posture_offsets(robot: RobotConfig, joint_angles) -> tuple[np.ndarray | None, np.ndarray]:
    """A flow's arm posture ``joint_angles`` (T, J) (None: nominal) as the executor flies it: (the posture (J,),
    or None where it is the nominal one, and the EE in the base frame (4, 4) at it). ``ValueError`` for a
    posture that changes along the flow: the planner keeps one per flow, and the executor flies one."""
    if joint_angles is None:
        return None, T_base_ee_nominal(robot)
    Q = np.atleast_2d(np.asarray(joint_angles, np.float64))
    if np.ptp(Q, axis=0).max() > 0.0:
        raise ValueError(f"flow.joint_angles: the arm posture changes along the flow (by up to "
                         f"{np.ptp(Q, axis=0).max():.3f} rad); the executor flies one posture per flow")
    if np.all(Q[0] == np.asarray(robot.arm.nominal_joint_angles, np.float64)):
        return None, T_base_ee_nominal(robot)
    return Q[0], T_base_ee_at(robot, Q[0])


def level_base_poses(Ts_world_ee: np.ndarray, T_base_ee: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the base flies for EE poses ``Ts_world_ee`` (K, 4, 4) with the arm at ``T_base_ee`` (4, 4) (the
    nominal arm): level, headed as ``T_world_ee @ inv(T_base_ee)`` (the heading of its x axis), at the arm's
    offset turned by that heading only. Returns headings (K,) rad and positions (K, 3), world."""
    Ts = np.asarray(Ts_world_ee, np.float64)
    R_b = Ts[:, :3, :3] @ inv_T(T_base_ee)[:3, :3]
    yaw = np.arctan2(R_b[:, 1, 0], R_b[:, 0, 0])
    return yaw, Ts[:, :3, 3] - rotations_about_z(yaw) @ np.asarray(T_base_ee, np.float64)[:3, 3]
