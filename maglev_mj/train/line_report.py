"""The summary of a line run (:class:`~maglev_mj.train.line.LineSimulation`): each train's trip, how close they
came, the wayside's power with every train on it, and whether the followers' trips ran unchanged.

Every number comes from :mod:`maglev_mj.metrics` (:func:`~maglev_mj.metrics.closest_approach`,
:func:`~maglev_mj.metrics.line_power`, :func:`~maglev_mj.metrics.trip_unchanged`); this only assembles them.
"""

from __future__ import annotations

from .. import metrics as mx
from ..guideway.report import section_summary, substation_loads
from ..channels import car_channels
from ..results import json_ready, summarize
from .consist import train_length_m
from .report import CAR_KEYS

__all__ = ["line_summary", "TRAIN_KEYS"]

#: a consist's coupler keys (:func:`~maglev_mj.metrics.coupler_metrics`) the line's ``per_train`` list keeps
COUPLER_KEYS = ("coupler_max_tension_n", "coupler_max_compression_n", "coupler_within_rating")

#: each train's summary keys the line's ``per_train`` list keeps
TRAIN_KEYS = ("trip_completed", "trip_reason", "trip_time_s", "final_station_m", "max_speed_m_s",
              "rms_speed_error_m_s", "min_lev_gap_m", "peak_current_pu", "ride_comfort_av_m_s2", "energy_kwh",
              "energy_supply_kwh", "energy_supply_kwh_per_km", "substation_power_peak_w", "legs")


def line_summary(line, per_train: list[dict], *, completed: bool, reason: str | None, shortest: dict) -> dict:
    """The summary of ``line`` (a run :class:`~maglev_mj.train.line.LineSimulation`) from each train's channels
    ``per_train`` (own clock): the first train's keys (as a single vehicle's run) but ``trip_completed`` and
    ``trip_reason``, which are the line's (every train did its trip), then ``line``: ``trains``, ``headway_s``,
    ``inverter_sets``, ``supervision``, ``margin_m``, ``block`` (``per_stretch`` and the lengths),
    ``shortest_headway`` (``shortest``: :func:`~maglev_mj.train.line.shortest_headway_s` on the planned trips), ``per_train``
    (``offset_s``, ``holds_s``, ``leaves_s``, ``interlock_denied_s``, ``first_denied_s``, the closest approach
    to the train ahead, ``unchanged`` against the first train's trip (None on another route), and
    :data:`TRAIN_KEYS`), and the power:
    :func:`~maglev_mj.metrics.line_power`'s peaks, and ``substations``: each substation's load against its rating
    (:func:`~maglev_mj.guideway.report.substation_loads`, at the line's headway); with the substations' overload
    protection (``wayside.substation_overload_trip``) ``protection``, its trips on the line's clock
    (:func:`~maglev_mj.metrics.substation_trips`)."""
    params = line.params
    lead = line.sims[0].cars[0] if params.train.cars > 1 else line.sims[0]
    curves = lead.alignment.curves()
    trains, cars = [], []  # each train's summary; each car's clock (time on the line's, station, power)
    for i, (tp, sim, ch) in enumerate(zip(line.train_params, line.sims, per_train)):
        if params.train.cars == 1:
            s = summarize(tp, ch, completed=completed, reason=reason, wall_time_s=line.wall_time_s,
                          extra={"energy": dict(sim.energy), "engine": sim.engine,
                                 "sections": section_summary(tp, [ch], [sim.energy])}, curves=curves)
            car_ch = [ch]
        else:
            s, car_ch = _consist_summary(line, sim, ch, completed=completed, reason=reason, curves=curves)
        trains.append(s)
        cars += [{"time_s": c["time_s"] + line.offset_s(i), "station_m": c["station_m"],
                  "substation_power_w": c["substation_power_w"]} for c in car_ch]
    out = {k: v for k, v in trains[0].items() if k not in ("params", "substation_power_w")}
    late = [(i, s["trip_reason"]) for i, s in enumerate(trains) if s["trip_completed"] is not True]
    out["trip_completed"] = not late
    out["trip_reason"] = f"train {late[0][0]}: {late[0][1]}" if late else None
    clock = [{"time_s": ch["time_s"] + line.offset_s(i), "station_m": ch["station_m"],
              "substation_power_w": ch["substation_power_w"] if params.train.cars == 1 else s["substation_power_w"]}
             for i, (ch, s) in enumerate(zip(per_train, trains))]
    # every car to the substation of the stretch it is in; each train's peak of its cars' sum
    power = mx.line_power(clock if params.train.cars == 1 else cars, substation_spacing_m=line.blocks.spacing_m)
    train_peaks = [mx.substation_power_peak_w(tr) for tr in clock]
    tail = None if params.train.cars == 1 else line.blocks.tail_m + 0.5 * params.vehicle.length_m
    rows = []
    for i, (plan, s) in enumerate(zip(line.plans, trains)):
        row = {"train": i, "offset_s": line.offset_s(i), "holds_s": list(plan.holds_s), "leaves_s": plan.leaves_s,
               "interlock_denied_s": line.denied_s[i], "first_denied_s": line.first_denied_s[i]}
        if i > 0:
            row.update(mx.closest_approach(clock[i - 1], clock[i], length_m=params.vehicle.length_m,
                                           ahead_leaves_s=line.plans[i - 1].leaves_s, ahead_tail_m=tail))
            same_route = [(x.station_m, x.dwell_s) for x in line.plans[0].params.route.stops] == \
                [(x.station_m, x.dwell_s - h) for x, h in zip(plan.params.route.stops, plan.holds_s[1:])]
            row["unchanged"] = (mx.trip_unchanged(trains[0], s) and not any(plan.holds_s) and line.denied_s[i] == 0.0
                                ) if same_route else None  # another route: no single trip to compare with
        row.update({k: s.get(k) for k in TRAIN_KEYS})
        if "cars" in s:  # a consist: its cars, and its couplers (mx.coupler_metrics)
            row.update(cars=s["cars"], **{k: s.get(k) for k in COUPLER_KEYS})
        rows.append(row)
    b = line.blocks
    ln = params.line
    prot = mx.substation_trips(line.trip_s, line.cause, breaker_s=params.wayside.substation_breaker_s)  # the substations' overload protection, on every train's load
    out["line"] = {
        "trains": ln.trains, "headway_s": ln.headway_s, "inverter_sets": ln.inverter_sets,
        "supervision": ln.supervision, "margin_m": ln.margin_m, "terminal_clear_s": ln.terminal_clear_s,
        "block": {"per_stretch": b.per_stretch, "substation_spacing_m": b.spacing_m,
                  "section_length_m": b.section_length_m, "switched_stretch_m": b.span_hi_m - b.span_lo_m},
        "shortest_headway": shortest,
        "closest_gap_m": min((r["closest_gap_m"] for r in rows[1:] if r.get("closest_gap_m") is not None),
                             default=None),
        "closest_time_gap_s": min((r["closest_time_gap_s"] for r in rows[1:]
                                   if r.get("closest_time_gap_s") is not None), default=None),
        "line_power_peak_w": power["line_power_peak_w"],
        "substation_power_peaks_w": power["substation_power_peaks_w"],
        "substations": substation_loads(params, power, trains=ln.trains, headway_s=ln.headway_s,
                                        tripped=[t["substation"] for t in prot["tripped"]]),
        **({"protection": prot} if line.protected else {}),
        "train_power_peaks_w": train_peaks,
        "cars": params.train.cars, "train_length_m": train_length_m(params),
        "per_train": rows,
    }
    out["engine"] = line.engine
    out["params"] = params.to_dict()
    return json_ready(out)


def _consist_summary(line, sim, ch, *, completed, reason, curves):
    """A consist's summary on a line: its lead car's trip keys, its draw on the wayside summed over its cars
    (:func:`~maglev_mj.metrics.train_wayside`: ``energy_supply_kwh``, ``energy_kwh``, ``substation_power_peak_w``,
    and the ``substation_power_w`` series), its couplers' (:func:`~maglev_mj.metrics.coupler_metrics`), ``cars`` (each car's :data:`~maglev_mj.train.report.CAR_KEYS`); and each
    car's channels (own names)."""
    car_ch = [car_channels(ch, c) for c in range(len(sim.cars))]
    reports = [summarize(cp, c, completed=completed, reason=reason, wall_time_s=line.wall_time_s,
                         extra={"energy": dict(car.energy), "engine": car.engine,
                                "sections": section_summary(cp, [c], [car.energy])}, curves=curves)
               for cp, car, c in zip(sim.car_params, sim.cars, car_ch)]
    out = dict(reports[0])
    out.update(mx.train_wayside(reports, [c["substation_power_w"] for c in car_ch]))
    out.update(mx.coupler_metrics(sim.params, ch))
    out["cars"] = [{k: r.get(k) for k in CAR_KEYS + ("energy_supply_kwh", "substation_power_peak_w")} for r in reports]
    return out, car_ch
