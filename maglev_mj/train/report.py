"""A train's summary: the lead car's run summary, each car's trip report, the train's energy and couplers.

Every number comes from :mod:`maglev_mj.metrics` (one definition): each car's summary is
:func:`maglev_mj.results.summarize` of its own channels and parameters; the train's keys are
:func:`~maglev_mj.metrics.coupler_metrics` and :func:`~maglev_mj.metrics.train_energy`.
"""

from __future__ import annotations

from .. import metrics as mx
from ..channels import car_channels
from ..results import json_ready, summarize

__all__ = ["train_summary", "CAR_KEYS"]

#: the keys of each car's summary the train's ``cars`` list keeps (comfort and energy per car)
CAR_KEYS = ("trip_completed", "trip_reason", "final_station_m", "max_speed_m_s", "rms_speed_error_m_s",
            "min_lev_gap_m", "peak_current_pu", "peak_thrust_n", "ride_comfort_av_m_s2", "ride_comfort_band",
            "ride_en12299_nmv", "ride_sperling_wz_z", "ride_sperling_wz_y", "lateral_accel_max_m_s2",
            "energy_kwh", "energy_kwh_per_km", "legs")


def train_summary(sim, channels, *, completed: bool, reason: str | None) -> dict:
    """The summary of a :class:`~maglev_mj.train.TrainSimulation` run: the lead car's keys (as a single car's run,
    ``summarize``) but ``trip_completed`` and ``trip_reason``, which are the train's (every car did its trip; the
    first car's reason that did not), then ``train`` (``cars``, ``length_m``, ``per_car`` each car's
    :data:`CAR_KEYS`, :func:`~maglev_mj.metrics.train_energy` as ``train_*``), the coupler keys at the top level
    (``coupler_max_tension_n``, ``coupler_max_compression_n``, ...)."""
    from .consist import train_length_m

    params = sim.params
    curves = sim.cars[0].alignment.curves()
    cars = []
    for i, (cp, s) in enumerate(zip(sim.car_params, sim.cars)):
        ch = car_channels(channels, i)
        summary = summarize(cp, ch, completed=completed, reason=reason, wall_time_s=sim.wall_time_s,
                            extra={"energy": dict(s.energy)}, curves=curves)
        cars.append(summary)
    out = {k: v for k, v in cars[0].items() if k != "params"}
    late = [(i, c["trip_reason"]) for i, c in enumerate(cars) if c["trip_completed"] is False]
    out["trip_completed"] = not late
    out["trip_reason"] = f"car {late[0][0]}: {late[0][1]}" if late else None
    out.update(mx.coupler_metrics(params, channels))
    energy = mx.train_energy(params, cars)
    out["train"] = {
        "cars": params.train.cars, "length_m": train_length_m(params), "engine": sim.engine,
        **{f"train_{k}": v for k, v in energy.items()},
        "per_car": [{k: c.get(k) for k in CAR_KEYS} for c in cars],
    }
    out["engine"] = sim.engine
    out["params"] = params.to_dict()
    return json_ready(out)
