"""``drake-fold fit-sensors``: fit the simulated Kinect and F/T noise to the real recordings."""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_fold.cli_args import CliError, input_file, number

_SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fit-sensors", help="fit the Kinect jitter/spike and ATI noise models to real data",
        description="Registers the KERAAL Kinect trials to their Vicon recordings, measures the "
                    "right hand's jitter and spikes, measures the ATI capture's static noise, and "
                    "prints the numbers (see docs/sensor_models.md).")
    p.add_argument("--keraal", type=Path, default=_SHARED / "kinect_vicon_keraal",
                   help="folder of G3-Kinect-*/G3-Vicon-* files")
    p.add_argument("--ati", type=Path, default=_SHARED / "seed_cell" / "ati_serial_ascii_capture.txt",
                   help="ATI ASCII capture (err, Fx..Tz in counts)")
    p.add_argument("--counts-per-force", type=number(0.0, 1e6, lo_open=True), default=20.0,
                   help="[counts/N]")
    p.add_argument("--counts-per-torque", type=number(0.0, 1e6, lo_open=True), default=333.33,
                   help="[counts/N·m]")
    p.set_defaults(handler=run)


def _fmt(v) -> str:
    import numpy as np

    return "[" + ", ".join(f"{x:.4g}" for x in np.atleast_1d(v)) + "]"


def run(args: argparse.Namespace) -> int:
    from drake_fold.sim.sensor_fit import fit_ati_noise, fit_kinect  # (scipy: imported when run)

    if not args.keraal.is_dir():
        raise CliError(f"--keraal {args.keraal}: not a folder (the KERAAL Kinect/Vicon trials)")
    input_file(args.ati, "--ati")
    k = fit_kinect(args.keraal)
    print("Kinect right hand vs Vicon (KERAAL):")
    for t in k.trials:
        r = t.registration
        print(f"  {t.name}: registered with {t.registered_with} hand, rms {r.rms * 1000:.1f} mm, "
              f"vicon {r.vicon_rate:.2f} Hz, offset {r.time_offset * 1000:+.0f} ms; right hand "
              f"rms {t.hand_rms * 1000:.1f} mm, jitter {_fmt(t.jitter_std * 1000)} mm, lag-1 "
              f"{t.jitter_lag1:+.2f}, trunk jitter {t.trunk_jitter_std * 1000:.2f} mm, "
              f"{t.spikes.events} spikes in {t.spikes.frames} frames "
              f"{'(used)' if t.name in k.used else '(not used: hand lost)'}")
    print(f"  pooled: jitter_std {k.jitter_std:.4f} m, trunk_jitter_std "
          f"{k.trunk_jitter_std:.5f} m, spike_rate {k.spike_rate:.4f} /frame, spike_magnitude "
          f"{_fmt(k.spike_magnitude)} m, spike_frames {list(k.spike_frames)}, spike_mean_frames "
          f"{k.spike_mean_frames:.2f}, swap_rate "
          f"{k.swap_rate:.4f} /frame, swap_frames {list(k.swap_frames)}")
    a = fit_ati_noise(args.ati, args.counts_per_force, args.counts_per_torque)
    print(f"ATI capture: {a.records} records, {a.static_windows}/{a.windows} static windows")
    print(f"  std [counts] {_fmt(a.std_counts)}; Gaussian before rounding "
          f"{_fmt(a.gaussian_std_counts)}")
    print(f"  force_noise_std {_fmt(a.force_noise_std)} N, torque_noise_std "
          f"{_fmt(a.torque_noise_std)} N·m; rest reading {_fmt(a.rest_mean_counts)} counts")
    return 0
