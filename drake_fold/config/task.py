"""Task configuration: grabbed-corner detection, the task manager's timeouts, the corner grasp.

Owned by the decision code (``drake_fold/decision``) and the grasp sequencer
(``drake_fold/control/grasp_core.py``). Every field has its unit in ``doc``; load from YAML with
:func:`drake_fold.config.validation.load_typed` (errors name the key).
"""

import dataclasses

from drake_fold.config.validation import ConfigError, spec


@dataclasses.dataclass
class GrabConfig:
    """When the operator counts as holding a cloth corner.

    Defaults: the original tested a 55 mm × 90 mm box in the tilted camera's x/y (one frame, no
    dwell); its predecessor used a 15 cm radius and 5 cm stillness. We test a circle in the table
    plane (the original's larger half-width, 90 mm, as the radius: its box's diagonal is 105 mm,
    the predecessor's 15 cm reaches the neighbouring corner of a once-folded 15 cm wide sheet),
    capped at a fraction of the shortest corner spacing so two discs never overlap, and the
    predecessor's 5 cm stillness for a dwell of 0.5 s (15 Kinect frames, about 2× the original's
    effective 7-frame update) so that one mis-classified frame never starts the robot.
    """

    radius: float = spec(0.09, lo=0.01, hi=0.5, doc="hand tip to corner distance in the table plane [m]")
    radius_fraction: float = spec(0.45, lo=0.05, hi=0.5,
                                  doc="cap of the radius as a fraction of the shortest corner spacing [-]")
    max_height: float = spec(0.15, lo=0.01, hi=1.0, doc="hand tip height above the cloth corner [m]")
    stillness: float = spec(0.05, lo=0.005, hi=0.3,
                            doc="the hand tip stays within this distance of where the dwell began [m]")
    dwell: float = spec(0.5, lo=0.0, hi=10.0, doc="closed, near and still for this long [s]")
    unknown_gap: float = spec(0.2, lo=0.0, hi=2.0,
                              doc="an Unknown/NotTracked hand state shorter than this does not reset [s]")
    require_open_first: bool = spec(True, doc="arm only after the hand was seen open or away from "
                                              "every corner since the wait began")


@dataclasses.dataclass
class GraspConfig:
    """The paper's four-step corner grasp (seed-system-facts.md §6.3 for the original's numbers).

    Grasp frame G: z along −W z (out of the palm, pointing down), x from the fixed finger
    (finger 3, the thumb) towards the rotating fingers 1 and 2; the thumb points at the corner.
    """

    approach_height: float = spec(0.03, lo=0.005, hi=0.5, doc="grasp point above the corner before descent [m]")
    travel_clearance: float = spec(0.10, lo=0.0, hi=0.6, doc="grasp point above the cloth while travelling [m]")
    corner_inset: float = spec(0.025, lo=0.0, hi=0.2,
                               doc="grasp point inside the corner along the corner bisector [m]")
    touch_height: float = spec(0.005, lo=-0.2, hi=0.3,
                               doc="grasp point above the cloth when the lowered fingers touch it [m]")
    max_overtravel: float = spec(0.012, lo=0.0, hi=0.2,
                                 doc="descent below touch_height before 'no contact' [m]")
    descend_speed: float = spec(0.01, lo=0.0005, hi=0.2, doc="descent speed while feeling for contact [m/s]")
    travel_speed: float = spec(0.10, lo=0.005, hi=1.0, doc="target speed of approach/raise/release moves [m/s]")
    reach_tolerance: float = spec(0.01, lo=0.0005, hi=0.1, doc="a waypoint counts as reached within this [m]")
    contact_force_step: float = spec(0.6, lo=0.01, hi=20.0,
                                     doc="force change that means contact (the original's 0.6 N) [N]")
    press_depth: float = spec(0.0, lo=0.0, hi=0.02,
                              doc="press below the contact height [m] (a stiff position-controlled "
                                  "arm turns each mm into tens of newtons, so 0 holds at contact)")
    settle_time: float = spec(1.0, lo=0.0, hi=10.0, doc="fingers lowered, force baseline averaged [s]")
    press_time: float = spec(0.5, lo=0.0, hi=10.0, doc="rotating fingers pin the cloth [s]")
    lift_time: float = spec(1.0, lo=0.0, hi=10.0, doc="fixed finger slides under and lifts [s]")
    centre_time: float = spec(1.0, lo=0.0, hi=10.0, doc="rotating fingers centre the corner [s]")
    pinch_time: float = spec(1.0, lo=0.0, hi=10.0, doc="pinch closes [s]")
    lift_check_height: float = spec(0.05, lo=0.0, hi=0.3, doc="raise above contact before the load check [m]")
    lift_check_time: float = spec(0.4, lo=0.0, hi=5.0, doc="load averaged over this after the raise [s]")
    min_lift_force: float = spec(0.2, lo=0.0, hi=20.0,
                                 doc="mean vertical load change that proves the corner is held "
                                     "(closed loop, 20 seeds: held corners 0.30–3.96 N, an empty "
                                     "pinch 0.11 N); 0 = off [N]")
    raise_timeout: float = spec(5.0, lo=0.1, hi=60.0, doc="the raise must be reached within this [s]")
    finger_down: float = spec(1.5708, lo=0.0, hi=3.75, doc="rotating fingers pointing down (π/2) [rad]")
    lift_finger: float = spec(1.85, lo=0.0, hi=3.75, doc="fixed finger under the corner [rad]")
    centre_preshape: float = spec(0.9, lo=0.0, hi=1.75, doc="preshape that centres the corner [rad]")
    pinch: list[float] = spec(factory=lambda: [2.25, 2.25, 2.0], lo=0.0, hi=3.75,
                              doc="final pinch f1 f2 f3 (the original's) [rad]")
    contact_grasp_check: bool = spec(
        True,
        doc="with the gripper's tactile flags reported (gripper.contact), the grasp's load "
            "check is decided by them: held when a finger touches the corner at its end (in "
            "the simulated cell a held folded corner that the person already pulled sideways "
            "lifted 0.147 N < min_lift_force, seed 3 fold 2); without flags the load decides")
    contact_slip_test: bool = spec(
        True,
        doc="the corner slipped out when no finger's tactile sensor has reported contact for "
            "contact_slip_time after one had in this fold (gripper.contact; then Abort, or a "
            "re-grasp with the camera's corners). A gripper that reports no contact is never "
            "armed, so the test then never fires")
    contact_slip_time: float = spec(
        0.1, lo=0.0, hi=5.0,
        doc="no finger in contact for this long means slip (a flag's single-sample dropouts "
            "are not a slip) [s]")
    slip_test: bool = spec(
        False,
        doc="test for the corner slipping out of the grasp in the fold (then Abort, or a "
            "re-grasp with the camera's corners). Off by default: in the simulated cell a "
            "light held corner's pull (+0.28 N) sits under ~0.35 N of F/T residual while the "
            "arm moves, so with slip_force 0.03 N one held fold in 40 read as a slip (seed 9, "
            "fold 2: -0.07 N) while the empty gripper reads -0.44 ... -0.53 N; see docs/faults.md")
    slip_force: float = spec(0.03, lo=-5.0, hi=20.0,
                             doc="window mean load along the pull (towards the hand and down) "
                                 "below this in the fold means slip [N]")
    slip_time: float = spec(0.5, lo=0.05, hi=10.0, doc="window of the slip test [s]")
    slip_arm_force: float = spec(
        0.15, lo=0.0, hi=20.0,
        doc="a slip is a held load that vanished: low windows count only after a window of "
            "the fold carried at least this (held corners: >= 0.29 N in the carry) [N]")
    slip_along_pull: bool = spec(True, doc="test the load projected on the pull direction "
                                           "(towards the hand and down) instead of the load "
                                           "vector's magnitude (which an empty gripper's "
                                           "0.5-0.8 N of residual also reaches)")
    slip_max_progress: float = spec(
        0.6, lo=0.0, hi=1.0,
        doc="the slip test runs only while the hand is within this fraction of its way to its "
            "end corner: later the two corners come down together and the cloth goes slack "
            "(held corners read −0.3 N along the pull there, ≥ +0.29 N before 0.6: 28 closed-loop "
            "folds, 97 windows) [-]")
    slip_min_height: float = spec(0.05, lo=0.0, hi=1.0, doc="slip only tested this high above the cloth [m]")
    max_attempts: int = spec(2, lo=1, hi=5, doc="grasp attempts before Abort (2 = one retry) [-]")
    retry_extra_inset: float = spec(0.05, lo=0.0, hi=0.1,
                                    doc="each retry pinches this much deeper inside the corner "
                                        "(a corner that is not where it was planned — a "
                                        "rounded or shifted crease — lies inside the outline; "
                                        "a sheet that slid 5 cm in fold 1 puts fold 2's crease "
                                        "corner 4-5 cm from the fold geometry's) [m]")
    retarget_radius: float = spec(0.10, lo=0.0, hi=0.5,
                                  doc="a retry re-aims at a detected corner this near the planned one [m]")

    def check(self) -> None:
        if len(self.pinch) != 3:
            raise ConfigError(f"pinch: expected 3 numbers, got {self.pinch}")


@dataclasses.dataclass
class TaskConfig:
    """The task manager: phases, timeouts, end-of-fold test and the nested grab/grasp settings."""

    folds: int = spec(2, lo=1, hi=2, doc="folds in a row (the paper: two) [-]")
    corners_from: str = spec("layout", choices=("layout", "camera"),
                             doc="cloth corners for the task: the Scenario's layout (a constant) "
                                 "or detected in the Kinect's colour + depth images (needs "
                                 "camera.enabled; detection rate = camera.rate)")
    setup_timeout: float = spec(30.0, lo=0.1, hi=600.0, doc="no valid cloth corners → Abort [s]")
    refold_settle_time: float = spec(1.0, lo=0.0, hi=30.0,
                                     doc="wait before reading the folded cloth's corners [s]")
    redetect_tolerance: float = spec(0.06, lo=0.005, hi=0.5,
                                     doc="re-detected corners within this of the fold geometry are used [m]")
    redetect_max_slide: float = spec(0.25, lo=0.0, hi=1.0,
                                     doc="a re-detection of the predicted shape (sides and "
                                         "diagonals within redetect_tolerance) up to this far "
                                         "from the fold geometry means the cloth slid: it is used "
                                         "[m]")
    wait_timeout: float = spec(120.0, lo=0.1, hi=3600.0, doc="operator never grabs → Abort [s]")
    decide_timeout: float = spec(2.0, lo=0.0, hi=60.0, doc="no usable hand line → Abort [s]")
    approach_timeout: float = spec(30.0, lo=0.1, hi=600.0, doc="pre-grasp pose not reached → Abort [s]")
    grasp_timeout: float = spec(40.0, lo=0.1, hi=600.0, doc="one grasp attempt longer than this fails [s]")
    collaborate_timeout: float = spec(90.0, lo=0.1, hi=3600.0, doc="fold not finished → Abort [s]")
    release_timeout: float = spec(15.0, lo=0.1, hi=600.0, doc="release not finished → Abort [s]")
    hold_timeout: float = spec(10.0, lo=0.1, hi=600.0, doc="Hold longer than this → Abort [s]")
    tracking_grace: float = spec(0.3, lo=0.0, hi=5.0, doc="hand tracking lost this long → Hold [s]")
    hand_open_grace: float = spec(0.2, lo=0.0, hi=5.0, doc="hand open this long → released [s]")
    resume_dwell: float = spec(0.5, lo=0.0, hi=10.0, doc="conditions good this long → leave Hold [s]")
    resume_radius: float = spec(0.15, lo=0.01, hi=1.0,
                                doc="mid-fold the hand must come back within this of where it was [m]")
    end_radius: float = spec(0.10, lo=0.01, hi=0.5,
                             doc="hand and robot within this of their end corners (table plane) [m]")
    end_dwell: float = spec(0.3, lo=0.0, hi=10.0, doc="both at their end corners this long → Release [s]")
    release_height: float = spec(0.01, lo=-0.05, hi=0.3,
                                 doc="grasp point above the end corner when the gripper opens [m]")
    open_time: float = spec(0.8, lo=0.0, hi=10.0, doc="gripper opening time [s]")
    retreat_height: float = spec(0.06, lo=0.0, hi=0.5, doc="rise after opening (the original's 60 mm) [m]")
    release_settle_radius: float = spec(0.03, lo=0.0, hi=0.2,
                                        doc="the place, the rise and the park count as done "
                                            "when the arm has settled within this of their goal "
                                            "[m]")
    release_settle_time: float = spec(1.5, lo=0.0, hi=30.0,
                                      doc="... after this long with the goal commanded [s]")
    park_after_release: bool = spec(True, doc="after the rise, take the gripper to "
                                              "park_position")
    park_position: list[float] = spec(factory=lambda: [0.35, 0.0, 0.50], lo=-3.0, hi=3.0,
                                      doc="where the gripper parks after a release, grasp point "
                                          "[x, y, z] in W [m]; empty: where it was when the task "
                                          "started. Choose it clear of the cloth, of the "
                                          "Kinect's view of the table and of the operator's "
                                          "next reach, with the tool straight down inside the "
                                          "joint limits at any yaw (the default: A6 about "
                                          "-104°, 16° inside its limit)")
    grab: GrabConfig = spec(factory=GrabConfig)
    grasp: GraspConfig = spec(factory=GraspConfig)

    def check(self) -> None:
        if len(self.park_position) not in (0, 3):
            raise ConfigError(f"park_position: expected [] or 3 numbers [m], got "
                              f"{self.park_position}")
