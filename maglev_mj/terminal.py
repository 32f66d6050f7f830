"""Progress bars on a terminal: the size options every tqdm bar of the package uses, and where a trip is."""

from __future__ import annotations

import shutil

__all__ = ["tqdm_size", "trip_status"]


def tqdm_size() -> dict:
    """tqdm's size options: follow the terminal, or 80 x 24 where it reports no size (a bare pty,
    where tqdm would otherwise draw nothing)."""
    return {"dynamic_ncols": True} if shutil.get_terminal_size((0, 0)).columns > 0 else {"ncols": 80, "nrows": 24}


def trip_status(trip, time_s: float) -> str:
    """Where a planned trip (:class:`maglev_mj.control.trip.Trip`) is at ``time_s`` (s), for a
    progress bar: ``"leg 2/3 900->3500 m at 1234 m"``, ``"dwell at 900 m"``, ``"at 3 m"`` before
    the start, ``"arrived at 4497 m"`` after the end. The station is the plan's (the vehicle
    follows it within millimetres on a completed trip)."""
    legs = trip.legs
    station = trip.sample(time_s)[0]
    if time_s < trip.start_time_s:
        return f"at {station:.0f} m"
    for i, leg in enumerate(legs):
        if time_s < leg.end_time_s:
            return f"leg {i + 1}/{len(legs)} {leg.start_station_m:.0f}->{leg.end_station_m:.0f} m at {station:.0f} m"
        if time_s < leg.end_time_s + leg.dwell_s:
            return f"dwell at {leg.end_station_m:.0f} m"
    return f"arrived at {trip.end_station_m:.0f} m"
