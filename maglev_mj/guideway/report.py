"""The summary of a run over guideway-fixed stator sections: the section map, boundary thrust ripple, wayside energy."""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .. import metrics as mx
from ..params import Params
from .stator import boundary_crossings_m, feeding_substation, stator_map, substation_spacing_m

__all__ = ["section_summary", "substation_loads", "run_substation_power", "train_section_summary"]


def run_substation_power(params: Params, *channels: Mapping[str, np.ndarray]) -> dict:
    """:func:`~maglev_mj.metrics.line_power` of one run: its power to the substation feeding the stretch its centre is
    in (:func:`~maglev_mj.guideway.stator.feeding_substation`: a tripped one's neighbour while it back-feeds). Several
    ``channels``: a train's cars (each its own inverters, booked by its own centre), summed per substation."""
    return mx.line_power([{k: ch[k] for k in ("time_s", "station_m", "substation_power_w")} for ch in channels],
                         substation_spacing_m=substation_spacing_m(params),
                         substation_of=lambda x, t: feeding_substation(params, x, t))


def substation_loads(params: Params, power: Mapping[str, np.ndarray], *, trains: int = 1,
                     headway_s: float | None = None) -> dict:
    """:func:`~maglev_mj.metrics.substation_duty` of :func:`~maglev_mj.metrics.line_power`'s ``power`` (its
    ``time_s`` and ``per_substation_w``) against the ``wayside`` rating of ``params``; ``trains`` the trains the
    record holds, ``headway_s`` the service's (None: no continuous verdict)."""
    w = params.wayside
    return mx.substation_duty(power["time_s"], power["per_substation_w"], rating_w=w.substation_rating_w,
                              overload_pu=w.substation_overload_pu, overload_s=w.substation_overload_s,
                              trains=trains, headway_s=headway_s)


def section_summary(params: Params, channels: Mapping[str, np.ndarray], energy_j: Mapping[str, float]) -> dict:
    """The ``sections`` key of a run's summary (``lsm.stator = "sections"``).

    ``section_length_m``, ``inverters_per_side``, ``switching``, ``dc_link_v`` (each inverter's);
    ``ripple``: :func:`~maglev_mj.metrics.boundary_thrust_ripple` at the crossings the record
    spans; ``energy_kwh``: :func:`~maglev_mj.metrics.section_energy_kwh` (the loop's exact totals);
    ``substation_power_peak_w``: :func:`~maglev_mj.metrics.substation_power_peak_w`; ``dc_link_min_pu``:
    :func:`~maglev_mj.metrics.dc_link_min_pu` (the bus's fall, ``wayside.substation_regulation_pu``); ``substations``: each
    substation's load (:func:`substation_loads`; the vehicle's power to the substation feeding the stretch its
    centre is in, :func:`~maglev_mj.guideway.stator.feeding_substation`, from the first substation to the last it
    drew from), no headway (a single run).
    """
    sm = stator_map(params)
    x = np.asarray(channels.get("station_m", np.zeros(0)), float)
    x = x[np.isfinite(x)]
    crossings = boundary_crossings_m(params, float(x.min()), float(x.max())) if x.size else np.zeros(0)
    ripple = mx.boundary_thrust_ripple(channels, crossings)
    return {"section_length_m": float(sm.section_length_m), "inverters_per_side": int(sm.n_inverters),
            "switching": params.lsm.switching, "switch_lead_m": params.lsm.switch_lead_m,
            "dc_link_v": float(sm.dc_link_v), "receptive": bool(params.wayside.receptive),
            "ripple": ripple if ripple is not None else {"crossings": 0, "boundary_rms_n": math.nan},
            "energy_kwh": mx.section_energy_kwh(energy_j),
            "substation_power_peak_w": mx.substation_power_peak_w(channels),
            "dc_link_min_pu": mx.dc_link_min_pu(channels, float(sm.dc_link_v)),
            "substations": substation_loads(params, run_substation_power(params, channels))}


def train_section_summary(params: Params, cars: list[Mapping[str, np.ndarray]],
                          energies: list[Mapping[str, float]]) -> dict:
    """The ``sections`` key of a train's run (``cars``: each car's channels under their one-car names, lead first;
    ``energies`` their loops' totals): the lead's :func:`section_summary` (the map, its boundary ripple), but the
    wayside's numbers are the whole train's: ``energy_kwh`` the cars' :func:`~maglev_mj.metrics.section_energy_kwh`
    summed, ``substation_power_peak_w`` the peak of the cars' summed supply power, ``dc_link_min_pu`` the least of
    any car's link (one bus: the same), and ``substations`` each substation's load from every car (each booked by
    its own centre)."""
    out = section_summary(params, cars[0], energies[0])
    per_car = [mx.section_energy_kwh(e) for e in energies]
    if all(e is not None for e in per_car):
        out["energy_kwh"] = {k: sum(e[k] for e in per_car) for k in per_car[0]}
    power = run_substation_power(params, *cars)
    out["substation_power_peak_w"] = power["line_power_peak_w"]
    nominal = out["dc_link_v"]
    lows = [mx.dc_link_min_pu(ch, nominal) for ch in cars]
    out["dc_link_min_pu"] = min(lows) if all(low is not None for low in lows) else None
    out["substations"] = substation_loads(params, power)
    return out
