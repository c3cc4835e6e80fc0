"""PNG figures of the paper study in the style of the paper's Figs. 22-27, 29, 30-31 (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_xyz(result: Any, path: Path, fig_label: str) -> Path:
    """X, Y, Z position vs time (library axes: z up) with the reference, as the paper's Figs. 22-27."""
    plt = _plt()
    s = result.series
    t = s["t_s"]
    pos, ref = s["pos_ned"], s["ref_ned"]
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    ax.plot(t, pos[:, 0], label="X (north)")
    ax.plot(t, -pos[:, 1], label="Y (west, library y)")
    ax.plot(t, -pos[:, 2], label="Z (altitude)")
    ax.plot(t, -ref[:, 2], "k--", lw=0.8, label="Z reference")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position [m]")
    model = "replica" if result.replica else "physical"
    ax.set_title(f"{fig_label}: {result.case.title} ({model})", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_battery(result: Any, path: Path) -> Path:
    """Battery SoC (top) and bus voltage (bottom) over the run (paper Fig. 26)."""
    plt = _plt()
    s = result.series
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 4.4), dpi=110, sharex=True)
    a1.plot(s["t_s"], s["soc"])
    a1.set_ylabel("SoC [-]")
    a1.grid(True, alpha=0.3)
    a2.plot(s["t_s"], s["bus_v"])
    a2.set_ylabel("battery voltage [V]")
    a2.set_xlabel("time [s]")
    a2.grid(True, alpha=0.3)
    a1.set_title(
        f"Fig. 26 style: {result.case.title} ({'replica' if result.replica else 'physical'})", fontsize=8
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_ripple(switched: Any, averaged: Any, zoom: dict[str, np.ndarray], path: Path) -> Path:
    """Bus voltage with the switched converter (paper Fig. 29): whole run, hover, one ms waveform."""
    plt = _plt()
    s = switched.series
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.0, 6.6), dpi=110)
    a1.fill_between(
        s["t_s"], s["bus_min_v"], s["bus_max_v"], color="C0", alpha=0.4, label="switched: min..max in step"
    )
    a1.plot(averaged.series["t_s"], averaged.series["bus_v"], "C1", lw=0.8, label="averaged converter")
    a1.set_ylabel("bus [V]")
    a1.legend(fontsize=7)
    a1.grid(True, alpha=0.3)
    a1.set_title(
        "Fig. 29 style: battery voltage with the DC/DC converter "
        f"({'replica' if switched.replica else 'physical'})",
        fontsize=8,
    )
    m = (s["t_s"] >= 8.0) & (s["t_s"] <= 8.2)
    a2.fill_between(s["t_s"][m], s["bus_min_v"][m], s["bus_max_v"][m], color="C0", alpha=0.4)
    a2.set_ylabel("bus [V] (8.0-8.2 s)")
    a2.grid(True, alpha=0.3)
    a3.plot((zoom["t_s"] - zoom["t_s"][0]) * 1e3, zoom["bus_v"], ".-", ms=2)
    a3.set_xlabel("time from 9.99 s [ms] (10 kHz physics)")
    a3.set_ylabel("bus [V]")
    a3.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_endurance(result: Any, path_battery: Path, path_alt: Path) -> tuple[Path, Path]:
    """Figs. 30 (battery voltage and SoC) and 31 (altitude, with a zoom on the loss) of the hover test."""
    plt = _plt()
    s = result.series
    t_min = s["t_s"] / 60.0
    model = "replica" if result.replica else "physical"
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 4.4), dpi=110, sharex=True)
    a1.plot(t_min, s["bus_v"])
    a1.set_ylabel("battery voltage [V]")
    a1.grid(True, alpha=0.3)
    a2.plot(t_min, s["soc"])
    a2.set_ylabel("SoC [-]")
    a2.set_xlabel("time [min]")
    a2.grid(True, alpha=0.3)
    a1.set_title(f"Fig. 30 style: hover at 5 m until altitude is lost ({model})", fontsize=8)
    fig.tight_layout()
    fig.savefig(path_battery)
    plt.close(fig)

    fig, (b1, b2) = plt.subplots(2, 1, figsize=(7.0, 4.4), dpi=110)
    alt = -s["pos_ned"][:, 2]
    b1.plot(t_min, alt)
    b1.set_ylabel("altitude [m]")
    b1.set_xlabel("time [min]")
    b1.grid(True, alpha=0.3)
    b1.set_title(f"Fig. 31 style: altitude over the discharge test ({model})", fontsize=8)
    t_end = s["t_s"][-1]
    m = s["t_s"] >= t_end - 60.0
    b2.plot(s["t_s"][m], alt[m])
    b2.set_xlabel("time [s] (last minute)")
    b2.set_ylabel("altitude [m]")
    b2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path_alt)
    plt.close(fig)
    return path_battery, path_alt
