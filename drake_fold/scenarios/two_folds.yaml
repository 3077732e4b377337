# The default cell: the original's 0.3 m x 0.5 m sheet, centred 0.52 m in front of the base
# (config/cell.py; the seed's own 0.635 m is scenario seed_layout), the person across the
# table, two folds in a row. Every key is documented in
# drake_fold/config/*.py (units in each field's doc).
name: two_folds
station: sim
plant_config:
  time_step: 0.004
# The robot, as Drake model directives (drake_fold/model_directives.py): the arm's base at
# the world origin, the F/T sensor on the flange, the gripper on the sensor. The table, the
# cloth and the Kinect are placed by the cell: keys.
directives:
- add_model: {name: lwr, file: "package://drake_fold_models/lwr/lwr.sdf"}
- add_weld: {parent: world, child: "lwr::lwr_link_0"}
- add_model: {name: ati_gamma, file: "package://drake_fold_models/ati_gamma/ati_gamma.sdf"}
- add_weld: {parent: "lwr::lwr_flange", child: "ati_gamma::ft_sensor_body"}
- add_model: {name: reflex, file: "package://drake_fold_models/reflex/reflex.sdf"}
- add_weld: {parent: "ati_gamma::ft_sensor", child: "reflex::reflex_palm"}
# The arm's IIWA-protocol link on hardware (Drake's IiwaDriver config; station: hardware).
model_drivers:
  lwr: {control_mode: position_only, lcm_bus: default}
lcm_buses:
  default: {lcm_url: "memq://"}
control_period: 0.004
seed: 0
controller: default
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
