"""Driver names → classes, and the process entry point used by ``drake-fold driver NAME``.

``python -m drake_fold.drivers.registry NAME --config FILE [--duration S]`` is the same
entry point without the CLI's command discovery (faster start; used by the selftest).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

from drake_fold.config.hardware import HardwareConfig, load_hardware_config
from drake_fold.config.validation import ConfigError

DRIVER_NAMES = ("kuka", "ati", "reflex", "kinect")


def make_driver(name: str, config: HardwareConfig, lc=None, log=None):
    """The driver object of ``name`` for ``config`` (imports only what that driver needs)."""
    if name == "kuka":
        from drake_fold.drivers.kuka_driver import KukaDriver
        return KukaDriver(config, lc, log)
    if name == "ati":
        from drake_fold.drivers.ati_driver import AtiDriver
        return AtiDriver(config, lc, log)
    if name == "reflex":
        from drake_fold.drivers.reflex_driver import ReflexDriver
        return ReflexDriver(config, lc, log)
    if name == "kinect":
        from drake_fold.drivers.kinect_driver import KinectDriver
        return KinectDriver(config, lc, log)
    raise ConfigError(f"unknown driver {name!r}; choose one of {list(DRIVER_NAMES)}")


def run_driver(name: str, config: HardwareConfig, duration: float | None = None) -> int:
    """Run one driver in this process until SIGINT/SIGTERM or ``duration`` [s]; exit code."""
    driver = make_driver(name, config)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if duration is not None:
        threading.Timer(duration, stop.set).start()
    driver.log(f"started (LCM {config.lcm_url})")
    driver.run(stop)
    driver.publish_status(force=True)
    driver.log(f"stopped: {json.dumps(driver.stats.summary())}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="drake_fold.drivers.registry")
    parser.add_argument("name", choices=DRIVER_NAMES)
    parser.add_argument("--config", required=True)
    parser.add_argument("--duration", type=float, default=None)
    args = parser.parse_args(argv)
    try:
        return run_driver(args.name, load_hardware_config(args.config), args.duration)
    except ConfigError as e:
        print(f"driver {args.name}: configuration error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
