"""Configuration of the estimators: hand Kalman tracker, wrench filter, hand-state fusion.

Hand-tracker presets (:func:`tracker_preset`):

* ``original`` reproduces the seed cell's filter exactly, units included: the filter works in
  millimetres, assumes dt = 4/30 s whatever the frame interval, σ_a = 4 (mm/s²), R = 4 mm²,
  adds the constant input u = 0.008 through B = [dt²/2, dt], starts from P₀ = Q and has no gating
  or tracking-state handling (seed-system-facts §1.1).
* ``tuned`` (the default): a constant-velocity filter in metres with the frames' own timestamps,
  a Student-t weighted update inside a χ² gate, a damped coast while measurements are rejected,
  3-of-3 confirmation of a shift and a move hypothesis for the rejected frames
  (:mod:`drake_fold.estimation.robust_joint_filter`; scored on real recordings,
  ``drake-fold eval-tracker``, docs/estimation.md).
* ``gated``: the previous default (Mahalanobis gating, manoeuvre detection, onset mixture).
* ``cv_baseline``: a plain constant-velocity filter (no gate, no robust weight), the yardstick.
"""

from __future__ import annotations

import dataclasses

from drake_fold.config.validation import ConfigError, spec


@dataclasses.dataclass
class TrackerConfig:
    """Per-joint constant-velocity Kalman filters on the operator's right hand.

    Noise values are in *filter units*: metres times ``unit_scale`` (1 for SI, 1000 for the
    original millimetre filter).
    """

    filter_model: str = spec(
        "student_t", choices=("student_t", "gated"),
        doc="per-joint filter: 'student_t' (robust_joint_filter: Student-t weighted update, "
            "gate with bounded coast, M-of-M confirmation) or 'gated' (joint_filter: gate, "
            "manoeuvre detection, onset mixture)")
    unit_scale: float = spec(1.0, lo=0.0, lo_open=True, doc="filter length unit per metre [-]")
    fixed_dt: float = spec(0.0, lo=0.0, hi=10.0,
                           doc="assumed step [s]; 0 = use the frames' timestamps")
    frame_interval: float = spec(0.0, lo=0.0, hi=10.0,
                                 doc="the joint filters take only the first frame of each "
                                     "interval k·h of this length [s]; 0 = every frame (the "
                                     "hand state and the operator choice see every frame)")
    accel_std: float = spec(12.0, lo=0.0, lo_open=True,
                            doc="white-noise acceleration std σ_a [filter units/s²]")
    measurement_var: float = spec(1.44e-4, lo=0.0, lo_open=True,
                                  doc="measurement variance R per axis, Tracked [filter units²]")
    constant_input: float = spec(0.0, doc="constant acceleration input u through B [filter units/s²]")
    initial_covariance: str = spec("diagonal", choices=("process_noise", "diagonal"),
                                   doc="P₀ = Q(dt) (seed) or diag(position, velocity variances)")
    initial_position_var: float = spec(1.44e-4, lo=0.0, lo_open=True,
                                       doc="P₀ position variance [filter units²]")
    initial_velocity_var: float = spec(1.0, lo=0.0, lo_open=True,
                                       doc="P₀ velocity variance [(filter units/s)²]")
    use_tracking_state: bool = spec(True, doc="inflate R for Inferred, skip NotTracked/NaN")
    inferred_var_scale: float = spec(25.0, lo=1.0, doc="R multiplier for Inferred joints [-]")
    gating: bool = spec(True, doc="reject measurements outside the χ²(3) gate")
    gate_probability: float = spec(0.9995, lo=0.5, hi=0.999999,
                                   doc="χ²(3) gate probability [-] (0.9995 → d² ≤ 17.7)")
    reacquire_after: int = spec(4, lo=1, hi=300,
                                doc="consecutive gated frames after which the filter restarts "
                                    "at the measurement [-]")
    manoeuvre_detection: bool = spec(True, doc="re-validate gated measurements: a run that keeps "
                                               "moving away from the prediction is a manoeuvre")
    manoeuvre_accel_std: float = spec(60.0, lo=0.0, lo_open=True,
                                      doc="σ_a while a manoeuvre is tracked [filter units/s²]")
    manoeuvre_growth: float = spec(1.3, lo=1.0, hi=10.0,
                                   doc="least growth of the innovation along the first gated "
                                       "innovation that signals a manoeuvre [-]")
    manoeuvre_spread: float = spec(0.7, lo=0.0, hi=1.0,
                                   doc="largest innovation change across the first gated "
                                       "innovation, relative to it [-]")
    manoeuvre_confirm_probability: float = spec(
        0.9995, lo=0.5, hi=0.999999,
        doc="χ²(3) probability of the test that the innovation change across the gated run is "
            "beyond the measurement noise (a plateau spike changes only by noise) [-]")
    onset_confirmation: bool = spec(
        True, doc="confirm a manoeuvre from the second gated frame on when the measurement "
                  "kept advancing along the first gated innovation (a move onset); False: the "
                  "growth/spread/χ² test of manoeuvre_growth etc.")
    onset_min_advance: float = spec(
        0.021, lo=0.0,
        doc="least advance of the latest gated measurement beyond the first one, along the "
            "first gated innovation, that confirms a move onset (≈ 2.5 σ of the difference of "
            "two frames with 6 mm white noise) [filter units]")
    onset_max_speed: float = spec(
        8.0, lo=0.0, lo_open=True,
        doc="a first gated jump faster than this (jump / time since the last accepted state) "
            "is never confirmed as a move: no hand moves that fast [filter units/s]")
    onset_prior: float = spec(
        0.15, lo=0.0, hi=1.0,
        doc="prior probability p that a gated measurement with a plausible jump (under "
            "onset_max_speed) is a real move onset rather than a spike; on the first gated "
            "frame the output is then prediction + w·innovation (two-hypothesis posterior "
            "mean, filter state untouched); 0 = output the prediction [-]")
    onset_mixture: str = spec(
        "likelihood", choices=("likelihood", "constant"),
        doc="weight w of the onset mixture: 'likelihood' = Bayes with a Gaussian move "
            "hypothesis (manoeuvre process noise) and a uniform spike hypothesis (ball of "
            "radius onset_max_speed·Δt); 'constant' = w = onset_prior")
    manoeuvre_exit_speed: float = spec(0.5, lo=0.0,
                                       doc="below this speed the manoeuvre ends [filter units/s]")
    manoeuvre_max_duration: float = spec(0.4, lo=0.0, hi=10.0,
                                         doc="a manoeuvre ends after this long [s]")
    spike_plateau_gating: bool = spec(
        True, doc="during a run of gated frames, a measurement nearer the run's last one than "
                  "the prediction continues the run even inside the gate (the gate widens as "
                  "the filter coasts, so a 10-15 cm spike held 3 frames was otherwise accepted "
                  "on its third frame)")
    manoeuvre_soft_gate: bool = spec(True, doc="while manoeuvring, inflate R of measurements "
                                               "outside the gate instead of rejecting them")
    manoeuvre_soft_power: float = spec(1.0, lo=0.0, hi=4.0, doc="R × (d²/gate)^power [-]")
    student_dof: float = spec(30.0, lo=0.0, lo_open=True, inf_ok=True,
                              doc="student_t: degrees of freedom ν of the measurement noise; "
                                  "weight (ν + 3)/(ν + d²); inf = Gaussian [-]")
    coast_velocity_decay: float = spec(0.5, lo=0.0, hi=1.0,
                                       doc="student_t: velocity factor ρ per rejected frame "
                                           "(the coast is bounded by |v|·Δt·ρ/(1 − ρ)) [-]")
    coast_noise_scale: float = spec(0.5, lo=0.0, hi=1.0,
                                    doc="student_t: share of the process noise added per "
                                        "rejected or missing frame (the gate's growth while "
                                        "coasting) [-]")
    confirm_frames: int = spec(3, lo=2, hi=30,
                               doc="student_t: consecutive outliers on one constant-velocity "
                                   "line that restart the filter on it [-]")
    confirm_radius: float = spec(0.04, lo=0.0, lo_open=True,
                                 doc="student_t: largest distance of those outliers from their "
                                     "line [m]")
    mixture_accel_std: float = spec(
        20.0, lo=0.0,
        doc="student_t: σ_a of the manoeuvre hypothesis for the last confirm_frames − 1 "
            "outliers (a CV filter from the last accepted state); 0 = no mixture output "
            "[filter units/s²]")
    mixture_prior: float = spec(0.5, lo=0.0, hi=1.0,
                                doc="student_t: prior probability of the manoeuvre hypothesis [-]")
    mixture_spike_radius: float = spec(
        0.3, lo=0.0, lo_open=True,
        doc="student_t: an outlier is uniform in a ball of this radius (the outlier hypothesis' "
            "density) [m]")
    merge_distance: float = spec(0.25, lo=0.0,
                                 doc="a right-hand joint measured this close to its left "
                                     "counterpart after a jump of merge_jump is a merged joint "
                                     "(rejected); 0 = off [m]")
    merge_jump: float = spec(0.3, lo=0.0,
                             doc="least distance of such a measurement from the estimate [m]")
    tracking_lost_after: float = spec(0.5, lo=0.01, hi=60.0,
                                      doc="no accepted HandRight measurement for this long → "
                                          "tracking_lost [s]")
    sensor_latency: float = spec(0.06, lo=0.0, hi=1.0,
                                 doc="capture-to-availability latency compensated [s]")
    prediction_horizon: float = spec(0.1, lo=0.0, hi=2.0,
                                     doc="extra look-ahead τ of hand_prediction [s]")
    operator_point_W: list[float] = spec(factory=lambda: [1.35, 0.0, 1.0], lo=-10.0, hi=10.0,
                                         doc="where the operator is expected (world) [m]")
    operator_max_distance: float = spec(1.2, lo=0.05, hi=20.0,
                                        doc="bodies farther than this from operator_point are "
                                            "ignored [m]")

    def check(self) -> None:
        if len(self.operator_point_W) != 3:
            raise ConfigError(f"operator_point_W: expected 3 numbers, got {self.operator_point_W}")


def tracker_preset(name: str) -> TrackerConfig:
    """A named tracker preset: ``tuned`` (default, fitted on Keraal), ``original`` (the seed's
    filter) or ``keraal_fit`` (an unconstrained end-to-end Keraal fit).

    Raises:
        ConfigError: unknown preset name.
    """
    if name == "tuned":
        return TrackerConfig()
    if name == "gated":
        return TrackerConfig(filter_model="gated", accel_std=4.0, measurement_var=1.5e-4,
                             initial_position_var=1.0e-4, student_dof=4.0,
                             confirm_radius=0.03, merge_distance=0.0)
    if name == "cv_baseline":
        # A plain constant-velocity Kalman filter: no gate, no robust weight, no merge test.
        return TrackerConfig(accel_std=3.0, measurement_var=0.008**2, gating=False,
                             student_dof=float("inf"), gate_probability=0.999999,
                             merge_distance=0.0, initial_position_var=0.008**2)
    if name == "original":
        return TrackerConfig(
            filter_model="gated", unit_scale=1000.0, fixed_dt=4.0 / 30.0, accel_std=4.0, measurement_var=4.0,
            constant_input=0.008, initial_covariance="process_noise", use_tracking_state=False,
            gating=False, tracking_lost_after=60.0, sensor_latency=0.0, prediction_horizon=0.0,
            merge_distance=0.0)
    if name == "keraal_fit":
        # End-to-end grid fit on the Keraal Kinect/Vicon trials (fast rehabilitation moves,
        # hand speeds up to 5–8 m/s): a loose filter and a wide gate. It follows fast motion
        # but lets 5–30 cm spikes through; see docs/estimation.md.
        return TrackerConfig(filter_model="gated", accel_std=60.0, measurement_var=1.0e-3,
                             gate_probability=0.99999, merge_distance=0.0)
    raise ConfigError(
        f"tracker preset: unknown name {name!r} (allowed: {', '.join(TRACKER_PRESETS)})")


TRACKER_PRESETS = ("tuned", "original", "keraal_fit", "gated", "cv_baseline")


@dataclasses.dataclass
class WrenchFilterConfig:
    """Tare, tool gravity compensation, Kalman smoothing and rotation of the F/T wrench."""

    tare_samples: int = spec(50, lo=0, hi=100000, doc="samples averaged for the tare (0 = none) [-]")
    tool_mass: float = spec(0.85, lo=0.0, hi=20.0, doc="mass beyond the sensor (gripper) [kg]")
    tool_com_S: list[float] = spec(factory=lambda: [0.0, 0.0, 0.06], lo=-1.0, hi=1.0,
                                   doc="tool centre of mass in the sensor frame [m]")
    held_mass_point_S: list[float] = spec(factory=lambda: [0.0, 0.0, 0.16], lo=-1.0, hi=1.0,
                                          doc="where a held cloth's weight acts (sensor frame) [m]")
    gravity: float = spec(9.81, lo=0.0, hi=20.0, doc="gravity magnitude [m/s²]")
    gravity_compensation: bool = spec(True, doc="subtract the tool's (and cloth's) weight")
    smoothing: bool = spec(True, doc="Kalman-smooth the compensated wrench")
    force_process_std: float = spec(2.0, lo=0.0, lo_open=True,
                                    doc="random-walk rate of the true force [N/√s]")
    force_measurement_var: float = spec(0.25, lo=0.0, lo_open=True,
                                        doc="force measurement variance [N²]")
    torque_process_std: float = spec(0.2, lo=0.0, lo_open=True,
                                     doc="random-walk rate of the true torque [N·m/√s]")
    torque_measurement_var: float = spec(1.0e-3, lo=0.0, lo_open=True,
                                         doc="torque measurement variance [(N·m)²]")
    inertial_compensation: bool = spec(
        True, doc="subtract the tool's inertial force m·a (COM acceleration from the joints)")
    accel_cutoff_hz: float = spec(
        25.0, lo=0.1, hi=200.0,
        doc="cutoff of the two-pole low-pass on the tool COM's second difference [Hz]")
    max_tool_accel: float = spec(
        20.0, lo=0.0, lo_open=True,
        doc="a second difference beyond this is a frozen or jumping joint reading, not motion: "
            "the low-pass holds its value [m/s²]")
    max_abs_force: float = spec(65.0, lo=0.0, lo_open=True,
                                doc="samples beyond this on any axis are rejected [N]")
    max_abs_torque: float = spec(5.0, lo=0.0, lo_open=True,
                                 doc="samples beyond this on any axis are rejected [N·m]")

    def check(self) -> None:
        for name in ("tool_com_S", "held_mass_point_S"):
            if len(getattr(self, name)) != 3:
                raise ConfigError(f"{name}: expected 3 numbers, got {getattr(self, name)}")


def wrench_preset(name: str) -> WrenchFilterConfig:
    """``tuned`` (default) or ``original`` (R = 50 N² as in the seed's force filter).

    Raises:
        ConfigError: unknown preset name.
    """
    if name == "tuned":
        return WrenchFilterConfig()
    if name == "original":
        # The seed's force KF: R = diag(50, 50, 50) N², Q_pp = σ²·dt⁴/4 = 4e-4 N² per 0.1 s step
        # (σ = 4, dt = 0.1 s). Done right: an independent random-walk filter per force axis
        # with that R and the same process variance per 0.1 s (4e-4 N² / 0.1 s → 0.063 N/√s).
        return WrenchFilterConfig(force_measurement_var=50.0,
                                  force_process_std=(4.0e-4 / 0.1) ** 0.5)
    raise ConfigError(f"wrench preset: unknown name {name!r} (allowed: original, tuned)")


@dataclasses.dataclass
class HandStateFusionConfig:
    """Deterministic fusion of the Kinect's hand state and the image classifier's."""

    kinect_weight_high: float = spec(0.6, lo=0.0, hi=1.0, doc="vote weight, Kinect High confidence")
    kinect_weight_low: float = spec(0.25, lo=0.0, hi=1.0, doc="vote weight, Kinect Low confidence")
    classifier_weight: float = spec(1.0, lo=0.0, hi=1.0,
                                    doc="vote weight of the classifier, times its confidence")
    smoothing: float = spec(0.35, lo=0.01, hi=1.0, doc="evidence update rate per frame [-]")
    switch_threshold: float = spec(0.3, lo=0.0, hi=1.0,
                                   doc="|evidence| needed to enter open/closed [-]")
    unknown_after: float = spec(1.0, lo=0.0, hi=60.0,
                                doc="no vote for this long → unknown [s]")

