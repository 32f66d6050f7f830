"""Every derived number of a run, defined once: the summary, the validation, the sweeps and
the tests all call these functions (data layer: it reads channels, never runs anything).

Channels are ``name -> 1-D float array (n,)`` as recorded (:mod:`maglev_mj.channels`);
sample ``i`` stands for the period ending at ``time_s[i]`` (:func:`sample_durations_s`).

The rules
---------
**Levitation, lift-off and touch-down.** The raw flag is ``levitated > 0.5`` (no start-off
wheel carries load). A *flight* is a run of levitated samples in which no wheel contact lasts
longer than :data:`BOUNCE_S` (10 ms: a graze, under half the 23 ms a full wheel impact lasts --
half a period of the 4137 kg primary ringing on its four 2e7 N/m wheels, 1 / (2 x 22 Hz) -- so
the wheels never took the vehicle's weight; a contact as long as an impact is a landing, and
the hops before it are not a flight). A flight is *sustained* when it lasts at least
:data:`LIFTOFF_HOLD_S` (0.5 s: several wheel and gap-loop periods, so a hop of tens of ms or a
bounce after a hop of a tenth of a second is not a flight; far shorter than any real one,
which lasts seconds). **Lift-off** is the start of the first sustained flight, **touch-down**
the end of the last one (the first sample back on the wheels); the re-lift after a wheel
contact in the middle of the trip is neither. A flight that begins with the record has no
lift-off, one that lasts to its end no touch-down. The first recorded sample always reads
levitated: the recorder writes the wheel forces of the period's last physics step, evaluated
before it, and at ``k = 0`` that is the start pose on undeflected wheels
(:func:`maglev_mj.model.start_pose`), so every wheel force is 0; that one-sample "flight" is
never sustained and drops out by the rule above.

**Cruise.** Samples at or above :data:`CRUISE_FRACTION` of the profile's ``v_max`` and in a
sustained flight.

**Current.** ``current_pu`` is the largest drive's current over its reference ``i_ref``
(1 pu, the rated current). *Above rated* is strictly greater than :data:`RATED_CURRENT_PU`: a
drive held exactly at its rating (the locked-rotor stand drives 1.0 pu) is not overloaded.
The peak is the largest finite sample; its speed the speed there.

**Times and integrals** weight each sample by the interval it ends (:func:`sample_durations_s`).
**Wheel contact**: any wheel of the kind with a force > 0. **Ride comfort**: ISO 2631-1 on
the secondary's accelerations over the whole record (:mod:`maglev_mj.comfort`).

**Trip.** A trip (``scenario.mode = "run"``) is completed when the simulation ran to its end,
the reference reached the profile's end station (``track.length_m - profile.stop_margin_m``),
the vehicle stopped within :data:`TRIP_STATION_TOL_M` of it, and the speed followed the
reference within :data:`TRIP_SPEED_RMS_M_S` r.m.s. and :data:`TRIP_SPEED_MAX_M_S` at worst
(the baseline: 0.02 m/s at worst). Test stands have no trip (``None``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .params import Params

__all__ = [
    "BOUNCE_S",
    "CRUISE_FRACTION",
    "LIFTOFF_HOLD_S",
    "RATED_CURRENT_PU",
    "TRIP_SPEED_MAX_M_S",
    "TRIP_SPEED_RMS_M_S",
    "TRIP_STATION_TOL_M",
    "Levitation",
    "acceleration_end_index",
    "cruise_mask",
    "energy_in_j",
    "family",
    "finite_max",
    "finite_min",
    "integral",
    "levitation",
    "peak_current",
    "ride_comfort_metrics",
    "ride_index_metrics",
    "sample_durations_s",
    "time_above_s",
    "time_where_s",
    "trip_verdict",
    "wheel_contact_time_s",
]

#: Longest wheel contact, s, that a flight bridges (a graze, shorter than half a wheel impact).
BOUNCE_S = 0.01
#: Shortest flight, s, that counts as levitation (lift-off starts one, touch-down ends one).
LIFTOFF_HOLD_S = 0.5
#: Cruise: speed at least this fraction of the profile's v_max (and in a sustained flight).
CRUISE_FRACTION = 0.99
#: The rated current, pu (1 pu = lsm.i_ref_a); "above rated" is strictly greater.
RATED_CURRENT_PU = 1.0
#: A trip ends within this distance of the profile's end station, m.
TRIP_STATION_TOL_M = 1.0
#: ... with at most this r.m.s. speed error, m/s (baseline 0.004, mass 11500 kg 0.01).
TRIP_SPEED_RMS_M_S = 0.25
#: ... and at most this largest speed error, m/s (baseline 0.02, mass 11500 kg 0.07).
TRIP_SPEED_MAX_M_S = 1.0
#: A vehicle whose largest speed stays below this, m/s, never moved.
NEVER_MOVED_M_S = 0.05
#: The current counts as at its limit from this fraction of controller.current_limit_pu.
AT_LIMIT_FRACTION = 0.98


# --------------------------------------------------------------------------- basics


def _finite(x: np.ndarray | None) -> np.ndarray:
    """The finite values of ``x`` (any shape), flattened; empty for None."""
    x = np.zeros(0) if x is None else np.asarray(x, dtype=float)
    return x[np.isfinite(x)]


def finite_max(x: np.ndarray | None) -> float | None:
    """Largest finite value of ``x`` (any shape), or None (no array, no finite value)."""
    f = _finite(x)
    return float(np.max(f)) if f.size else None


def finite_min(x: np.ndarray | None) -> float | None:
    """Smallest finite value of ``x`` (any shape), or None."""
    f = _finite(x)
    return float(np.min(f)) if f.size else None


_MODULE_PREFIX = re.compile(r"m\d+_")


def family_members(channels: Mapping[str, np.ndarray], name: str, prefix: str = "") -> list[str]:
    """Channel names ``name/<prefix>*``, and with magnet modules ``name/m<i>_<prefix>*``, in order."""
    start = f"{name}/"
    out = []
    for k in channels:
        if k.startswith(start):
            member = k[len(start):]
            m = _MODULE_PREFIX.match(member)
            if (member[m.end():] if m else member).startswith(prefix):
                out.append(k)
    return out


def family(channels: Mapping[str, np.ndarray], name: str, prefix: str = "") -> np.ndarray | None:
    """Members of ``name/<prefix>*`` (of every module) stacked -> (n_members, n), or None if there are none."""
    cols = [np.asarray(channels[k], dtype=float) for k in family_members(channels, name, prefix)]
    return np.vstack(cols) if cols else None


def sample_durations_s(time_s: np.ndarray) -> np.ndarray:
    """Duration, s, that each sample stands for: (n,).

    Sample ``i`` covers ``(time_s[i-1], time_s[i]]`` (``time_s`` is the end of a PWM
    period); the first sample covers one median spacing. A single sample covers
    ``time_s[0]`` (from t = 0). Non-finite or negative spacings count 0.
    """
    t = np.asarray(time_s, dtype=float)
    if t.size == 0:
        return np.zeros(0)
    if t.size == 1:
        return np.array([max(float(t[0]), 0.0)]) if math.isfinite(t[0]) else np.zeros(1)
    steps = np.diff(t)
    ok = steps[np.isfinite(steps) & (steps > 0)]
    first = float(np.median(ok)) if ok.size else 0.0
    dur = np.concatenate([[first], steps])
    dur[~np.isfinite(dur) | (dur < 0)] = 0.0
    return dur


def time_where_s(time_s: np.ndarray, mask: np.ndarray) -> float:
    """Time, s, covered by the samples where ``mask`` (n,) holds."""
    return float(np.sum(sample_durations_s(time_s)[np.asarray(mask, dtype=bool)]))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (exclusive) of the runs of True in ``mask`` (n,)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])))
    return edges[::2], edges[1::2]


# --------------------------------------------------------------------------- levitation


@dataclass(frozen=True)
class Levitation:
    """The sustained flights of a record (see the module's rules).

    ``flights``: ``[(i0, i1), ...]`` sample ranges ``[i0, i1)``, bounces bridged;
    ``mask`` (n,): levitated samples inside them (a bridged contact's samples are not);
    ``liftoff_index`` / ``touchdown_index``: the first sample of the first flight (None if
    there is none or it starts the record) and the first sample after the last one (None
    if there is none or it lasts to the end).
    """

    flights: tuple[tuple[int, int], ...]
    mask: np.ndarray
    liftoff_index: int | None
    touchdown_index: int | None

    @property
    def span(self) -> slice:
        """From the first flight's start to the last one's end (empty if none)."""
        if not self.flights:
            return slice(0, 0)
        return slice(self.flights[0][0], self.flights[-1][1])


def levitation(channels: Mapping[str, np.ndarray], *, hold_s: float = LIFTOFF_HOLD_S,
               bounce_s: float = BOUNCE_S) -> Levitation | None:
    """The sustained flights of ``channels`` (``levitated``, ``time_s``); None without them."""
    lev, t = channels.get("levitated"), channels.get("time_s")
    if lev is None or t is None:
        return None
    raw = np.asarray(lev, dtype=float) > 0.5
    n = raw.size
    dur = sample_durations_s(t)
    starts, ends = _runs(raw)
    merged: list[list[int]] = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        if merged and float(np.sum(dur[merged[-1][1]:a])) <= bounce_s + 1e-9:
            merged[-1][1] = b  # a bounce: the flight goes on
        else:
            merged.append([a, b])
    flights = tuple((a, b) for a, b in merged if float(np.sum(dur[a:b])) >= hold_s - 1e-9)
    mask = np.zeros(n, dtype=bool)
    for a, b in flights:
        mask[a:b] = raw[a:b]
    liftoff = flights[0][0] if flights and flights[0][0] > 0 else None
    touchdown = flights[-1][1] if flights and flights[-1][1] < n else None
    return Levitation(flights=flights, mask=mask, liftoff_index=liftoff, touchdown_index=touchdown)


def cruise_mask(channels: Mapping[str, np.ndarray], v_max_m_s: float,
                lev: Levitation | None = None) -> np.ndarray:
    """(n,) bool: speed >= CRUISE_FRACTION x ``v_max_m_s`` and in a sustained flight."""
    lev = lev if lev is not None else levitation(channels)
    speed = np.asarray(channels["speed_m_s"], dtype=float)
    flying = lev.mask if lev is not None else np.zeros(speed.size, dtype=bool)
    return (speed >= CRUISE_FRACTION * v_max_m_s) & flying


def acceleration_end_index(channels: Mapping[str, np.ndarray]) -> int:
    """First sample at which the speed reference reaches its largest value (end of the acceleration)."""
    vref = np.asarray(channels["speed_ref_m_s"], dtype=float)
    return int(np.argmax(vref >= np.nanmax(vref) - 1e-9))


# --------------------------------------------------------------------------- current and wheels


def peak_current(channels: Mapping[str, np.ndarray], window: slice = slice(None)) -> int | None:
    """Index of the largest finite ``current_pu`` sample within ``window``, or None."""
    cur = channels.get("current_pu")
    if cur is None:
        return None
    idx = np.arange(len(cur))[window]
    c = np.asarray(cur, dtype=float)[window]
    ok = np.isfinite(c)
    if not ok.any():
        return None
    return int(idx[np.argmax(np.where(ok, c, -np.inf))])


def time_above_s(channels: Mapping[str, np.ndarray], threshold_pu: float = RATED_CURRENT_PU,
                 window: slice = slice(None)) -> float | None:
    """Time, s, with ``current_pu`` strictly above ``threshold_pu`` within ``window``; None without it."""
    cur, t = channels.get("current_pu"), channels.get("time_s")
    if cur is None or t is None:
        return None
    dur = sample_durations_s(t)[window]
    return float(np.sum(dur[np.asarray(cur, dtype=float)[window] > threshold_pu]))


def wheel_contact_time_s(channels: Mapping[str, np.ndarray], kind: str) -> float | None:
    """Time, s, with any wheel ``wheel_force_n/<kind>*`` pushing (> 0 N); None without such wheels."""
    forces = family(channels, "wheel_force_n", kind)
    t = channels.get("time_s")
    if forces is None or t is None:
        return None
    return time_where_s(t, np.any(forces > 0.0, axis=0))


def ride_comfort_metrics(channels: Mapping[str, np.ndarray], sample_rate_hz: float | None) -> dict:
    """ISO 2631-1 ride comfort of the secondary over the whole record (summary keys), None where undefined."""
    from .comfort import ride_comfort

    keys = ("ride_comfort_av_m_s2", "ride_comfort_awx_m_s2", "ride_comfort_awy_m_s2", "ride_comfort_awz_m_s2",
            "ride_comfort_band")
    axes = [channels.get(f"secondary_accel_{a}_m_s2") for a in "xyz"]
    if sample_rate_hz is None or any(a is None or len(a) < 2 for a in axes):
        return dict.fromkeys(keys)
    try:
        rc = ride_comfort(*axes, sample_rate_hz)
    except ValueError:  # non-finite samples, sample rate too low for the weighting
        return dict.fromkeys(keys)
    return dict(zip(keys, (rc["a_v"], rc["a_wx"], rc["a_wy"], rc["a_wz"], rc["band"])))


def ride_index_metrics(channels: Mapping[str, np.ndarray]) -> dict:
    """EN 12299 mean comfort N_MV and Sperling's Wz (vertical, lateral) of the secondary (summary keys
    ``ride_en12299_nmv``, ``ride_sperling_wz_z``, ``ride_sperling_wz_y``), None where undefined."""
    from .comfort import ride_indices

    keys = ("ride_en12299_nmv", "ride_sperling_wz_z", "ride_sperling_wz_y")
    t = channels.get("time_s")
    axes = [channels.get(f"secondary_accel_{a}_m_s2") for a in "xyz"]
    if t is None or len(t) < 2 or any(a is None or len(a) != len(t) for a in axes):
        return dict.fromkeys(keys)
    return ride_indices(t, *axes)


# --------------------------------------------------------------------------- trip


def trip_verdict(params: Params, channels: Mapping[str, np.ndarray], *, completed: bool,
                 reason: str | None) -> tuple[bool | None, str | None]:
    """``(trip_completed, trip_reason)``: was the trip done (module rules)? ``(None, None)`` for a test stand.

    ``completed``/``reason``: whether the simulation ran to its end, and why not. The reason,
    one line, says what happened: "never moved: ...", "stalled at 11.4 m of 117 m: ...",
    "overshot: ...", "did not follow the speed profile: ...", "the run ended at t = ... before
    the profile did: ...", "the simulation stopped: ...".
    """
    if params.scenario.mode != "run":
        return None, None
    if not completed:
        return False, f"the simulation stopped: {reason or 'unknown'}"
    t, station, speed = (channels.get(k) for k in ("time_s", "station_m", "speed_m_s"))
    pos_ref, speed_ref = channels.get("pos_ref_m"), channels.get("speed_ref_m_s")
    if any(x is None or not len(x) for x in (t, station, speed, pos_ref, speed_ref)):
        return False, "no record of the trip (time, station, speed and their references)"
    end_m = params.track.length_m - params.profile.stop_margin_m
    v_max = params.profile.v_max_m_s
    err = np.asarray(speed, float) - np.asarray(speed_ref, float)
    rms = float(np.sqrt(np.mean(err ** 2))) if np.isfinite(err).all() else math.inf
    worst = finite_max(np.abs(err)) or 0.0
    top = finite_max(np.abs(speed)) or 0.0
    final = float(station[-1])
    limit = _at_current_limit(params, channels)
    if abs(float(pos_ref[-1]) - end_m) > TRIP_STATION_TOL_M or abs(float(speed_ref[-1])) > 1e-6:
        return False, (f"the run ended at t = {float(t[-1]):.2f} s before the profile did: reference at "
                       f"{float(pos_ref[-1]):.1f} m of {end_m:.0f} m, vehicle at {final:.1f} m")
    if top < NEVER_MOVED_M_S:
        return False, f"never moved: max speed {top:.2f} m/s against the profile's {v_max:g} m/s" + limit
    if final < end_m - TRIP_STATION_TOL_M:
        return False, (f"stalled at {final:.1f} m of {end_m:.0f} m: max speed {top:.2f} m/s against the profile's "
                       f"{v_max:g} m/s" + limit)
    if final > end_m + TRIP_STATION_TOL_M:
        return False, f"overshot: stopped at {final:.1f} m, {final - end_m:.1f} m past the profile's end" + limit
    if rms > TRIP_SPEED_RMS_M_S or worst > TRIP_SPEED_MAX_M_S:
        return False, (f"did not follow the speed profile: speed error r.m.s. {rms:.2f} m/s, max {worst:.2f} m/s "
                       f"(at most {TRIP_SPEED_RMS_M_S:g} and {TRIP_SPEED_MAX_M_S:g})" + limit)
    return True, None


def _at_current_limit(params: Params, channels: Mapping[str, np.ndarray]) -> str:
    """"; current at its 1.6 pu limit for 3.0 s from t = 0.52 s", or "" if it never reached it."""
    cur, t = channels.get("current_pu"), channels.get("time_s")
    if cur is None or t is None:
        return ""
    lim = params.controller.current_limit_pu
    at = np.asarray(cur, float) >= AT_LIMIT_FRACTION * lim
    if not at.any():
        return ""
    first = int(np.argmax(at))
    return f"; current at its {lim:g} pu limit for {time_where_s(t, at):.1f} s from t = {float(t[first]):.2f} s"


def integral(time_s: np.ndarray, values: np.ndarray) -> float:
    """Integral over the record of ``values`` (n,), each sample weighted by its duration; non-finite ones left out."""
    values = np.asarray(values, float)
    ok = np.isfinite(values)
    return float(np.sum(values[ok] * sample_durations_s(time_s)[ok]))


def energy_in_j(channels: Mapping[str, np.ndarray]) -> float | None:
    """Electrical energy in, J: the integral of ``power_w``; None without it."""
    power, t = channels.get("power_w"), channels.get("time_s")
    return None if power is None or t is None else integral(t, power)
