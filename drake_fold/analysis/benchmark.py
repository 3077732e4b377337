"""Controller timing on this machine (`drake-fold bench`).

Times, with the real cores and ``time.perf_counter``:

* ``diff_ik_ms`` — one :meth:`DiffIkCore.step` (kinematics + QP) while tracking a moving target;
* ``mpc_ms`` — one :meth:`MpcFollowerCore.step` (admittance + prediction + the osqp MPC) while
  following a hand that carries a corner across the cloth;
* ``controller_tick_ms`` — one control period of the controller Diagram itself (see
  :func:`bench_diagram_tick`): Kalman update, task manager, follower/MPC, diff-IK QP, safety,
  with the Drake event dispatch, port evaluation and Context copies they cost;
  ``controller_tick_unpreempted_ms`` the same over the periods in which the OS did not
  preempt the thread (no involuntary context switch), ``controller_tick_preempted`` the share
  of periods it did: on a shared host another process's time slice (4 ms here) lands in a
  period now and then, which the first figure includes and the second shows without;
* ``core_chain_tick_ms`` — the same chain of pure cores without Drake: HandTrackerCore (a
  Kinect body frame every 1/30 s, as the sensor delivers them, so p99 includes frame ticks) →
  WrenchFilterCore → the decision's ``task_step`` → MPC follower → diff-IK → SafetyCore. Parts
  whose modules are missing are skipped and listed under ``tick_parts_missing``.

* ``host_reference_ms`` — a fixed workload that depends on nothing in this project
  (:func:`host_reference`), timed every :data:`REFERENCE_EVERY` periods of the Diagram's loop:
  how fast the host runs during the bench (a shared host's speed drifts by up to 2×).

Each as ``{"p50", "p99", "max"}`` in ms, written to ``DIR/bench.json``. Every timed loop runs
as ``drake-fold hardware run`` runs its loop (with ``--realtime``, as ``hardware run --realtime``
does: pinned to one CPU under SCHED_FIFO, :class:`drake_fold.realtime.RealtimeThread`;
``scheduling`` in ``bench.json`` says what the OS granted), with
:class:`drake_fold.realtime.SlackCollector`:
the start-up heap collected and frozen, so a full collection of it (~40 ms here) is never
timed as a tick; automatic garbage collection off, the young generation collected between
the ticks, outside the timed part.
"""

from __future__ import annotations

import json
import math
import os
import platform
import resource
import time
import types
from pathlib import Path

import numpy as np

from drake_fold.control.diff_ik_core import DiffIkCore, grasp_kinematics
from drake_fold.control.mpc import MpcFollowerCore
from drake_fold.control.mpc_core import FollowerState, yaw_quaternion
from drake_fold.control.presets import load_preset
from drake_fold.control.safety_core import SafetyCore, SafetyInputs
from drake_fold.realtime import DEFAULT_PRIORITY, RealtimeThread, SlackCollector

Q_START = np.deg2rad([0.0, -30.0, 0.0, 70.0, 0.0, -80.0, 0.0])

#: Idle time after each timed period while the loops run under SCHED_FIFO [s] (≥ 5 % of a
#: period, kept short so that little else runs on the CPU in between). The real loop
#: sleeps most of each 4 ms period; back to back, a real-time thread would use the whole CPU
#: and Linux's real-time throttling (``sched_rt_runtime_us``, 95 % per second) would stop it for
#: ~50 ms each second, inside whichever period is running then.
REST_UNDER_FIFO = 0.1e-3
_rest_s = 0.0


def _rest() -> None:
    """Between two timed periods: the idle time the real-time loop has (see REST_UNDER_FIFO)."""
    if _rest_s > 0.0:
        time.sleep(_rest_s)


def involuntary_switches() -> int:
    """Involuntary context switches of this thread so far (preemptions by the OS)."""
    who = getattr(resource, "RUSAGE_THREAD", resource.RUSAGE_SELF)
    return resource.getrusage(who).ru_nivcsw


def stats_ms(samples: list[float]) -> dict[str, float]:
    """p50 / p99 / max of durations in seconds, in milliseconds."""
    a = np.asarray(samples) * 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(np.max(a))}


def demo_plan():
    """A fold plan for the default cloth: the person holds (0.785, 0.25), the robot (0.485, 0.25)."""
    return types.SimpleNamespace(
        human_corner=np.array([0.785, 0.25, 0.2]), robot_start=np.array([0.485, 0.25, 0.2]),
        robot_end=np.array([0.485, -0.25, 0.2]), human_end=np.array([0.785, -0.25, 0.2]),
        held_edge_length=0.3, fold_axis=np.array([0.0, -1.0, 0.0]))


def hand_motion(t: float) -> tuple[np.ndarray, np.ndarray]:
    """The operator's hand: lifts and carries the corner along −y at 0.15 m/s, back and forth."""
    phase = (t % 6.0) / 6.0
    s = np.sin(2 * np.pi * phase)
    p = np.array([0.785, 0.25 - 0.22 * (1 - np.cos(2 * np.pi * phase)), 0.25 + 0.05 * s])
    v = np.array([0.0, -0.22 * 2 * np.pi / 6.0 * np.sin(2 * np.pi * phase),
                  0.05 * 2 * np.pi / 6.0 * np.cos(2 * np.pi * phase)])
    return p, v


def bench_diff_ik(preset, ticks: int) -> list[float]:
    core = DiffIkCore(preset.diff_ik, preset.period)
    q, v = Q_START.copy(), np.zeros(7)
    _, p0, _ = grasp_kinematics(q)
    out = []
    with SlackCollector() as collector:
        for i in range(ticks):
            t = i * preset.period
            target = np.r_[p0 + 0.05 * np.array([np.sin(t), np.sin(0.7 * t),
                                                 0.5 * np.sin(1.3 * t)]),
                           yaw_quaternion(np.pi + 0.2 * np.sin(0.5 * t))]
            t0 = time.perf_counter()
            q, v, _ = core.step(q, v, target, np.zeros(6))
            out.append(time.perf_counter() - t0)
            collector.after_step()
            _rest()
    return out


def bench_mpc(preset, ticks: int) -> list[float]:
    core = MpcFollowerCore(preset, preset.period)
    st, plan, out = FollowerState(), demo_plan(), []
    with SlackCollector() as collector:
        for i in range(ticks):
            hp, hv = hand_motion(i * preset.period)
            ee = st.p if st.started else np.array([0.485, 0.25, 0.22])
            t0 = time.perf_counter()
            st = core.step(st, hp, hv, plan, ee, np.array([0.0, 1.5, 0.0]))
            out.append(time.perf_counter() - t0)
            collector.after_step()
            _rest()
    return out


def _optional_parts(preset):
    """Estimator and decision cores if their modules exist: (callables, missing names)."""
    parts, missing = {}, []
    try:
        from drake_fold.config.estimation import tracker_preset
        from drake_fold.estimation.hand_tracker_core import HandTrackerCore
        from drake_fold.kinect_bodies import Body, BodyFrame, JointType, TrackingState

        tracker = HandTrackerCore(tracker_preset(preset.tracker))
        rng = np.random.default_rng(0)

        def estimator(t, hand_W):
            pos = np.tile([0.0, 0.0, 1.2], (25, 1)) + rng.normal(0, 0.003, (25, 3))
            pos[JointType.HandRight] = [hand_W[1], -hand_W[0] + 1.5, 1.5 - hand_W[2]]
            body = Body(1, pos, np.full(25, int(TrackingState.Tracked)))
            tracker.process(BodyFrame(t, [body]))
            return tracker.estimate()

        parts["estimator"] = estimator
    except (ImportError, AttributeError, TypeError) as e:
        missing.append(f"estimator ({e})")
    try:
        from drake_fold.config.estimation import WrenchFilterConfig
        from drake_fold.estimation.wrench_filter import WrenchFilterCore

        wf = WrenchFilterCore(WrenchFilterConfig())
        parts["wrench_filter"] = lambda t, q: wf.step(t, np.r_[0, 0, 10.0, 0, 0, 0], q)
    except (ImportError, AttributeError, TypeError) as e:
        missing.append(f"wrench_filter ({e})")
    try:
        from drake_fold.config.task import TaskConfig
        from drake_fold.decision.corners import camera_pose_from_rpy
        from drake_fold.decision.phases import TaskInputs
        from drake_fold.decision.task_core import task_step
        from drake_fold.decision.task_state import TaskState

        cfg, X_WC = TaskConfig(), camera_pose_from_rpy([0.635, 0.0, 1.5], [180.0, 0.0, 90.0])
        corners = np.array([[0.485, 0.25, 0.2], [0.785, 0.25, 0.2], [0.785, -0.25, 0.2],
                            [0.485, -0.25, 0.2]])
        box = {"s": TaskState()}

        def decision(t, hand_W, ee):
            u = TaskInputs.from_vectors(t, corners, hand_W, np.array([0.05, 0, 0]), 3, 0.0,
                                        ee, np.zeros(3), 0.0, np.zeros(5), 0)
            box["s"] = task_step(box["s"], u, preset.period, cfg, X_WC)

        parts["decision"] = decision
    except (ImportError, AttributeError, TypeError) as e:
        missing.append(f"decision ({e})")
    return parts, missing


def bench_tick(preset, ticks: int) -> tuple[list[float], list[str], list[str]]:
    h = preset.period
    parts, missing = _optional_parts(preset)
    mpc = MpcFollowerCore(preset, h)
    ik = DiffIkCore(preset.diff_ik, h)
    safety = SafetyCore(preset.safety, h)
    fst, plan = FollowerState(), demo_plan()
    q, v = Q_START.copy(), np.zeros(7)
    sst = safety.start(q)
    out = []
    with SlackCollector() as collector:
        for i in range(ticks):
            t = 1.0 + i * h
            hand_true, hv_true = hand_motion(i * h)
            t0 = time.perf_counter()
            hp, hv = hand_true, hv_true
            if "estimator" in parts and i % max(1, round(1.0 / (30.0 * h))) == 0:
                est = parts["estimator"](t, hand_true)
                hp = getattr(est, "position_W", hp) if est is not None else hp
            if "wrench_filter" in parts:
                parts["wrench_filter"](t, q)
            R, ee, _ = grasp_kinematics(q)
            if "decision" in parts:
                parts["decision"](t, hp, ee)
            fst = mpc.step(fst, hand_true, hv, plan, ee, np.array([0.0, 1.5, 0.0]))
            q_cmd, v, _ = ik.step(q, v, fst.target, fst.twist)
            sst = safety.step(sst, t, SafetyInputs(q_cmd, q, v, np.zeros(6), np.zeros(3), t, t,
                                                   0.0, 5.0))
            q = sst.q_out
            out.append(time.perf_counter() - t0)
            collector.after_step()
            _rest()
    return out, sorted(parts), missing


#: The host reference's fixed inputs (seeded; never changed).
_REF_RNG = np.random.default_rng(1234)
_REF_M, _REF_V = _REF_RNG.normal(size=(6, 7)), _REF_RNG.normal(size=7)
_REF_BIG = _REF_RNG.normal(size=1 << 18)  # 2 MB: beyond the private caches, as a Diagram is
#: A host-reference sample every this many timed periods (outside their timing).
REFERENCE_EVERY = 50


def host_reference() -> float:
    """Wall time [s] of a fixed workload like a control period's: one pass over 2 MB (a
    Diagram's working set is beyond the private caches too), then small NumPy products and
    bounds, Python float arithmetic, list conversions (~0.2 ms on a fast host).

    It depends on nothing in this project, so its time says how fast the host runs right now:
    on a shared machine the same code's periods differ by up to 2× between minutes, and
    ``controller_tick_ms`` over ``host_reference_ms`` stays comparable between runs.
    """
    t0 = time.perf_counter()
    acc = float(_REF_BIG[::8].sum()) * 1e-9  # one pass over every cache line of 2 MB
    for _ in range(40):
        b = _REF_M @ _REF_V
        c = np.minimum(np.maximum(b, -1.0), 1.0)
        acc += math.sqrt(float(c.dot(c))) + sum(_REF_V.tolist()) * 1e-3
    if not math.isfinite(acc):  # keeps the loop from being optimised into nothing
        raise ArithmeticError("host reference is not finite")
    return time.perf_counter() - t0


def bench_diagram_tick(preset, ticks: int, scenario_name: str = "two_folds"
                       ) -> tuple[list[float], dict]:
    """Wall time [s] of each control period of the controller Diagram, mid-fold.

    Returns:
        ``(durations [s], info)``; ``info["preempted"]`` flags the periods with an involuntary
        context switch.

    The Diagram is :func:`drake_fold.control.diagram.make_controller`'s (the one the simulation and
    the hardware station run); :mod:`drake_fold.analysis.bench_rig` feeds it a kinematic arm,
    30 Hz Kinect frames of a hand carrying the corner, and F/T samples. One sample is one
    ``Simulator.AdvanceTo`` over a period: every event due in it (the 250 Hz chain, and the
    100 Hz task manager and 60 Hz tracker when they fall in that period).
    """
    from drake_fold.analysis import bench_rig
    from drake_fold.scenario import load_scenario

    cell = bench_rig.make_bench_rig(load_scenario(scenario_name), preset)
    out, preempted, phases, reference = [], [], set(), []
    with SlackCollector() as collector:  # as `drake-fold hardware run` does
        for i in range(ticks):
            if i % REFERENCE_EVERY == 0:
                reference.append(host_reference())
            n0 = involuntary_switches()
            t0 = time.perf_counter()
            bench_rig.advance(cell)
            out.append(time.perf_counter() - t0)
            preempted.append(involuntary_switches() > n0)
            bench_rig.follow(cell)
            phases.add(bench_rig.phase(cell))
            collector.after_step()
            _rest()
    status = cell.parts.follower.GetOutputPort("mpc_status").Eval(
        cell.parts.follower.GetMyContextFromRoot(cell.context))
    return out, {"phases": sorted(phases), "final_mpc_status": int(status[0]),
                 "preempted": preempted, "cycles_collected": collector.collected,
                 "host_reference": reference}


def run_bench(out_dir: Path, preset_name: str = "default", ticks: int = 5000,
              realtime: bool = False) -> dict:
    """Run all timings and write ``out_dir/bench.json``; returns the result.

    With ``realtime`` every timed loop runs as ``drake-fold hardware run --realtime`` runs the
    control loop: its thread pinned to one CPU under SCHED_FIFO
    (:class:`~drake_fold.realtime.RealtimeThread`), idle :data:`REST_UNDER_FIFO` after each
    period; ``bench.json``'s ``scheduling`` says what the OS granted. By default the loops run
    as ordinary time-shared threads.
    """
    global _rest_s
    preset = load_preset(preset_name)
    with RealtimeThread(DEFAULT_PRIORITY if realtime else 0, None if realtime else -1) as rt:
        _rest_s = REST_UNDER_FIFO if rt.scheduling.policy == "SCHED_FIFO" else 0.0
        try:
            result = _timings(preset, ticks)
        finally:
            _rest_s = 0.0
    result["scheduling"] = rt.scheduling.as_dict()
    result["preset"] = preset_name
    result["period_s"] = preset.period
    result["ticks"] = ticks
    result["load_average"] = list(os.getloadavg())
    result["machine"] = {"python": platform.python_version(), "processor": platform.processor(),
                         "machine": platform.machine(), "cpus": os.cpu_count()}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "bench.json").write_text(json.dumps(result, indent=2))
    return result


def _timings(preset, ticks: int) -> dict:
    result = {
        "diff_ik_ms": stats_ms(bench_diff_ik(preset, ticks)),
        "mpc_ms": stats_ms(bench_mpc(preset, ticks)),
    }
    tick, info = bench_diagram_tick(preset, ticks)
    preempted = info.pop("preempted")
    result["host_reference_ms"] = stats_ms(info.pop("host_reference"))
    result["controller_tick_ms"] = stats_ms(tick)
    calm = [dt for dt, p in zip(tick, preempted, strict=True) if not p]
    result["controller_tick_unpreempted_ms"] = stats_ms(calm) if calm else None
    result["controller_tick_preempted"] = float(np.mean(preempted))
    result["controller_tick"] = {"what": "controller Diagram, one control period", **info}
    chain, parts, missing = bench_tick(preset, ticks)
    result["core_chain_tick_ms"] = stats_ms(chain)
    result["tick_parts"] = parts + ["mpc", "diff_ik", "safety"]
    result["tick_parts_missing"] = missing
    return result
