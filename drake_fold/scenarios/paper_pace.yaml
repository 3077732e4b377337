# two_folds at the pace of the seed cell's own experiment (the paper's two folds, plotted in
# the seed's Fold3/Fold6 figures; seed-system-facts.md section 9): fold 1 carried about
# 250 mm in about 24 s (1.04 cm/s) with a 4 cm rise of the hand, fold 2 about 350 mm in about
# 21 s (1.67 cm/s) with a 7 cm rise. The short fold comes first, as in the paper (here the
# 0.3 m carry, then the doubled cloth's 0.5 m). The plotted rise is not kept: a flap carried
# that low drags the lower layer of this simulated cloth along (a 0.5 m carry 4 cm high slid
# it 30 cm; a 0.3 m carry 7.5 cm high, 13 cm off the table's edge), so the hand rises as high
# as the flap is long, as in two_folds. The person adapts to the robot, as the paper's operator
# had to: when the robot's corner is 2.5 cm behind along the fold the person slows, at 5 cm
# they wait (at most adapt_patience). Every key is documented in drake_fold/config/*.py.
name: paper_pace
station: sim
# The fidelity figures (docs/fidelity.md) are measured on this 2 ms plant step with the 2 ms
# command latency line (a command first acts 4 ms after its tick, as on the 4 ms step of
# two_folds). On the 4 ms step seed 10's `original` dragged the lower layer 9 cm toward the
# robot in fold 1, the refold corners kept the fold geometry's, and fold 2's grab was never
# detected (19 of 20 folds; the refold corner prediction's fragility is open).
plant_config:
  time_step: 0.002
control_period: 0.004
arm:
  command_latency: 0.002
seed: 0
controller: default
duration_limit: 300.0
operator:
  # across the table (its far edge is at x = 1.02 m), facing the robot
  standing_position: [1.22, 0.0, -0.70]  # the floor is 0.70 m below the robot base plane
  fold_direction: along_y          # fold 1's held edge along W y: the 0.3 m carry first
  # mean speed along the carry path per fold [m/s]: the path is the horizontal carry plus
  # twice the rise (= the flap, half the carry), so twice the plotted horizontal pace
  # (1.04 and 1.67 cm/s) keeps the plotted timing
  fold_speeds: [0.0208, 0.0333]
  lift_per_flap: 1.0              # the hand rises the flap's length (see above)
  adapt_to_robot: true
  adapt_distance: 0.05            # [m]
task:
  # The seed ran each fold as a separate run from the robot's start pose (it had no second-fold
  # logic, seed-system-facts.md §4.4): between the folds the arm goes back to its start pose.
  park_position: []
