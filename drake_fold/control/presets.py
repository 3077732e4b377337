"""Controller presets: one typed dataclass tree per YAML file in ``controllers/``.

A preset says everything the controller needs: its tick, which hand-tracker preset feeds it,
which follower drives the end effector (the collaborative MPC, the original cell's displacement
follower, or plain admittance), and the gains and limits of differential IK, admittance, MPC and
the safety supervisor. Every gain is explained with its unit in ``controllers/README.md``.

Load with :func:`load_preset` from a shipped name or a YAML path; unknown keys and bad values
raise :class:`~drake_fold.config.validation.ConfigError` naming the key. Field names are stable:
other modules (stability analysis, the cell builder) read them.
"""

# No `from __future__ import annotations`: pydrake.yaml_load_typed needs real field types.
import dataclasses
import logging
from pathlib import Path

import numpy as np

from drake_fold.config.validation import ConfigError, load_typed, spec

FOLLOWERS = ("mpc", "original", "admittance")
TRACKERS = ("original", "tuned", "gated", "cv_baseline")
ADMITTANCE_LAWS = ("mass_damper", "proportional", "off")
#: ISO 10218-1 (5.6.3) / ISO/TS 15066 reduced speed: the grasp-point speed limit of a preset
#: unless it names an ``ee_speed_override`` [m/s].
ISO_REDUCED_SPEED = 0.25
#: ATI Gamma SI-65-5 rating (Fx, Fy; the sensor's smallest force range) [N] and torque rating
#: [N·m]: an overload threshold above them trusts readings the sensor does not guarantee.
FT_FORCE_RATING = 65.0
FT_TORQUE_RATING = 5.0
#: Longest Kinect silence the supervisor may accept in a vision phase [s] (6 frames at 30 Hz).
KINECT_TIMEOUT_MAX = 0.2
#: Grasp-point speed no override may exceed [m/s] (the LWR IV+ tool speed is ~2 m/s).
EE_SPEED_HARD_MAX = 1.0


def _len_check(obj: object, names_sizes: tuple[tuple[str, int], ...]) -> None:
    for name, n in names_sizes:
        if len(getattr(obj, name)) != n:
            raise ConfigError(f"{name}: expected {n} numbers, got {getattr(obj, name)}")


@dataclasses.dataclass
class DiffIkPreset:
    """QP differential inverse kinematics of the grasp point (see ``diff_ik_core``)."""

    position_weight: float = spec(1.0, lo=0.0, lo_open=True,
                                  doc="weight of the translational twist error [1/(m/s)^2]")
    orientation_weight: float = spec(0.1, lo=0.0,
                                     doc="weight of the angular twist error [1/(rad/s)^2]")
    damping: float = spec(0.02, lo=0.0, lo_open=True,
                          doc="joint-velocity damping at a singularity [1/(rad/s)^2]")
    singular_threshold: float = spec(0.08, lo=0.0, lo_open=True,
                                     doc="damping fades in below this singular value of the "
                                         "weighted Jacobian [m/rad]")
    posture_weight: float = spec(1e-3, lo=0.0,
                                 doc="weight of the nullspace posture term [1/(rad/s)^2]")
    posture_gain: float = spec(1.0, lo=0.0, doc="posture velocity per posture error [1/s]")
    nominal_q_deg: list[float] = spec(
        factory=lambda: [0.0, -35.0, 0.0, 85.0, 0.0, -60.0, 0.0], lo=-170.0, hi=170.0,
        doc="posture the nullspace term pulls toward [deg]")
    position_gain: float = spec(10.0, lo=0.0, doc="twist per grasp-point position error [1/s]")
    orientation_gain: float = spec(5.0, lo=0.0, doc="angular twist per orientation error [1/s]")
    velocity_fraction: float = spec(0.9, lo=0.01, hi=1.0,
                                    doc="joint speed bound as a fraction of V_MAX [-]")
    acceleration_limit_deg: list[float] = spec(
        factory=lambda: [300.0] * 7, lo=1.0, hi=5000.0,
        doc="joint acceleration bound per joint [deg/s^2]")
    joint_margin_deg: float = spec(3.0, lo=0.0, hi=30.0,
                                   doc="commands stay this far inside Q_MIN/Q_MAX [deg]")
    cartesian_speed_limit: float = spec(0.5, lo=0.0,
                                        doc="grasp-point speed cap inside the QP (0 = off) [m/s]")
    angular_speed_limit: float = spec(1.5, lo=0.0, lo_open=True,
                                      doc="saturation of the desired angular twist [rad/s]")

    def check(self) -> None:
        _len_check(self, (("nominal_q_deg", 7), ("acceleration_limit_deg", 7)))

    @property
    def nominal_q(self) -> np.ndarray:
        """Nominal posture [rad]."""
        return np.deg2rad(self.nominal_q_deg)

    @property
    def acceleration_limit(self) -> np.ndarray:
        """Joint acceleration bound [rad/s²]."""
        return np.deg2rad(self.acceleration_limit_deg)


@dataclasses.dataclass
class AdmittancePreset:
    """Compliance to the cloth tension in the table plane (see ``admittance``)."""

    law: str = spec("mass_damper", choices=ADMITTANCE_LAWS,
                    doc="mass_damper (ours), proportional (the original's intent) or off")
    mass: float = spec(3.0, lo=0.0, lo_open=True, doc="virtual mass [kg]")
    damping: float = spec(60.0, lo=0.0, lo_open=True, doc="virtual damping [N·s/m]")
    stiffness: float = spec(0.0, lo=0.0, doc="virtual spring to zero offset (0 = none) [N/m]")
    pretension: float = spec(1.5, lo=0.0, hi=20.0,
                             doc="desired in-plane pull of the cloth against the fold [N]")
    dead_zone: float = spec(1.0, lo=0.0, hi=20.0, doc="force-error dead zone [N]")
    force_saturation: float = spec(20.0, lo=0.0, lo_open=True,
                                   doc="force error is clipped to this magnitude [N]")
    max_speed: float = spec(0.10, lo=0.0, doc="admittance velocity saturation [m/s]")
    max_offset: float = spec(0.10, lo=0.0, doc="admittance offset saturation [m]")
    filter_cutoff: float = spec(8.0, lo=0.0,
                                doc="first-order low-pass on force_W (0 = off) [Hz]")
    kp: float = spec(0.00135, lo=0.0, doc="proportional law gain per command tick [m/N]")
    lift_height: float = spec(0.10, lo=0.0, hi=0.5,
                              doc="admittance-only follower: arc height over the fold [m]")


@dataclasses.dataclass
class MpcPreset:
    """Collaborative MPC of the grasp-point position (see ``mpc_core``)."""

    horizon: int = spec(10, lo=2, hi=60, doc="number of steps N [-]")
    step: float = spec(0.05, lo=0.001, hi=0.5, doc="horizon step [s]")
    position_weight: float = spec(400.0, lo=0.0, lo_open=True,
                                  doc="tracking weight of the horizontal position [1/m^2]")
    vertical_weight: float = spec(400.0, lo=0.0, doc="tracking weight of the height [1/m^2]")
    velocity_weight: float = spec(2.0, lo=0.0,
                                  doc="weight of the velocity error to the reference [s^2/m^2]")
    acceleration_weight: float = spec(0.5, lo=0.0,
                                      doc="weight of velocity changes per step [s^2/m^2]")
    terminal_weight: float = spec(4.0, lo=0.0, doc="extra factor on the last position error [-]")
    max_speed: float = spec(0.25, lo=0.0, lo_open=True, hi=2.0,
                            doc="grasp-point speed bound (collaborative reduced speed) [m/s]")
    max_vertical_speed: float = spec(0.12, lo=0.0, lo_open=True,
                                     doc="vertical speed bound (part of max_speed) [m/s]")
    max_acceleration: float = spec(1.5, lo=0.0, lo_open=True, doc="per-axis acceleration [m/s^2]")
    speed_polygon_sides: int = spec(8, lo=4, hi=32,
                                    doc="sides of the inner polygon of the speed disc [-]")
    workspace_min: list[float] = spec(factory=lambda: [0.30, -0.45, 0.21], lo=-3.0, hi=3.0,
                                      doc="workspace box lower corner for the grasp point [m]")
    workspace_max: list[float] = spec(factory=lambda: [0.95, 0.45, 0.70], lo=-3.0, hi=3.0,
                                      doc="workspace box upper corner for the grasp point [m]")
    min_height_over_table: float = spec(0.015, lo=0.0, hi=0.5,
                                        doc="grasp point at least this above the table top [m]")
    edge_margin: float = spec(0.0, lo=-0.1, hi=0.1,
                              doc="allowed corner distance = held_edge_length + this [m]")
    edge_slack_weight: float = spec(1e4, lo=0.0, lo_open=True,
                                    doc="quadratic penalty of edge-length slack [1/m^2]")
    latency_compensation: float = spec(0.06, lo=0.0, hi=1.0,
                                       doc="hand extrapolated by this before the horizon [s] "
                                           "(with frame_age_compensation: on top of the "
                                           "estimate's age, i.e. the arm's own lag)")
    frame_age_compensation: bool = spec(False, doc="also extrapolate the hand estimate by its "
                                                   "age (controller time − the Kinect frame's "
                                                   "capture time), so the reference moves "
                                                   "smoothly between 30 Hz frames instead of "
                                                   "in steps")
    max_extrapolation: float = spec(0.4, lo=0.0, hi=3.0,
                                    doc="hand extrapolation never exceeds this [s]")
    yaw_offset_deg: float = spec(0.0, lo=-180.0, hi=180.0,
                                 doc="gripper yaw relative to the held-edge direction [deg]")
    max_yaw_rate: float = spec(0.6, lo=0.0, lo_open=True, doc="yaw rate bound [rad/s]")
    max_yaw_acceleration: float = spec(3.0, lo=0.0, lo_open=True,
                                       doc="yaw acceleration bound [rad/s^2]")
    rotate_grip_offset: bool = spec(False, doc="turn the latched hand-to-corner offset with the "
                                                "hand line's heading (the corner is held rigidly "
                                                "in the hand, so it turns with it)")
    resync_distance: float = spec(0.05, lo=0.001, hi=1.0,
                                  doc="re-start from ee_position_W if the plan is this far off [m]")
    grip_offset_window: float = spec(
        1.0, lo=0.0, hi=30.0,
        doc="the hand-to-corner offset latched from one hand estimate when the plan arrives is "
            "replaced by the mean of the estimates over this long after it, while the person "
            "holds the grabbed corner (a mean up to the fold also took in the hand setting off "
            "0.3-0.5 s before Collaborate); 0 = keep the single latched sample [s]")
    grip_offset_radius: float = spec(
        0.05, lo=0.0, lo_open=True, hi=0.5,
        doc="hand estimates farther than this from the refined offset are left out of it (a "
            "spike, or the hand setting off before the fold starts) [m]")
    grip_point: str = spec(
        "plan_corner", choices=("plan_corner", "hand_model"),
        doc="where the operator's grip is taken to be when the hand-to-corner offset is "
            "latched: at the plan's corner, or (hand_model) along the fold axis at the pinch "
            "point the hand model puts pinch_forward ahead of HandRight along the hand line "
            "and pinch_drop below it (across the axis the plan's corner stays)")
    pinch_forward: float = spec(0.05, lo=-0.2, hi=0.2,
                                doc="pinch point ahead of the HandRight joint along the "
                                    "table-plane hand line [m]")
    pinch_drop: float = spec(0.03, lo=-0.2, hi=0.2,
                             doc="pinch point below the HandRight joint [m]")
    max_iterations: int = spec(400, lo=10, hi=10000, doc="osqp iteration cap [-]")
    solver_tolerance: float = spec(
        1e-4, lo=1e-9, hi=1e-2,
        doc="osqp absolute and relative tolerance (positions in m, velocities in m/s): 1e-4 "
            "moved the commanded path by at most 0.5 mm against 1e-5 over the bench's 12 s "
            "carry, and cut the solve's p99 from 105 to 25 iterations [-]")

    def check(self) -> None:
        _len_check(self, (("workspace_min", 3), ("workspace_max", 3)))
        if any(a >= b for a, b in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ConfigError("workspace_min: must be below workspace_max on every axis")
        if self.max_vertical_speed >= self.max_speed:
            raise ConfigError("max_vertical_speed: must be < max_speed")


@dataclasses.dataclass
class OriginalPreset:
    """The seed cell's displacement follower (seed-system-facts.md §5.2), for comparison."""

    command_rate: float = spec(1.125, lo=0.01, hi=1000.0, doc="robot command rate [Hz]")
    dead_zone: float = spec(0.0005, lo=0.0, doc="per-axis hand displacement dead zone [m]")
    clamp_horizontal: float = spec(0.047, lo=0.0, doc="per-tick clamp of W x and y [m]")
    clamp_up: float = spec(0.007, lo=0.0, doc="per-tick clamp of upward W z motion [m]")
    clamp_down: float = spec(0.0035, lo=0.0, doc="per-tick clamp of downward W z motion [m]")
    truncate_to_mm: bool = spec(True, doc="truncate each step toward zero to whole mm")
    kf_per_tick: bool = spec(False, doc="the hand KF takes one Kinect frame per command "
                                        "tick, as the seed's loop read the newest frame once "
                                        "per iteration (false: every frame; controllers/"
                                        "README.md says why that is the default)")


@dataclasses.dataclass
class SafetyPreset:
    """Limits enforced by the SafetySupervisor (the only place they are enforced)."""

    joint_margin_deg: float = spec(1.0, lo=0.0, hi=30.0,
                                   doc="q must stay this far inside Q_MIN/Q_MAX [deg]")
    velocity_fraction: float = spec(1.0, lo=0.05, hi=1.2,
                                    doc="joint speed limit as a fraction of V_MAX [-]")
    ee_speed_limit: float = spec(0.25, lo=0.0, lo_open=True, hi=EE_SPEED_HARD_MAX,
                                 doc="grasp-point speed limit (measured and commanded) [m/s]; "
                                     "above 0.25 only with ee_speed_override")
    ee_speed_override: str = spec("", doc="why ee_speed_limit may exceed the ISO 10218-1 "
                                          "reduced speed 0.25 m/s (logged when loaded)")
    workspace_min: list[float] = spec(factory=lambda: [0.20, -0.60, 0.19], lo=-3.0, hi=3.0,
                                      doc="safe box lower corner for the grasp point [m]")
    workspace_max: list[float] = spec(factory=lambda: [1.05, 0.60, 0.90], lo=-3.0, hi=3.0,
                                      doc="safe box upper corner for the grasp point [m]")
    tension_limit: float = spec(40.0, lo=0.0, lo_open=True, doc="cloth tension |force_W| [N]")
    force_overload: float = spec(65.0, lo=0.0, lo_open=True, hi=FT_FORCE_RATING,
                                 doc="F/T overload, any force axis, <= the Gamma's 65 N [N]")
    torque_overload: float = spec(5.0, lo=0.0, lo_open=True, hi=FT_TORQUE_RATING,
                                  doc="F/T overload, any torque axis, <= the Gamma's 5 N·m [N·m]")
    kinect_timeout: float = spec(0.2, lo=0.0, lo_open=True, hi=KINECT_TIMEOUT_MAX,
                                 doc="body frames older than this are stale, <= 0.2 [s]")
    ft_timeout: float = spec(0.02, lo=0.0, lo_open=True,
                             doc="F/T samples older than this are stale [s]")
    vision_phases: list[int] = spec(factory=lambda: [5], lo=0, hi=1000,
                                    doc="task_phase codes that need the Kinect and the operator "
                                        "(decision.phases.Phase.Collaborate = 5)")
    stop_phases: list[int] = spec(factory=lambda: [9], lo=0, hi=1000,
                                  doc="task_phase codes in which the task has stopped for good "
                                      "(decision.phases.Phase.Abort = 9): the output brakes to "
                                      "rest and stays there, latched as an abort")
    startup_grace: float = spec(0.5, lo=0.0, hi=10.0,
                                doc="staleness is not checked before this time [s]")
    abort_timeout: float = spec(3.0, lo=0.0, lo_open=True,
                                doc="a hold that lasts longer becomes an abort [s]")
    abort_causes: list[str] = spec(factory=lambda: ["ft_overload"],
                                   doc="causes that abort at once instead of holding")
    hold_deceleration_deg: float = spec(400.0, lo=1.0,
                                        doc="joint braking deceleration when holding [deg/s^2]")
    resume_delay: float = spec(0.3, lo=0.0, hi=10.0,
                               doc="all causes clear for this long before resuming [s]")
    resume_speed_fraction: float = spec(0.15, lo=0.01, hi=1.0,
                                        doc="joint speed while re-joining q_command [-]")
    tracking_error_deg: float = spec(1.5, lo=0.0, lo_open=True, hi=90.0,
                                     doc="the arm is not following (link lost, blocked) when "
                                         "|last command - q_measured| exceeds this [deg]")

    def check(self) -> None:
        if self.ee_speed_limit > ISO_REDUCED_SPEED and not self.ee_speed_override.strip():
            raise ConfigError(f"ee_speed_limit: {self.ee_speed_limit} m/s is above the ISO "
                              f"10218-1 reduced speed {ISO_REDUCED_SPEED} m/s; give the reason "
                              "in ee_speed_override to allow it")
        _len_check(self, (("workspace_min", 3), ("workspace_max", 3)))
        if any(a >= b for a, b in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ConfigError("workspace_min: must be below workspace_max on every axis")
        from drake_fold.control.safety_core import CAUSES
        from drake_fold.decision.phases import Phase

        bad = [c for c in self.abort_causes if c not in CAUSES]
        if bad:  # a misspelt cause would silently never abort
            raise ConfigError(f"abort_causes: unknown cause {bad[0]!r} (allowed: "
                              f"{', '.join(CAUSES)})")
        codes = {int(ph) for ph in Phase}
        for key in ("vision_phases", "stop_phases"):
            values = getattr(self, key)
            if any(int(v) != v or int(v) not in codes for v in values):
                raise ConfigError(f"{key}: expected Phase codes {sorted(codes)}, got {values}")


@dataclasses.dataclass
class ReachPreset:
    """Tool poses by IK and the reachability check at Decide (:mod:`drake_fold.control.reach`)."""

    check: bool = spec(True, doc="check every pose of a fold plan at Decide; refuse or re-plan "
                                 "a plan the arm cannot reach")
    tool_cone_deg: float = spec(20.0, lo=0.0, hi=60.0,
                                doc="the gripper axis within this of the vertical [deg]")
    heading_tolerance_deg: float = spec(10.0, lo=0.0, hi=45.0,
                                        doc="the grasp x axis within this of the vertical plane "
                                            "through the grasp's heading [deg]")
    tilt_tolerance_deg: float = spec(1.0, lo=0.01, hi=10.0,
                                     doc="orientation tolerance of a pose at the fold's tilt [deg]")
    position_tolerance: float = spec(0.001, lo=1e-4, hi=0.05,
                                     doc="grasp point within this of the wanted point, per axis [m]")
    joint_margin_deg: float = spec(5.0, lo=0.0, hi=30.0,
                                   doc="every arm joint this far inside its limits [deg]")
    table_clearance: float = spec(0.01, lo=0.0, hi=0.2,
                                  doc="arm, F/T sensor and palm at least this far from the "
                                      "table (the fingers may touch it) [m]")
    posture_weight: float = spec(0.01, lo=0.0, doc="IK cost weight of |q − q_start|² [1/rad²]")
    path_samples: int = spec(3, lo=1, hi=20, doc="poses checked along the fold's path [-]")


@dataclasses.dataclass
class ControllerPreset:
    """One controller variant (one YAML in ``controllers/``)."""

    name: str = spec("default", doc="preset name (for reports)")
    description: str = spec("", doc="one line on what this variant is")
    follower: str = spec("mpc", choices=FOLLOWERS, doc="what drives the end-effector target")
    period: float = spec(0.002, lo=0.0005, hi=1.0, doc="controller tick [s]")
    tracker: str = spec("tuned", choices=TRACKERS, doc="HandTracker preset name")
    diff_ik: DiffIkPreset = spec(factory=DiffIkPreset)
    admittance: AdmittancePreset = spec(factory=AdmittancePreset)
    mpc: MpcPreset = spec(factory=MpcPreset)
    original: OriginalPreset = spec(factory=OriginalPreset)
    safety: SafetyPreset = spec(factory=SafetyPreset)
    reach: ReachPreset = spec(factory=ReachPreset)


def presets_dir() -> Path:
    """Folder of the shipped preset YAMLs (``controllers/``), installed or in a checkout."""
    try:
        from drake_fold.paths import controllers_dir

        return controllers_dir()
    except ModuleNotFoundError:  # running from a source checkout without `pip install -e`
        return Path(__file__).resolve().parents[2] / "controllers"


def list_presets() -> list[str]:
    """Names of the shipped controller presets."""
    return sorted(p.stem for p in presets_dir().glob("*.yaml"))


def load_preset(name_or_path: str | Path = "default") -> ControllerPreset:
    """Load and validate a controller preset from a shipped name or a YAML path.

    Raises:
        ConfigError: unknown name, missing file, unknown key or bad value (naming the key).
    """
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml") and not p.exists():
        p = presets_dir() / f"{name_or_path}.yaml"
        if not p.is_file():
            raise ConfigError(
                f"unknown controller preset {str(name_or_path)!r}: not a file, and not one of "
                f"{list_presets()}")
    preset = load_typed(ControllerPreset, path=p)
    _log_overrides(preset)
    return preset


def _log_overrides(preset: ControllerPreset) -> None:
    """Log a preset's safety overrides (once per preset and reason in a process)."""
    s = preset.safety
    if s.ee_speed_override.strip():
        key = (preset.name, s.ee_speed_limit, s.ee_speed_override)
        if key not in _LOGGED:
            _LOGGED.add(key)
            logging.getLogger("drake_fold.safety").warning(
                "preset %s: ee_speed_limit %g m/s above the ISO reduced speed %g m/s (override: "
                "%s)", preset.name, s.ee_speed_limit, ISO_REDUCED_SPEED, s.ee_speed_override)


_LOGGED: set = set()


def preset_from_text(text: str) -> ControllerPreset:
    """Load and validate a preset from YAML text."""
    preset = load_typed(ControllerPreset, text=text)
    _log_overrides(preset)
    return preset
