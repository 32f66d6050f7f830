"""The report's figures (matplotlib, Agg): one module-level function per figure, taking the
path to write and the data it shows (keyword-only), returning the path. The items bind them to
their data with :func:`functools.partial`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .analysis import passive_lift_n
from .core import G, laws


def _fig(rows: int = 1, cols: int = 1, *, w: float = 9.0, h: float = 3.2, sharex: bool = False):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=sharex)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    return fig, axes


def _savefig(fig, path: Path) -> Path:
    from ..plots import DPI

    fig.savefig(path, dpi=DPI)
    fig.clear()
    return path


def run_plot(path: Path, *, plot: str, run) -> Path:
    """One of :mod:`maglev_mj.plots`' figures (``plot``: ``"figure5"``, ``"drive"``, ``"lateral"``) of ``run``."""
    from .. import plots

    return getattr(plots, plot)(run.result(), path)


def static_lift(path: Path, *, g3_m: np.ndarray, lift_n: np.ndarray, ref_kn: float) -> Path:
    """Figure 8: the held vehicle's lift ``lift_n`` at LSM gaps ``g3_m`` against EQ8, and physics.md's point."""
    f, ax = _fig(w=7.5, h=4.2)
    a = ax[0, 0]
    gg = np.linspace(g3_m.min(), g3_m.max(), 200)
    a.plot(gg * 1e3, laws().lift_lsm_passive_n(gg, 0.0) / 1e3, color="black", lw=1.0, label="EQ8 (law)")
    a.plot(g3_m * 1e3, lift_n / 1e3, "o", ms=4, color="tab:blue", label="held MJCF vehicle (test stand)")
    a.plot([36.1], [ref_kn], "s", ms=9, mfc="none", color="tab:red", label="physics.md: 43.2 kN at 36.1 mm")
    a.set_xlabel("LSM gap g3 [mm]")
    a.set_ylabel("static lift Lp [kN]")
    a.set_title("Figure 8: static lift (PM-iron attraction) against gap", fontsize=10)
    a.legend(fontsize=8)
    return _savefig(f, path)


def locked_rotor(path: Path, *, rows: Sequence[dict], gaps: Sequence[float], gap_sum_m: float) -> Path:
    """Figures 9-10: the anchored vehicle's thrust against motor angle (table ``rows``) and EQ4 x sin(alpha)."""
    f, ax = _fig(w=8.0, h=4.3)
    a = ax[0, 0]
    aa = np.linspace(0, 2 * np.pi, 361)
    for g, color in zip(gaps, ("tab:blue", "tab:orange", "tab:green")):
        rs = sorted((r for r in rows if r["lev_gap_m"] == g), key=lambda r: r["angle_deg"])
        g3 = gap_sum_m - g
        law_amp = float(laws().thrust_per_pu_n(g3, 0.0)) * np.mean([r.get("measured_current_pu", r["current_pu"])
                                                                     for r in rs])
        a.plot(np.degrees(aa), law_amp * np.sin(aa) / 1e3, color=color, lw=0.9, ls="--",
               label=f"EQ4 x sin(alpha), g1 = {g * 1e3:.0f} mm")
        a.plot([r["angle_deg"] for r in rs], [r["thrust_n"] / 1e3 for r in rs], "o", color=color,
               label=f"anchored vehicle, drive at 1 pu, g1 = {g * 1e3:.0f} mm")
    a.set_xticks(np.arange(0, 361, 30))
    a.set_xlabel("motor angle alpha [deg]")
    a.set_ylabel("thrust [kN]")
    a.set_title("Figures 9-10: locked-rotor thrust against motor angle", fontsize=10)
    a.legend(fontsize=8)
    return _savefig(f, path)


def liftoff_touchdown(path: Path, *, t: np.ndarray, gap_m: np.ndarray, secondary_gap_m: np.ndarray,
                      speed_m_s: np.ndarray, wheel_sum_n: np.ndarray, accel_m_s2: np.ndarray,
                      marks: Sequence[tuple[int, str]], fs_hz: float) -> Path:
    """Figure 5 detail: gaps, start-off wheel force and heave acceleration around each ``(index, label)`` mark."""
    f, ax = _fig(2, 2, w=10.0, h=3.0)
    for col, (i, what) in enumerate(marks):
        sl = slice(max(i - int(0.3 * fs_hz), 0), min(i + int(1.2 * fs_hz), len(t)))
        a = ax[0, col]
        a.plot(t[sl], gap_m[sl] * 1e3, color="tab:blue", label="primary (mean gap)")
        a.plot(t[sl], secondary_gap_m[sl] * 1e3, color="darkviolet", label="secondary")
        a.axvline(t[i], color="gray", ls=":", lw=1)
        a.set_ylabel("gap [mm]")
        a.set_title(f"{what} at {speed_m_s[i]:.2f} m/s", fontsize=9, loc="left")
        a.legend(fontsize=8)
        b = ax[1, col]
        b.plot(t[sl], wheel_sum_n[sl] / 1e3, color="dimgray", label="start-off wheels (sum)")
        b2 = b.twinx()
        b2.plot(t[sl], accel_m_s2[sl], color="tab:red", lw=0.7, label="primary heave accel.")
        b2.set_ylabel("accel. [m/s^2]", color="tab:red")
        b.axvline(t[i], color="gray", ls=":", lw=1)
        b.set_ylabel("wheel force [kN]")
        b.set_xlabel("time [s]")
        b.legend(fontsize=8, loc="upper right")
    f.suptitle("Figure 5 detail: lift-off and touch-down", fontsize=10)
    return _savefig(f, path)


def passive_lift(path: Path, *, params, v_cruise_m_s: float, g_cruise_m: float) -> Path:
    """Passive lift (EDS + Lp, no current) against the levitation gap, at 5 m/s and in cruise, and the weights."""
    p = params
    top = p.magnets.lev_gap_rest_m + p.wheels.vertical_travel_m
    gg = np.linspace(0.001, top, 400)
    f, ax = _fig(w=7.5, h=4.2)
    a = ax[0, 0]
    for v in (5.0, v_cruise_m_s):
        a.plot(gg * 1e3, np.asarray(passive_lift_n(p, gg, v)) / 1e3, label=f"EDS + Lp at {v:.0f} m/s")
    for m in (6000.0, p.vehicle.mass_kg, 11500.0):
        a.axhline(m * G / 1e3, ls="--", lw=0.9, color="gray")
        a.text(gg[0] * 1e3, m * G / 1e3, f" {m:g} kg", fontsize=8, va="bottom")
    a.axvline(g_cruise_m * 1e3, color="tab:green", lw=0.9, label="flying gap")
    a.axvspan(top * 1e3, gg[-1] * 1e3 + 1, color="tab:red", alpha=0.1, label="vertical limit")
    a.axvspan(0, p.magnets.lev_gap_rest_m * 1e3, color="gray", alpha=0.1, label="below the unshimmed rest")
    a.set_xlim(0, top * 1e3 + 1)
    a.set_xlabel("levitation gap g1 [mm]")
    a.set_ylabel("passive lift [kN]")
    a.set_title("Passive lift (no LSM current) against the weights", fontsize=10)
    a.legend(fontsize=8, loc="lower right")
    return _savefig(f, path)


def drag_peak(path: Path, *, speed_m_s: np.ndarray, current_pu: np.ndarray, drag_n: np.ndarray, thr90_pu: float,
              v_liftoff_m_s: float | None) -> Path:
    """Current and drag against speed during the acceleration (arrays already cut to it)."""
    f, ax = _fig(w=8.5, h=4.2)
    a = ax[0, 0]
    a.plot(speed_m_s, current_pu, color="tab:red", label="current (largest drive) [pu]")
    a.axhline(1.0, color="0.5", ls="--", lw=0.8, label="1 pu")
    # drawn over the 1 pu line (a peak near 1.1 pu puts them together), wider and in its own colour
    a.axhline(thr90_pu, color="tab:orange", ls=":", lw=1.6, zorder=3, label=f"90 % of the peak ({thr90_pu:.2f} pu)")
    a.axvline(v_liftoff_m_s if v_liftoff_m_s is not None else np.nan, color="tab:green", lw=0.8, label="lift-off")
    a.set_xlabel("speed [m/s]")
    a.set_ylabel("current [pu]")
    b = a.twinx()
    b.plot(speed_m_s, drag_n / 1e3, color="tab:blue", label="EDS drag [kN]")
    b.set_ylabel("drag [kN]", color="tab:blue")
    a.legend(fontsize=8, loc="lower center")
    b.legend(fontsize=8, loc="lower right")
    a.set_title("Acceleration: current and drag against speed", fontsize=10)
    return _savefig(f, path)


def missing_pulses(path: Path, *, t: np.ndarray, err_faulted: np.ndarray, err_base: np.ndarray,
                   d_thrust_n: np.ndarray, d_la_n: np.ndarray, windows_s: Sequence[float], fault_s: float,
                   recovery_s: float) -> Path:
    """Figure 6: angle errors and the faulted-minus-baseline thrust and normal force, fault windows shaded."""
    fg, ax = _fig(3, 1, w=10.0, h=2.4, sharex=True)
    ax[0, 0].plot(t, err_faulted, color="tab:purple", lw=0.7, label="faulted")
    ax[0, 0].plot(t, err_base, color="gray", lw=0.7, label="baseline")
    ax[0, 0].set_ylabel("angle error [rad]")
    ax[1, 0].plot(t, d_thrust_n / 1e3, color="tab:red", lw=0.8)
    ax[1, 0].set_ylabel("thrust change [kN]")
    ax[2, 0].plot(t, d_la_n / 1e3, color="tab:blue", lw=0.8)
    ax[2, 0].set_ylabel("normal force change [kN]")
    ax[2, 0].set_xlabel("time [s]")
    lim = max(max(np.abs(ax[2, 0].get_ylim())), max(np.abs(ax[1, 0].get_ylim())))
    for a in ax[1:, 0]:
        a.set_ylim(-lim, lim)
    for tk in windows_s:
        for a in ax[:, 0]:
            a.axvspan(tk, tk + fault_s, color="tab:orange", alpha=0.3, lw=0)
            a.axvspan(tk + fault_s, tk + fault_s + recovery_s, color="tab:orange", alpha=0.1, lw=0)
    ax[0, 0].legend(fontsize=8)
    fg.suptitle("Figure 6: missing position pulses (faulted minus baseline, same seed); position wrong: dark, "
                "recovery: light", fontsize=10)
    return _savefig(fg, path)


def curve_scan(path: Path, *, v_max_m_s: Sequence[float], contact_s: Sequence[float], max_force_n: Sequence[float],
               mass_kg: float, radius_m: float, gp_travel_n: float) -> Path:
    """The flat turn: guidance-wheel contact time and largest force against the maximum speed."""
    f, ax = _fig(1, 2, w=5.2, h=3.8)
    vs = list(v_max_m_s)
    ax[0, 0].plot(vs, list(contact_s), "o-")
    ax[0, 0].set_xlabel("v_max [m/s]")
    ax[0, 0].set_ylabel("guidance-wheel contact [s]")
    b = ax[0, 1]
    b.plot(vs, [x / 1e3 for x in max_force_n], "o-", label="max guidance-wheel force")
    vv = np.linspace(0, max(vs), 100)
    b.plot(vv, mass_kg * vv ** 2 / radius_m / 1e3, "--", color="gray", label="m v^2 / R")
    b.axhline(gp_travel_n / 1e3, color="tab:green", ls=":", label="|Gp| at the wheel travel (flying)")
    b.set_xlabel("v_max [m/s]")
    b.set_ylabel("force [kN]")
    b.legend(fontsize=8)
    f.suptitle("The 50 m flat turn: guidance-wheel contact against speed", fontsize=10)
    return _savefig(f, path)


def mass_trend(path: Path, *, masses_kg: np.ndarray, la_over_weight: np.ndarray, need_over_weight: np.ndarray,
               liftoff_m_s: np.ndarray, peak_current_pu: Sequence[float]) -> Path:
    """Active vertical force, lift-off speed and peak current against the vehicle mass."""
    ms = masses_kg
    f, ax = _fig(1, 2, w=5.2, h=3.8)
    ax[0, 0].plot(ms, la_over_weight * 100, "o-", label="simulated La")
    ax[0, 0].plot(ms, need_over_weight * 100, "x--", label="laws' need at the flying gap")
    ax[0, 0].axhline(0, color="black", lw=0.8)
    ax[0, 0].axvline(9000, color="gray", ls=":", lw=0.8)
    ax[0, 0].set_xlabel("vehicle mass [kg]")
    ax[0, 0].set_ylabel("active vertical force / weight [%]")
    ax[0, 0].legend(fontsize=8)
    ax[0, 1].plot(ms, liftoff_m_s, "o-", color="tab:green", label="lift-off speed [m/s]")
    ax[0, 1].set_xlabel("vehicle mass [kg]")
    ax[0, 1].set_ylabel("lift-off speed [m/s]", color="tab:green")
    b = ax[0, 1].twinx()
    b.plot(ms, list(peak_current_pu), "s--", color="tab:red")
    b.set_ylabel("peak current [pu]", color="tab:red")
    f.suptitle("Mass trend: active vertical force, lift-off speed, peak current", fontsize=10)
    return _savefig(f, path)


def weighting(path: Path, *, fs_hz: float, gains: Sequence[tuple[str, float, float]]) -> Path:
    """ISO 2631-1 weightings: analog, the digital filters at ``fs_hz``, and physics.md's ``(kind, f, |W|)`` points."""
    from scipy import signal

    from ..comfort import weighting_filter, weighting_response

    f, ax = _fig(w=7.5, h=4.0)
    a = ax[0, 0]
    ff = np.geomspace(0.1, 200, 400)
    for kind, name in (("k", "Wk (vertical)"), ("d", "Wd (horizontal)")):
        a.loglog(ff, np.abs(weighting_response(ff, kind=kind)), label=name)
        _, h = signal.sosfreqz(weighting_filter(kind, fs_hz), worN=ff[ff < 0.45 * fs_hz], fs=fs_hz)
        a.loglog(ff[ff < 0.45 * fs_hz], np.abs(h), ls=":", color="black", lw=0.8)
    for _, fr, ref in gains:
        a.plot([fr], [ref], "o", mfc="none", color="tab:red")
    a.set_xlabel("frequency [Hz]")
    a.set_ylabel("|W|")
    a.set_title("ISO 2631-1 weightings (dotted: digital, circles: physics.md)", fontsize=10)
    a.legend(fontsize=8)
    return _savefig(f, path)


def energy(path: Path, *, run) -> Path:
    """The energy accounts of a trip against time: electrical in, copper loss, thrust and drag work, kinetic energy."""
    from ..metrics import sample_durations_s

    ch = run.channels
    t = np.asarray(ch["time_s"])
    dur = sample_durations_s(t)
    v = np.asarray(ch["speed_m_s"])
    f, ax = _fig(w=9.0, h=4.2)
    a = ax[0, 0]
    for y, lab, st in ((np.cumsum(ch["power_w"] * dur), "electrical energy in", "-"),
                       (np.cumsum(ch["copper_loss_w"] * dur), "copper loss", "-"),
                       (np.cumsum(np.asarray(ch["thrust_n"]) * v * dur), "thrust work (air gap)", "-"),
                       (np.cumsum(np.asarray(ch["drag_n"]) * np.abs(v) * dur), "drag work", "--"),
                       (0.5 * run.params.vehicle.mass_kg * v ** 2, "kinetic energy (along the track)", ":")):
        a.plot(t, y / 1e6, st, label=lab)
    a.set_xlabel("time [s]")
    a.set_ylabel("energy [MJ]")
    a.set_title("Energy accounts of the baseline trip", fontsize=10)
    a.legend(fontsize=8)
    return _savefig(f, path)
