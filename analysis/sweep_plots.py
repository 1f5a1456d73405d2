"""Figures of the weight sweep: triangle heatmaps over the simplex and the w_T-w_P trade-off curve."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.sweep import METRICS  # noqa: E402

LABELS = {"mean_loss_thrust_n": "mean L_T (N)", "mean_loss_kinematic": "mean L_K (step units)",
          "mean_loss_power_w": "mean L_P (W)", "mean_fom": "mean FoM (-)", "mean_loss_eta": "mean L_eta (-)"}


def _triangle(rows: list[dict], metric: str, n: int = 20) -> np.ndarray:
    """(n+1, n+1) grid indexed [w_P, w_T], NaN outside the simplex or where no row exists."""
    grid = np.full((n + 1, n + 1), np.nan)
    for r in rows:
        grid[int(round(r["w_p"] * n)), int(round(r["w_t"] * n))] = r[metric]
    return grid


def plot_sweep(rows: list[dict], out_dir: Path | str) -> list[Path]:
    """One heatmap figure per request set (materials x metrics) and one trade-off figure; returns the paths."""
    out = Path(out_dir)
    materials = sorted({r["material"] for r in rows})
    sets = sorted({r["request_set"] for r in rows})
    paths = []
    edges = np.linspace(-0.025, 1.025, 22)
    for s in sets:
        fig, axes = plt.subplots(len(materials), len(METRICS), figsize=(3.2 * len(METRICS), 2.9 * len(materials)),
                                 squeeze=False)
        for i, m in enumerate(materials):
            sub = [r for r in rows if r["material"] == m and r["request_set"] == s]
            for j, metric in enumerate(METRICS):
                ax = axes[i, j]
                mesh = ax.pcolormesh(edges, edges, _triangle(sub, metric), cmap="coolwarm", shading="flat")
                fig.colorbar(mesh, ax=ax, label=LABELS[metric])
                ax.set_xlabel("w_T (-)")
                ax.set_ylabel("w_P (-)   [w_K = 1 - w_T - w_P]")
                ax.set_title(f"{m}, {s}", fontsize="small")
        fig.tight_layout()
        paths.append(out / f"triangles_{s}.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    fig, axes = plt.subplots(len(sets), 3, figsize=(13, 3.6 * len(sets)), squeeze=False)
    for i, s in enumerate(sets):
        for m in materials:
            line = sorted((r for r in rows if r["material"] == m and r["request_set"] == s and r["w_k"] == 0.0),
                          key=lambda r: r["w_t"])
            wt = [r["w_t"] for r in line]
            for j, metric in enumerate(("mean_loss_thrust_n", "mean_loss_power_w", "mean_fom")):
                axes[i, j].plot(wt, [r[metric] for r in line], marker=".", label=m)
                axes[i, j].set_xlabel("w_T (-), w_P = 1 - w_T, w_K = 0")
                axes[i, j].set_ylabel(LABELS[metric])
                axes[i, j].set_title(f"{s} requests", fontsize="small")
        axes[i, 0].legend()
    fig.tight_layout()
    paths.append(out / "tradeoff_wt_wp.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths
