# Tarot 650 class quadrotor with a 3-DOF pitch-pitch-pitch arm under the front of the body (paper IV-A).
# Frames: base = body FLU (x forward, y left, z up) at the centre of mass. Joint axes are in the
# frame of the previous link; a positive pitch about +y turns the link's x axis downwards.
name: tarot650
description: 650 mm quadrotor, 3-DOF pitch-pitch-pitch arm, two-finger gripper
base:
  mass_kg: 3.2
  inertia_kgm2: [0.065, 0.065, 0.12]
  rotor_arm_m: 0.325
  rotor_radius_m: 0.19
  rotor_height_m: 0.06
  body_radius_m: 0.12
  body_height_m: 0.10
  max_thrust_per_rotor_n: 22.0
  yaw_torque_per_thrust_m: 0.016
arm:
  T_base_mount_xyz: [0.10, 0.0, -0.08]
  joints:
    - {name: shoulder_pitch, axis: [0, 1, 0], origin_xyz: [0.0, 0.0, 0.0], limits_rad: [-0.6, 2.4]}
    - {name: elbow_pitch, axis: [0, 1, 0], origin_xyz: [0.22, 0.0, 0.0], limits_rad: [-2.4, 2.4]}
    - {name: wrist_pitch, axis: [0, 1, 0], origin_xyz: [0.18, 0.0, 0.0], limits_rad: [-2.2, 2.2]}
  T_last_ee_xyz: [0.09, 0.0, 0.0]
  nominal_joint_angles: [0.45, 0.75, 0.3708]
gripper:
  max_opening_m: 0.14
  finger_length_m: 0.06
limits:
  max_speed_mps: 0.4
  max_accel_mps2: 0.6
  max_yaw_rate_radps: 1.0
vehicle:
  # MAV_CMD_DO_SET_ACTUATOR drives the arm servos (actuators 1-3 of set 0; the value -1..1 spans each
  # joint's limits) and MAV_CMD_DO_GRIPPER the gripper (instance 1).
  actuator_set: 0
  arm_actuators:
    - {joint: shoulder_pitch, index: 1, angle_at_minus1_rad: -0.6, angle_at_plus1_rad: 2.4}
    - {joint: elbow_pitch, index: 2, angle_at_minus1_rad: -2.4, angle_at_plus1_rad: 2.4}
    - {joint: wrist_pitch, index: 3, angle_at_minus1_rad: -2.2, angle_at_plus1_rad: 2.2}
  gripper_instance: 1
