# The default cell: the original's 0.3 m x 0.5 m sheet centred 0.635 m in front of the base,
# the person across the table, two folds in a row. Every key is documented in
# drake_fold/config/*.py (units in each field's doc).
name: two_folds
station: sim
time_step: 0.001
control_period: 0.002
seed: 0
controller: default
