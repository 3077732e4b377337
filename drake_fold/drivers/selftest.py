"""Hardware selftest: emulators + driver processes + the hardware station + a controller.

Two phases of ``duration / 2`` each, so both arm links are measured: (1) KukaVarProxy arm,
serial ATI, rosbridge gripper, Kinect playback; (2) FRI arm, Net F/T, rosbridge, playback.
Each phase starts the emulators (one process) and one process per driver on a private LCM
multicast port (``ttl=0``: never leaves the host), builds the hardware station and the
controller in one Diagram, runs it in real time, injects faults half-way through, and reads
the drivers' ``DRIVER_STATUS`` and the emulators' report. The result (``selftest.json``) has
per-link rate [Hz], command-to-device latency p50/p99 [ms] and fault counts.

The controller is a parameter: ``controller(builder, station, scenario)`` adds its systems
and connects them to the station's ports (see :func:`add_sway_controller`).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem

from drake_fold import ports
from drake_fold.drivers.base import LatestMessage, LcmPump
from drake_fold.drivers.lcmtypes import lcmt_df_driver_status
from drake_fold.realtime import SlackCollector
from drake_fold.scenario import Scenario, load_scenario
from drake_fold.station.hardware_station import make_hardware_station

ControllerFn = Callable[[DiagramBuilder, Diagram, Scenario], None]

#: Faults injected in each phase: (device, kind, at fraction of the phase, duration [s]).
PHASE_FAULTS = {
    "kvp": [("kvp", "timeout", 0.35, 0.6), ("ati", "garbled", 0.5, 0.3),
            ("reflex", "disconnect", 0.6, 0.5), ("kvp", "empty", 0.75, 0.3)],
    "fri": [("fri", "quality_drop", 0.35, 0.3), ("rdt", "timeout", 0.5, 0.7),
            ("fri", "garbled", 0.75, 0.2)],
}
#: Whole-run rates each link must reach [Hz]: the arm links at their cycle, the serial ATI at
#: what 38400 baud carries of ASCII records (about 85 Hz), Net F/T at 1 kHz, the Reflex at
#: its 20 Hz hand_state, the Kinect playback at 30 Hz.
MIN_RATE = {"kuka/kvp": 20.0, "kuka/fri": 500.0, "ati/serial": 50.0, "ati/netft": 500.0,
            "reflex/rosbridge": 10.0, "kinect/playback": 20.0}
#: The driver that must detect a fault injected into each emulated device.
DRIVER_OF_DEVICE = {"kvp": "kuka", "fri": "kuka", "ati": "ati", "rdt": "ati",
                    "reflex": "reflex"}
#: Largest |commanded - measured| joint error of the emulated arm outside fault windows [rad].
TRACKING_BOUND = 0.05


def sway_joints(q_ref: np.ndarray, t: float, amplitude: float, frequency: float) -> np.ndarray:
    """Joint targets [rad]: ``q_ref`` plus a sine of ``amplitude`` [rad] on every joint."""
    return q_ref + amplitude * np.sin(2 * np.pi * frequency * t) * np.ones(7)


class SwayController(LeafSystem):
    """Latches the first measured joints, then sways about them (link exercise, not a task).

    Discrete state: ``[latched, q_ref(7)]``, updated every ``period``.
    """

    def __init__(self, period: float, amplitude: float = 0.05, frequency: float = 0.25):
        super().__init__()
        self._amplitude, self._frequency = amplitude, frequency
        self.q_input = self.DeclareVectorInputPort("q_measured", 7)
        self._state = self.DeclareDiscreteState(8)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch)
        self.DeclareVectorOutputPort("q_command", BasicVector(7), self._output)

    def _latch(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value()
        if x[0] < 0.5:
            discrete_state.get_mutable_vector(self._state).SetFromVector(
                np.concatenate([[1.0], self.q_input.Eval(context)]))

    def _output(self, context, output) -> None:
        x = context.get_discrete_state(self._state).get_value()
        q_ref = x[1:] if x[0] > 0.5 else self.q_input.Eval(context)
        output.SetFromVector(sway_joints(q_ref, context.get_time(), self._amplitude,
                                         self._frequency) if x[0] > 0.5 else q_ref)


def add_sway_controller(builder: DiagramBuilder, station: Diagram, scenario: Scenario) -> None:
    """A :data:`ControllerFn`: sway the arm ±0.05 rad at 0.25 Hz, gripper at its start command."""
    from pydrake.systems.primitives import ConstantVectorSource

    ctrl = builder.AddNamedSystem("sway_controller", SwayController(scenario.control_period))
    builder.Connect(station.GetOutputPort(ports.LWR_POSITION_MEASURED), ctrl.q_input)
    builder.Connect(ctrl.get_output_port(), station.GetInputPort(ports.LWR_POSITION))
    grip = builder.AddNamedSystem("gripper_hold", ConstantVectorSource(
        np.array(scenario.gripper.initial_command, dtype=float)))
    builder.Connect(grip.get_output_port(), station.GetInputPort(ports.GRIPPER_COMMAND))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def default_recording() -> Path | None:
    """The Kinect recording the selftest plays: 150 frames of KERAAL shipped as package data
    (``drake_fold/drivers/data``, see its SOURCE.md)."""
    p = Path(__file__).resolve().parent / "data" / "G3-Kinect-CTK-P1T1-Unknown-C-0_first150.txt"
    return p if p.is_file() else None


def _phase_config(link: str, lcm_url: str, ready: dict, fri_port: int,
                  recording: Path | None) -> dict:
    cfg = {"name": f"selftest-{link}", "lcm_url": lcm_url, "status_wait": 15.0,
           "kuka": {"link": link, "host": "127.0.0.1", "kvp_port": ready.get("kvp_port", 7000),
                    "fri_bind": "127.0.0.1", "fri_port": fri_port},
           "reflex": {"host": "127.0.0.1", "port": ready["rosbridge_port"], "io_timeout": 0.5,
                      "reconnect_period": 0.3},
           "kinect": {"enabled": recording is not None, "source": "playback",
                      "recording": str(recording or "")}}
    if link == "kvp":
        cfg["ati"] = {"link": "serial", "serial_port": ready["serial_port"]}
    else:
        cfg["ati"] = {"link": "netft", "host": "127.0.0.1", "rdt_port": ready["rdt_port"],
                      "counts_per_force": 1000000.0, "counts_per_torque": 1000000.0}
    return cfg


#: Niceness asked for the emulated devices and the arm driver (a KRC is a real-time machine of
#: its own, and the FRI driver must answer every 1 ms); refused without privileges, then they
#: run at the default priority (``selftest.json`` ``priority``).
DEVICE_NICE = -10


def _raise_priority() -> None:
    with contextlib.suppress(OSError):
        os.nice(DEVICE_NICE)


def _spawn(args: list[str], log: Path, stdin=None, urgent: bool = False) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", *args], stdin=stdin, stdout=log.open("w"),
                            stderr=subprocess.STDOUT, env=env, text=True,
                            preexec_fn=_raise_priority if urgent else None)


def _niceness(pid: int) -> int | None:
    try:
        return os.getpriority(os.PRIO_PROCESS, pid)
    except OSError:
        return None


def run_phase(link: str, duration: float, out_dir: Path, scenario: Scenario,
              controller: ControllerFn, recording: Path | None, faults: bool = True) -> dict:
    """One selftest phase with arm link ``link`` ('kvp' or 'fri'); returns its figures."""
    lcm_url = f"udpm://239.255.76.67:{free_udp_port()}?ttl=0"
    fri_port = free_udp_port()
    ready_file = out_dir / f"{link}_emulators_ready.json"
    report_file = out_dir / f"{link}_emulators_report.json"
    ready_file.unlink(missing_ok=True)
    emu = _spawn(["drake_fold.drivers.emulators.serve", "--kuka", link, "--fri-port",
                  str(fri_port), "--ati", "serial" if link == "kvp" else "netft", "--reflex",
                  "--hold-period", str(0.02 if link == "kvp" else 0.002), "--ready",
                  str(ready_file), "--report", str(report_file)],
                 out_dir / f"{link}_emulators.log", stdin=subprocess.PIPE, urgent=True)
    procs: list[subprocess.Popen] = []
    try:
        deadline = time.monotonic() + 30.0
        while not ready_file.exists():
            if emu.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"emulators did not start: see {link}_emulators.log")
            time.sleep(0.05)
        time.sleep(0.05)
        cfg = _phase_config(link, lcm_url, json.loads(ready_file.read_text()), fri_port,
                            recording)
        cfg_path = out_dir / f"{link}_hardware.yaml"
        cfg_path.write_text(yaml.safe_dump(cfg))
        names = ["kuka", "ati", "reflex"] + (["kinect"] if recording is not None else [])
        procs = [_spawn(["drake_fold.drivers.registry", n, "--config", str(cfg_path)],
                        out_dir / f"{link}_driver_{n}.log", urgent=n == "kuka") for n in names]
        priority = {"emulators": _niceness(emu.pid),
                    **{n: _niceness(p.pid) for n, p in zip(names, procs, strict=True)}}
        from drake_fold.config.hardware import load_hardware_config

        hw = load_hardware_config(cfg_path)
        lc_listen = __import__("lcm").LCM(lcm_url)
        statuses: dict[str, LatestMessage] = {}
        pump = LcmPump(lc_listen)

        def on_status(_ch, data):
            m = lcmt_df_driver_status.decode(data)
            statuses.setdefault(f"{m.driver}/{m.link}", LatestMessage()).put(m, time.time())

        lc_listen.subscribe(hw.channels.driver_status, on_status)
        pump.start()

        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", make_hardware_station(
            scenario, hw, DrakeLcm(lcm_url)))
        controller(builder, station, scenario)
        diagram = builder.Build()
        sim = Simulator(diagram)
        sim.set_target_realtime_rate(1.0)
        t_init = time.monotonic()
        sim.Initialize()  # waits for the first arm status (status_wait)
        # Every driver process reports once before the phase's clock starts (a loaded host
        # takes seconds to start a Python process); a driver that never does fails the rate
        # checks.
        deadline = time.monotonic() + hw.status_wait
        while (time.monotonic() < deadline
               and not all(any(k.startswith(n + "/") for k in list(statuses)) for n in names)):
            time.sleep(0.05)
        wait_s = time.monotonic() - t_init
        sim.ResetStatistics()  # real-time pacing starts now, not before the wait
        timers = []
        if faults:
            for dev, kind, frac, dur in PHASE_FAULTS[link]:
                def inject(dev=dev, kind=kind, dur=dur):
                    if emu.poll() is None:
                        emu.stdin.write(f"inject {dev} {kind} {dur}\n")
                        emu.stdin.flush()
                timers.append(threading.Timer(frac * duration, inject))
        for t in timers:
            t.start()
        collector = SlackCollector()  # the collector in the slack, as `hardware run` does
        sim.set_monitor(collector.monitor)
        t_start = time.monotonic()
        with collector:
            sim.AdvanceTo(duration)
        wall = time.monotonic() - t_start
        for t in timers:
            t.cancel()
        exited = {n: p.poll() for n, p in zip(names, procs, strict=True) if p.poll() is not None}
        links = {}
        for key, slot in statuses.items():
            m, _, _ = slot.get()
            links[key] = {"rate_hz": round(m.rate_hz, 2), "state": int(m.state),
                          "message": m.message,
                          "latency_p50_ms": None if np.isnan(m.latency_p50_ms)
                          else round(m.latency_p50_ms, 3),
                          "latency_p99_ms": None if np.isnan(m.latency_p99_ms)
                          else round(m.latency_p99_ms, 3),
                          "faults": dict(zip(m.fault_kind, m.fault_count, strict=True))}
        pump.stop()
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                p.kill()
        if emu.poll() is None:
            emu.stdin.write("stop\n")
            emu.stdin.flush()
            try:
                emu.wait(10.0)
            except subprocess.TimeoutExpired:
                emu.kill()
    device = json.loads(report_file.read_text()) if report_file.exists() else {}
    return {"arm_link": link, "duration_s": duration, "wall_s": round(wall, 3),
            "drivers_exited": exited, "priority": priority,
            "realtime_factor": round(duration / wall, 3), "status_wait_s": round(wait_s, 3),
            "lcm_url": lcm_url, "links": links, "device": device}


def driver_summaries(out_dir: Path, link: str) -> dict:
    """The final ``stopped: {...}`` summary line of each driver log of a phase (whole-run rate)."""
    out = {}
    for log in sorted(out_dir.glob(f"{link}_driver_*.log")):
        for line in reversed(log.read_text().splitlines()):
            if "stopped: " in line:
                out[log.stem.split("_driver_")[1]] = json.loads(line.split("stopped: ", 1)[1])
                break
    return out


def selftest_checks(phases: list[dict], kinect: bool = True) -> dict[str, bool]:
    """Named pass/fail checks of the phases' figures (``passed`` = all of them).

    * ``<driver>/<link> >= R Hz``: whole-run rate of each link (:data:`MIN_RATE`);
    * ``arm tracked its commands within B rad``: the emulated arm's worst |target − joints|
      outside fault windows (emulator report ``tracking_error_rad``);
    * ``every injected fault detected``: the driver of each faulted device counted a fault;
    * ``every link recovered``: after each injected arm fault the emulated KRC applied the
      driver's commands again; every other driver's last status is ok (state 1);
    * ``no driver exited``: every driver process was still running at the end;
    * ``kinect link ran``: body frames went out during both phases.
    """
    checks: dict[str, bool] = {}
    for key, v in MIN_RATE.items():
        driver, link = key.split("/")
        if driver == "kinect" and not kinect:
            continue
        rates = [ph["driver_totals"].get(driver, {}).get("rate_hz") for ph in phases
                 if any(k == key for k in ph["links"])]
        checks[f"{key} >= {v:g} Hz"] = bool(rates) and all((r or 0) >= v for r in rates)
    errors = [ph["device"].get("tracking_error_rad") for ph in phases]
    checks[f"arm tracked its commands within {TRACKING_BOUND:g} rad"] = all(
        e is not None and e <= TRACKING_BOUND for e in errors)
    detected = True
    for ph in phases:
        for dev, kinds in ph["device"].get("faults_injected", {}).items():
            if not kinds:
                continue
            driver = DRIVER_OF_DEVICE.get(dev, dev)
            counts = [sum(f["faults"].values()) for k, f in ph["links"].items()
                      if k.startswith(driver + "/")]
            detected &= bool(counts) and counts[0] >= 1
    checks["every injected fault detected"] = detected
    arm_recovered = all(f.get("recovered", False) for ph in phases
                        for f in ph["device"].get("arm_faults", []))
    others_ok = all(f["state"] == 1 for ph in phases for k, f in ph["links"].items()
                    if not k.startswith("kuka/"))
    checks["every link recovered"] = arm_recovered and others_ok
    checks["no driver exited"] = all(not ph.get("drivers_exited") for ph in phases)
    if kinect:
        checks["kinect link ran"] = all(
            (ph["driver_totals"].get("kinect", {}).get("exchanges") or 0) > 0 for ph in phases)
    return checks


def run_selftest(duration: float = 10.0, out_dir: str | Path | None = None,
                 controller: ControllerFn = add_sway_controller,
                 scenario: Scenario | None = None, recording: Path | None = None,
                 faults: bool = True) -> dict:
    """Run both phases (``duration`` [s] in total) and write ``out_dir/selftest.json``."""
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="selftest_"))
    out.mkdir(parents=True, exist_ok=True)
    scenario = scenario or load_scenario()
    recording = recording or default_recording()
    phases = []
    for link in ("kvp", "fri"):
        phase = run_phase(link, duration / 2, out, scenario, controller, recording, faults)
        phase["driver_totals"] = driver_summaries(out, link)
        phases.append(phase)
    links = {}
    for ph in phases:
        for key, figures in ph["links"].items():
            name = key if key.startswith("kuka") else f"{key} ({ph['arm_link']} phase)"
            total = ph["driver_totals"].get(key.split("/")[0], {})
            links[name] = {**figures, "mean_rate_hz": total.get("rate_hz"),
                           "run_latency_p50_ms": total.get("latency_p50_ms"),
                           "run_latency_p99_ms": total.get("latency_p99_ms")}
    checks = selftest_checks(phases, recording is not None)
    arm_faults = [f for ph in phases for f in ph["device"].get("arm_faults", [])]
    result = {"duration_s": duration, "recording": str(recording) if recording else None,
              "links": links, "arm_faults": arm_faults, "checks": checks,
              "passed": all(checks.values()), "phases": phases}
    (out / "selftest.json").write_text(json.dumps(result, indent=2, default=str))
    return result
