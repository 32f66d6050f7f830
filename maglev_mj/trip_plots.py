"""The trip plot: a run along its line against station (presentation layer, matplotlib Agg).

:func:`trip` draws four panels against the vehicle's station (km): the speed with the
reference and the speed limits the planner kept (:meth:`maglev_mj.control.trip.Trip.limit_m_s`,
v max included), the electrical power into the windings (negative: regenerated), the
levitation gaps (mean and the segments' range), and the lateral acceleration the car body
feels (:func:`maglev_mj.metrics.quasi_static_lateral`: its 1 s mean, with the route's
uncompensated limit). Stations are vertical lines, curves shaded. Units on the axes: km,
km/h and m/s, kW, mm, m/s^2; the channels are SI. :func:`maglev_mj.output.save_run` writes it
as ``trip.png`` for every scenario with a route.

:func:`wayside` draws the power the wayside supply delivers (``substation_power_w``; negative:
regenerated into a receptive supply) and the braking resistor's, against station and against time,
with the substations and the stretches they feed and the peak marked; :func:`maglev_mj.output.save_run`
writes it as ``wayside.png`` for every run over guideway-fixed stator sections (``lsm.stator = "sections"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import metrics as mx
from .plots import _figure, _legend, _save, _title

if TYPE_CHECKING:
    from .results import Result

__all__ = ["trip", "wayside"]


def trip(result: Result, path: str | Path) -> Path:
    """Write the trip plot of ``result`` (speed and limits, power, gaps, lateral acceleration
    against station) to the PNG ``path``; return it."""
    from .control.trip import Trip
    from .track import Alignment

    p, ch = result.params, result.channels
    x = np.asarray(ch.get("station_m", np.zeros(result.n_samples)), float)
    km = x / 1e3
    fig, (ax_v, ax_p, ax_g, ax_a) = _figure(4, height_in=2.4, width_in=11.0)
    plan = Trip.from_params(p)
    grid = np.linspace(0.0, p.track.length_m, 4000)
    ax_v.plot(grid / 1e3, plan.limit_m_s(grid), color="tab:red", lw=1.0, label="speed limit")
    if "speed_ref_m_s" in ch and "pos_ref_m" in ch:   # the reference at its own station
        ax_v.plot(np.asarray(ch["pos_ref_m"], float) / 1e3, ch["speed_ref_m_s"], label="reference", color="0.5",
                  lw=1.0, ls="--")
    if "speed_m_s" in ch:
        ax_v.plot(km, ch["speed_m_s"], label="vehicle", color="tab:blue", lw=1.2)
    ax_v.set_ylabel("speed [m/s]")
    right = ax_v.secondary_yaxis("right", functions=(lambda v: v * 3.6, lambda k: k / 3.6))
    right.set_ylabel("[km/h]")
    if "power_w" in ch:
        ax_p.plot(km, np.asarray(ch["power_w"], float) * 1e-3, color="tab:purple", lw=0.8, label="into the windings")
        ax_p.axhline(0.0, color="0.3", lw=0.6)
    ax_p.set_ylabel("power [kW]")
    gaps = mx.family(ch, "lev_gap_m")
    if gaps is not None:
        ax_g.fill_between(km, gaps.min(axis=0) * 1e3, gaps.max(axis=0) * 1e3, color="tab:green", alpha=0.25, lw=0,
                          label="segments' range")
        ax_g.plot(km, gaps.mean(axis=0) * 1e3, color="tab:green", lw=0.9, label="mean")
    ax_g.set_ylabel("levitation gap [mm]")
    lat = mx.quasi_static_lateral(ch, result.summary.get("sample_rate_hz"))
    if lat is not None:
        ax_a.plot(km, lat[0], color="tab:orange", lw=1.0, label=f"felt in the car body ({mx.LATERAL_WINDOW_S:g} s mean)")
    lim = p.route.lateral_accel_max_m_s2
    for sign in (1, -1):
        ax_a.axhline(sign * lim, color="tab:red", lw=0.8, ls=":", label="route limit" if sign > 0 else None)
    ax_a.set_ylabel("lateral accel. [m/s$^2$]")
    ax_a.set_xlabel("station [km]")
    for k, curve in enumerate(Alignment.from_params(p.track).curves()):
        for i, ax in enumerate((ax_v, ax_p, ax_g, ax_a)):
            ax.axvspan(curve.from_m / 1e3, curve.to_m / 1e3, color="tab:orange", alpha=0.12, lw=0,
                       label="curve" if i == 3 and k == 0 else None)
    for station, _ in mx.trip_stations(p):
        for ax in (ax_v, ax_p, ax_g, ax_a):
            ax.axvline(station / 1e3, color="0.2", lw=0.7, alpha=0.6)
        ax_v.annotate(f"{station:g} m", (station / 1e3, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                      ha="center", va="bottom")
    _legend(ax_v, x=1.085)  # past the km/h axis
    for ax in (ax_p, ax_g, ax_a):
        _legend(ax)
    s = result.summary
    what = "Trip"
    if s.get("trip_time_s") is not None:
        what += f": {s['trip_time_s']:.1f} s"
    if s.get("energy_kwh") is not None:
        what += f", {s['energy_kwh']:.2f} kWh net ({s.get('energy_kwh_per_km') or float('nan'):.2f} kWh/km)"
    _title(fig, result, what)
    return _save(fig, path)


def wayside(result: Result, path: str | Path) -> Path:
    """Write the wayside power profile of ``result`` (a run over stator sections) to the PNG ``path``:
    the supply's and the braking resistor's power against station (the substations marked, each at the
    middle of the stretch it feeds) and against time, the peak annotated; return it. A train's: all its cars'
    power together, against the lead's station."""
    from .channels import car_channels
    from .guideway.stator import substation_spacing_m

    p, ch = result.params, result.channels
    n = result.n_samples
    train = p.train.cars > 1 and p.line.trains == 1
    cars = [car_channels(ch, i) for i in range(p.train.cars)] if train else [ch]
    t = np.asarray(ch.get("time_s", np.arange(n)), float)
    x = np.asarray(ch.get("station_m", np.zeros(n)), float)
    sub = sum(np.asarray(c.get("substation_power_w", np.full(n, np.nan)), float) for c in cars)
    res = sum(np.asarray(c.get("braking_resistor_w", np.zeros(n)), float) for c in cars)
    long_line = p.track.length_m >= 2e3
    xs, x_unit = (x / 1e3, "km") if long_line else (x, "m")
    w, w_unit = (1e-6, "MW") if np.nanmax(np.abs(sub), initial=0.0) >= 2e6 else (1e-3, "kW")
    fig, axes = _figure(2, height_in=2.8, width_in=11.0, sharex=False)  # station above, time below
    ax_x, ax_t = axes
    peak = mx.substation_power_peak_w({"substation_power_w": sub})
    k = int(np.nanargmax(sub)) if peak is not None else None
    for ax, xx, lab in ((ax_x, xs, f"station [{x_unit}]"), (ax_t, t, "time [s]")):
        ax.plot(xx, sub * w, color="tab:blue", lw=0.8, label="from the supply (negative: regenerated)")
        if np.any(res > 0):
            ax.plot(xx, -res * w, color="tab:red", lw=0.8, label="into the braking resistor (drawn negative)")
        ax.axhline(0.0, color="0.3", lw=0.6)
        if k is not None:
            ax.plot([xx[k]], [peak * w], "v", color="k", ms=6, label=f"peak {peak * w:.3g} {w_unit}")
        ax.set_ylabel(f"power [{w_unit}]")
        ax.set_xlabel(lab)
    d = substation_spacing_m(p)
    scale = 1e-3 if long_line else 1.0
    for i in range(p.n_substations):
        ax_x.axvline((i + 0.5) * d * scale, color="tab:green", lw=1.0, ls="--",
                     label="substation" if i == 0 else None)
        if i:
            ax_x.axvline(i * d * scale, color="0.5", lw=0.6, ls=":", label="feeding stretches' border" if i == 1 else None)
    ax_x.set_xlim(np.nanmin(xs), np.nanmax(xs))
    sections = result.summary.get("sections") or {}
    legend_x = {}
    if p.wayside.substation_regulation_pu > 0 and "dc_link_v" in ch and sections.get("dc_link_v"):
        ax_v = ax_x.twinx()  # the bus falls with the load (wayside.substation_regulation_pu)
        label = f"DC link, right axis (least {sections['dc_link_min_pu']:.3g} pu)"
        ax_v.plot(xs, np.asarray(ch["dc_link_v"], float) / sections["dc_link_v"], color="tab:olive", lw=0.8)
        ax_x.plot([], [], color="tab:olive", lw=0.8, label=label)  # in the station panel's legend
        ax_v.set_ylabel("DC link [pu of no load]")
        legend_x[0] = 1.08  # past the right axis' ticks and label
    loads = sections.get("substations") or {}
    if loads.get("rating_w"):  # rated: each substation's load over the overload's window against the ratings
        window, rating = loads["overload_s"], loads["rating_w"]
        from .guideway.report import run_substation_power

        power = run_substation_power(p, *cars)
        for j, row in enumerate(power["per_substation_w"]):
            colour = ("tab:orange", "tab:green", "tab:purple", "tab:brown")[j % 4]
            mean = mx.trailing_mean(power["time_s"], np.abs(row), window)
            if np.isfinite(mean).any():
                ax_t.plot(power["time_s"], mean * w, lw=1.2, color=colour, label=f"substation {j + 1}: |P| over {window:g} s")
            else:  # a record shorter than the window: its whole mean, what the short-time verdict takes
                span = float(power["time_s"][-1] - power["time_s"][0]) if len(power["time_s"]) else 0.0
                ax_t.axhline(loads["short_time_w"][j] * w, lw=1.2, color=colour, ls=":",
                             label=f"substation {j + 1}: mean |P| of the {span:.3g} s record (< {window:g} s)")
        ax_t.axhline(rating * w, color="0.3", lw=0.8, ls="--", label=f"rating {rating * w:.3g} {w_unit}")
        ax_t.axhline(loads["overload_pu"] * rating * w, color="tab:red", lw=0.8, ls="--",
                     label=f"{loads['overload_pu']:g} pu for {window:g} s")
        inst = p.wayside.substation_instantaneous_pu
        if p.wayside.substation_overload_trip and inst > 0:  # the instantaneous element: its measure and setting
            tau = p.wayside.substation_instantaneous_s
            if "substation_release_w" in cars[0]:  # the relay's own, of the substation feeding the (lead) vehicle
                ax_t.plot(t, np.asarray(cars[0]["substation_release_w"], float) * w, color="tab:purple", lw=1.0,
                          label=f"feeding substation: |P| through the release's {tau:g} s filter")
            ax_t.axhline(inst * rating * w, color="tab:purple", lw=0.8, ls="--",
                         label=f"instantaneous release {inst:g} pu")
    for n_trip, trip in enumerate((sections.get("protection") or {}).get("tripped", [])):  # its protection
        ax_t.axvline(trip["time_s"], color="tab:red", lw=1.0, ls="-.",
                     label="a substation's protection trips (its number; i: instantaneous)" if n_trip == 0 else None)
        mark = f"{trip['substation'] + 1}" + ("i" if trip.get("element") == "instantaneous" else "")
        ax_t.annotate(mark, (trip["time_s"], 1.0), xycoords=("data", "axes fraction"),
                      xytext=(2, -10), textcoords="offset points", color="tab:red", fontsize=8)
    for i, ax in enumerate(axes):
        _legend(ax, x=legend_x.get(i, 1.01))
    s = result.summary
    what = f"Wayside power of the {p.train.cars}-car train" if train else "Wayside power"
    energy = sections.get("energy_kwh") or {}
    if train and energy:
        what += f": {energy['supply'] - energy['regenerated']:.3g} kWh net from the supply"
    elif s.get("energy_supply_kwh") is not None:
        what += f": {s['energy_supply_kwh']:.3g} kWh net from the supply"
        if s.get("energy_supply_kwh_per_km") is not None:
            what += f" ({s['energy_supply_kwh_per_km']:.3g} kWh/km)"
    what += ", receptive supply" if p.wayside.receptive else ", braking resistor"
    _title(fig, result, what + "\n")  # the scenario's description on a line of its own
    return _save(fig, path)
