"""The main job: the simulated cell with the controller, two folds, logged for the report.

:func:`run_simulation` builds the sim station and the controller Diagram from a Scenario and a
preset, runs until the task is Done or Aborted (or the time limit), and returns the logs and
events; :mod:`drake_fold.report` turns them into ``metrics.json`` and the plots.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, InitializeParams, Simulator
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
)
from pydrake.systems.primitives import LogVectorOutput

from drake_fold import branching, ports, provenance  # noqa: F401 (provenance: the code version)
from drake_fold.branching import Branch
from drake_fold.cell_geometry import kinect_pose
from drake_fold.control.diagram import CONTROLLER_INPUTS, ControllerParts, add_controller
from drake_fold.control.presets import ControllerPreset, load_preset
from drake_fold.decision.phases import Phase
from drake_fold.kinect_bodies import JointType, empty_body_frame
from drake_fold.scenario import Scenario

#: Logging period of the time series [s] (particles are logged slower).
LOG_PERIOD = 0.02
PARTICLE_LOG_PERIOD = 0.5
#: Meshcat's initial viewpoint and the point it looks at, in W [m].
CAMERA_IN_WORLD = np.array([1.05, -0.75, 0.75])
CAMERA_TARGET = np.array([0.55, 0.0, 0.25])
#: Controller states sampled during the run to time one controller tick each.
TICK_SAMPLES = 120


def fold_plan_vector(plan) -> np.ndarray:
    """[fold axis 3, human corner 3, robot start 3, robot end 3, human end 3, edge length, valid]."""
    if plan is None:
        return np.concatenate([np.full(16, np.nan), [0.0]])
    return np.concatenate([plan.fold_axis_W, plan.human_corner_W, plan.robot_start_W,
                           plan.robot_end_W, plan.human_end_W, [plan.held_edge_length], [1.0]])


class FoldPlanVector(LeafSystem):
    """The TaskManager's abstract ``fold_plan`` as a 17-vector (see :func:`fold_plan_vector`)."""

    def __init__(self):
        super().__init__()
        self._plan = self.DeclareAbstractInputPort("fold_plan", AbstractValue.Make(None))
        self.DeclareVectorOutputPort("plan", BasicVector(17), self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector(fold_plan_vector(self._plan.Eval(context)))


class RawHandProbe(LeafSystem):
    """The raw Kinect HandRight of the first body, in W (NaN when absent or not tracked)."""

    def __init__(self, X_WC):
        super().__init__()
        self._X = X_WC.GetAsMatrix4()
        self._frames = self.DeclareAbstractInputPort("body_frames",
                                                     AbstractValue.Make(empty_body_frame()))
        self.DeclareVectorOutputPort("hand_raw_W", BasicVector(3), self._calc)

    def _calc(self, context, output) -> None:
        f = self._frames.Eval(context)
        j = int(JointType.HandRight)
        if not f.bodies or f.bodies[0].tracking[j] == 0:
            output.SetFromVector(np.full(3, np.nan))
            return
        p_C = f.bodies[0].positions[j]
        output.SetFromVector(self._X[:3, :3] @ p_C + self._X[:3, 3])


class BodyJointProbe(LeafSystem):
    """One joint of a world-frame Body (the simulated operator's ground truth) [m]."""

    def __init__(self, joint: JointType):
        super().__init__()
        from drake_fold.kinect_bodies import NUM_JOINTS, Body

        self._j = int(joint)
        model = Body(body_id=0, positions=np.zeros((NUM_JOINTS, 3)), tracking=np.zeros(NUM_JOINTS))
        self._body = self.DeclareAbstractInputPort("body_W", AbstractValue.Make(model))
        self.DeclareVectorOutputPort("position_W", BasicVector(3), self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector(self._body.Eval(context).positions[self._j])


@dataclasses.dataclass
class RunResult:
    """What a run produced (arrays by log name; events; timing)."""

    scenario: Scenario
    preset: ControllerPreset
    logs: dict[str, np.ndarray]
    task_events: list[dict]
    safety_events: list[dict]
    final_phase: int
    sim_time: float
    wall_time: float
    tick_s: np.ndarray
    replay_html: str | None
    fold_labels: dict[int, dict[str, str | None]] = dataclasses.field(default_factory=dict)
    interrupted: bool = False
    #: With ``branch_before``: the state to start branch runs from (None otherwise).
    branch: Branch | None = None


def _status_text(phase: int, fold: int, why: str = "", rate: float = math.nan) -> str:
    """The run's state for the progress display: fold, phase, achieved rate, why it stopped."""
    name = Phase(phase).name if phase in Phase._value2member_map_ else str(phase)
    note = f"  ({why[:90]}{'…' if len(why) > 90 else ''})" if why else ""
    speed = f"  {rate:4.2f}x real time" if math.isfinite(rate) else ""
    return f"fold {fold + 1}  {name:<15s}{speed}{note}"


def _progress_line(t: float, limit: float, phase: int, fold: int, wall: float,
                   why: str = "", rate: float = math.nan) -> str:
    """One progress line for a log (not a terminal: no bar, a line every 5 s)."""
    return f"t={t:5.1f}s of {limit:.0f} s  wall {wall:6.1f}s  " + _status_text(phase, fold, why,
                                                                               rate)


#: Below this achieved rate [-] over a progress interval, a ``realtime`` run warns (once)...
REALTIME_WARN_RATE = 0.95
#: ...when it has also fallen this far behind the wall clock since its first progress line
#: [s]: a paced run catches up after a one-off stall (the reach check at Decide), so only a
#: lag that keeps growing means it cannot keep real time.
REALTIME_WARN_LAG = 1.0


def _time_controller_ticks(parts: ControllerParts, samples: list) -> np.ndarray:
    """Wall time [s] of one controller period from each sampled (time, context, inputs).

    Each sample's copy runs one untimed period first, then the timed one, so the figure is a
    period of a running loop (whose previous period just ran), not the one-off cost of a new
    Simulator's first step with every cache empty. Inputs hold their sampled values.
    """
    diagram = parts.diagram
    h = parts.diff_ik.period
    out = []
    for t, ctx, inputs in samples:
        sim = Simulator(diagram, ctx)
        _fix_inputs(diagram, ctx, inputs)
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
        sim.AdvanceTo(t + 0.5 * h)  # the warm-up period (untimed)
        _fix_inputs(diagram, ctx, inputs)
        w0 = time.perf_counter()
        sim.AdvanceTo(t + 1.5 * h)
        out.append(time.perf_counter() - w0)
    return np.asarray(out)


def _fix_inputs(diagram, ctx, inputs: dict) -> None:
    for name, value in inputs.items():
        port = diagram.GetInputPort(name)
        if name == ports.KINECT_BODY_FRAMES:
            port.FixValue(ctx, AbstractValue.Make(value))
        else:
            port.FixValue(ctx, value)


def run_simulation(scenario: Scenario, preset: ControllerPreset | None = None, *,
                   meshcat: Meshcat | None = None, realtime: bool = False,
                   progress: bool = True, record: bool = True,
                   interpose: Callable | None = None,
                   extend: Callable | None = None,
                   stop: Callable[[], bool] | None = None,
                   stop_after_folds: int | None = None,
                   start: Branch | None = None,
                   branch_before: Callable[[Diagram, Context], bool] | None = None
                   ) -> RunResult:
    """Run the simulated cell until the task is Done/Aborted or ``scenario.duration_limit``.

    Args:
        scenario: the cell and its operator.
        preset: controller variant (default: the Scenario's ``controller``).
        meshcat: a Meshcat to show the live scene in (one is made when ``record`` is set).
        realtime: pace the simulation at wall-clock speed.
        progress: print a progress bar on stderr.
        record: record the Meshcat scene for ``replay.html``.
        interpose: optional ``fn(builder, station) -> ports``: systems put between the station
            and the controller (fault injection). ``ports`` offers ``GetOutputPort(name)`` and
            ``GetInputPort(name)`` with the station's names; the controller connects to it.
        extend: optional ``fn(builder, station, parts)`` called before Build (extra loggers).
        stop: optional ``fn() -> bool`` polled at every simulator step (a Simulator monitor):
            when it returns True the run ends at that step, with ``interrupted`` set and every
            log up to that time (the per-tick timing is then skipped).
        stop_after_folds: end the run 1 s after this many folds are done (as after Done or
            Abort), not at the end of the task; None: run the whole task.
        start: continue from a trunk run's :class:`~drake_fold.branching.Branch` (same cell;
            see :mod:`drake_fold.branching`) instead of from t = 0.
        branch_before: optional ``fn(diagram, root_context) -> bool`` checked every 0.5 s:
            the run stops at the first check that returns True and ``RunResult.branch`` is
            the state at the check before it (a trunk for branch runs; None if it never
            returned True).
    """
    preset = preset or load_preset(scenario.controller)
    scenario = effective_scenario(scenario, preset)
    if record and meshcat is None:
        meshcat = Meshcat()
    from drake_fold.station.sim_station import make_sim_station

    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_sim_station(scenario, meshcat,
                                                                 meshcat_recording=record))
    station_ports = interpose(builder, station) if interpose is not None else station
    parts = add_controller(builder, station_ports, scenario, preset)
    ctrl = parts.diagram
    plan_vec = builder.AddNamedSystem("log.fold_plan", FoldPlanVector())
    builder.Connect(ctrl.GetOutputPort(ports.DIAG_FOLD_PLAN), plan_vec.get_input_port())
    raw = builder.AddNamedSystem("log.raw_hand", RawHandProbe(kinect_pose(scenario)))
    builder.Connect(station.GetOutputPort(ports.KINECT_BODY_FRAMES), raw.get_input_port())
    truth_hand = builder.AddNamedSystem("log.true_hand_joint", BodyJointProbe(JointType.HandRight))
    builder.Connect(station.GetOutputPort(ports.TRUTH_OPERATOR_BODY), truth_hand.get_input_port())
    if meshcat is not None:
        from drake_fold.viz import FoldPlanMarker

        marker = builder.AddNamedSystem("viz.fold_plan", FoldPlanMarker(meshcat))
        builder.Connect(plan_vec.get_output_port(), marker.get_input_port())
        from drake_fold.viz import PredictedHandMarker

        m = preset.mpc
        path = builder.AddNamedSystem("viz.predicted_hand", PredictedHandMarker(
            meshcat, m.horizon * m.step, m.latency_compensation, m.max_extrapolation))
        for name, port in (("hand_W", ports.DIAG_HAND_POSITION_W),
                           ("hand_velocity_W", ports.DIAG_HAND_VELOCITY_W), ("phase", ports.DIAG_PHASE)):
            builder.Connect(ctrl.GetOutputPort(port), path.GetInputPort(name))
    if extend is not None:
        extend(builder, station, parts)

    sources = {
        "ee_W": station.GetOutputPort(ports.TRUTH_EE_W),
        "hand_true_W": station.GetOutputPort(ports.TRUTH_HAND_W),
        "hand_closed_true": station.GetOutputPort(ports.TRUTH_HAND_CLOSED),
        "operator": station.GetOutputPort(ports.TRUTH_OPERATOR),
        "corners_true_W": station.GetOutputPort(ports.TRUTH_CLOTH_CORNERS),
        "grasp_held": station.GetOutputPort(ports.TRUTH_GRASP_HELD),
        "attachment_forces": station.GetOutputPort(ports.TRUTH_ATTACHMENT_FORCES),
        "fabric_summary": station.GetOutputPort(ports.TRUTH_FABRIC_SUMMARY),
        "q": station.GetOutputPort(ports.LWR_POSITION_MEASURED),
        "v": station.GetOutputPort(ports.LWR_VELOCITY_ESTIMATED),
        "wrench_S": station.GetOutputPort(ports.FT_WRENCH_MEASURED),
        "gripper": station.GetOutputPort(ports.GRIPPER_STATE),
        "gripper_contact": station.GetOutputPort(ports.GRIPPER_CONTACT),
        "hand_raw_W": raw.get_output_port(),
        "hand_joint_true_W": truth_hand.get_output_port(),
        "hand_est_W": ctrl.GetOutputPort(ports.DIAG_HAND_POSITION_W),
        "hand_tracking_lost": ctrl.GetOutputPort(ports.DIAG_HAND_TRACKING_LOST),
        "hand_state": ctrl.GetOutputPort(ports.DIAG_HAND_STATE),
        "force_W": ctrl.GetOutputPort(ports.DIAG_FORCE_W),
        "phase": ctrl.GetOutputPort(ports.DIAG_PHASE),
        "fold_index": ctrl.GetOutputPort(ports.DIAG_FOLD_INDEX),
        "control_mode": ctrl.GetOutputPort(ports.DIAG_CONTROL_MODE),
        "ee_target_W": ctrl.GetOutputPort(ports.DIAG_EE_TARGET_W),
        "q_cmd": ctrl.GetOutputPort(ports.LWR_POSITION),
        "safety_status": ctrl.GetOutputPort(ports.DIAG_SAFETY_STATUS),
        "mpc_status": ctrl.GetOutputPort(ports.DIAG_MPC_STATUS),
        "plan": plan_vec.get_output_port(),
    }
    loggers = {name: LogVectorOutput(port, builder, LOG_PERIOD) for name, port in sources.items()}
    loggers["particles"] = LogVectorOutput(station.GetOutputPort(ports.TRUTH_CLOTH_PARTICLES), builder,
                                           PARTICLE_LOG_PERIOD)
    for name, logger in loggers.items():  # named, so that a branch run finds its trunk's
        logger.set_name(f"logger.{name}")
    diagram = builder.Build()
    diagram.set_name("drake_fold_cell")

    sim = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, sim)
    if realtime:
        sim.set_target_realtime_rate(1.0)
    if stop is not None:
        def monitor(context):
            if stop():
                return EventStatus.ReachedTermination(diagram, "interrupted")
            return EventStatus.Succeeded()

        sim.set_monitor(monitor)
    interrupted = False
    root = sim.get_mutable_context()
    task_ctx = parts.task.GetMyContextFromRoot(root)
    ctrl_ctx = parts.diagram.GetMyContextFromRoot(root)
    if start is not None:
        branching.start_from(start, diagram, root)
        sim.Initialize(InitializeParams(suppress_initialization_events=True))
    else:
        sim.Initialize()
    if meshcat is not None:
        # Look at the table from the operator's left, over the robot's shoulder.
        meshcat.SetCameraPose(CAMERA_IN_WORLD, CAMERA_TARGET)
    if meshcat is not None and record:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    limit = scenario.duration_limit
    chunk = 0.5
    wall0 = time.perf_counter()
    samples, next_sample = [], 1.0
    sample_every = max(limit / TICK_SAMPLES, 0.25)
    phase = int(Phase.Setup)
    done_at = None
    labels: dict[int, dict[str, str | None]] = dict(start.fold_labels) if start else {}
    branch, branched = None, False
    if branch_before is not None:
        branch = branching.take(diagram, root, loggers, labels)
    tty = sys.stderr.isatty()
    bar, shown_rate = None, math.nan
    if progress and tty:
        from tqdm import tqdm

        bar = tqdm(total=limit, unit="s", file=sys.stderr, dynamic_ncols=True, leave=True,
                   bar_format="{l_bar}{bar}| t={n:.1f}/{total:.0f} s [{elapsed}]{postfix}")
    next_line = 0.0
    rate_mark = (0.0, 0.0)  # (sim time, wall time) where the achieved rate is measured from
    pace_origin = None  # (sim time, wall time) of the first progress line: the lag's origin
    warned = False
    while root.get_time() < limit - 1e-9:
        sim.AdvanceTo(min(limit, root.get_time() + chunk))
        phase = int(parts.task.GetOutputPort("phase").Eval(task_ctx)[0])
        fold = int(parts.task.GetOutputPort("fold_index").Eval(task_ctx)[0])
        plan = parts.task.GetOutputPort("fold_plan").Eval(task_ctx)
        if plan is not None and int(Phase.Decide) <= phase <= int(Phase.Release):
            labels[fold] = {"human_corner": plan.human_corner_label,
                            "robot_start_corner": plan.robot_start_label,
                            "robot_end_corner": plan.robot_end_label,
                            "human_end_corner": plan.human_end_label}
        t = root.get_time()
        if stop is not None and stop():
            interrupted = True
            break
        if branch_before is not None:
            if branch_before(diagram, root):
                branched = True
                break
            branch = branching.take(diagram, root, loggers, labels)
        if t >= next_sample and len(samples) < TICK_SAMPLES:
            inputs = {n: parts.diagram.GetInputPort(n).Eval(ctrl_ctx) for n in CONTROLLER_INPUTS}
            copy = parts.diagram.CreateDefaultContext()
            copy.SetTimeStateAndParametersFrom(ctrl_ctx)
            samples.append((t, copy, inputs))
            next_sample = t + sample_every
        if progress and (tty or t >= next_line):
            why = ""
            if phase in (int(Phase.Hold), int(Phase.Abort)):  # say why the robot stopped
                events = parts.task.GetOutputPort("events").Eval(task_ctx)
                why = events[-1].reason if events else ""
            wall_now = time.perf_counter() - wall0
            rate = math.nan
            if pace_origin is None:
                pace_origin = (t, wall_now)
            if wall_now - rate_mark[1] > 0.5:  # the achieved rate since the last mark
                rate = (t - rate_mark[0]) / (wall_now - rate_mark[1])
                lag = (wall_now - pace_origin[1]) - (t - pace_origin[0])
                if (realtime and not warned and rate < REALTIME_WARN_RATE
                        and lag > REALTIME_WARN_LAG):
                    warn = ("drake-fold: warning: the simulation cannot keep real time here "
                            f"({rate:.2f}x from t = {rate_mark[0]:.1f} s, {lag:.1f} s behind "
                            "the wall clock); the live view runs slower than the cell would")
                    if bar is not None:
                        bar.write(warn, file=sys.stderr)
                    else:
                        print(warn, file=sys.stderr, flush=True)
                    warned = True
                rate_mark = (t, wall_now)
            if math.isfinite(rate):
                shown_rate = rate
            if bar is not None:  # a terminal: tqdm's bar, redrawn in place
                bar.update(t - bar.n)
                bar.set_postfix_str(_status_text(phase, fold, why, shown_rate), refresh=True)
            else:  # a log file: a line every 5 s
                print(_progress_line(t, limit, phase, fold, wall_now, why, rate),
                      file=sys.stderr, flush=True)
            next_line = t + 5.0
        folds_done = stop_after_folds is not None and fold >= stop_after_folds
        if (phase in (int(Phase.Done), int(Phase.Abort)) or folds_done) and done_at is None:
            done_at = t
        if done_at is not None and t >= done_at + 1.0:
            break
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    replay = None
    if meshcat is not None and record:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        replay = meshcat.StaticHtml()

    logs = {}
    for name, logger in loggers.items():
        log = logger.FindLog(root)
        times, data = log.sample_times().copy(), log.data().T.copy()
        if start is not None:
            times, data = branching.join_logs(start, name, times, data)
        logs[name] = data
        if name == "ee_W":
            logs["t"] = times
        if name == "particles":
            logs["particles_t"] = times
    task_events = [{"t": float(e.t), "from": Phase(e.phase_from).name, "to": Phase(e.phase_to).name,
                    "reason": e.reason}
                   for e in parts.task.GetOutputPort("events").Eval(task_ctx)]
    safety_ctx = parts.safety.GetMyContextFromRoot(root)
    safety_events = [{"t": float(t), "cause": c, "detail": d}
                     for t, c, d in parts.safety.GetOutputPort("events").Eval(safety_ctx)]
    ticks = np.zeros(0) if interrupted else _time_controller_ticks(parts, samples)
    return RunResult(scenario=scenario, preset=preset, logs=logs, task_events=task_events,
                     safety_events=safety_events, final_phase=phase, sim_time=root.get_time(),
                     wall_time=wall, tick_s=ticks, replay_html=replay, fold_labels=labels,
                     interrupted=interrupted, branch=branch if branched else None)


def effective_scenario(scenario: Scenario, preset: ControllerPreset) -> Scenario:
    """The Scenario a run with ``preset`` simulates (its control period is the preset's)."""
    return dataclasses.replace(scenario, control_period=preset.period)
