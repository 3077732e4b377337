"""Fault injection: one :class:`FaultConfig` per injected fault, listed in ``Scenario.faults``.

A fault acts during a window ``[t0 + start, t0 + start + duration)`` where ``t0`` is 0 for
``trigger: time`` or, for ``trigger: grasped``, the first time in fold ``fold`` that the robot's
grasp holds the cloth with the grasp point lifted above the table (that fold under way; ground truth of the sim
station, seen only by the injectors, never by the controller). The injectors live in
:mod:`drake_fold.faults`; every random draw comes from ``seed`` so a run is reproducible.

=================  ====================================================  =====================
kind               what happens in the window                            ``magnitude``
=================  ====================================================  =====================
kinect_dropout     no new body frames (the last one stays on the port)   —
kinect_spike       the operator's hands jump by ``magnitude`` on frames  jump [m]
                   (a random direction per frame, every frame with
                   probability ``rate``)
kinect_hand_drop   the operator's right hand is untracked (NaN,          —
                   NotTracked) on the frames a ``kinect_spike`` with
                   the same ``rate`` and ``seed`` would jump (the
                   reference a spike case is judged against)
kinect_reorder     frames arrive out of order (pairs swapped) or an      —
                   older frame is delivered again (duplicated), chosen
                   per frame with probability ``rate``
second_person      a bystander walks in from the side and stands next    walk speed [m/s]
                   to the operator
hand_flip_storm    the operator's hand state flips Open/Closed on each   —
                   frame with probability ``rate``
joint_nan          ``lwr.position_measured`` / ``velocity_estimated``     0: NaN, then ±inf;
                   read NaN for the first half of the window, ±inf      1: ±inf only
                   for the second (alternating sign by joint)
ft_spike           ``magnitude`` added to sensor axis ``axis`` (0..2       force [N] / torque
                   force x, y, z; 3..5 torque; default z)               [N·m]
ft_level           sensor axis ``axis`` reads ``magnitude`` (replaces    force [N] / torque
                   the reading: a load just below or above the           [N·m]
                   overload, whatever the tool weighs)
ft_stale           ``ft.wrench_measured`` frozen at its last value        —
ft_bias_drift      a bias growing at ``magnitude`` along sensor x         drift rate [N/s]
gripper_slip       the robot's grasp lets go of the cloth (the corner     —
                   falls) until the gripper is opened by the controller
robot_link_lost    arm status frozen and arm commands not delivered       —
                   (the robot holds its last command, as the KRC driver
                   does on command expiry); ``lwr.status_stale`` reads 1
                   once the frozen status is older than
                   :data:`ARM_STATUS_EXPIRY` (as the hardware station's)
solver_failure     the collaborative MPC's QP reports failure            —
=================  ====================================================  =====================

``gripper_slip`` is applied inside the sim station (:mod:`drake_fold.station.sim_scene`);
``solver_failure`` inside the follower (only ``trigger: time`` windows: the controller never sees
ground truth). Everything else sits between the station and the controller.
"""

import dataclasses

from drake_fold.config.validation import ConfigError, spec

FAULT_KINDS = ("kinect_dropout", "kinect_spike", "kinect_hand_drop", "kinect_reorder",
               "second_person", "hand_flip_storm", "joint_nan", "ft_spike", "ft_level", "ft_stale",
               "ft_bias_drift", "gripper_slip", "robot_link_lost", "solver_failure")
TRIGGERS = ("time", "grasped")
#: Arm status older than this reads stale (the hardware station's default
#: ``expiry.arm_status``, :class:`drake_fold.config.hardware.ExpiryConfig`) [s].
ARM_STATUS_EXPIRY = 0.1


@dataclasses.dataclass
class FaultConfig:
    """One injected fault (see the module docstring for each ``kind``)."""

    kind: str = spec("kinect_dropout", choices=FAULT_KINDS, doc="what goes wrong")
    trigger: str = spec("grasped", choices=TRIGGERS,
                        doc="time: start counts from t = 0; grasped: from the first time the "
                            "robot holds its corner lifted (fold 1 under way)")
    start: float = spec(2.0, lo=0.0, hi=3600.0, doc="window start after the trigger [s]")
    duration: float = spec(0.5, lo=0.0, lo_open=True, hi=3600.0, doc="window length [s]")
    magnitude: float = spec(0.0, lo=-1000.0, hi=1000.0,
                            doc="size of the fault, unit by kind (m, m/s, N, N/s; see above)")
    rate: float = spec(1.0, lo=0.0, hi=1.0,
                       doc="probability per frame that a frame is affected (spike, reorder, "
                           "flip storm) [-]")
    seed: int = spec(0, lo=0, hi=2**31 - 1, doc="random stream of this fault [-]")
    fold: int = spec(1, lo=1, hi=20, doc="trigger grasped: counts from this fold's lift [-]")
    axis: int = spec(2, lo=0, hi=5, doc="ft_spike, ft_level: sensor axis (0..2 force x, y, z; "
                                        "3..5 torque x, y, z) [-]")

    def check(self) -> None:
        if self.kind == "solver_failure" and self.trigger != "time":
            raise ConfigError("trigger: solver_failure needs trigger 'time' (the controller "
                              "has no ground truth)")
        if self.kind == "joint_nan" and self.magnitude not in (0.0, 1.0):
            raise ConfigError(f"magnitude: joint_nan takes 0 (NaN) or 1 (inf), got "
                              f"{self.magnitude}")
        if self.kind == "kinect_spike" and not 0.0 < self.magnitude <= 5.0:
            raise ConfigError(f"magnitude: kinect_spike jump must be in (0, 5] m, got "
                              f"{self.magnitude}")
        if self.kind == "second_person" and not 0.0 < self.magnitude <= 3.0:
            raise ConfigError(f"magnitude: second_person walk speed must be in (0, 3] m/s, got "
                              f"{self.magnitude}")
