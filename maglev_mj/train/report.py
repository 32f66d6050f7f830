"""A train's summary: the lead car's run summary, each car's trip report, the train's energy and couplers.

Every number comes from :mod:`maglev_mj.metrics` (one definition): each car's summary is
:func:`maglev_mj.results.summarize` of its own channels and parameters; the train's keys are
:func:`~maglev_mj.metrics.coupler_metrics` and :func:`~maglev_mj.metrics.train_energy`.
"""

from __future__ import annotations

from .. import metrics as mx
from ..channels import car_channels
from ..results import json_ready, summarize

__all__ = ["train_summary", "train_table", "coupler_places", "CAR_KEYS", "GRADE_FRACTION", "BRAKING_FRACTION"]

#: the train is "on the grade" while any car's centre is where the grade is at least this fraction of the steepest
GRADE_FRACTION = 0.9
#: "braking": the reference decelerates at least this fraction of ``profile.a_max_m_s2``
BRAKING_FRACTION = 0.5

#: the keys of each car's summary the train's ``cars`` list keeps (comfort and energy per car)
CAR_KEYS = ("trip_completed", "trip_reason", "final_station_m", "max_speed_m_s", "rms_speed_error_m_s",
            "min_lev_gap_m", "peak_current_pu", "peak_thrust_n", "ride_comfort_av_m_s2", "ride_comfort_band",
            "ride_en12299_nmv", "ride_sperling_wz_z", "ride_sperling_wz_y", "lateral_accel_max_m_s2",
            "energy_kwh", "energy_kwh_per_km", "legs", "emergency_stop")


def train_summary(sim, channels, *, completed: bool, reason: str | None) -> dict:
    """The summary of a :class:`~maglev_mj.train.TrainSimulation` run: the lead car's keys (as a single car's run,
    ``summarize``) but ``trip_completed`` and ``trip_reason``, which are the train's (every car did its trip; the
    first car's reason that did not), then ``train`` (:func:`train_table`, ``engine``, ``per_car`` each car's
    :data:`CAR_KEYS`), the coupler keys at the top level (:func:`~maglev_mj.metrics.coupler_metrics`:
    ``coupler_max_tension_n``, ``coupler_max_compression_n``, their fractions of the ratings, ...); over stator
    sections ``sections`` (:func:`~maglev_mj.guideway.report.section_summary` of every car: the whole train's wayside)."""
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
    out["coupler_per_place"] = coupler_places(params, sim.cars[0].alignment, channels)
    out["train"] = {**train_table(params, cars), "engine": sim.engine,
                    "per_car": [{k: c.get(k) for k in CAR_KEYS} for c in cars]}
    if sim.cars[0].stator.enabled:  # the wayside: the lead's map and ripple, the whole train's loads and energy
        from ..guideway.report import section_summary

        out["sections"] = section_summary(params, [car_channels(channels, i) for i in range(len(cars))],
                                          [dict(s.energy) for s in sim.cars],
                                          relay=sim.cars[0]._drives.stator.relay)
    out["engine"] = sim.engine
    out["params"] = params.to_dict()
    return json_ready(out)


def train_table(params, car_summaries) -> dict:
    """A train's own keys (the summary's ``train`` table) from its cars' summaries (lead first; ``params`` the
    train's). One summary is a single vehicle as a train of one (what a sweep over ``train.cars`` puts in its
    one-car rows): ``cars``, ``length_m`` (:func:`~maglev_mj.train.consist.train_length_m`), ``trip_time_s``
    (:func:`~maglev_mj.metrics.train_trip_time_s`: the last car's arrival), ``train_energy_kwh``,
    ``train_energy_kwh_per_train_km``, ``train_energy_kwh_per_pax_km`` (:func:`~maglev_mj.metrics.train_energy`),
    ``worst`` and ``worst_car`` (:func:`~maglev_mj.metrics.train_worst_car`: the worst car's ride indices, felt
    lateral acceleration and least levitation gap, and which car)."""
    from .consist import train_length_m

    return {"cars": len(car_summaries), "length_m": train_length_m(params),
            "trip_time_s": mx.train_trip_time_s(car_summaries),
            **{f"train_{k}": v for k, v in mx.train_energy(params, car_summaries).items()},
            **mx.train_worst_car(car_summaries)}


def coupler_places(params, al, channels) -> list[dict]:
    """The couplers' extremes (:func:`~maglev_mj.metrics.coupler_extremes_n`) where a train's couplers work hardest:
    each curve (while any part of the train is in it: the lead's front in to the last car's rear out), the
    steepest grade (while any car's centre is where the grade is at least :data:`GRADE_FRACTION` of the steepest),
    braking (the reference decelerating at :data:`BRAKING_FRACTION` of ``profile.a_max_m_s2`` or more) and the
    emergency brake (its trigger to the lead's rest, :func:`~maglev_mj.metrics.emergency_stop`).
    ``params``: the train's; ``al``: its :class:`~maglev_mj.track.Alignment`. Each row: ``place``, ``samples``,
    the two extremes and ``within_rating``."""
    import numpy as np

    from ..channels import car_channels
    from .consist import car_offsets_m

    st = np.asarray(channels["station_m"], float)
    half, tail = 0.5 * params.vehicle.length_m, car_offsets_m(params)[-1]
    masks = [(f"curve {c.radius_m:g} m ({c.from_m:g}-{c.to_m:g} m)", (st + half >= c.from_m) & (st - tail - half <= c.to_m))
             for c in al.curves()]
    cars = [np.asarray(car_channels(channels, i)["station_m"], float) for i in range(params.train.cars)]
    grades = np.abs(np.array([al.grade_at(np.clip(x, 0.0, al.length_m)) for x in cars]))
    steepest = float(np.nanmax(grades)) if grades.size else 0.0
    if steepest > 0.0:
        masks.append((f"grade {steepest:.3g}", np.any(grades >= GRADE_FRACTION * steepest, axis=0)))
    ref = channels.get("accel_ref_m_s2")
    if ref is not None:
        masks.append(("braking", np.asarray(ref, float) <= -BRAKING_FRACTION * params.profile.a_max_m_s2))
    stop = mx.emergency_stop(params, channels)  # the lead's (every car brakes at once): trigger to rest
    if stop is not None:
        t = np.asarray(channels["time_s"], float)
        end = stop["trigger_time_s"] + stop["stop_time_s"] if stop["stopped"] else np.inf
        masks.append(("emergency brake", (t >= stop["trigger_time_s"]) & (t <= end)))
    c = params.coupler
    rows = []
    for place, mask in masks:
        ext = mx.coupler_extremes_n(channels, mask)
        t, p = ext["coupler_max_tension_n"], ext["coupler_max_compression_n"]
        rows.append({"place": place, "samples": int(np.count_nonzero(mask)), **ext,
                     "within_rating": None if t is None else bool(t <= c.tension_rating_n
                                                                   and p <= c.compression_rating_n)})
    return rows
