"""The eddy-current brake (``brake.eddy_*``; maglev_mj/eddy_brake.py): its force law against the thin-sheet closed form,
when it applies (a loss of propulsion held for the detection time, the emergency trigger, never a short dip), the
plant's force against the law at the recorded speed, what it does to a power loss at cruise, and its energy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from maglev_mj import metrics as mx
from maglev_mj.drive.faults import TERMINALS
from maglev_mj.eddy_brake import (EB, EBS, eddy_brake_constants, eddy_brake_force_n, eddy_brake_state,
                                  eddy_brake_update, eddy_force_closed_form_n, eddy_stop_distance_m)
from maglev_mj.errors import ScenarioError
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation, run_scenario

BASELINE = str(Path(__file__).resolve().parent.parent / "scenarios" / "baseline.toml")
T = 2e-4  # s: the test vehicle's 5 kHz period


def _constants(**brake):
    p = load_scenario(BASELINE, {f"brake.{k}": v for k, v in {"eddy_peak_decel_m_s2": 2.0, **brake}.items()})
    return p, eddy_brake_constants(p, 4)


def test_the_force_law_is_the_thin_sheet_one():
    """``F = F_peak 2 x / (1 + x^2)``: the peak at the critical speed, odd in the speed, ``1/v`` far above it, linear
    through rest; the plant's kernel gives the same, against the motion."""
    p, eb = _constants(eddy_critical_speed_m_s=10.0)
    peak = 2.0 * p.vehicle.mass_kg / 4
    assert eb[EB.peak_force_n] == pytest.approx(peak)
    v = np.linspace(0.0, 100.0, 2001)
    f = eddy_force_closed_form_n(peak, 10.0, v)
    assert v[np.argmax(f)] == pytest.approx(10.0) and f.max() == pytest.approx(peak)
    assert f[-1] == pytest.approx(peak * 2 * 10.0 / 100.0, rel=0.011)  # ~ 2 F_peak v_c / v
    assert f[1] == pytest.approx(peak * 2 * v[1] / 10.0, rel=1e-4)  # viscous near rest
    ebs = eddy_brake_state()
    ebs[EBS.deployed] = 1.0
    for speed in (-25.0, -3.0, 0.0, 0.7, 10.0, 44.0):
        got = eddy_brake_force_n.py_func(eb, ebs, speed)
        assert got == pytest.approx(-math.copysign(1.0, speed) * eddy_force_closed_form_n(peak, 10.0, speed), abs=1e-9)
    ebs[EBS.deployed] = 0.25
    assert eddy_brake_force_n.py_func(eb, ebs, 10.0) == pytest.approx(-0.25 * peak)


def test_the_stopping_distance_closed_form_integrates_the_law():
    """The brake alone from 44 m/s: the closed form of the distance against an ODE integration of ``m dv/dt = -F``."""
    a_peak, vc = 2.0, 10.0

    def rhs(_x, y):
        return [-float(eddy_force_closed_form_n(a_peak, vc, y[0])) / y[0]]  # dv/dx = a / v

    def slow(_x, y):
        return y[0] - 1e-3

    slow.terminal = True
    sol = solve_ivp(rhs, (0.0, 2000.0), [44.0], events=slow, rtol=1e-10, atol=1e-12)
    assert sol.status == 1  # the event ended it
    assert sol.t_events[0][0] == pytest.approx(eddy_stop_distance_m(44.0, a_peak, vc), rel=1e-4)


def _run_update(eb, ebs, terminals_at, t_end):
    """Steps the brake's update every period to ``t_end``; the time it applied (None: never) and the deployed series."""
    dep = []
    for k in range(int(round(t_end / T))):
        t = k * T
        eddy_brake_update.py_func(eb, ebs, np.asarray(terminals_at(t), np.int64), t)
        dep.append(ebs[EBS.deployed])
    applied = ebs[EBS.applied_s]
    return (None if math.isnan(applied) else applied), np.array(dep)


def test_it_applies_after_a_loss_of_propulsion_held_for_the_detection_time():
    """Every drive without switching from 0.1 s: applied 0.3 s later, its force built over 0.5 s, latched when the
    drives switch again; one drive still switching is no loss."""
    _, eb = _constants()
    lost = [TERMINALS.diodes, TERMINALS.shorted, TERMINALS.open, TERMINALS.diodes]
    ok = [TERMINALS.switching] * 4
    applied, dep = _run_update(eb, eddy_brake_state(), lambda t: lost if 0.1 <= t < 1.5 else ok, 2.0)
    assert applied == pytest.approx(0.4, abs=T)
    k = int(round(applied / T))
    assert np.all(dep[:k] == 0.0) and dep[k] == 0.0 and dep[k + 1] == pytest.approx(T / 0.5)
    assert dep[k + int(round(0.25 / T))] == pytest.approx(0.5, abs=1e-3) and np.all(dep[k + int(round(0.5 / T)):] == 1.0)
    one_left = [TERMINALS.diodes, TERMINALS.diodes, TERMINALS.switching, TERMINALS.diodes]
    assert _run_update(eb, eddy_brake_state(), lambda t: one_left if t >= 0.1 else ok, 1.0)[0] is None


def test_a_short_dip_does_not_apply_it_but_a_long_block_does():
    """The undervoltage protection's 150 ms block (a 100 ms dip, restarted 50 ms after) is shorter than the 0.3 s
    detection time; blocked again at once, the count starts over; a 0.6 s block (the 0.5 s restart) applies it."""
    _, eb = _constants()
    off, ok = [TERMINALS.diodes] * 4, [TERMINALS.switching] * 4

    def dips(t):  # two 150 ms blocks 10 ms apart
        return off if (0.1 <= t < 0.25 or 0.26 <= t < 0.41) else ok

    assert _run_update(eb, eddy_brake_state(), dips, 1.0)[0] is None
    applied, _ = _run_update(eb, eddy_brake_state(), lambda t: off if 0.1 <= t < 0.7 else ok, 1.0)
    assert applied == pytest.approx(0.4, abs=T)


def test_the_emergency_trigger_and_the_switches():
    """The emergency's trigger applies it at once, and ``eddy_on_emergency`` off gives it none; with
    ``eddy_on_power_loss`` off a power loss does not; without a brake fitted nothing does."""
    off = [TERMINALS.diodes] * 4
    ok = [TERMINALS.switching] * 4
    p, eb = _constants()
    eb[EB.emergency_s] = 0.2
    assert _run_update(eb, eddy_brake_state(), lambda t: ok, 0.5)[0] == pytest.approx(0.2, abs=T)
    p = load_scenario(BASELINE, {"brake.eddy_peak_decel_m_s2": 2.0, "brake.eddy_on_emergency": False})
    assert eddy_brake_constants(p, 4, emergency_s=0.2)[EB.emergency_s] == math.inf
    _, eb = _constants(eddy_on_power_loss=False)
    assert _run_update(eb, eddy_brake_state(), lambda t: off, 1.0)[0] is None
    p = load_scenario(BASELINE)
    eb = eddy_brake_constants(p, 4, emergency_s=0.1)
    ebs = eddy_brake_state()
    assert _run_update(eb, ebs, lambda t: off, 1.0)[0] is None and ebs[EBS.deployed] == 0.0


def test_bad_brake_values_are_one_line_errors():
    with pytest.raises(ScenarioError, match="brake.eddy_peak_decel_m_s2"):
        load_scenario(BASELINE, {"brake.eddy_peak_decel_m_s2": -1.0})
    with pytest.raises(ScenarioError, match="brake.eddy_critical_speed_m_s"):
        load_scenario(BASELINE, {"brake.eddy_critical_speed_m_s": 0.0})


def test_the_plants_force_is_the_law_at_the_recorded_speed():
    """Applied by the emergency trigger while the vehicle accelerates (a 0.5 m/s critical speed, so that its slow
    start feels it): the recorded force is the law at the recorded speed (each segment at its own speed, the record
    their mean: 1 %) times the fraction deployed, the vehicle brakes harder than the same run without, and its heat is
    the force times the speed."""
    more = {"sim.duration_s": 2.0, "profile.start_delay_s": 0.0, "brake.emergency_at_s": 1.0,
            "brake.eddy_on_emergency": True, "brake.eddy_critical_speed_m_s": 0.5, "sim.record_every": 1}
    p = load_scenario(BASELINE, {**more, "brake.eddy_peak_decel_m_s2": 2.0})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    t, v, f, dep = ch["time_s"], ch["speed_m_s"], ch["eddy_brake_n"], ch["eddy_brake_deployed"]
    assert np.all(f[t < 1.0] == 0.0) and np.all(dep[t < 1.0] == 0.0)
    assert dep[t >= 1.0 + 0.5 + T].min() == 1.0
    on = (t > 1.0 + 2 * T) & (np.abs(v) > 0.02)
    expect = dep[on] * eddy_force_closed_form_n(2.0 * p.vehicle.mass_kg, 0.5, v[on])
    np.testing.assert_allclose(f[on], expect, rtol=0.01)
    assert f.max() > 0.5 * 2.0 * p.vehicle.mass_kg  # it reached its peak's range
    summary = mx.eddy_brake(p, ch)
    assert summary["applied_s"] == pytest.approx(1.0 + T, abs=1.5 * T)  # it pulls from the period after its trigger
    assert summary["energy_j"] == pytest.approx(mx.integral(t, f * np.abs(v)))
    plain = run_scenario(load_scenario(BASELINE, more))
    without = plain.channels
    assert without["speed_m_s"][-1] > v[-1] + 0.05  # the emergency alone brakes with the drives; the fin adds to it
    # the energy closes with the brake's heat as it does without (the residual: dampers, wheels, stored field)
    res_with = mx.energy_closure(p, ch)["residual"]
    res_without = mx.energy_closure(plain.params, without)["residual"]
    assert abs(res_with - res_without) < 0.02 * summary["energy_j"]


def test_applied_by_the_emergency_the_drives_motor_against_it():
    """Why ``eddy_on_emergency`` is off by default: the drives follow the emergency's 1.5 m/s^2 as a reference, so on
    the grade, where the fin brakes harder, they motor against it: the same stop, more energy from the supply (by
    about the fin's heat)."""
    runs = {}
    for on in (False, True):
        r = run_scenario("grade", {"brake.emergency_at_s": 6.0, "brake.eddy_peak_decel_m_s2": 2.0,
                                   "brake.eddy_on_emergency": on})
        runs[on] = (mx.emergency_stop(r.params, r.channels), mx.trip_energy_j(r.channels))
    (stop_off, e_off), (stop_on, e_on) = runs[False], runs[True]
    assert e_off["eddy_brake"] == 0.0 and e_on["eddy_brake"] > 1e5
    assert stop_on["stop_distance_m"] == pytest.approx(stop_off["stop_distance_m"], abs=0.1)
    assert e_on["in"] - e_off["in"] > 0.8 * e_on["eddy_brake"]


def test_a_power_loss_at_cruise_with_the_brake():
    """The test vehicle's power lost at cruise (9.9 m/s, the drives freewheeling): the brake applies the detection
    time after, and it comes to rest in less than two thirds of the distance the drag and the landing take alone;
    the summary, the fault row and the energy account carry it."""
    fault_s = 7.454
    more = {"faults.power_off_s": fault_s, "sim.duration_s": 14.0}
    with_brake = run_scenario(BASELINE, {**more, "brake.eddy_peak_decel_m_s2": 2.0})
    without = run_scenario(BASELINE, more)
    rows = {}
    for name, r in (("with", with_brake), ("without", without)):
        rows[name] = mx.fault_outcome(r.params, r.channels, fault_time_s=fault_s, completed=True, reason=None)
    assert rows["with"]["eddy_brake_applied_s"] == pytest.approx(fault_s + 0.3, abs=2e-3)  # a recording interval
    assert rows["without"]["eddy_brake_applied_s"] is None
    assert rows["with"]["distance_to_rest_m"] < 2 / 3 * rows["without"]["distance_to_rest_m"]
    s = with_brake.summary["eddy_brake"]
    assert s["peak_force_n"] > 0.9 * 2.0 * with_brake.params.vehicle.mass_kg  # near its peak at 9.9 m/s
    energy = mx.trip_energy_j(with_brake.channels)
    assert energy["eddy_brake"] == pytest.approx(s["energy_j"]) and energy["eddy_brake"] > 0
    assert "eddy_brake" not in without.summary
    # the fin: 5 mm thick for 10 m/s in 3.2e7 S/m; at its hottest the half of the peak force each side's fin takes
    # per metre, over 2.43e6 J/(m^3 K) x 5 mm x 0.1 m: 7.4 K for the 18 kN of 9000 kg at 2 m/s^2
    assert s["fin_thickness_m"] == pytest.approx(2.0 / (4e-7 * math.pi * 3.2e7 * 10.0)) == pytest.approx(4.97e-3, 1e-3)
    heat_per_m = 2.43e6 * s["fin_thickness_m"] * 0.1  # J/(m K) of one fin's heated band
    assert s["fin_temperature_rise_k"] == pytest.approx(0.5 * s["peak_force_n"] / heat_per_m)
    assert 7.0 < s["fin_temperature_rise_k"] < 7.5
    # and the fins' heat along the stop is the brake's: each metre of the two fins holds the force passed over it
    ch = with_brake.channels
    x = ch["station_m"]
    assert mx.integral(x, ch["eddy_brake_n"]) == pytest.approx(s["energy_j"], rel=0.01)


def test_a_train_brakes_car_by_car():
    """A 3-car train of test vehicles, its power lost at cruise, every car fitted: each car's brake applies the
    detection time after the fault, from its own drives, and the train is at rest within 20 m (without the brake: 26.0
    m, docs/guide/faults.md); the train's fault row carries the first application and the distance."""
    from maglev_mj.channels import car_channels
    from maglev_mj.train import TrainSimulation, car_params

    fault_s = 7.459
    p = load_scenario(BASELINE, {"train.cars": 3, "profile.start_station_m": 14.0, "faults.power_off_s": fault_s,
                                 "train.fault_car": -1, "brake.eddy_peak_decel_m_s2": 2.0, "sim.duration_s": 14.0})
    ch, completed, reason = TrainSimulation(p).run()
    assert completed, reason
    row = mx.train_fault_outcome([car_params(p, i) for i in range(3)], ch, fault_cars=[0, 1, 2], fault_time_s=fault_s,
                                 completed=completed, reason=reason)
    assert row["eddy_brake_applied_s"] == pytest.approx(fault_s + 0.3, abs=2e-3)
    assert row["distance_to_rest_m"] < 20.0
    # the fin: every car's poles pass it, each near its peak force (9000 kg at 2 m/s^2) when fully applied: just
    # under three cars' 7.4 K (21.8 K: 0.5 s at 0.4 g after the application, fully applied at 7.9 m/s, 0.97 of it)
    single = mx.eddy_fin_temperature_rise_k(p.brake, 2.0 * car_params(p, 0).vehicle.mass_kg)
    assert 0.95 * 3 * single < row["eddy_fin_temperature_rise_k"] <= 3 * single
    for i in range(3):
        car = car_channels(ch, i)
        dep = car["eddy_brake_deployed"]
        assert dep[-1] == 1.0 and np.all(dep[car["time_s"] < fault_s + 0.3 - 1e-3] == 0.0), i


def test_maglev_run_prints_the_brake_when_it_applied(tmp_path, capsys):
    """One line when it applied (its time, peak and heat); none fitted but never applied, none not fitted."""
    from maglev_mj.cli import main

    args = ["run", BASELINE, "--set", "sim.duration_s=1.5", "--set", "profile.start_delay_s=0"]
    assert main(args + ["--set", "brake.eddy_peak_decel_m_s2=2", "--out", str(tmp_path / "a")]) == 1  # not done
    assert "eddy_brake" not in capsys.readouterr().out
    assert main(args + ["--set", "brake.eddy_peak_decel_m_s2=2", "--set", "faults.power_off_s=0.5",
                        "--out", str(tmp_path / "b")]) == 1
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("eddy_brake: ")]
    assert len(line) == 1 and line[0].startswith("eddy_brake: applied at 0.80") and "kJ into the fin" in line[0]
    assert line[0].endswith(" K")
