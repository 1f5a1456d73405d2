"""Figures of a closed-loop run: trajectory against the reference, thrust request vs delivered, the losses."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.closed_loop.controller import Mission  # noqa: E402
from analysis.closed_loop.loop import CycleRecord  # noqa: E402


def _col(records: list[CycleRecord], name: str) -> np.ndarray:
    return np.array([getattr(r, name) for r in records])


def plot_run(records: list[CycleRecord], mission: Mission, out_dir: Path | str) -> list[Path]:
    """Write trajectory.png and losses.png under out_dir; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = _col(records, "t_s")
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    state = "position_m" if mission.kind == "position" else "speed_m_s"
    unit = "m" if mission.kind == "position" else "m/s"
    ax[0].plot(t, _col(records, "reference"), "k--", label="reference")
    ax[0].plot(t, _col(records, state), label="vehicle")
    ax[0].set_ylabel(f"{mission.kind} ({unit})")
    ax[0].legend()
    ax[1].plot(t, _col(records, "request_n"), "k--", label="request")
    ax[1].plot(t, _col(records, "predicted_thrust_n"), label="predicted")
    ax[1].plot(t, _col(records, "measured_thrust_n"), label="measured", alpha=0.7)
    ax[1].set_ylabel("thrust (N)")
    ax[1].legend()
    ax[2].plot(t, _col(records, "frequency_hz") * 10, label="frequency x10 (Hz)")
    ax[2].plot(t, _col(records, "stroke_amplitude_deg"), label="stroke (deg)")
    ax[2].plot(t, _col(records, "pitch_amplitude_deg") * (1 - 2 * _col(records, "direction")),
               label="signed pitch (deg)")
    ax[2].set_ylabel("gait")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(fontsize="small")
    fig.tight_layout()
    paths = [out / "trajectory.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax[0].plot(t, _col(records, "loss_thrust"), label="predicted")
    ax[0].plot(t, _col(records, "measured_loss_thrust"), label="measured", alpha=0.7)
    ax[0].set_ylabel("L_T (N)")
    ax[0].legend()
    ax[1].plot(t, _col(records, "loss_kinematic"))
    ax[1].set_ylabel("L_K (step units)")
    ax[2].plot(t, _col(records, "loss_power"), label="predicted")
    ax[2].plot(t, _col(records, "measured_power_w"), label="measured", alpha=0.7)
    ax[2].set_ylabel("L_P = power (W)")
    ax[2].set_xlabel("time (s)")
    ax[2].legend()
    fig.tight_layout()
    paths.append(out / "losses.png")
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths
