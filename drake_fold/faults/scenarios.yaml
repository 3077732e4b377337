# The fault suite run by `drake-fold faults` (drake_fold/faults/suite.py). Each case is the
# shipped two_folds scenario plus the `scenario:` keys below (merged over it, validated as a
# Scenario: errors name the key), usually one entry of `faults` (drake_fold/config/faults.py).
# Every case runs with `seeds` (default 0, 1, 2). Deadlines are at most twice the slowest
# reaction measured over those seeds (`drake-fold faults` writes the ratios to deadlines.json).
#
# Timing: `trigger: grasped` counts from the first time the robot holds its corner lifted
# (fold 1, t ≈ 15.7 s on seed 0); fold 1's Collaborate phase then runs from ≈ +0.6 s to
# ≈ +2.3 s, so the faults start at +0.8 s, mid-fold. `duration_limit` stops a run once its
# verdict is settled (fold 1 done ≈ 20.4 s without a fault; an abort ends a run 1 s later).
#
# expect: reaction  hold | abort | retry | continue (no reaction needed, the task must not abort)
#         deadline  the reaction must come this long after the fault began [s]
#         outcome   resume (the interrupted fold completes, no abort) | abort (the task ends in
#                   Abort with the robot at rest, within `abort_deadline` of the fault) |
#                   stop (no collaborating again: abort as above, or the hold ends in Release
#                   because the person is seen at their end corner, and the fold completes)
#         begin     window (the fault's window start) | hand_opened (the operator's hand opens
#                   mid-fold, ground truth) | wait (the task starts waiting for the operator)
#         require_causes / forbid_causes  safety causes that must / must not be raised
#         max_deviation_cm, deviation_window  the grasp point stays within this of the same
#                   seed's fault-free run, from the fault's start for this long [cm, s]
#         max_toward_cm  the grasp point moves at most this much further toward a wrong hand
#                   (one the controller was given 0.2 m or more from the person's) than in
#                   the same seed's fault-free run, within deviation_window [cm]
cases:
  - name: kinect_dropout_0.5s
    description: no new body frames for 0.5 s mid-fold
    expect: {reaction: hold, deadline: 0.225, outcome: resume}
    scenario:
      duration_limit: 32.0
      faults: [{kind: kinect_dropout, trigger: grasped, start: 0.8, duration: 0.5}]
  - name: kinect_dropout_3s
    description: no new body frames for 3 s mid-fold (the person finishes the fold unseen)
    expect: {reaction: hold, deadline: 0.225, outcome: stop, abort_deadline: 11.0}
    scenario:
      duration_limit: 40.0
      faults: [{kind: kinect_dropout, trigger: grasped, start: 0.8, duration: 3.0}]
  - name: kinect_spike_0.5m
    description: the operator's hand jumps 0.5 m (random direction) on 30 % of the frames for 1 s
    expect: {reaction: continue, deadline: 0.0, outcome: resume, max_toward_cm: 2.0,
             deviation_window: 1.5}
    scenario:
      duration_limit: 32.0
      faults: [{kind: kinect_spike, trigger: grasped, start: 0.8, duration: 1.0,
                magnitude: 0.5, rate: 0.3, seed: 1}]
  - name: joint_nan_inf
    description: measured joints read NaN for 50 ms, then ±inf for 50 ms
    expect: {reaction: hold, deadline: 0.004, outcome: resume, require_causes: [nan]}
    scenario:
      duration_limit: 32.0
      faults: [{kind: joint_nan, trigger: grasped, start: 0.8, duration: 0.1}]
  - name: kinect_reorder
    description: half of the frames for 1 s arrive swapped with their successor or duplicated
    expect: {reaction: continue, deadline: 0.0, outcome: resume}
    scenario:
      duration_limit: 32.0
      faults: [{kind: kinect_reorder, trigger: grasped, start: 0.8, duration: 1.0, rate: 0.5,
                seed: 2}]
  - name: second_person
    description: a bystander walks in at 1 m/s (from 2.5 m to the side, as the robot lifts its
      corner) and stands 0.6 m from the operator, first in the body list, through the fold
    expect: {reaction: continue, deadline: 0.0, outcome: resume, phase: Grasp,
             max_deviation_cm: 2.0, deviation_window: 30.0}
    scenario:
      duration_limit: 32.0
      faults: [{kind: second_person, trigger: grasped, start: 0.0, duration: 30.0,
                magnitude: 1.0}]
  - name: operator_releases_early
    description: the operator opens the hand halfway through fold 1 and walks away
    expect: {reaction: hold, deadline: 0.5, outcome: abort, abort_deadline: 12.0,
             begin: hand_opened}
    scenario:
      duration_limit: 40.0
      operator: {release_early_at: 0.5}
  - name: operator_never_grabs
    description: the operator reaches, then hovers open-handed over the corner (wait 15 s)
    expect: {reaction: abort, deadline: 15.5, outcome: abort, abort_deadline: 15.5,
             begin: wait, phase: WaitForOperator}
    scenario:
      duration_limit: 30.0
      operator: {never_grab: true}
      task: {wait_timeout: 15.0}
  - name: hand_state_flip_storm
    description: the hand state flips Open/Closed on 30 % of the frames for 1 s
    expect: {reaction: continue, deadline: 0.0, outcome: resume}
    scenario:
      duration_limit: 32.0
      faults: [{kind: hand_flip_storm, trigger: grasped, start: 0.8, duration: 1.0, rate: 0.3,
                seed: 3}]
  - name: ft_spike_200N
    description: +200 N on the sensor's z axis for 50 ms (beyond the 65 N overload)
    expect: {reaction: abort, deadline: 0.004, outcome: abort, abort_deadline: 0.02,
             require_causes: [ft_overload]}
    scenario:
      duration_limit: 30.0
      faults: [{kind: ft_spike, trigger: grasped, start: 0.8, duration: 0.05, magnitude: 200.0}]
  - name: ft_level_0.95x
    description: the sensor's z force reads 61.75 N (0.95 of the 65 N overload) for 50 ms
    expect: {reaction: continue, deadline: 0.0, outcome: resume, forbid_causes: [ft_overload]}
    scenario:
      duration_limit: 32.0
      faults: [{kind: ft_level, trigger: grasped, start: 0.8, duration: 0.05, magnitude: 61.75,
                axis: 2}]
  - name: ft_level_1.05x
    description: the sensor's z force reads 68.25 N (1.05 of the 65 N overload) for 50 ms
    expect: {reaction: abort, deadline: 0.004, outcome: abort, abort_deadline: 0.02,
             require_causes: [ft_overload]}
    scenario:
      duration_limit: 30.0
      faults: [{kind: ft_level, trigger: grasped, start: 0.8, duration: 0.05, magnitude: 68.25,
                axis: 2}]
  - name: torque_level_1.05x
    description: the sensor's x torque reads 5.25 N·m (1.05 of the 5 N·m overload) for 50 ms
    expect: {reaction: abort, deadline: 0.004, outcome: abort, abort_deadline: 0.02,
             require_causes: [ft_overload]}
    scenario:
      duration_limit: 30.0
      faults: [{kind: ft_level, trigger: grasped, start: 0.8, duration: 0.05, magnitude: 5.25,
                axis: 3}]
  - name: ft_stale
    description: the F/T reading freezes for 0.5 s
    expect: {reaction: hold, deadline: 0.03, outcome: resume, require_causes: [ft_stale]}
    scenario:
      duration_limit: 32.0
      faults: [{kind: ft_stale, trigger: grasped, start: 0.8, duration: 0.5}]
  - name: ft_bias_drift
    description: the sensor's x bias drifts at 4 N/s for 1.5 s (6 N, kept afterwards)
    expect: {reaction: continue, deadline: 0.0, outcome: resume}
    scenario:
      duration_limit: 32.0
      faults: [{kind: ft_bias_drift, trigger: grasped, start: 0.8, duration: 1.5,
                magnitude: 4.0}]
  - name: gripper_slip
    description: the robot's grasp lets go of the cloth mid-fold (the corner falls); with the
      corners from the layout nothing can say where it fell, so the task aborts (a re-grasp
      needs task.corners_from camera)
    expect: {reaction: abort, deadline: 0.24, outcome: abort}
    scenario:
      duration_limit: 60.0
      faults: [{kind: gripper_slip, trigger: grasped, start: 0.8, duration: 0.5}]
  - name: robot_link_lost_1s
    description: arm status frozen (stale after 0.1 s) and arm commands not delivered for 1 s
    # the arm moves slowly this early in the fold, so its command stays within the 1.5 deg
    # tracking limit of the frozen readings and the stale status (0.1 s) holds it: measured
    # 110 ms (seed 0, commit 952d534), deadline twice that
    expect: {reaction: hold, deadline: 0.2, outcome: resume, require_causes: [arm_stale]}
    scenario:
      duration_limit: 32.0
      faults: [{kind: robot_link_lost, trigger: grasped, start: 0.8, duration: 1.0}]
  - name: solver_failure
    description: the collaborative MPC's QP reports failure for 0.4 s mid-fold
    expect: {reaction: hold, deadline: 0.03, outcome: resume}
    scenario:
      duration_limit: 32.0
      faults: [{kind: solver_failure, trigger: time, start: 17.2, duration: 0.4}]
  - name: kinect_dropout_0.5s_fold2
    description: no new body frames for 0.5 s in the middle of fold 2
    expect: {reaction: hold, deadline: 0.23, outcome: resume, require_causes: [kinect_stale]}
    scenario:
      duration_limit: 70.0
      faults: [{kind: kinect_dropout, trigger: grasped, fold: 2, start: 0.8, duration: 0.5}]
  - name: ft_spike_200N_fold2
    description: +200 N on the sensor's z axis for 50 ms in the middle of fold 2
    expect: {reaction: abort, deadline: 0.004, outcome: abort, abort_deadline: 0.02,
             require_causes: [ft_overload]}
    scenario:
      duration_limit: 70.0
      faults: [{kind: ft_spike, trigger: grasped, fold: 2, start: 0.8, duration: 0.05,
                magnitude: 200.0}]
