"""The summary of a run over guideway-fixed stator sections: the section map, boundary thrust ripple, wayside energy."""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from .. import metrics as mx
from ..params import Params
from .stator import boundary_crossings_m, stator_map, substation_spacing_m

__all__ = ["section_summary", "substation_loads", "run_substation_power"]


def run_substation_power(params: Params, *channels: Mapping[str, np.ndarray]) -> dict:
    """:func:`~maglev_mj.metrics.line_power` of one run: its power to the substation that fed it, as the loop booked it
    (its ``feeding_substation``: :func:`~maglev_mj.guideway.substations.feeding_index` at its position reading, a
    tripped one's neighbour while it back-feeds). Several
    ``channels``: a train's cars (each its own inverters, booked by its own centre), summed per substation."""
    keys = ("time_s", "station_m", "substation_power_w", "feeding_substation")
    return mx.line_power([{k: ch[k] for k in keys if k in ch} for ch in channels],
                         substation_spacing_m=substation_spacing_m(params))


def substation_loads(params: Params, power: Mapping[str, np.ndarray], *, trains: int = 1,
                     headway_s: float | None = None, tripped: Sequence[int] = ()) -> dict:
    """:func:`~maglev_mj.metrics.substation_duty` of :func:`~maglev_mj.metrics.line_power`'s ``power`` (its
    ``time_s`` and ``per_substation_w``) against the ``wayside`` rating of ``params``; ``trains`` the trains the
    record holds, ``headway_s`` the service's (None: no continuous verdict), ``tripped`` the substations the overload
    protection tripped."""
    w = params.wayside
    return mx.substation_duty(power["time_s"], power["per_substation_w"], rating_w=w.substation_rating_w,
                              overload_pu=w.substation_overload_pu, overload_s=w.substation_overload_s,
                              trains=trains, headway_s=headway_s, link_floor_pu=params.inverter.undervoltage_trip_pu,
                              tripped=tripped, instantaneous_s=w.substation_instantaneous_s,
                              instantaneous_pu=w.substation_instantaneous_pu if w.substation_overload_trip else 0.0)


def section_summary(params: Params, cars: Sequence[Mapping[str, np.ndarray]],
                    energies: Sequence[Mapping[str, float]], *, relay=None) -> dict:
    """The ``sections`` key of a run's summary (``lsm.stator = "sections"``): ``cars`` each car's channels under
    their one-car names, lead first (one for a single vehicle), ``energies`` their loops' totals.

    ``section_length_m``, ``inverters_per_side``, ``switching``, ``dc_link_v`` (each inverter's);
    ``ripple``: :func:`~maglev_mj.metrics.boundary_thrust_ripple` at the crossings the lead's record
    spans; and the whole vehicle's or train's wayside: ``energy_kwh`` the cars'
    :func:`~maglev_mj.metrics.section_energy_kwh` summed (the loops' exact totals); ``substation_power_peak_w`` the
    peak of the cars' summed supply power (:func:`~maglev_mj.metrics.substation_power_peak_w`); ``dc_link_min_pu``
    the least of any car's :func:`~maglev_mj.metrics.dc_link_min_pu` (the bus's fall,
    ``wayside.substation_regulation_pu``; a train's cars share one); ``substations``: each substation's load
    (:func:`substation_loads`; each car's power to the substation feeding the stretch its centre is in,
    the loop's booking, from the first substation to the last drawn from), no headway (a single run); with the
    substations' overload protection on (``wayside.substation_overload_trip``) ``protection``, what it did
    (:func:`~maglev_mj.metrics.substation_trips` of ``relay``, the run's
    :class:`~maglev_mj.guideway.substations.SubstationRelay`: each substation's trip time and element).
    """
    sm = stator_map(params)
    lead = cars[0]
    x = np.asarray(lead.get("station_m", np.zeros(0)), float)
    x = x[np.isfinite(x)]
    crossings = boundary_crossings_m(params, float(x.min()), float(x.max())) if x.size else np.zeros(0)
    ripple = mx.boundary_thrust_ripple(lead, crossings)
    per_car = [mx.section_energy_kwh(e) for e in energies]
    power = run_substation_power(params, *cars)
    prot = mx.substation_trips(relay.trip_s, relay.cause, breaker_s=relay.breaker_s) if relay is not None else \
        mx.substation_trips(())
    lows = [mx.dc_link_min_pu(ch, float(sm.dc_link_v)) for ch in cars]
    return {"section_length_m": float(sm.section_length_m), "inverters_per_side": int(sm.n_inverters),
            "switching": params.lsm.switching, "switch_lead_m": params.lsm.switch_lead_m,
            "dc_link_v": float(sm.dc_link_v), "receptive": bool(params.wayside.receptive),
            "ripple": ripple if ripple is not None else {"crossings": 0, "boundary_rms_n": math.nan},
            "energy_kwh": {k: sum(e[k] for e in per_car) for k in per_car[0]}
            if all(e is not None for e in per_car) else None,
            "substation_power_peak_w": power["line_power_peak_w"],
            "dc_link_min_pu": min(lows) if all(low is not None for low in lows) else None,
            "substations": substation_loads(params, power, tripped=[t["substation"] for t in prot["tripped"]]),
            **({"protection": prot} if params.wayside.substation_overload_trip and relay is not None else {})}
