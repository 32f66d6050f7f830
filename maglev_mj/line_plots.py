"""The line plot: several trains on one line (``line.trains > 1``; presentation layer, matplotlib Agg).

:func:`line_plot` draws, against the line's clock, each train's station (km) with the block the train ahead
holds shaded (the stations its sections are switched from, :class:`maglev_mj.train.line.Blocks`) and the
substation stretches' borders, and below the wayside's power: each train's and the line's total
(:func:`maglev_mj.metrics.line_power`), the peak marked. :func:`maglev_mj.output.save_run` writes it as
``line.png`` for every line run.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import metrics as mx
from .plots import _figure, _legend, _save, _title

if TYPE_CHECKING:
    from .results import Result

__all__ = ["line_plot"]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def line_plot(result: Result, path: str | Path) -> Path:
    """Write the line plot of ``result`` (a :func:`maglev_mj.train.line.run_line` result) to the PNG ``path``."""
    from .channels import car_channel, train_channel
    from .train.line import Blocks

    p, ch, s = result.params, result.channels, result.summary
    ln = s["line"]
    blocks = Blocks(p)
    loads = ln.get("substations") or {}
    rated = bool(loads.get("rating_w"))
    fig, axes = _figure(3 if rated else 2, height_in=3.2, width_in=11.0, sharex=True)
    ax_x, ax_p = axes[:2]
    clock = []
    for i, row in enumerate(ln["per_train"]):
        t = np.asarray(ch[train_channel(i, "time_s")], float)
        keep = np.isfinite(t)
        t = t[keep] + row["offset_s"]
        x = np.asarray(ch[train_channel(i, "station_m")], float)[keep]
        pw = sum(np.asarray(ch[train_channel(i, car_channel(c, "substation_power_w"))], float)  # its cars' sum
                 for c in range(p.train.cars))[keep]
        clock.append({"time_s": t, "station_m": x, "substation_power_w": pw})
        colour = _COLOURS[i % len(_COLOURS)]
        held = sum(row["holds_s"])
        ax_x.plot(t, x / 1e3, color=colour, lw=1.0,
                  label=f"train {i}: departs {row['offset_s']:.1f} s" + (f", held {held:.1f} s" if held else ""))
        if i + 1 < len(ln["per_train"]):  # the block it holds against the next (until it leaves the line)
            on = t <= row["leaves_s"]
            lo, hi = blocks.held_m(x[on])
            tt = t[on]
            if tt.size and tt[-1] < row["leaves_s"]:  # at rest at the end until it leaves
                tt, lo, hi = np.append(tt, row["leaves_s"]), np.append(lo, lo[-1]), np.append(hi, hi[-1])
            ax_x.fill_between(tt, lo / 1e3, hi / 1e3, color=colour, alpha=0.15, lw=0,
                              label=f"block train {i} holds")
        ax_p.plot(t, pw / 1e6, color=colour, lw=0.6, label=f"train {i}")
    power = mx.line_power(clock, substation_spacing_m=blocks.spacing_m)
    ax_p.plot(power["time_s"], power["substation_power_w"] / 1e6, color="k", lw=0.7, label="line total")
    peak = power["line_power_peak_w"]
    if peak is not None:
        k = int(np.nanargmax(power["substation_power_w"]))
        ax_p.plot([power["time_s"][k]], [peak / 1e6], "v", color="k", ms=6, label=f"peak {peak / 1e6:.3g} MW")
    if rated:  # each substation's load over the overload's window against its short-time and continuous rating
        ax_s = axes[2]
        window, rating = loads["overload_s"], loads["rating_w"]
        for j, row in enumerate(power["per_substation_w"]):
            ax_s.plot(power["time_s"], mx.trailing_mean(power["time_s"], np.abs(row), window) / 1e6, lw=0.8,
                      color=_COLOURS[j % len(_COLOURS)], label=f"substation {j + 1}")
        ax_s.axhline(rating / 1e6, color="0.3", lw=0.8, ls="--", label=f"rating {rating / 1e6:.3g} MW")
        ax_s.axhline(loads["overload_pu"] * rating / 1e6, color="tab:red", lw=0.8, ls="--",
                     label=f"{loads['overload_pu']:g} pu for {window:g} s")
        for n_trip, trip in enumerate((ln.get("protection") or {}).get("tripped", [])):  # its overload protection
            ax_s.axvline(trip["time_s"], color="tab:red", lw=1.0, ls="-.",
                         label=f"substation {trip['substation'] + 1} trips"
                         + (" (instantaneous)" if trip.get("element") == "instantaneous" else "") if n_trip < 4 else None)
        verdict = "within their rating" if loads["within_rating"] else "OVER THEIR RATING"
        ax_s.set_ylabel(f"|P|, {window:g} s mean [MW]")
        ax_s.set_title(f"substations {verdict} at the {ln['headway_s']:g} s headway (continuously rated for a train "
                       f"every {max(loads['rated_headway_s']):.0f} s)", fontsize=9, loc="left")
    for j in range(1, p.n_substations):
        ax_x.axhline(j * blocks.spacing_m / 1e3, color="0.5", lw=0.6, ls=":",
                     label="substation stretches' border" if j == 1 else None)
    ax_x.set_ylabel("station [km]")
    ax_p.set_ylabel("from the supply [MW]")
    ax_p.axhline(0.0, color="0.3", lw=0.6)
    axes[-1].set_xlabel("line time [s]")
    for ax in axes:
        _legend(ax)
    gap, tgap = ln.get("closest_gap_m"), ln.get("closest_time_gap_s")
    what = f"{ln['trains']} trains, {ln['headway_s']:g} s headway, {ln['inverter_sets']} inverter set(s) per substation"
    if gap is not None and tgap is not None:
        what += f": closest {gap:.0f} m, {tgap:.1f} s"
    _title(fig, result, what + "\n")
    return _save(fig, path)
