"""PNG plots of the stability maps (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: The original cell: kp 1.35 mm/N once per 1.125 Hz tick → 1.52 mm/s per N.
ORIGINAL_POINT = (1.35 * 1.125, 1.125)


def _curve(values: list) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_maps(report: dict, out_dir: Path) -> list[Path]:
    """One PNG per preset with the (gain, rate) and (gain, delay) maps.

    The shaded side of each boundary is unstable; the preset itself is a star, the original
    cell's kp 1.35 mm/N at 1.125 Hz a red cross on the rate maps.

    Returns:
        The written files.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, m in report.get("maps", {}).items():
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
        rate = m["rate"]
        x = np.array(rate["rates_hz"])
        g = _curve(rate["critical_velocity_gain_mm_s_n"])
        top = np.nanmax(g) * 10 if np.any(np.isfinite(g)) else 1e3
        ax1.fill_between(x, np.where(np.isfinite(g), g, top), top, color="tab:red", alpha=0.25,
                         label="unstable")
        ax1.plot(x, g, "k-", label="stability limit")
        ax1.plot(rate["preset_rate_hz"], rate["preset_velocity_gain_mm_s_n"], "b*", ms=14,
                 label=f"{name} preset")
        ax1.plot(ORIGINAL_POINT[1], ORIGINAL_POINT[0], "rx", ms=10, mew=2,
                 label="original kp 1.35 mm/N @ 1.125 Hz")
        ax1.set_xscale("log")
        ax1.set_yscale("log")
        ax1.set_xlabel("command rate [Hz]")
        ax1.set_ylabel("force-law velocity gain [mm/s per N]")
        ax1.set_title(f"{name}: gain vs command rate")
        ax1.legend(fontsize=7)
        ax1.grid(True, which="both", alpha=0.3)
        d = m["delay"]
        x = np.array(d["delays_ms"])
        g = _curve(d["critical_velocity_gain_mm_s_n"])
        top = np.nanmax(g) * 10 if np.any(np.isfinite(g)) else 1e3
        ax2.fill_between(x, np.where(np.isfinite(g), g, top), top, color="tab:red", alpha=0.25,
                         label="unstable")
        ax2.plot(x, g, "k-", label="stability limit")
        ax2.plot(d["preset_delay_ms"], d["preset_velocity_gain_mm_s_n"], "b*", ms=14,
                 label=f"{name} preset")
        ax2.set_yscale("log")
        ax2.set_xlabel("transport delay in the force loop [ms]")
        ax2.set_ylabel("force-law velocity gain [mm/s per N]")
        ax2.set_title(f"{name}: gain vs delay "
                      f"(k_c = {report['cloth']['nominal_n_per_m']:.0f} N/m)")
        ax2.legend(fontsize=7)
        ax2.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"stability_map_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
