"""``drake-fold eval-tracker [--keraal DIR [--fit]] [--seeds N] [--json FILE]``.

Prints the hand tracker's scores (issue 4's Done-when):

* simulated streams with ground truth and injected spikes: RMS error [mm] of the raw Kinect
  stream, the ``original`` preset and the ``tuned`` preset per seed, the ratios, and the effect
  of a 50 cm spike lasting two frames on the tuned estimate;
* with ``--keraal DIR`` (the Keraal Kinect/Vicon folder, e.g. ``../shared/data/
  kinect_vicon_keraal``): raw and filtered HandRight error against Vicon [mm], RMS and median,
  and the lags [ms] (see :mod:`drake_fold.estimation.keraal_eval` for the protocol);
* with ``--fit`` as well: the grid fit of σ_a, R and the onset prior on the three Keraal trials
  under the simulated criteria, and its leave-one-trial-out check
  (:mod:`drake_fold.estimation.keraal_fit`; a few minutes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_fold.config.estimation import tracker_preset

PRESETS = ("original", "tuned")


def _simulated(seeds: int) -> dict:
    from drake_fold.estimation.tracker_eval import simulated_rms, spike_effect

    rows = simulated_rms({n: tracker_preset(n) for n in PRESETS}, range(seeds))
    print("simulated streams (30 Hz, 6 mm noise, 2 %/frame spikes of 5-30 cm for 1-3 frames)")
    print(f"{'seed':>4} {'raw[mm]':>8} {'original[mm]':>13} {'tuned[mm]':>10} "
          f"{'tuned/raw':>10} {'tuned/original':>15}")
    for r in rows:
        print(f"{int(r['seed']):4d} {1000 * r['raw']:8.1f} {1000 * r['original']:13.1f} "
              f"{1000 * r['tuned']:10.1f} {r['tuned'] / r['raw']:10.2f} "
              f"{r['tuned'] / r['original']:15.2f}")
    spike = spike_effect(tracker_preset("tuned"))
    print(f"50 cm spike for 2 frames ({spike.positions} positions): moves the tuned estimate by "
          f"at most {1000 * spike.influence_max:.2f} mm (vs the same frames lost); vs the clean "
          f"run max {1000 * spike.vs_clean_max:.1f} mm, median "
          f"{1000 * spike.vs_clean_median:.1f} mm")
    return {"rows": rows, "spike": spike.__dict__}


def _keraal(folder: Path) -> dict:
    from drake_fold.estimation.keraal_eval import TRIALS, score_trial, trial_paths

    print(f"\nKeraal Kinect vs Vicon ({folder}), HandRight, all overlapping frames")
    print(f"{'trial':>5} {'preset':>9} {'frames':>6} {'raw rms':>8} {'filt rms':>9} "
          f"{'raw med':>8} {'filt med':>9} {'raw lag':>8} {'filt lag':>9} {'reg fit':>8}")
    out = {}
    for trial in TRIALS:
        k, v = trial_paths(folder, trial)
        for name in PRESETS:
            s = score_trial(k, v, tracker_preset(name))
            out[f"{trial}/{name}"] = s.__dict__
            print(f"{trial:>5} {name:>9} {s.frames:6d} {1000 * s.raw_rms:8.1f} "
                  f"{1000 * s.filtered_rms:9.1f} {1000 * s.raw_median:8.1f} "
                  f"{1000 * s.filtered_median:9.1f} {1000 * s.raw_lag:8.0f} "
                  f"{1000 * s.filtered_lag:9.0f} {1000 * s.registration_rms:8.1f}")
    print("(mm; lags in ms by velocity cross-correlation against Vicon; the time offset is "
          "fitted on raw, so raw lag ≈ 0 by construction)")
    return out


def _row(g) -> str:
    from drake_fold.estimation.keraal_eval import TRIALS

    ratios = " ".join(f"{t} {g.rms_ratio(t):.4f}" for t in TRIALS)
    return (f"σ_a {g.accel_std:g} m/s², R {g.measurement_var:g} m², p {g.onset_prior:g}: "
            f"J {g.objective():.4f}; tuned/raw RMS {ratios}; simulated worst tuned/raw "
            f"{g.sim_vs_raw:.3f}, tuned/original {g.sim_vs_original:.3f}")


def _fit(folder: Path) -> dict:
    from drake_fold.estimation.keraal_fit import fit_tracker

    r = fit_tracker(folder)
    print(f"\nfit on CTK+ELK+RTK ({len(r.grid)} grid points; J = Σ SSE_tuned/SSE_raw)")
    print("fitted (feasible, least J): " + (_row(r.best) if r.best else "none feasible"))
    if r.best is not None:
        print(f"  50 cm two-frame spike influence {1000 * r.best.spike:.2f} mm")
    print("least J, simulated criteria ignored: " + _row(r.unconstrained))
    out = {"best": r.best.__dict__ if r.best else None, "unconstrained": r.unconstrained.__dict__}
    for trial, g in r.leave_one_out.items():
        if g is None:
            print(f"leave out {trial}: none feasible")
            continue
        print(f"leave out {trial}: chosen {_row(g)}")
        print(f"  held-out {trial} tuned/raw RMS {g.rms_ratio(trial):.4f}")
        out[f"leave_out_{trial}"] = g.__dict__
    return out


def run(args) -> int:
    if args.seeds < 1:
        print("drake-fold eval-tracker: --seeds must be ≥ 1", file=sys.stderr)
        return 2
    if args.fit and args.keraal is None:
        print("drake-fold eval-tracker: --fit needs --keraal DIR", file=sys.stderr)
        return 2
    result = {"simulated": _simulated(args.seeds)}
    if args.keraal is not None:
        if not args.keraal.is_dir():
            print(f"drake-fold eval-tracker: --keraal: not a folder: {args.keraal}",
                  file=sys.stderr)
            return 2
        result["keraal"] = _keraal(args.keraal)
        if args.fit:
            result["fit"] = _fit(args.keraal)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


def register(sub) -> None:
    p = sub.add_parser("eval-tracker", help="score the hand-tracker presets (simulated, Keraal)",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("--keraal", type=Path, default=None,
                   help="Keraal Kinect/Vicon folder (e.g. ../shared/data/kinect_vicon_keraal)")
    p.add_argument("--fit", action="store_true",
                   help="with --keraal: grid-fit σ_a, R and the onset prior (a few minutes)")
    p.add_argument("--seeds", type=int, default=4, help="simulated streams (seeds 0..N-1)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    p.set_defaults(handler=run)
