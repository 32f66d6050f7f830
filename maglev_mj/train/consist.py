"""The cars of a consist: where each rides behind the lead, and its own parameters.

Car 0 is the lead. Car i rides ``i * pitch`` behind it (centre to centre), the pitch being the car
length less the two pivot insets plus the bar (:func:`car_pitch_m`), so the couplers start at their
rest length on a straight. Every car is the scenario's vehicle and runs the scenario's trip shifted
back by its offset: the same motion table, so the cars' references agree to rounding and the
couplers carry only what the cars' differences put on them (grades, curves, faults, drag). The
trip of the train is the lead's, planned with every speed limit held from the lead's front entering
it to the last car's rear leaving it (:func:`train_speed_limits`). Each car's sensors draw their
own noise (``sim.seed + i``); the ``[faults]`` section acts on ``train.fault_car`` only (or on
every car with -1).
"""

from __future__ import annotations

import dataclasses

from ..control.trip import route_limits
from ..errors import ScenarioError
from ..params import FaultParams, Params, params_from_mapping

__all__ = ["car_pitch_m", "car_offsets_m", "car_params", "train_speed_limits", "train_length_m", "section_clearance_m"]


def car_pitch_m(params: Params) -> float:
    """Centre-to-centre distance of neighbouring cars (m), couplers at rest length."""
    c = params.coupler
    return params.vehicle.length_m - 2 * c.pivot_inset_m + c.length_m


def car_offsets_m(params: Params) -> tuple[float, ...]:
    """Distance (m) of each car's centre behind the lead's, lead first: ``(0, pitch, 2 pitch, ...)``."""
    pitch = car_pitch_m(params)
    return tuple(i * pitch for i in range(params.train.cars))


def train_length_m(params: Params) -> float:
    """Length of the consist over the car bodies, front of the lead to the rear of the last car (m)."""
    return car_offsets_m(params)[-1] + params.vehicle.length_m


def train_speed_limits(params: Params) -> list[tuple[float, float, float]]:
    """``(from_m, to_m, v_max_m_s)`` of the lead car's centre: the scenario's limits (given and derived
    from the curves, :func:`~maglev_mj.control.trip.route_limits`), each held on until the last car's
    rear has left it."""
    tail = car_offsets_m(params)[-1]
    return [(a, b + tail, v) for a, b, v in route_limits(params)]


def car_params(params: Params, index: int) -> Params:
    """The parameters of car ``index`` (0 = the lead) of the scenario's consist.

    One car (``train.cars = 1``): ``params`` itself. Otherwise the scenario's, with the start, the stops,
    the stop margin and the speed limits moved back by the car's offset (the limits given explicitly,
    as :func:`train_speed_limits` of the lead, so every car plans the same trip), its own noise seed,
    the faults only if it is ``train.fault_car`` (or that is -1), and an emergency brake at a station as
    the time the lead's plan reaches it (:func:`emergency_time_s`: every car brakes at once).
    """
    n = params.train.cars
    if not 0 <= index < n:
        raise ValueError(f"car {index} of a {n}-car train")
    if n == 1:
        return params
    off = car_offsets_m(params)[index]
    pr, route = params.profile, params.route
    half = 0.5 * params.vehicle.length_m
    table = params.to_dict()
    table["profile"]["start_station_m"] = pr.start_station_m - off
    table["profile"]["stop_margin_m"] = pr.stop_margin_m + off
    if route.planned:  # route_limits widens every given limit by half a car: give them that much narrower
        table["route"]["speed_limits"] = [
            {"from_m": max(0.0, a - off + half), "to_m": b - off - half, "v_max_m_s": v}
            for a, b, v in train_speed_limits(params)]
        table["route"]["curve_limits"] = False
        table["route"]["stops"] = [{"station_m": s.station_m - off, "dwell_s": s.dwell_s} for s in route.stops]
    table["sim"]["seed"] = params.sim.seed + index
    if params.brake.emergency_at_station_m > 0:  # one train line: every car brakes when the lead's plan gets there
        table["brake"]["emergency_at_s"] = emergency_time_s(params) or 0.0
        table["brake"]["emergency_at_station_m"] = 0.0
    if params.train.fault_car not in (-1, index):
        table["faults"] = dataclasses.asdict(FaultParams())

    return params_from_mapping(table, source=f"{params.source} (car {index})", name=params.name)


def emergency_time_s(params: Params) -> float | None:
    """When a train's emergency brake applies (s): the time the lead car's planned motion reaches
    ``brake.emergency_at_station_m`` (:func:`~maglev_mj.control.emergency.emergency_trigger_s`), so that every car
    brakes at that instant (the train line's command); None if it never does."""
    from ..control.emergency import emergency_trigger_s
    from ..control.profile import Profile

    lead = car_params(params.replace({"brake.emergency_at_station_m": 0.0}, source=params.source), 0)
    return emergency_trigger_s(params, Profile.from_params(lead))


def section_clearance_m(params: Params) -> tuple[float, float]:
    """``(gap, Ls)``: the distance (m) between the rear of one car's switched-on stretch and the front of the next
    car's (the pitch less the stretch, lead included: :func:`~maglev_mj.guideway.stator.stator_map`) and the section
    length. Each car of a consist over sections has its own inverter set (a substation's stretch provides ``cars``
    sets: 1.30 m sections under 12 m cars, each car's modules need their own sections energised at once); with
    ``gap >= Ls`` no section is ever in two cars' stretches (section ``n`` touches both only if ``Ls > gap``), so
    each car's sections are its own and the cars' drives are independent, as each car's model has them."""
    from ..guideway.stator import section_length_m, stator_map

    sm = stator_map(params, enabled=True)
    return car_pitch_m(params) - (float(sm.span_hi_m) - float(sm.span_lo_m)), section_length_m(params)


def check_consist(params: Params) -> None:
    """A one-line :class:`~maglev_mj.errors.ScenarioError` if the consist does not fit the scenario: the last
    car must start on the guideway, ``train.fault_car`` name a car, the run be a trip, and over sections no
    section be under two cars (:func:`section_clearance_m`)."""
    n = params.train.cars
    if n == 1:
        return
    src = params.source
    if params.scenario.mode != "run":
        raise ScenarioError(f"{src}: train.cars = {n}: a train runs trips only (scenario.mode = \"run\")")
    if params.train.fault_car >= n:
        raise ScenarioError(f"{src}: train.fault_car = {params.train.fault_car}: the train has cars 0 to {n - 1}")
    if params.lsm.stator == "sections":
        gap, ls = section_clearance_m(params)
        if gap < ls:
            raise ScenarioError(f"{src}: lsm.section_length_m = {ls:g}: a {n}-car train over sections needs sections no "
                                f"longer than the {gap:g} m between one car's switched stretch and the next's (else a "
                                "section would be under two cars at once)")
    need = car_offsets_m(params)[-1] + 0.5 * params.vehicle.length_m
    if params.profile.start_station_m < need:
        raise ScenarioError(f"{src}: profile.start_station_m = {params.profile.start_station_m:g}: a {n}-car train "
                            f"needs at least {need:g} m for its last car to start on the guideway")
