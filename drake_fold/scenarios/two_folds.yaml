# The default cell: the original's 0.3 m x 0.5 m sheet, centred 0.52 m in front of the base
# (config/cell.py; the seed's own 0.635 m is scenario seed_layout), the person across the
# table, two folds in a row. Every key is documented in
# drake_fold/config/*.py (units in each field's doc).
name: two_folds
station: sim
plant_config:
  time_step: 0.004
control_period: 0.004
seed: 0
controller: default
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
