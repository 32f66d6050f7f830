"""Each rule of :mod:`maglev_mj.metrics` pinned on its edge, on synthetic channels; the trip
verdict on real runs that never move and that stall."""

from __future__ import annotations

import math

import numpy as np
import pytest
import synthetic
from synthetic import synthetic_channels, synthetic_params

from maglev_mj import metrics as mx

DT = 1.0 / synthetic.RATE_HZ


def _record(lev: np.ndarray) -> dict[str, np.ndarray]:
    """Channels of a 1 kHz record with the given ``levitated`` flag (speed = sample index / 1000)."""
    n = lev.size
    t = (np.arange(n) + 1) * DT
    return {"time_s": t, "levitated": lev.astype(float), "speed_m_s": np.arange(n) * 1e-3}


def _samples(seconds: float) -> int:
    return int(round(seconds / DT))


def test_the_first_sample_and_a_short_hop_are_not_a_liftoff():
    lev = np.zeros(3000)
    lev[0] = 1.0  # the recorder's first sample: undeflected wheels
    lev[1000:1020] = 1.0  # a 20 ms hop ...
    lev[1072:2500] = 1.0  # ... 52 ms back on the wheels, then the flight (the baseline's pattern)
    lv = mx.levitation(_record(lev))
    assert lv.liftoff_index == 1072 and lv.touchdown_index == 2500
    assert lv.flights == ((1072, 2500),)
    assert not lv.mask[0] and not lv.mask[1000:1020].any()


@pytest.mark.parametrize("hold_offset, sustained", [(0, True), (-1, False)])
def test_liftoff_hold_edge(hold_offset, sustained):
    """A flight of exactly LIFTOFF_HOLD_S is sustained; one sample shorter is a hop."""
    n_fly = _samples(mx.LIFTOFF_HOLD_S) + hold_offset
    lev = np.zeros(2000)
    lev[300:300 + n_fly] = 1.0
    lv = mx.levitation(_record(lev))
    assert (lv.liftoff_index == 300) is sustained
    assert (lv.touchdown_index == 300 + n_fly) is sustained
    assert lv.mask.sum() == (n_fly if sustained else 0)


@pytest.mark.parametrize("gap_offset, bridged", [(0, True), (1, False)])
def test_bounce_edge(gap_offset, bridged):
    """A wheel contact of exactly BOUNCE_S is a bounce inside the flight; one sample longer a landing.

    Each half flies 0.4 s (< LIFTOFF_HOLD_S): only bridged do they make one sustained flight.
    """
    n_gap = _samples(mx.BOUNCE_S) + gap_offset
    lev = np.zeros(2000)
    lev[100:500] = 1.0
    lev[500 + n_gap:900 + n_gap] = 1.0
    lv = mx.levitation(_record(lev))
    if bridged:
        assert lv.flights == ((100, 900 + n_gap),)
        assert lv.liftoff_index == 100 and lv.touchdown_index == 900 + n_gap
        assert not lv.mask[500:500 + n_gap].any(), "the bounce's samples are on the wheels"
    else:
        assert lv.flights == () and lv.liftoff_index is None and lv.touchdown_index is None


def test_hops_with_wheel_impacts_are_not_a_flight():
    """The baseline at 10 kHz PWM: a 29 ms hop, 17 ms on the wheels, a 6 ms hop, 29 ms on the wheels, then the
    flight. Contacts as long as a wheel impact (half of 1 / 22 Hz = 23 ms) are landings, a 10 ms graze is not:
    the lift-off is the start of the flight, as at 5 kHz (where the vehicle sits 52 ms on its wheels)."""
    lev = np.zeros(4000)
    lev[1000:1029] = 1.0
    lev[1046:1052] = 1.0
    lev[1081:3500] = 1.0
    lev[2000:2010] = 0.0  # a 10 ms graze in the flight
    lv = mx.levitation(_record(lev))
    assert lv.liftoff_index == 1081 and lv.flights == ((1081, 3500),)
    lev[2000:2011] = 0.0  # 11 ms: a landing, and two flights
    lv = mx.levitation(_record(lev))
    assert lv.flights == ((1081, 2000), (2011, 3500)) and lv.liftoff_index == 1081 and lv.touchdown_index == 3500


def test_a_third_of_a_second_is_a_hop_and_two_thirds_a_flight():
    lev = np.zeros(3000)
    lev[100:400] = 1.0
    lev[1000:1600] = 1.0
    lv = mx.levitation(_record(lev))
    assert lv.flights == ((1000, 1600),)


def test_relift_after_a_contact_is_not_the_liftoff():
    """The 11 500 kg pattern: a 3 s flight, a long contact in the curve, the re-lift, the landing."""
    lev = np.zeros(9000)
    lev[0] = 1.0
    lev[1000:4000] = 1.0  # first flight, 3 s
    lev[4005:4100] = 1.0  # 5 ms bounce (bridged)
    lev[4300:8000] = 1.0  # after 200 ms on the guidance and start-off wheels: the longer re-lift
    lv = mx.levitation(_record(lev))
    assert lv.liftoff_index == 1000 and lv.touchdown_index == 8000
    assert lv.flights == ((1000, 4100), (4300, 8000))
    assert lv.span == slice(1000, 8000)


def test_record_that_starts_or_ends_in_flight():
    lev = np.ones(2000)
    lv = mx.levitation(_record(lev))
    assert lv.flights == ((0, 2000),) and lv.liftoff_index is None and lv.touchdown_index is None
    assert mx.levitation({"time_s": np.arange(3) * 1.0}) is None


def test_rated_current_is_strictly_above_one_pu():
    """Samples at exactly 1.0 pu do not count, samples at 1.05 pu do: a threshold of 1.1 pu or
    ``>= 1.0`` changes the time by 50 ms each."""
    ch = synthetic_channels(synthetic_params())
    n_above = synthetic.ABOVE_RATED.stop - synthetic.ABOVE_RATED.start
    assert mx.time_above_s(ch) == pytest.approx(n_above * DT, abs=DT / 2)
    assert mx.RATED_CURRENT_PU == 1.0
    assert np.all(ch["current_pu"][synthetic.AT_RATED] == 1.0)
    assert mx.time_above_s(ch, 1.1) == pytest.approx((n_above - 50) * DT, abs=DT / 2)
    # the window: only the acceleration part
    assert mx.time_above_s(ch, window=slice(0, 800)) == pytest.approx(100 * DT, abs=DT / 2)


def test_peak_current_ignores_non_finite_samples():
    ch = synthetic_channels(synthetic_params())
    assert mx.peak_current(ch) == 800
    ch["current_pu"] = ch["current_pu"].copy()
    ch["current_pu"][10] = np.nan
    ch["current_pu"][20] = np.inf
    assert mx.peak_current(ch) == 800
    assert mx.peak_current(ch, window=slice(0, 700)) == 650  # the first sample of the 1.0 pu plateau


def test_cruise_edge():
    p = synthetic_params()
    ch = synthetic_channels(p)
    v_max = 8.0
    ch["speed_m_s"] = np.full(synthetic.N, mx.CRUISE_FRACTION * v_max)
    ch["speed_m_s"][1000] = np.nextafter(mx.CRUISE_FRACTION * v_max, 0.0)
    m = mx.cruise_mask(ch, v_max)
    assert m[synthetic.LIFTOFF_INDEX:1000].all() and not m[1000]
    assert not m[:synthetic.LIFTOFF_INDEX].any() and not m[synthetic.TOUCHDOWN_INDEX:].any()


def test_wheel_contact_counts_a_force_above_zero():
    ch = synthetic_channels(synthetic_params())
    ch["wheel_force_n/vertical_limit_left_rear"][700] = 1e-9
    assert mx.wheel_contact_time_s(ch, "vertical_limit_") == pytest.approx(0.051, abs=DT / 2)
    assert mx.wheel_contact_time_s(ch, "nothing_") is None


def test_acceleration_end_and_energy():
    ch = synthetic_channels(synthetic_params())
    i = mx.acceleration_end_index(ch)
    assert ch["speed_ref_m_s"][i] == ch["speed_ref_m_s"].max() and i == int(np.argmax(ch["speed_ref_m_s"]))
    assert mx.energy_in_j(ch) == pytest.approx(synthetic.POWER_W * 2.0)


# --------------------------------------------------------------------------- trip verdict


def _trip(**changes):
    """A synthetic record of a trip that reaches the end station (baseline parameters)."""
    p = synthetic_params()
    ch = synthetic_channels(p)
    end = p.track.length_m - p.profile.stop_margin_m
    n = synthetic.N
    ch["pos_ref_m"] = np.linspace(p.profile.start_station_m, end, n)
    ch["station_m"] = ch["pos_ref_m"].copy()
    ch["speed_ref_m_s"] = ch["speed_ref_m_s"].copy()
    ch["speed_ref_m_s"][-1] = 0.0
    ch["speed_m_s"] = ch["speed_ref_m_s"].copy()
    for k, v in changes.items():
        ch[k] = v(ch) if callable(v) else v
    return p, ch, end


def test_trip_completed_within_tolerances_and_not_beyond():
    p, ch, end = _trip()
    assert mx.trip_verdict(p, ch, completed=True, reason=None) == (True, None)
    # the station tolerance, on its edge
    p, ch, end = _trip(station_m=lambda c: c["station_m"] + np.r_[np.zeros(synthetic.N - 1), -0.999])
    assert mx.trip_verdict(p, ch, completed=True, reason=None)[0] is True
    p, ch, end = _trip(station_m=lambda c: c["station_m"] + np.r_[np.zeros(synthetic.N - 1), -1.001])
    ok, why = mx.trip_verdict(p, ch, completed=True, reason=None)
    assert ok is False and why.startswith(f"stalled at {end - 1.001:.1f} m of {end:.0f} m")
    p, ch, end = _trip(station_m=lambda c: c["station_m"] + np.r_[np.zeros(synthetic.N - 1), 1.5])
    ok, why = mx.trip_verdict(p, ch, completed=True, reason=None)
    assert ok is False and why.startswith("overshot: stopped at")
    # the largest speed error, on its edge
    for bump, ok in ((0.999 * mx.TRIP_SPEED_MAX_M_S, True), (1.001 * mx.TRIP_SPEED_MAX_M_S, False)):
        p, ch, _ = _trip(speed_m_s=lambda c, b=bump: c["speed_m_s"] + np.r_[b, np.zeros(synthetic.N - 1)])
        assert mx.trip_verdict(p, ch, completed=True, reason=None)[0] is ok
    # the r.m.s. speed error, on its edge
    for e, ok in ((0.999 * mx.TRIP_SPEED_RMS_M_S, True), (1.001 * mx.TRIP_SPEED_RMS_M_S, False)):
        p, ch, _ = _trip(speed_m_s=lambda c, e=e: c["speed_m_s"] + e)
        ok_, why = mx.trip_verdict(p, ch, completed=True, reason=None)
        assert ok_ is ok and (ok or why.startswith("did not follow the speed profile"))


def test_trip_reasons_for_a_stopped_simulation_a_short_run_and_a_test_stand():
    p, ch, _ = _trip()
    assert mx.trip_verdict(p, ch, completed=False, reason="diverged at t = 1 s") == (
        False, "the simulation stopped: diverged at t = 1 s")
    p, ch, _ = _trip(pos_ref_m=lambda c: c["pos_ref_m"] * 0.5)
    ok, why = mx.trip_verdict(p, ch, completed=True, reason=None)
    assert ok is False and "before the profile did" in why
    # on the edge: the reference 1.001 m short of the end has not finished; 0.999 m short it has
    for short, finished in ((1.001, False), (0.999, True)):
        p, ch, end = _trip(pos_ref_m=lambda c, d=short: c["pos_ref_m"] - d * (np.arange(synthetic.N) == synthetic.N - 1),
                           station_m=lambda c, d=short: c["station_m"] - d * (np.arange(synthetic.N) == synthetic.N - 1))
        ok, why = mx.trip_verdict(p, ch, completed=True, reason=None)
        assert ok is finished and (finished or "before the profile did" in why), why
    p, ch, end = _trip(speed_m_s=np.full(synthetic.N, 0.049), station_m=lambda c: np.full(synthetic.N, 3.0))
    assert mx.trip_verdict(p, ch, completed=True, reason=None)[1].startswith("never moved: max speed 0.05 m/s")
    p, ch, end = _trip(speed_m_s=np.full(synthetic.N, 0.051), station_m=lambda c: np.full(synthetic.N, 3.0))
    assert mx.trip_verdict(p, ch, completed=True, reason=None)[1].startswith("stalled at 3.0 m")
    stand = p.replace({"scenario.mode": "locked_rotor"})
    assert mx.trip_verdict(stand, ch, completed=True, reason=None) == (None, None)


#: the DC link sagging to 40 % at 1 s, for good: a drive that cannot reach the profile's speed (a 15 % grade, used
#: before, no longer stalls the vehicle: it was the motion observer's re-acquisition keeping the speed its model had
#: run up -- 47 m/s beside a vehicle come to rest -- that braked it to a stop at 92 m)
WEAK_SUPPLY = {"faults.dc_sag_s": 1.0, "faults.dc_sag_fraction": 0.6}


@pytest.fixture(scope="module")
def bad_trips():
    from maglev_mj import run_scenario

    return {name: run_scenario("scenarios/baseline.toml", ov).summary
            # never moves: the drive's power is lost 1 ms in (a vehicle of 1e30 kg, used before, is refused now:
            # no guideway lifts it, maglev_mj.lift_bound)
            for name, ov in (("never_moves", {"faults.power_off_s": 0.001}), ("stalls", WEAK_SUPPLY))}


def test_a_vehicle_that_never_moves_did_not_complete_its_trip(bad_trips):
    s = bad_trips["never_moves"]
    assert s["completed"] is True and s["trip_completed"] is False
    assert s["trip_reason"].startswith("never moved: max speed 0.00 m/s against the profile's 10 m/s")
    assert "current at its 1.6 pu limit" not in s["trip_reason"]  # no power, no current
    assert s["liftoff_speed_m_s"] is None and s["min_lev_gap_m"] is None  # the first sample is not a flight


def test_a_vehicle_that_stalls_on_a_weak_supply_did_not_complete_its_trip(bad_trips):
    s = bad_trips["stalls"]
    assert s["completed"] is True and s["trip_completed"] is False
    assert s["trip_reason"].startswith(f"stalled at {s['final_station_m']:.1f} m of 117 m")
    # on 40 % of its DC link from 1 s the drive's voltage limit meets the back-EMF at a few m/s: at its current
    # limit through the drag peak and after, the vehicle falls behind its profile (6 m/s at most) and is short of
    # the end when the run's time is up
    assert "current at its 1.6 pu limit" in s["trip_reason"]
    assert s["final_station_m"] < 117.0 - 10.0 and s["max_speed_m_s"] < 7.0


def test_a_stall_at_the_current_limit_says_so_and_one_below_it_does_not():
    lim = synthetic_params().controller.current_limit_pu
    for level, said in ((lim, True), (0.9 * mx.AT_LIMIT_FRACTION * lim, False)):
        p, ch, end = _trip(station_m=lambda c: np.minimum(c["station_m"], 11.4),
                           current_pu=np.full(synthetic.N, level))
        ok, why = mx.trip_verdict(p, ch, completed=True, reason=None)
        assert ok is False and why.startswith("stalled at 11.4 m")
        assert ("current at its 1.6 pu limit for" in why) is said, why
    p, ch, end = _trip(station_m=lambda c: np.minimum(c["station_m"], 11.4))
    del ch["current_pu"]  # no current recorded: no clause, still a verdict
    assert mx.trip_verdict(p, ch, completed=True, reason=None)[1].endswith("m/s")


def test_sample_durations_on_their_edges():
    assert mx.sample_durations_s(np.array([0.5])).tolist() == [0.5]  # one sample: from t = 0
    assert mx.sample_durations_s(np.array([-0.5])).tolist() == [0.0]
    assert mx.sample_durations_s(np.array([np.nan])).tolist() == [0.0]
    d = mx.sample_durations_s(np.array([1.0, 1.001, 1.002, 1.0015, 1.003]))
    assert d == pytest.approx([0.001, 0.001, 0.001, 0.0, 0.0015])  # a step back (-0.5 ms) counts 0
    d = mx.sample_durations_s(np.array([1.0, 1.001, 0.4, 1.002]))
    assert d[2] == 0.0  # however far back


def test_runs_of_a_mask_that_ends_on_either_value():
    starts, ends = mx._runs(np.array([True, False]))
    assert starts.tolist() == [0] and ends.tolist() == [1]
    starts, ends = mx._runs(np.array([False, True, True]))
    assert starts.tolist() == [1] and ends.tolist() == [3]
    starts, ends = mx._runs(np.array([False, False]))
    assert starts.size == 0 and ends.size == 0


def test_ride_comfort_of_a_record_and_of_none():
    ch = synthetic_channels(synthetic_params())
    rc = mx.ride_comfort_metrics(ch, synthetic.RATE_HZ)
    assert all(rc[k] is not None and np.isfinite(rc[k]) and rc[k] > 0 for k in
               ("ride_comfort_av_m_s2", "ride_comfort_awx_m_s2", "ride_comfort_awy_m_s2", "ride_comfort_awz_m_s2"))
    assert isinstance(rc["ride_comfort_band"], str)
    short = {k: v[:1] for k, v in ch.items()}
    assert set(mx.ride_comfort_metrics(short, synthetic.RATE_HZ).values()) == {None}
    assert set(mx.ride_comfort_metrics(ch, None).values()) == {None}
    partial = dict(ch)
    del partial["secondary_accel_y_m_s2"]
    assert set(mx.ride_comfort_metrics(partial, synthetic.RATE_HZ).values()) == {None}


def _ringing_record() -> dict[str, np.ndarray]:
    """1 kHz, 10 m/s from station 80 m: a right guidance wheel pushing in samples 100-199, segment
    lateral offsets of 2 mm and -6 mm (the latter only up to station 95 m)."""
    n = 2000
    t = (np.arange(n) + 1) * DT
    station = 80.0 + 10.0 * t
    guide = np.zeros(n)
    guide[100:200] = 50.0
    a = np.full(n, 0.002)
    b = np.where(station < 95.0, -0.006, 0.001)
    return {"time_s": t, "station_m": station, "wheel_force_n/guidance_right_front": guide,
            "wheel_force_n/guidance_left_front": np.zeros(n), "lateral_m/left_0": a, "lateral_m/right_0": b}


def test_last_guidance_contact_station_is_the_last_pushing_sample():
    ch = _ringing_record()
    assert mx.last_contact_station_m(ch, "guidance") == pytest.approx(ch["station_m"][199])
    ch["wheel_force_n/guidance_right_front"][:] = 0.0
    assert mx.last_contact_station_m(ch, "guidance") is None  # never touches
    assert mx.last_contact_station_m(ch, "start_off") is None  # no such wheels


def test_max_lateral_after_a_station_includes_the_station_and_nothing_before():
    ch = _ringing_record()
    i95 = int(np.argmax(ch["station_m"] >= 95.0))
    assert mx.max_lateral_after_m(ch, ch["station_m"][i95]) == pytest.approx(0.002)
    assert mx.max_lateral_after_m(ch, ch["station_m"][i95 - 1]) == pytest.approx(0.006)  # the last -6 mm sample
    assert mx.max_lateral_after_m({"time_s": ch["time_s"], "station_m": ch["station_m"]}, 0.0) is None


def test_ripple_ratio_of_a_sine_on_a_mean_and_its_window():
    t = (np.arange(4000) + 1) * DT
    iq = 240.0 + 12.0 * np.sqrt(2.0) * np.sin(2 * np.pi * 10.0 * t)  # 12 A r.m.s. on 240 A: 5 %
    iq[t > 3.0] = 0.0  # outside the window: ignored
    ch = {"time_s": t, "iq_cmd_a": iq}
    assert mx.ripple_ratio(ch, "iq_cmd_a", t0_s=1.0, t1_s=3.0) == pytest.approx(0.05, rel=1e-3)
    assert mx.ripple_ratio(ch, "iq_cmd_a", t0_s=1.0, t1_s=3.5) > 0.5  # the window's edge includes the drop
    assert mx.ripple_ratio(ch, "iq_cmd_a", t0_s=5.0, t1_s=6.0) is None  # no samples
    assert mx.ripple_ratio(ch, "iq_cmd_a", t0_s=3.5, t1_s=3.9) is None  # zero mean


def test_the_instantaneous_releases_verdict_is_the_filtered_peak():
    """A 6 pu step of 100 kW from 1 s and a 20 ms burst of 6 pu: through the 20 ms filter the step reaches 6 pu,
    the burst ``6 (1 - 1/e)`` = 3.79 pu (to the record's 1 ms sampling: 1e-9 here, exact steps); at 4.5 pu the step's
    substation is over, the burst's within; the required rating is the filtered peak over 4.5 pu where it exceeds the
    short-time load's; a non-uniform record gives the same filter; without a release, no verdict."""
    dt = 1e-3
    t = (np.arange(3000) + 1) * dt
    p = np.vstack([np.where(t > 1.0, 6e5, 0.0), np.where((t > 1.0) & (t <= 1.02 + 1e-9), 6e5, 0.0)])
    d = mx.substation_duty(t, p, rating_w=1e5, overload_pu=3.0, overload_s=60.0, instantaneous_pu=4.5,
                           instantaneous_s=0.02)
    assert d["instantaneous_peak_w"][0] == pytest.approx(6e5 * (1 - math.exp(-2000 * dt / 0.02)), rel=1e-9)
    assert d["instantaneous_peak_w"][1] == pytest.approx(6e5 * (1 - math.exp(-1.0)), rel=1e-9)
    assert d["instantaneous_within_rating"] is False and d["within_rating"] is False
    assert d["required_rating_w"][0] == pytest.approx(d["instantaneous_peak_w"][0] / 4.5, rel=1e-12)
    assert d["required_rating_w"][1] == pytest.approx(max(d["short_time_w"][1] / 3.0, 3.79e5 / 4.5), rel=1e-3)
    one = mx.substation_duty(t, p[1:], rating_w=1e5, overload_pu=3.0, overload_s=60.0, instantaneous_pu=4.5)
    assert one["instantaneous_within_rating"] is True and one["within_rating"] is True
    uneven = np.sort(np.concatenate([t, t[:-1] + 0.3 * dt]))  # the same load, sampled twice as often in places
    q = np.vstack([np.interp(uneven, t, row, left=0.0) for row in p])
    q[:, np.searchsorted(uneven, 1.0, side="right")] = 6e5  # the step's first interval, held at the sample ending it
    f = mx.release_filtered(uneven, q, 0.02)
    assert f[0].max() == pytest.approx(d["instantaneous_peak_w"][0], rel=1e-9)
    none = mx.substation_duty(t, p, rating_w=1e5, overload_pu=3.0, overload_s=60.0)
    assert none["instantaneous_peak_w"] is None and none["instantaneous_within_rating"] is None


def test_substation_duty_against_brute_force_windows_and_its_verdicts():
    """The short-time load is the largest mean of |P| over any window; on a uniform record and a window of whole
    samples that is the largest sum of that many consecutive samples (brute force), to rounding. The energy per
    train, the rated headway and the two verdicts follow from it, each flipped by a rating just either side; the
    regulation limit from the largest draw."""
    rng = np.random.default_rng(3)
    dt, n, k = 0.1, 900, 600  # 90 s at 10 Hz, a 60 s window
    t = (np.arange(n) + 1) * dt
    p = rng.normal(0.0, 1e6, (3, n)) * (rng.random((3, n)) < 0.3)  # bursts of either sign: |P| heats either way
    d = mx.substation_duty(t, p, rating_w=4e5, overload_pu=3.0, overload_s=k * dt, trains=2, headway_s=50.0)
    a = np.abs(p)
    brute = [max(a[j, i:i + k].sum() for i in range(n - k + 1)) / k for j in range(3)]
    assert d["short_time_w"] == pytest.approx(brute, rel=1e-9)
    assert d["peak_w"] == pytest.approx(a.max(axis=1).tolist(), rel=0)
    energy = a.sum(axis=1) * dt / 2  # per train
    assert d["energy_per_train_kwh"] == pytest.approx((energy / 3.6e6).tolist(), rel=1e-12)
    assert d["rated_headway_s"] == pytest.approx((energy / 4e5).tolist(), rel=1e-12)
    r_short = max(brute) / 3.0  # the least rating the short-time load allows
    for rating, headway, short_ok, cont_ok in (
            (r_short * 1.001, energy.max() / (r_short * 1.001) * 1.01, True, True),
            (r_short * 0.999, None, False, None),
            (4e5, energy.max() / 4e5 * 0.99, None, False)):
        d = mx.substation_duty(t, p, rating_w=rating, overload_pu=3.0, overload_s=k * dt, trains=2, headway_s=headway)
        if short_ok is not None:
            assert d["short_time_within_rating"] is short_ok
        if cont_ok is not None or headway is None:
            assert d["continuous_within_rating"] is cont_ok
        assert d["within_rating"] is all(v for v in (d["short_time_within_rating"], d["continuous_within_rating"])
                                         if v is not None)
    unrated = mx.substation_duty(t, p, rating_w=0.0, overload_pu=3.0, overload_s=60.0, trains=2, headway_s=50.0)
    assert unrated["rated_headway_s"] is None and unrated["within_rating"] is None
    # the required rating: the least that is within both verdicts (the worst substation's), at 50 s headway
    need = unrated["required_rating_max_w"]
    assert need == max(unrated["required_rating_w"])
    for factor, ok in ((1.0 + 1e-9, True), (1.0 - 1e-6, False)):
        d = mx.substation_duty(t, p, rating_w=need * factor, overload_pu=3.0, overload_s=60.0, trains=2, headway_s=50.0)
        assert d["within_rating"] is ok
    # the voltage's limit: the largest draw (P > 0; not |P|) is what a source behind a resistance must carry,
    # rating / (4 regulation); a substation that only took energy back has none
    d = mx.substation_duty(t, p, rating_w=4e5, overload_pu=3.0, overload_s=60.0)
    assert d["peak_draw_w"] == p.max(axis=1).tolist() and all(x > 0 for x in d["peak_draw_w"])
    assert d["regulation_limit_pu"] == pytest.approx((4e5 / (4 * p.max(axis=1))).tolist(), rel=1e-15)
    assert d["regulation_limit_min_pu"] == min(d["regulation_limit_pu"])
    # with the inverters' undervoltage protection at 0.67 pu the link must stay above it, V = V_0 - R P / V >= u V_0,
    # which holds to P = u (1 - u) V_0^2 / R; a protection below half the link changes nothing (the collapse is first)
    guarded = mx.substation_duty(t, p, rating_w=4e5, overload_pu=3.0, overload_s=60.0, link_floor_pu=0.67)
    assert guarded["regulation_limit_pu"] == pytest.approx((0.67 * 0.33 * 4e5 / p.max(axis=1)).tolist(), rel=1e-15)
    for u in (0.4, 0.5):
        assert mx.substation_duty(t, p, rating_w=4e5, overload_pu=3.0, overload_s=60.0,
                                  link_floor_pu=u)["regulation_limit_pu"] == d["regulation_limit_pu"]
    back = mx.substation_duty(t, -np.abs(p[:1]), rating_w=4e5, overload_pu=3.0, overload_s=60.0)
    assert back["peak_draw_w"] == [0.0] and back["regulation_limit_pu"] == [None]
    assert back["regulation_limit_min_pu"] is None
    assert unrated["regulation_limit_pu"] == [None] * 3 and unrated["regulation_limit_min_pu"] is None
    # a record shorter than the window: its whole mean (never less than the window's mean with the rest unloaded)
    short = mx.substation_duty(t[:100], p[:, :100], rating_w=1.0, overload_pu=3.0, overload_s=60.0)
    assert short["short_time_w"] == pytest.approx(a[:, :100].mean(axis=1).tolist(), rel=1e-12)


def test_trailing_mean_is_the_last_window_and_nan_before_one():
    """On a uniform record, the mean of the window's samples ending at each one; NaN until a whole window has
    passed; its largest value the short-time load of a window that ends on a sample (substation_duty's, at most)."""
    t = (np.arange(50) + 1) * 0.5
    v = np.random.default_rng(5).random(50)
    m = mx.trailing_mean(t, v, 5.0)  # ten samples
    assert np.isnan(m[:9]).all() and np.isfinite(m[9:]).all()
    assert m[9:] == pytest.approx([v[i - 9:i + 1].mean() for i in range(9, 50)], rel=1e-12)
    duty = mx.substation_duty(t, v[None, :], rating_w=1.0, overload_pu=3.0, overload_s=5.0)
    assert np.nanmax(m) == pytest.approx(duty["short_time_w"][0], rel=1e-12)


def test_line_power_leaves_out_a_records_nan_padding():
    """A line's channels pad a train that ended earlier with NaN: those rows are no samples (not a substation's
    load at a garbage index), so the padded record gives the unpadded one's power."""
    t = (np.arange(100) + 1) * 0.1
    tr = {"time_s": t, "station_m": np.linspace(0.0, 2500.0, 100), "substation_power_w": np.full(100, 1e5)}
    pad = {k: np.concatenate([v, np.full(20, np.nan)]) for k, v in tr.items()}
    a = mx.line_power([tr], substation_spacing_m=1000.0)
    b = mx.line_power([pad], substation_spacing_m=1000.0)
    assert np.array_equal(a["per_substation_w"], b["per_substation_w"]) and a["per_substation_w"].shape == (3, 100)
