# The default cell with a KUKA LBR iiwa 14 R820 in place of the LWR IV+: the same table, sheet,
# Kinect, F/T sensor, gripper and person (two_folds.yaml), the arm's model generated from its
# DH table (models/iiwa14/, drake_fold/kinematics.py IIWA14). Its start pose puts the grasp point
# where the LWR's start pose does (0.50, 0, 0.417) m, tool straight down. Every key is
# documented in drake_fold/config/*.py (units in each field's doc).
name: iiwa14_cell
station: sim
plant_config:
  time_step: 0.004
directives:
- add_model: {name: iiwa, file: "package://drake_fold_models/iiwa14/iiwa14.sdf"}
- add_weld: {parent: world, child: "iiwa::iiwa_link_0"}
- add_model: {name: ati_gamma, file: "package://drake_fold_models/ati_gamma/ati_gamma.sdf"}
- add_weld: {parent: "iiwa::iiwa_flange", child: "ati_gamma::ft_sensor_body"}
- add_model: {name: reflex, file: "package://drake_fold_models/reflex/reflex.sdf"}
- add_weld: {parent: "ati_gamma::ft_sensor", child: "reflex::reflex_palm"}
# The arm's IIWA-protocol link on hardware (Drake's IiwaDriver config; station: hardware).
model_drivers:
  iiwa: {control_mode: position_only, lcm_bus: default}
lcm_buses:
  default: {lcm_url: "memq://"}
control_period: 0.004
seed: 0
controller: default
arm:
  model: iiwa14
  initial_q_deg: [0.0, -13.79, 0.0, 76.0, 0.0, -90.21, 0.0]
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
