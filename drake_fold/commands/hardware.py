"""``drake-fold hardware check|run|selftest``: the real cell (or its emulators) over LCM."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("hardware", help="check, run or selftest the hardware station")
    sub = p.add_subparsers(dest="hardware_command", metavar="ACTION", required=True)
    c = sub.add_parser("check", help="reach each enabled device; report its rate and latency")
    c.add_argument("--config", required=True, help="hardware YAML (see hw/*.yaml)")
    c.add_argument("--seconds", type=float, default=3.0, help="how long to listen per device")
    c.set_defaults(handler=run_check)
    r = sub.add_parser("run", help="run the controller diagram in real time on the cell; "
                       "start the drivers first (drake-fold driver NAME --config FILE)")
    r.add_argument("--config", required=True, help="hardware YAML (see hw/*.yaml)")
    r.add_argument("--scenario", default="two_folds", help="scenario name or YAML path")
    r.add_argument("--controller", default="full", choices=("full", "sway"),
                   help="full = drake_fold.control.diagram.add_controller; sway = link exercise")
    r.add_argument("--duration", type=float, default=None, help="[s] (default: the scenario's)")
    r.add_argument("--realtime", action="store_true",
                   help="pin the control loop to one CPU under SCHED_FIFO priority 50 (needs "
                        "root or an rtprio limit; keep the drivers on other CPUs: a FIFO loop "
                        "that overruns starves ordinary processes on its CPU)")
    r.set_defaults(handler=run_run)
    s = sub.add_parser("selftest", help="start emulators and drivers, run the controller "
                       "against them over LCM, write DIR/selftest.json")
    s.add_argument("--duration", type=float, default=20.0, help="total over both phases [s]")
    s.add_argument("--out", type=Path, default=Path("selftest_out"), help="output folder")
    s.add_argument("--controller", default="full", choices=("full", "sway"),
                   help="full = the task controller (add_controller); sway = link exercise")
    s.add_argument("--recording", type=Path, default=None, help="Kinect playback file")
    s.set_defaults(handler=run_selftest)


def controller_fn(name: str, scenario):
    """The ControllerFn for ``name``: 'sway' (link exercise) or 'full' (the task controller,
    :func:`drake_fold.control.diagram.add_controller` with the scenario's preset)."""
    from drake_fold.drivers.selftest import add_sway_controller

    if name == "sway":
        return add_sway_controller
    try:
        from drake_fold.control.diagram import add_controller
        from drake_fold.control.presets import load_preset
    except ImportError as e:
        raise SystemExit(
            f"the task controller is not available ({e}); use --controller sway") from None
    preset = load_preset(scenario.controller)
    return lambda builder, station, sc: add_controller(builder, station, sc, preset)


def run_check(args: argparse.Namespace) -> int:
    import lcm

    from drake_fold.config.hardware import load_hardware_config
    from drake_fold.drivers.registry import make_driver

    hw = load_hardware_config(args.config)
    results = {}
    for name in ("kuka", "ati", "reflex", "kinect"):
        if not getattr(hw, name).enabled:
            continue
        # memq: the check talks to the device only; nothing is commanded, so the arm holds.
        driver = make_driver(name, hw, lcm.LCM("memq://"), log=lambda line: None)
        stop = threading.Event()
        thread = threading.Thread(target=driver.run, args=(stop,), daemon=True)
        thread.start()
        stop.wait(args.seconds)
        stop.set()
        thread.join(max(2.0, hw.kuka.io_timeout * 3))
        results[name] = driver.stats.summary()
        ok = driver.stats.total_exchanges > 1
        print(f"{name:7s} {'OK  ' if ok else 'FAIL'} {results[name]['rate_hz']:8.1f} Hz  "
              f"{driver.stats.message}")
    print(json.dumps(results, indent=2))
    return 0 if all(r["exchanges"] > 1 for r in results.values()) else 1


def run_run(args: argparse.Namespace) -> int:
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_fold.config.hardware import load_hardware_config
    from drake_fold.realtime import DEFAULT_PRIORITY, RealtimeThread, SlackCollector
    from drake_fold.scenario import load_scenario
    from drake_fold.station.hardware_station import make_hardware_station

    hw = load_hardware_config(args.config)
    scenario = load_scenario(args.scenario)
    add_controller = controller_fn(args.controller, scenario)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_hardware_station(
        scenario, hw, DrakeLcm(hw.lcm_url)))
    add_controller(builder, station, scenario)
    sim = Simulator(builder.Build())
    sim.set_target_realtime_rate(1.0)
    print(f"waiting up to {hw.status_wait:g} s for the arm status on {hw.channels.lwr_status}",
          file=sys.stderr)
    sim.Initialize()
    sim.ResetStatistics()
    # Everything built so far lives as long as the run: frozen out of the collector, so no
    # full collection (~40 ms on the bench machine, ten 250 Hz ticks) stalls the loop; and
    # the collector runs after each step, in its slack, not inside a control period.
    collector = SlackCollector()
    sim.set_monitor(collector.monitor)
    duration = args.duration or scenario.duration_limit
    rt = RealtimeThread(DEFAULT_PRIORITY if args.realtime else 0,
                        None if args.realtime else -1)
    try:
        with collector, rt:
            s = rt.scheduling
            print(f"control loop: {s.policy}" + (f" {s.priority}" if s.priority else "")
                  + (f" on CPU {s.cpu}" if s.cpu is not None else "")
                  + (f" ({s.detail})" if s.detail else ""), file=sys.stderr)
            sim.AdvanceTo(duration)
    except KeyboardInterrupt:
        print("interrupted: the drivers hold the arm once commands stop", file=sys.stderr)
    print(f"ran {sim.get_context().get_time():.2f} s at real-time rate "
          f"{sim.get_actual_realtime_rate():.3f}")
    return 0


def run_selftest(args: argparse.Namespace) -> int:
    from drake_fold.drivers.selftest import run_selftest as selftest
    from drake_fold.scenario import load_scenario

    scenario = load_scenario()
    result = selftest(args.duration, args.out, controller_fn(args.controller, scenario),
                      scenario, args.recording)
    for name, figures in result["links"].items():
        print(f"{name:32s} {figures['mean_rate_hz'] or 0:8.1f} Hz  latency p50/p99 "
              f"{figures['run_latency_p50_ms']}/{figures['run_latency_p99_ms']} ms  "
              f"faults {figures['faults']}")
    for name, ok in result["checks"].items():
        print(f"{'PASS' if ok else 'FAIL'} {name}")
    print(f"wrote {args.out / 'selftest.json'}")
    return 0 if result["passed"] else 1
