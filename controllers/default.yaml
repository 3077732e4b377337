# The default drake_fold controller: collaborative MPC on the predicted hand trajectory, mapped
# through the fold geometry, corrected by a mass-damper admittance on the cloth tension; QP
# differential IK at 500 Hz; the safety supervisor enforces every limit. Units: see README.md.
name: default
description: collaborative MPC + admittance + QP diff-IK at 250 Hz
follower: mpc
period: 0.004
tracker: tuned
diff_ik:
  position_weight: 1.0
  orientation_weight: 0.1
  damping: 0.02
  singular_threshold: 0.08
  posture_weight: 1.0e-3
  posture_gain: 1.0
  nominal_q_deg: [0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0]
  position_gain: 10.0
  orientation_gain: 5.0
  velocity_fraction: 0.9
  acceleration_limit_deg: [300.0, 300.0, 300.0, 300.0, 300.0, 300.0, 300.0]
  joint_margin_deg: 3.0
  cartesian_speed_limit: 0.24
  angular_speed_limit: 1.5
admittance:
  law: mass_damper
  mass: 3.0
  damping: 60.0
  stiffness: 150.0
  pretension: 1.5
  dead_zone: 1.0
  force_saturation: 20.0
  max_speed: 0.10
  max_offset: 0.08
  filter_cutoff: 8.0
  kp: 0.00135
  lift_height: 0.10
mpc:
  horizon: 10
  step: 0.05
  position_weight: 400.0
  vertical_weight: 400.0
  velocity_weight: 2.0
  acceleration_weight: 0.5
  terminal_weight: 4.0
  max_speed: 0.25
  max_vertical_speed: 0.12
  max_acceleration: 1.5
  speed_polygon_sides: 8
  workspace_min: [0.30, -0.45, 0.21]
  workspace_max: [0.95, 0.45, 0.70]
  min_height_over_table: 0.015
  edge_margin: 0.0
  edge_slack_weight: 10000.0
  latency_compensation: 0.035  # the arm's own IK/servo lag; the estimate's age (Kinect 60 ms + frame age + poll) is added by frame_age_compensation
  frame_age_compensation: true
  max_extrapolation: 0.4
  yaw_offset_deg: 0.0
  max_yaw_rate: 0.6
  max_yaw_acceleration: 3.0
  resync_distance: 0.05
  max_iterations: 400
  solver_tolerance: 1.0e-4
  grip_point: hand_model  # along the fold axis, mirror the pinch the hand model finds, not the plan's corner
  pinch_forward: 0.05
  pinch_drop: 0.03
safety:
  joint_margin_deg: 1.0
  velocity_fraction: 1.0
  ee_speed_limit: 0.25
  workspace_min: [0.20, -0.60, 0.19]
  workspace_max: [1.05, 0.60, 0.90]
  tension_limit: 40.0
  force_overload: 65.0
  torque_overload: 5.0
  kinect_timeout: 0.2
  ft_timeout: 0.02
  vision_phases: [5]
  startup_grace: 0.5
  abort_timeout: 3.0
  abort_causes: [ft_overload]
  hold_deceleration_deg: 400.0
  resume_delay: 0.3
  resume_speed_fraction: 0.15
