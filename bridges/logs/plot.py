"""``sitl plot LOG``: the standard figures of a columnar log, as PNG files in a folder (matplotlib).

Figures: ``position.png`` (north/east/altitude), ``attitude.png`` (roll/pitch/yaw from the
quaternion), ``battery.png`` (terminal and open-circuit voltage, current, state of charge),
``motors.png`` (per-motor current, rotor speed, thrust), ``energy.png`` (per motor, motors, battery).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bridges.logs.columnar import read_log

FIGURES = ("position", "attitude", "battery", "motors", "energy")


def _euler_deg(qw: Any, qx: Any, qy: Any, qz: Any) -> tuple[Any, Any, Any]:
    roll = np.arctan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    pitch = np.arcsin(np.clip(2 * (qw * qy - qz * qx), -1.0, 1.0))
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return np.degrees(roll), np.degrees(pitch), np.degrees(yaw)


def plot_log(log_path: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Draw the standard figures of ``log_path`` into ``out_dir`` (default: ``<log stem>_plots``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log_path = Path(log_path)
    d = read_log(log_path)
    out = Path(out_dir) if out_dir is not None else log_path.with_name(log_path.stem + "_plots")
    out.mkdir(parents=True, exist_ok=True)
    t = d["time_s"]
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        fig.supxlabel("simulation time [s]")
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(t, d["x_m"], label="north")
    ax[0].plot(t, d["y_m"], label="east")
    ax[0].set_ylabel("position [m]")
    ax[1].plot(t, -d["z_m"], label="altitude")
    if "setpoint_z_m" in d:
        ax[1].plot(t, -d["setpoint_z_m"], "--", label="set-point")
    ax[1].set_ylabel("altitude [m]")
    for a in ax:
        a.legend(loc="best")
        a.grid(True)
    save(fig, "position")

    roll, pitch, yaw = _euler_deg(d["qw"], d["qx"], d["qy"], d["qz"])
    fig, ax = plt.subplots(figsize=(9, 4))
    for v, name in ((roll, "roll"), (pitch, "pitch"), (yaw, "yaw")):
        ax.plot(t, v, label=name)
    ax.set_ylabel("attitude [deg]")
    ax.legend(loc="best")
    ax.grid(True)
    save(fig, "attitude")

    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(t, d["bus_voltage_v"], label="terminal")
    ax[0].plot(t, d["battery_ocv_v"], label="open circuit")
    ax[0].set_ylabel("voltage [V]")
    ax[0].legend(loc="best")
    ax[1].plot(t, d["battery_current_a"])
    ax[1].set_ylabel("current [A]")
    ax[2].plot(t, 100 * d["battery_soc"])
    ax[2].set_ylabel("state of charge [%]")
    for a in ax:
        a.grid(True)
    save(fig, "battery")

    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k in range(4):
        ax[0].plot(t, d[f"motor_current_{k}_a"], label=f"motor {k}")
        ax[1].plot(t, d[f"rotor_speed_{k}_rad_s"], label=f"motor {k}")
        ax[2].plot(t, d[f"thrust_{k}_n"], label=f"motor {k}")
    ax[0].set_ylabel("current [A]")
    ax[1].set_ylabel("rotor speed [rad/s]")
    ax[2].set_ylabel("thrust [N]")
    ax[0].legend(loc="best", ncol=4)
    for a in ax:
        a.grid(True)
    save(fig, "motors")

    fig, ax = plt.subplots(figsize=(9, 4))
    for k in range(4):
        ax.plot(t, d[f"energy_motor_{k}_j"] / 1000, label=f"motor {k}")
    ax.plot(t, d["energy_motors_j"] / 1000, label="motors", lw=2)
    ax.plot(t, d["battery_energy_j"] / 1000, label="battery terminals", lw=2)
    ax.set_ylabel("energy [kJ]")
    ax.legend(loc="best")
    ax.grid(True)
    save(fig, "energy")
    return written
