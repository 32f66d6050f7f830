"""The drives' thermal protection (``inverter.junction_*``, ``heatsink_*``, ``thermal_trip``; drive/thermal.py): the
replicas against their closed form, the trip and what it does to the terminals, the recorded replicas against the
recorded currents, the summary's verdict, and the active short circuit that the protection ends."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.drive.faults import TERMINALS, drive_faults, terminal_state
from maglev_mj.drive.thermal import TH, replica_gains, thermal_update, trip_time_s
from maglev_mj.errors import ScenarioError
from maglev_mj.params import FaultParams, InverterParams, load_scenario
from maglev_mj.sim import Simulation, run_scenario

BASELINE = str(Path(__file__).resolve().parent.parent / "scenarios" / "baseline.toml")
T = 2e-4  # s: the 5 kHz period
I_REF = 600.0  # A: the test vehicle's 1 pu


def _bank(inverter: InverterParams, n: int = 1, trip: bool = True):
    """The thermal fields of a DriveBank for ``n`` drives (what :func:`thermal_update` reads)."""
    return SimpleNamespace(thermal=np.zeros((len(TH), n)), thermal_per_a2=1.0 / I_REF ** 2,
                           thermal_gain=np.array(replica_gains(inverter, T)),
                           thermal_limit_pu2=np.array([inverter.junction_limit_pu ** 2, inverter.heatsink_limit_pu ** 2]),
                           thermal_trip=trip, thermal_reset=0.0)


def _hold(db, current_pu: float, seconds: float, j: int = 0) -> int | None:
    """``seconds`` of a constant current ``current_pu`` (at a turning angle: only |i| counts) into drive ``j``; the
    first period whose update tripped it (None: none)."""
    first = None
    for k in range(int(round(seconds / T))):
        was = db.thermal[TH.tripped, j]
        thermal_update.py_func(db, j, current_pu * I_REF * complex(math.cos(0.1 * k), math.sin(0.1 * k)))
        if first is None and was == 0.0 and db.thermal[TH.tripped, j] != 0.0:
            first = k
    return first


def test_each_replica_is_the_first_order_lag_of_the_current_squared():
    """From cold, 1.5 pu for 2 s: the junction replica (1 s) at ``x^2 (1 - exp(-t / tau))`` period by period (the step
    is exact for a current constant over its period), the heatsink replica (300 s) likewise; then 2 s at zero: each
    falls as ``exp(-t / tau)``."""
    inv = InverterParams()
    db = _bank(inv, trip=False)
    _hold(db, 1.5, 2.0)
    t = 2.0
    assert db.thermal[TH.junction_pu2, 0] == pytest.approx(2.25 * -math.expm1(-t / 1.0), rel=1e-9)
    assert db.thermal[TH.heatsink_pu2, 0] == pytest.approx(2.25 * -math.expm1(-t / 300.0), rel=1e-9)
    j0, h0 = db.thermal[TH.junction_pu2, 0], db.thermal[TH.heatsink_pu2, 0]
    _hold(db, 0.0, 2.0)
    assert db.thermal[TH.junction_pu2, 0] == pytest.approx(j0 * math.exp(-2.0), rel=1e-9)
    assert db.thermal[TH.heatsink_pu2, 0] == pytest.approx(h0 * math.exp(-2.0 / 300.0), rel=1e-9)
    assert db.thermal[TH.tripped, 0] == 0.0  # above the junction's limit for a while, but the protection is off
    assert math.sqrt(j0) > inv.junction_limit_pu * 0.5


@pytest.mark.parametrize("current_pu, replica, start_pu", [(4.3, "junction", 0.0), (3.0, "junction", 1.0),
                                                           (1.5, "heatsink", 1.0), (1.6, "heatsink", 0.0)])
def test_the_trip_comes_when_the_closed_form_says(current_pu, replica, start_pu):
    """A constant current trips the replica it is above at ``tau ln((x^2 - x0^2) / (x^2 - L^2))`` from ``x0``, to
    the period. The defaults' claims: 4.3 pu (the active short circuit's steady current) trips the junction in 0.24 s;
    1.5 pu after long at 1 pu trips the heatsink in 55 s (the usual drive overload rating, 150 % for 60 s)."""
    inv = InverterParams()
    db = _bank(inv)
    row = TH.junction_pu2 if replica == "junction" else TH.heatsink_pu2
    db.thermal[row, 0] = start_pu ** 2
    tau, limit = ((inv.junction_time_constant_s, inv.junction_limit_pu) if replica == "junction"
                  else (inv.heatsink_time_constant_s, inv.heatsink_limit_pu))
    expect = trip_time_s(current_pu, limit, tau, start_pu)
    k = _hold(db, current_pu, expect + 0.01)
    assert k is not None and (k + 1) * T == pytest.approx(expect, abs=T)
    assert db.thermal[row, 0] >= limit ** 2
    if (current_pu, start_pu) == (4.3, 0.0):
        assert expect == pytest.approx(0.24, abs=0.005)
    if (current_pu, start_pu) == (1.5, 1.0):
        assert expect == pytest.approx(55.2, abs=0.1)


def test_the_trip_is_latched_and_per_drive_and_below_the_limits_nothing_trips():
    inv = InverterParams()
    db = _bank(inv, n=2)
    _hold(db, 1.05, 5.0, j=1)  # below both limits: never
    assert db.thermal[TH.tripped, 1] == 0.0 and trip_time_s(1.05, inv.heatsink_limit_pu, 300.0) == math.inf
    assert _hold(db, 5.0, 0.5, j=0) is not None
    _hold(db, 0.0, 30.0, j=0)  # cooled right down: still tripped
    assert db.thermal[TH.tripped, 0] == 1.0 and db.thermal[TH.junction_pu2, 0] < 1e-6
    assert db.thermal[TH.tripped, 1] == 0.0  # the other drive is not touched
    assert trip_time_s(3.0, 2.0, 1.0, start_pu=2.5) == 0.0


def test_a_tripped_drive_freewheels_whatever_its_safe_state_but_a_failed_short_stays_shorted():
    none = drive_faults(FaultParams())
    assert terminal_state(none, False, 0.0, 10.0, False, True, 0, 1.0) == TERMINALS.diodes
    assert terminal_state(none, True, 0.0, 10.0, False, True, 0, 1.0) == TERMINALS.diodes  # not the safe state's short
    assert terminal_state(none, True, 0.0, 10.0, True, True, 0, 1.0) == TERMINALS.diodes  # blocked as well
    short = drive_faults(FaultParams(short_circuit_s=0.5, short_circuit_index=0, short_circuit_duration_s=1.0))
    assert terminal_state(short, True, 0.0, 10.0, False, True, 0, 1.0) == TERMINALS.shorted  # a switch failed short
    assert terminal_state(short, True, 0.0, 10.0, False, True, 0, 2.0) == TERMINALS.open  # until its contactor opens


def test_a_tripped_drive_resets_once_its_replicas_have_cooled_to_the_reset_level_and_trips_again():
    """``inverter.thermal_reset_utilisation`` 0.8, junction limit 1 pu: 1.5 pu trips it (one trip); with its current
    gone the junction replica falls as ``exp(-t / 1 s)`` and the trip resets when it is down to 0.8 of the limit's
    square, ``tau ln(theta_trip / (0.8 L^2))`` after the trip (to the period); the heatsink's, 300 s, is far below its
    reset level. Heated again, it trips again (two trips). Latched (0), it never resets."""
    inv = InverterParams(junction_limit_pu=1.0, thermal_trip=True, thermal_reset_utilisation=0.8)
    db = _bank(inv)
    db.thermal_reset = 0.8
    first = _hold(db, 1.5, 1.0)
    assert first == pytest.approx(trip_time_s(1.5, 1.0, 1.0) / T, abs=1)
    assert db.thermal[TH.trips, 0] == 1.0 and db.thermal[TH.tripped, 0] == 1.0
    theta = db.thermal[TH.junction_pu2, 0]
    k = 0
    while db.thermal[TH.tripped, 0] != 0.0:
        thermal_update.py_func(db, 0, 0j)
        k += 1
    assert k * T == pytest.approx(1.0 * math.log(theta / 0.8), abs=T)
    assert db.thermal[TH.heatsink_pu2, 0] < 0.8 * 1.1 ** 2
    assert _hold(db, 1.5, 1.0) is not None and db.thermal[TH.trips, 0] == 2.0
    latched = _bank(InverterParams(junction_limit_pu=1.0))
    _hold(latched, 1.5, 1.0)
    _hold(latched, 0.0, 5.0)
    assert latched.thermal[TH.tripped, 0] == 1.0 and latched.thermal[TH.trips, 0] == 1.0


def test_a_reset_level_without_the_trip_is_a_one_line_error():
    with pytest.raises(ScenarioError, match="inverter.thermal_reset_utilisation") as e:
        load_scenario(BASELINE, {"inverter.thermal_reset_utilisation": 0.8})
    assert "needs inverter.thermal_trip = true" in str(e.value) and "\n" not in str(e.value)


@pytest.fixture(scope="module")
def start_run():
    """The baseline's first 2 s, every period recorded (compiled)."""
    p = load_scenario(BASELINE, {"sim.duration_s": 2.0, "sim.record_every": 1, "profile.start_delay_s": 0.0})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    return p, sim, ch


def test_the_recorded_replicas_are_the_recorded_currents_through_the_lag(start_run):
    """Recorded every period, each drive's replicas are its recorded period-mean current's square through the
    first-order lag (metrics.release_filtered, the same exact step), to rounding; its terminals switched throughout."""
    p, sim, ch = start_run
    t = ch["time_s"]
    for d in sim.drive_names:
        x2 = (ch[f"drive_id_a/{d}"] ** 2 + ch[f"drive_iq_a/{d}"] ** 2) / p.lsm.i_ref_a ** 2
        for name, tau in (("junction", p.inverter.junction_time_constant_s),
                          ("heatsink", p.inverter.heatsink_time_constant_s)):
            np.testing.assert_allclose(ch[f"drive_{name}_pu/{d}"] ** 2, mx.release_filtered(t, x2, tau),
                                       rtol=1e-6, atol=1e-12, err_msg=f"{d} {name}")
        assert np.all(ch[f"drive_terminals/{d}"] == TERMINALS.switching)
    assert np.all(ch["thermal_trips"] == 0.0)


def test_the_summary_says_how_near_the_drives_came_to_their_limits(start_run):
    p, sim, ch = start_run
    heat = mx.drive_thermal(p, ch)
    peaks = {d: max((ch[f"drive_junction_pu/{d}"].max() / 2.0) ** 2, (ch[f"drive_heatsink_pu/{d}"].max() / 1.1) ** 2)
             for d in sim.drive_names}
    assert heat["hottest_drive"] == max(peaks, key=peaks.get) and heat["utilisation"] == pytest.approx(max(peaks.values()))
    assert heat["junction_peak_pu"] == max(ch[f"drive_junction_pu/{d}"].max() for d in sim.drive_names)
    assert heat["within_rating"] and heat["trips"] == 0 and heat["first_trip_s"] is None
    assert 0.0 < heat["utilisation"] < 1.0
    lower = load_scenario(BASELINE, {"inverter.junction_limit_pu": 0.5 * heat["junction_peak_pu"]})
    assert not mx.drive_thermal(lower, ch)["within_rating"]
    assert mx.drive_thermal(lower, ch)["utilisation"] == pytest.approx(4.0)  # (x / (x / 2))^2
    later = mx.drive_thermal(p, ch, slice(len(ch["time_s"]) // 2, None))  # a window: its own peaks
    assert later["junction_peak_pu"] <= heat["junction_peak_pu"]


def test_maglev_run_prints_a_drive_beyond_its_thermal_rating(tmp_path, capsys):
    from maglev_mj.cli import main

    args = ["run", BASELINE, "--set", "sim.duration_s=1.0", "--set", "profile.start_delay_s=0"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 1  # a second of a trip: not done
    assert "drive_thermal" not in capsys.readouterr().out
    assert main(args + ["--set", "inverter.junction_limit_pu=0.1", "--out", str(tmp_path / "b")]) == 1
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("drive_thermal: ")]
    assert len(line) == 1 and "beyond rating (junction " in line[0] and "of 0.1," in line[0] and "tripped" not in line[0]
    assert main(args + ["--set", "inverter.junction_limit_pu=0.1", "--set", "inverter.thermal_trip=true",
                        "--out", str(tmp_path / "c")]) == 1
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("drive_thermal: ")]
    assert len(line) == 1 and "4 trips, the first at " in line[0]


@pytest.mark.parametrize("key", ["inverter.junction_limit_pu", "inverter.heatsink_time_constant_s"])
def test_a_limit_or_time_constant_of_zero_is_a_one_line_error(key):
    with pytest.raises(ScenarioError, match=key) as e:
        load_scenario(BASELINE, {key: 0.0})
    assert "\n" not in str(e.value)


def test_the_active_short_circuit_trips_the_junction_replicas_and_the_vehicle_freewheels_to_rest():
    """The test vehicle's power lost at 9.9 m/s with the active short circuit as its safe state: 4.5 pu through every
    winding heats the junction replicas from their cruise 0.87 pu to 2 pu in 0.18 s by the closed form (the onset's
    current rises over 20 ms: 0.2 s), and the drives trip to their diodes, which brake it much more gently than the
    short (without the protection: to rest in 5.2 m; with it about 25 m, nearly the diodes' 27.6)."""
    over = {"faults.power_off_s": 7.45, "inverter.safe_state": "short_circuit", "sim.duration_s": 16.0}
    held = run_scenario(BASELINE, over)
    cut = run_scenario(BASELINE, {**over, "inverter.thermal_trip": True})
    heat = cut.summary["drive_thermal"]
    assert heat["trips"] == 4 and 0.15 <= heat["first_trip_s"] - 7.45 <= 0.25
    assert heat["junction_peak_pu"] == pytest.approx(2.0, abs=0.02)  # the trip holds it there
    assert held.summary["drive_thermal"]["junction_peak_pu"] > 2.9 and held.summary["drive_thermal"]["trips"] == 0
    c = cut.channels
    late = c["time_s"] > heat["first_trip_s"] + 0.05
    for d in ("left_0", "left_1", "right_0", "right_1"):
        assert np.all(c[f"drive_terminals/{d}"][late] == TERMINALS.diodes)
        assert np.all(held.channels[f"drive_terminals/{d}"][held.channels["time_s"] > 7.46] == TERMINALS.shorted)

    def to_rest(r):
        x, v, t = r.channels["station_m"], r.channels["speed_m_s"], r.channels["time_s"]
        i0 = int(np.argmax(t >= 7.45))
        i1 = mx.first_standstill(v, i0)
        return None if i1 is None else float(x[i1] - x[i0])

    assert to_rest(held) == pytest.approx(5.2, abs=0.3)
    assert 20.0 < to_rest(cut) < 28.0


def test_the_foldback_limit_falls_linearly_from_its_level_to_itself_at_the_trip():
    from maglev_mj.control.foldback import foldback_limit, foldback_replica_step

    f = foldback_limit.py_func
    assert f(1.6, 0.0, 1.1, 5.0) == 1.6  # off
    assert f(1.6, 1.0, 1.1, 0.99 ** 2) == 1.6 and f(1.6, 1.0, 1.1, 1.0) == 1.6  # up to its level
    assert f(1.6, 1.0, 1.1, 1.05 ** 2) == pytest.approx(1.3)  # halfway: half the way down
    assert f(1.6, 1.0, 1.1, 1.1 ** 2) == pytest.approx(1.0) and f(1.6, 1.0, 1.1, 4.0) == 1.0  # at the trip and beyond
    # a drive asked for all it may give settles where its current is its limit: between the two levels, never at
    # the trip (from cold, with the defaults' 300 s heatsink, an hour at 5 kHz would be slow: a 1 s lag, same fixed point)
    gain, theta = -math.expm1(-T / 1.0), 0.0
    for _ in range(int(20.0 / T)):
        theta = foldback_replica_step.py_func(theta, gain, complex(f(1.6, 1.0, 1.1, theta) * I_REF, 0.0), I_REF)
    x = math.sqrt(theta)
    assert 1.0 < x < 1.1 and x == pytest.approx(f(1.6, 1.0, 1.1, theta), rel=1e-6)  # the fixed point x = limit(x)
    assert x == pytest.approx(1.0 + 0.6 * 0.1 / 0.7, rel=1e-6)  # x = 1.6 - 0.6 (x - 1) / 0.1


def test_the_foldback_keeps_the_drives_below_their_trip_where_without_it_they_trip():
    """The baseline's start on a fast, low heatsink replica (2 s, 0.7 pu; the trip on): without the foldback every
    drive trips 2.9 s in, in the EDS drag peak, and the vehicle stalls at 9 m; with it from 0.6 pu none trips, the
    replicas peak between the two levels, and the vehicle, limited to about 0.65 pu, goes on below the drag peak."""
    base = {"inverter.thermal_trip": True, "inverter.heatsink_time_constant_s": 2.0, "inverter.heatsink_limit_pu": 0.7,
            "sim.duration_s": 12.0}
    from maglev_mj.control.foldback import foldback_limit

    tripped = run_scenario(BASELINE, base).summary
    run = run_scenario(BASELINE, {**base, "controller.thermal_foldback_pu": 0.6})
    held, ch = run.summary, run.channels
    assert tripped["drive_thermal"]["trips"] == 4 and 2.5 < tripped["drive_thermal"]["first_trip_s"] < 3.3
    h = held["drive_thermal"]
    assert h["trips"] == 0 and h["within_rating"] and 0.6 < h["heatsink_peak_pu"] < 0.7
    assert held["final_station_m"] > tripped["final_station_m"] + 20.0
    # each drive's current within the limit its replica allows (the controller's own replica, from the sampled
    # current, follows the plant's period-mean one to within 0.005 pu; the current loop tracks to within 0.03 pu)
    for d in ("left_0", "left_1", "right_0", "right_1"):
        x = ch[f"drive_heatsink_pu/{d}"]
        cur = np.hypot(ch[f"drive_id_a/{d}"], ch[f"drive_iq_a/{d}"]) / 600.0
        folded = x > 0.62
        allowed = np.array([foldback_limit.py_func(1.6, 0.6, 0.7, (v - 0.005) ** 2) for v in x[folded]])
        assert folded.sum() > 1000 and np.all(cur[folded] <= allowed + 0.03), d
        assert np.min(allowed) < 0.8  # the foldback bit: its limit came down from 1.6 to near its floor of 0.6


def test_with_a_reset_the_tripped_drives_restart_as_their_heatsinks_cool_and_trip_again():
    """The foldback test's fast, low heatsink (2 s, 0.7 pu) with a reset at 0.8: every drive trips 2.9 s in, as latched;
    its current gone within milliseconds, it switches again ``2 s ln(u / 0.8)`` later (u the replica's utilisation
    at the trip, just over 1: 0.446 s; every period recorded) and, at the current limit on the drag peak, trips
    again within 0.1 s: the protection's hiccup, each trip counted. The vehicle crawls on (22 m in the 21 s trip
    against the latched trip's 8.6 m: the whole trip measured in docs/guide/faults.md); the foldback does better."""
    over = {"inverter.thermal_trip": True, "inverter.heatsink_time_constant_s": 2.0, "inverter.heatsink_limit_pu": 0.7,
            "inverter.thermal_reset_utilisation": 0.8, "sim.duration_s": 4.0, "sim.record_every": 1}
    p = load_scenario(BASELINE, over)
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    t = ch["time_s"]
    for d in sim.drive_names:
        off = ch[f"drive_terminals/{d}"] != TERMINALS.switching
        edges = np.flatnonzero(np.diff(off.astype(int)))
        assert len(edges) >= 4, d  # tripped, restarted, tripped, restarted at least
        k_trip, k_back = edges[0] + 1, edges[1] + 1
        assert 2.5 < t[k_trip] < 3.3
        u_trip = ch[f"drive_heatsink_pu/{d}"][k_trip - 1] ** 2 / 0.7 ** 2
        assert u_trip >= 1.0
        # late by the diodes' fall of the current, about 2 ms from 1.6 pu, which heats on: 1 ms measured
        assert t[k_back] - t[k_trip] == pytest.approx(2.0 * math.log(u_trip / 0.8), abs=0.003)
        assert t[edges[2] + 1] - t[k_back] < 0.15  # heated again at the limit: the next trip
    assert ch["thermal_trips"][-1] >= 8 and np.all(np.diff(ch["thermal_trips"]) >= 0)


def test_a_hiccup_longer_than_the_detection_time_applies_the_eddy_current_brake():
    """Every drive tripped at once and off 0.45 s, longer than ``brake.eddy_detect_s`` (0.3 s): the vehicle's safety
    system, which reads the drives' terminals, cannot tell the hiccup from a loss of propulsion, and applies the fin
    0.3 s after the trip; latched, it stays on through the restarts."""
    over = {"inverter.thermal_trip": True, "inverter.heatsink_time_constant_s": 2.0, "inverter.heatsink_limit_pu": 0.7,
            "inverter.thermal_reset_utilisation": 0.8, "brake.eddy_peak_decel_m_s2": 2.0, "sim.duration_s": 4.0}
    r = run_scenario(BASELINE, over)
    heat, eddy = r.summary["drive_thermal"], r.summary["eddy_brake"]
    assert heat["trips"] >= 8
    assert eddy["applied_s"] == pytest.approx(heat["first_trip_s"] + 0.3, abs=2e-3)  # recorded at 1 kHz
    assert r.channels["eddy_brake_deployed"][-1] == 1.0


@pytest.mark.parametrize("value, words", [(1.1, "must be below inverter.heatsink_limit_pu = 1.1"),
                                          (1.7, "must be below inverter.heatsink_limit_pu")])
def test_a_foldback_level_at_or_above_the_trip_is_a_one_line_error(value, words):
    with pytest.raises(ScenarioError, match="controller.thermal_foldback_pu") as e:
        load_scenario(BASELINE, {"controller.thermal_foldback_pu": value})
    assert words in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ScenarioError, match="must be at most controller.current_limit_pu = 1.6"):
        load_scenario(BASELINE, {"controller.thermal_foldback_pu": 1.7, "inverter.heatsink_limit_pu": 2.5})


def test_a_current_level_controller_is_folded_back_to_the_closed_forms_fixed_point():
    """A CurrentController asking 1 pu of iq of every drive from rest, on a fast, low replica (heatsink 0.1 s,
    0.5 pu) with the foldback from 0.4 pu: each drive settles where its current is its folded limit,
    ``x = 1.6 - 1.2 (x - 0.4) / 0.1``, x = 6.4 / 13 = 0.492 pu, below the trip it would otherwise reach at once."""
    from maglev_mj.control import CurrentController

    class Ask(CurrentController):
        def currents(self, r):
            return np.full(self.n_drives, 1j * self.i_ref_a)

    p = load_scenario(BASELINE, {"sim.duration_s": 1.0, "inverter.heatsink_time_constant_s": 0.1,
                                 "inverter.heatsink_limit_pu": 0.5, "controller.thermal_foldback_pu": 0.4,
                                 "inverter.thermal_trip": True})
    sim = Simulation(p, controller=Ask(p), engine="python")
    ch, completed, reason = sim.run()
    assert completed, reason
    late = ch["time_s"] > 0.7
    for d in sim.drive_names:
        np.testing.assert_allclose(ch[f"drive_iq_a/{d}"][late] / p.lsm.i_ref_a, 6.4 / 13.0, rtol=0.03)
        assert ch[f"drive_heatsink_pu/{d}"].max() < 0.5
    assert ch["thermal_trips"][-1] == 0


def test_the_rms_current_is_the_duty_cycles_equivalent_continuous_current(start_run):
    """``rms_current_pu``: the largest drive's r.m.s. over the record, duration-weighted; a service repeating the
    record heats the heatsink replica to its square (the replica's steady state of a periodic load whose period is
    short against its time constant), checked by repeating the record through the lag until it settles."""
    p, sim, ch = start_run
    heat = mx.drive_thermal(p, ch)
    t = ch["time_s"]
    w = mx.sample_durations_s(t)
    per = {d: math.sqrt(np.sum(w * (ch[f"drive_id_a/{d}"] ** 2 + ch[f"drive_iq_a/{d}"] ** 2)) / np.sum(w))
           / p.lsm.i_ref_a for d in sim.drive_names}
    assert heat["rms_current_pu"] == pytest.approx(max(per.values()), rel=1e-12)
    d = max(per, key=per.get)
    x2 = (ch[f"drive_id_a/{d}"] ** 2 + ch[f"drive_iq_a/{d}"] ** 2) / p.lsm.i_ref_a ** 2
    repeated = np.tile(x2, 200)  # 400 s of the 2 s record, back to back
    theta = mx.release_filtered(np.arange(repeated.size) * (t[1] - t[0]), repeated, 30.0)
    assert math.sqrt(theta[-x2.size:].mean()) == pytest.approx(heat["rms_current_pu"], rel=0.01)
