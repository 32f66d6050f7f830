"""Figures of the fault catalogue: one summary of every case, one figure per case."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_file

__all__ = ["case_figure", "summary_figure"]


def _figure(nrows: int, height: float):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(nrows, 1, figsize=(9, height), sharex=True)


def _save(plt, fig, path: Path) -> None:
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def summary_figure(rows: Sequence[dict], path: Path) -> None:
    """Bars per case: landing speed, peak decelerations (g) and least clearances (mm)."""
    plt, fig, axes = _figure(3, 9.0)
    names = [r["case"] for r in rows]
    x = np.arange(len(rows))
    landing = [_num(r.get("landing_speed_m_s")) for r in rows]
    broken = [not r.get("limits_hold", True) for r in rows]
    axes[0].bar(x, landing, color=["tab:red" if b else "tab:blue" for b in broken])
    axes[0].set_ylabel("landing speed [m/s]")
    top = np.nanmax(landing) if np.isfinite(landing).any() else 1.0
    axes[0].set_ylim(0.0, 1.2 * top)  # room for the marks above the bars
    axes[1].bar(x - 0.2, [_num(r.get("peak_decel_along_g")) for r in rows], 0.4, label="along (decel.)")
    axes[1].bar(x + 0.2, [_num(r.get("peak_accel_across_g")) for r in rows], 0.4, label="across")
    axes[1].set_ylabel("peak [g]")
    axes[1].legend(fontsize=8)
    for off, key, label in ((-0.27, "least_lev_gap_m", "lev gap"), (0.0, "least_lsm_gap_m", "LSM gap"),
                            (0.27, "least_lateral_clearance_m", "lateral clearance")):
        axes[2].bar(x + off, [1e3 * _num(r.get(key)) for r in rows], 0.27, label=label)
    axes[2].set_ylabel("least clearance [mm]")
    axes[2].legend(fontsize=8)
    for i, b in enumerate(broken):  # a case that breaks a limit: its bar red, marked above it
        if b:
            h = landing[i] if np.isfinite(landing[i]) else 0.0
            axes[0].annotate("limits broken", (i, h), xytext=(0, 2), textcoords="offset points", ha="center",
                             va="bottom", fontsize=7, color="tab:red")
    axes[2].set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    fig.suptitle("Fault catalogue (each fault where it hurts most)")
    _save(plt, fig, path)


def case_figure(row: dict, ch: dict, path: Path) -> None:
    """One case: speed, gaps, roll and the wheel forces against time, the fault's time marked."""
    plt, fig, axes = _figure(4, 9.0)
    t = np.asarray(ch["time_s"])
    axes[0].plot(t, ch["speed_m_s"], color="k")
    axes[0].set_ylabel("speed [m/s]")
    axes[1].plot(t, 1e3 * np.asarray(ch["lev_gap_mean_m"]), label="lev gap (mean)")
    axes[1].plot(t, 1e3 * np.asarray(ch["lsm_gap_mean_m"]), label="LSM gap (mean)")
    axes[1].set_ylabel("gap [mm]")
    axes[1].legend(fontsize=8)
    axes[2].plot(t, 1e3 * np.asarray(ch["roll_rad"]), label="roll")
    axes[2].plot(t, 1e3 * np.asarray(ch["pitch_rad"]), label="pitch")
    axes[2].set_ylabel("[mrad]")
    axes[2].legend(fontsize=8)
    for kind in ("start_off", "vertical_limit", "guidance"):
        if f"wheel_{kind}_n" in ch:
            axes[3].plot(t, 1e-3 * np.asarray(ch[f"wheel_{kind}_n"]), label=f"{kind} (largest wheel)")
    axes[3].set_ylabel("wheel force [kN]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=8)
    if row.get("where") not in (None, "-"):
        for ax in axes:
            ax.axvline(row["fault_time_s"], color="tab:red", lw=0.8)
    title = f"{row['case']}: {row['fault']} at {row['where']} (t = {row['fault_time_s']:.2f} s)"
    fig.suptitle(textwrap.fill(title, 90))  # a long fault's title on two lines, not cut at the figure's edges
    _save(plt, fig, path)
