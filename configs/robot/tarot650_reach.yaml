# The Tarot 650 frame with a long arm mounted under the front of the body, for shelves (issue #28): at its
# nominal posture the arm points straight forward and the wrist down, so the gripper works 0.40 m in front
# of the rotor discs, about as high as the body. A shelf level's object is then set down from in front of
# the unit, the arm inside the level, the rotors outside it.
# Frames as tarot650.yaml: base = body FLU (x forward, y left, z up) at the centre of mass.
# Reach: mount 0.18 + links 0.32 + 0.30 = 0.80 m ahead of the base centre; the rotor discs end 0.42 m ahead.
# Statics (python -m tasks.sim.statics tarot650_reach, with the library's heaviest object, 0.45 kg, held):
# the front rotors need 15.25 N (54.5 % of 28 N), the rear ones 3.88 N, the shoulder servo 3.92 N m (49 %).
# The same arm on tarot650's 22 N rotors would need 69 %, at the 70 % limit: hence the larger rotors.
name: tarot650_reach
description: 650 mm quadrotor, long 3-DOF pitch-pitch-pitch arm reaching forward, two-finger gripper
base:
  mass_kg: 3.45  # 3.2 kg frame and battery, plus the longer links and the stronger servos
  inertia_kgm2: [0.07, 0.075, 0.13]
  rotor_arm_m: 0.325
  rotor_radius_m: 0.19
  rotor_height_m: 0.06
  body_radius_m: 0.12
  body_height_m: 0.10
  max_thrust_per_rotor_n: 28.0  # 4114-class motors on 15-inch propellers at 6S
  yaw_torque_per_thrust_m: 0.016
arm:
  T_base_mount_xyz: [0.18, 0.0, -0.04]
  joints:
    - {name: shoulder_pitch, axis: [0, 1, 0], origin_xyz: [0.0, 0.0, 0.0], limits_rad: [-0.6, 2.4]}
    - {name: elbow_pitch, axis: [0, 1, 0], origin_xyz: [0.32, 0.0, 0.0], limits_rad: [-2.4, 2.4]}
    - {name: wrist_pitch, axis: [0, 1, 0], origin_xyz: [0.30, 0.0, 0.0], limits_rad: [-2.2, 2.2]}
  T_last_ee_xyz: [0.09, 0.0, 0.0]  # as tarot650: the wrist link stops 1 cm over a held object
  nominal_joint_angles: [0.0, 0.0, 1.5708]
  # Where the nominal posture's AM meets the scene, a flow may fly at one of these (in this order): the
  # upper arm pitched by 0.35 or 0.7 rad and the forearm level again, so the forearm still enters a shelf
  # level straight while the base flies 0.11 m higher (0.21 m), or 0.11 m lower; the reach drops 2 (7.5) cm.
  postures:
    - [0.35, -0.35, 1.5708]
    - [-0.35, 0.35, 1.5708]
    - [0.7, -0.7, 1.5708]
  link_masses_kg: [0.10, 0.09, 0.06]  # carbon tubes with the next joint's servo; the wrist with the gripper's
  servo_torque_nm: 8.0  # the shoulder and elbow servos hold the outstretched arm and the object
gripper:
  max_opening_m: 0.14
  finger_length_m: 0.06
limits:
  max_speed_mps: 0.4
  # Half tarot650's: the base leans into each acceleration (tilt ~ a / g) and the 0.8 m arm swings its forearm
  # and gripper with it, 4.9 cm at 0.6 m/s^2 against a 3 cm envelope margin (the arm IK follows the tilt only
  # slowly, control.ik_base_tau_s). Shelf sweep, seed 0 (50 tasks): of 8 inner-level flights that met a board,
  # 5 still did at 0.6 with the IK's tilt feed-forward and posture pull, none at 0.3 (the sweep: 19 of 19 placed).
  max_accel_mps2: 0.3
  max_yaw_rate_radps: 1.0
control:
  # The loaded AM's pitch inertia about the base is 0.19 kg m^2 (0.49 with 0.45 kg held at the gripper),
  # tarot650's 0.105 (0.25). With tarot650's attitude gains (15, 2.4) the attitude loop (5.6 rad/s loaded)
  # was no faster than the position loop (3.3 rad/s) and the two rang: 20-47 degrees of tilt in a hover
  # holding 0.15-0.35 kg, the object shaken loose. kR = J w^2 and kW = 2 z J w with w 12 rad/s, z 0.94 at
  # the heaviest object: hover within 2.3 degrees with 0.45 kg. Yaw is a PID loop, stable only while
  # kW kR > J kiR: the loaded yaw inertia (0.41-0.53 kg m^2 with 0.25-0.45 kg held) with the generic (2, 0.8) and kiR 10 swung the
  # heading ever wider in gusts (5 cm sideways at the gripper); kR 5, kW 2.8 hold it (0.4 cm).
  kR: [70.0, 70.0, 5.0]
  kW: [11.0, 11.0, 2.8]
  ik_base_tau_s: 0.5
  ik_rest_weight: 0.1
vehicle:
  actuator_set: 0
  arm_actuators:
    - {joint: shoulder_pitch, index: 1, angle_at_minus1_rad: -0.6, angle_at_plus1_rad: 2.4}
    - {joint: elbow_pitch, index: 2, angle_at_minus1_rad: -2.4, angle_at_plus1_rad: 2.4}
    - {joint: wrist_pitch, index: 3, angle_at_minus1_rad: -2.2, angle_at_plus1_rad: 2.2}
  gripper_instance: 1
