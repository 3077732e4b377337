"""Cell geometry, arm and gripper configuration (the foundation of the Scenario)."""


import dataclasses

from drake_fold.config.validation import ConfigError, spec
from drake_fold.kinematics import ArmSpec, arm_spec


@dataclasses.dataclass
class CellConfig:
    """Where things are in the cell. World ``W`` = robot base frame (z up)."""

    table_top_height: float = spec(0.20, lo=-0.5, hi=1.5, doc="table top above the robot base plane [m]")
    table_size: list[float] = spec(factory=lambda: [0.8, 1.2], lo=0.1, hi=5.0,
                                   doc="table top extent along W x and y [m]")
    table_center_xy: list[float] = spec(factory=lambda: [0.62, 0.0], lo=-5.0, hi=5.0,
                                        doc="table top centre in W [m]")
    table_thickness: float = spec(0.04, lo=0.005, hi=0.5, doc="table top thickness [m]")
    # The original centred its sheet 0.635 m out; with the gripper vertical our arm reaches
    # the far corners (x + 0.15 m, y ± 0.25 m) only up to about 0.70 m, so the default sits
    # 0.52 m out (far corners 0.67 m, wrist–shoulder 0.73 m of the 0.79 m reach).
    fabric_center_xy: list[float] = spec(factory=lambda: [0.52, 0.0], lo=-5.0, hi=5.0,
                                         doc="cloth centre on the table in W [m]")
    fabric_yaw_deg: float = spec(0.0, lo=-180.0, hi=180.0, doc="cloth yaw about W z [deg]")
    kinect_position: list[float] = spec(factory=lambda: [0.52, 0.0, 1.5], lo=-10.0, hi=10.0,
                                        doc="Kinect camera-frame origin p_WC [m]")
    kinect_rpy_deg: list[float] = spec(factory=lambda: [180.0, 0.0, 90.0], lo=-360.0, hi=360.0,
                                       doc="Kinect camera-frame orientation R_WC as roll-pitch-yaw "
                                           "(R = Rz·Ry·Rx) [deg]; default looks straight down")

    def check(self) -> None:
        for name, n in (("table_size", 2), ("table_center_xy", 2), ("fabric_center_xy", 2),
                        ("kinect_position", 3), ("kinect_rpy_deg", 3)):
            if len(getattr(self, name)) != n:
                raise ConfigError(f"{name}: expected {n} numbers, got {getattr(self, name)}")


@dataclasses.dataclass
class ArmConfig:
    """The arm: which one, its start, and its simulated joint position servo."""

    model: str = spec("lwr4", choices=("lwr4", "iiwa14"),
                      doc="which arm: lwr4 (KUKA LWR IV+) or iiwa14 (KUKA LBR iiwa 14 R820); "
                          "its kinematics and limits (drake_fold.kinematics.ARMS) are the "
                          "controller's, and the directives must add its model")
    initial_q_deg: list[float] = spec(
        factory=lambda: [0.0, -16.1, 0.0, 70.0, 0.0, -93.9, 0.0], lo=-175.0, hi=175.0,
        doc="initial joint angles [deg]")
    position_gain: list[float] = spec(
        factory=lambda: [8000.0, 8000.0, 5000.0, 5000.0, 2000.0, 1000.0, 800.0], lo=0.0,
        lo_open=True, doc="joint stiffness of the simulated KRC position loop [N·m/rad]")
    damping_ratio: float = spec(1.0, lo=0.05, hi=5.0, doc="damping ratio of the position loop [-]")
    gravity_compensation: bool = spec(True, doc="the KRC compensates the arm's own gravity")
    # The real cell's fast path is FRI 1.x: the KRC sends a measurement every FRI cycle (1 ms
    # in hw/cell_fri.yaml; friOpen allows 1-100 ms) and the PC answers each at once with the
    # latest command (hardware-protocols.md section 2), so a command waits at most one cycle
    # plus the controller -> driver LCM hop. The simulated cell already applies a command one
    # plant step (Scenario.plant_config.time_step, 4 ms) after the tick that computed it, which covers that
    # path; command_latency is any delay beyond it, in whole plant steps.
    # The KRC's own servo is not documented in the references: the simulated one is the joint
    # PD above (position_gain, damping_ratio), which `analyze stability` reads from the plant.
    command_latency: float = spec(0.0, lo=0.0, hi=0.5,
                                  doc="delay of lwr.position before the KRC's servo beyond the "
                                      "plant step that first applies it, rounded to the plant "
                                      "step [s]; the safety supervisor's tracking check allows "
                                      "a moving joint to trail its command by this much (on "
                                      "hardware: the measured delay beyond one tick)")

    @property
    def spec(self) -> ArmSpec:
        """The arm's :class:`~drake_fold.kinematics.ArmSpec`."""
        return arm_spec(self.model)

    def check(self) -> None:
        if len(self.initial_q_deg) != 7:
            raise ConfigError(f"initial_q_deg: expected 7 numbers, got {self.initial_q_deg}")
        if len(self.position_gain) != 7:
            raise ConfigError(f"position_gain: expected 7 numbers, got {self.position_gain}")
        limit = self.spec.q_max_deg
        for i, (q, lim) in enumerate(zip(self.initial_q_deg, limit, strict=True)):
            if abs(q) > lim:
                raise ConfigError(f"initial_q_deg[{i}]: {q} deg is outside the {self.model} "
                                  f"joint limit ±{lim} deg")


@dataclasses.dataclass
class GripperConfig:
    """Simulated Reflex One motor position control."""

    position_gain: float = spec(5.0, lo=0.0, lo_open=True, doc="finger joint stiffness [N·m/rad]")
    damping: float = spec(0.05, lo=0.0, doc="finger joint damping [N·m·s/rad]")
    motor_speed: float = spec(2.0, lo=0.01, hi=20.0, doc="motor speed limit of the Reflex servos [rad/s]")
    initial_command: list[float] = spec(
        factory=lambda: [0.0, 0.0, 0.0, 0.0, 0.0], lo=0.0, hi=3.75,
        doc="initial motor command [f1, f2, f3, preshape1, preshape2] [rad]")

    def check(self) -> None:
        if len(self.initial_command) != 5:
            raise ConfigError(f"initial_command: expected 5 numbers, got {self.initial_command}")
