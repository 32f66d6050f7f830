"""Trains (issue 24): one car is the vehicle as before, the couplers' law, a consist's momentum balance, the engines.

Every consist here is three test vehicles (one compiled train loop for the suite: its type depends on
the number of cars) on the baseline's 120 m straight, for a few simulated seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.channels import car_channels, channel_info
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation
from maglev_mj.train import TrainSimulation, car_offsets_m, car_params
from maglev_mj.train.coupler import CarLink, Couplers, coupler_forces
from synthetic import RECORDED_SINCE_GOLDENS

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"
#: three test vehicles; the lead 14 m in, so the last car (9.2 m behind) starts with its centre at 4.8 m
TRAIN = {"train.cars": 3, "profile.start_station_m": 14.0}


def test_one_car_is_the_vehicle_before_trains():
    """``train.cars = 1`` (the default) is the simulator before trains: the baseline's first 0.3 s, every
    channel, every third row, as recorded by the code before the train's sections, mounts and couplers existed
    (tests/data/baseline_before_trains.npz). Bit for bit on the machine that recorded it; 1e-12 of each
    channel's scale allows only another CPU's rounding."""
    ref = np.load(ROOT / "tests" / "data" / "baseline_before_trains.npz")
    ch, completed, reason = Simulation(load_scenario(BASELINE, {"sim.duration_s": 0.3})).run()
    assert completed, reason
    assert set(ch) - set(ref.files) == RECORDED_SINCE_GOLDENS  # the channels recorded since, no other
    assert set(ref.files) <= set(ch)
    for name in ref.files:
        scale = float(np.nanmax(np.abs(ref[name]))) or 1.0
        np.testing.assert_allclose(ch[name][::3], ref[name], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_car_params_follow_the_lead_back_by_their_pitch():
    p = load_scenario("urban_line", {"train.cars": 3, "profile.start_station_m": 33.2})
    offs = car_offsets_m(p)
    assert offs == pytest.approx((0.0, 12.6, 25.2))  # 12 m car - 2 x 0.3 m pivot insets + the 1.2 m bar
    cars = [car_params(p, i) for i in range(3)]
    assert [c.profile.start_station_m for c in cars] == pytest.approx([33.2, 20.6, 8.0])
    assert [c.sim.seed for c in cars] == [0, 1, 2]
    from maglev_mj.control.trip import Trip

    trips = [Trip.from_params(c) for c in cars]
    lead = trips[0].rows
    for off, trip in zip(offs, trips):  # one plan, shifted back: the cars' references agree to rounding
        np.testing.assert_allclose(trip.rows[:, 0], lead[:, 0], atol=1e-9)
        np.testing.assert_allclose(trip.rows[:, 1], lead[:, 1] - off, atol=1e-9)
    # the 25 m curve (120-199 m): the limit holds until the last car's rear leaves it
    (a, b, v), = [lim for lim in trips[0].speed_limits if lim[0] < 300.0]
    assert v == pytest.approx(7.11, abs=0.01)
    assert b == pytest.approx(199.27 + 25.2 + 6.0, abs=0.05)
    with pytest.raises(Exception, match="start_station_m"):
        TrainSimulation(load_scenario(BASELINE, {"train.cars": 3}))


def _links(n_cars, rng):
    """Synthetic cars: random mount poses and velocities (the couplers' law only reads these arrays)."""
    links = []
    for i in range(n_cars):
        xpos = np.zeros((3, 3))
        xmat = np.zeros((3, 9))
        cvel = np.zeros((3, 6))
        com = np.zeros((3, 3))
        for b in (1, 2):
            q = np.linalg.qr(np.eye(3) + 0.1 * rng.standard_normal((3, 3)))[0]
            q *= np.sign(np.diag(q))
            xmat[b] = q.ravel()
            cvel[b] = 0.3 * rng.standard_normal(6)
        com[0] = [-5.0 * i, 0.0, 1.0]
        xpos[1] = [-5.0 * i + 2.0, 0.0, 1.0]  # front mount
        xpos[2] = [-5.0 * i - 2.0, 0.0, 1.0]  # rear mount
        links.append(CarLink(xpos=xpos, xmat=xmat, cvel=cvel, subtree_com=com, xfrc_applied=np.zeros((3, 6)),
                             front=1, rear=2, root=0))
    return tuple(links)


def test_the_couplers_conserve_momentum_and_angular_momentum():
    """Whatever the poses (bar swung beyond its stops, the gear in tension or compression), the forces and moments
    the couplers put on the cars sum to zero, and so do their moments about the origin: a massless bar."""
    rng = np.random.default_rng(7)
    p = load_scenario(BASELINE, TRAIN)
    cp = Couplers(p, n_cars=3, n_rows=1)
    for trial in range(20):
        links = _links(3, rng)
        for lk in links:  # gaps 1.0 +- 0.1 m between neighbouring mounts: every regime of the gear
            lk.xpos[1, 0] += rng.uniform(-0.1, 0.1)
            lk.xpos[1, 1:] += rng.uniform(-0.3, 0.3, 2)
        coupler_forces(links, cp.kernel, 0.0)
        force = sum(lk.xfrc_applied[b, :3] for lk in links for b in (1, 2))
        moment = sum(lk.xfrc_applied[b, 3:] + np.cross(lk.xpos[b], lk.xfrc_applied[b, :3]) for lk in links
                     for b in (1, 2))
        scale = np.abs(np.concatenate([lk.xfrc_applied for lk in links])).max()
        assert np.abs(force).max() <= 1e-9 * scale and np.abs(moment).max() <= 1e-8 * scale
    # the gear: no force within the slack, k (x - slack/2) beyond it (at rest: no damping)
    links = _links(3, np.random.default_rng(1))  # three cars: the kernel compiled for the suite's trains
    for lk in links:
        lk.xmat[1:] = np.eye(3).ravel()
        lk.cvel[:] = 0.0
    kernel = Couplers(p, n_cars=3, n_rows=1).kernel
    gap0 = links[0].xpos[2, 0] - links[1].xpos[1, 0]
    for stretch, want in ((0.0005, 0.0), (0.01, p.coupler.stiffness_n_m * (0.01 - 0.001)),
                          (-0.01, -p.coupler.stiffness_n_m * (0.01 - 0.001))):
        links[1].xpos[1, 0] = links[0].xpos[2, 0] - p.coupler.length_m - stretch
        coupler_forces(links, kernel, 0.0)
        assert kernel.force_n[0] == pytest.approx(want, rel=1e-9, abs=1e-9)
        assert links[0].xfrc_applied[2, 0] == pytest.approx(-want, rel=1e-9, abs=1e-9)  # tension pulls the lead back
    assert gap0 > 0


@pytest.fixture(scope="module")
def trailer_train():
    """Three test vehicles at 1.0 m/s^2, the last with its power off from the start (a trailer on its frictionless
    wheels): the others pull it. 2.5 s: the jerk phase (0.63 s), then constant acceleration, before lift-off."""
    p = load_scenario(BASELINE, {**TRAIN, "train.fault_car": 2, "faults.power_off_s": 0.001,
                                 "profile.a_max_m_s2": 1.0, "sim.duration_s": 2.5})
    sim = TrainSimulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    return p, ch


def test_each_coupler_accelerates_the_cars_behind_it(trailer_train):
    """Momentum of the cars behind coupler i: its tension = sum over them of (m a - thrust + drag), within 2 % of
    their m a, over the constant-acceleration window (means over 1.0-2.5 s: the suspensions' oscillation
    averages out; wheels frictionless, level track, so nothing else acts along the track)."""
    p, ch = trailer_train
    t = ch["time_s"]
    win = (t >= 1.0) & (t <= 2.5)
    m = p.vehicle.mass_kg
    need, scale = [], []
    for car in range(3):
        c = car_channels(ch, car)
        v = c["speed_m_s"]
        a = (v[win][-1] - v[win][0]) / (t[win][-1] - t[win][0])
        need.append(m * a - np.mean(c["thrust_n"][win]) + np.mean(c["drag_n"][win] + c["aero_drag_n"][win]))
        scale.append(m * a)
    assert 0.9 < scale[2] / m < 1.1  # the profile's 1.0 m/s^2
    assert np.max(np.abs(car_channels(ch, 2)["thrust_n"][win])) == 0.0  # the trailer: no thrust
    for i in range(2):
        got = float(np.mean(ch[f"coupler_force_n/{i}"][win]))
        want = sum(need[i + 1:])
        assert abs(got - want) <= 0.02 * sum(scale[i + 1:]), (i, got, want)
    assert np.mean(ch["coupler_force_n/1"][win]) > 0.9 * scale[2]  # the trailer is pulled: tension
    summary = mx.coupler_metrics(p, ch)
    assert summary["coupler_max_tension_n"] >= np.max(ch["coupler_force_n/1"]) > 0
    assert summary["coupler_within_rating"] is True
    assert channel_info("coupler_force_n/1").unit == "N" and channel_info("car2/thrust_n").unit == "N"


def test_the_engines_agree_for_a_train():
    """The compiled train loop and the Python reference loop (each car's ReferenceLoop, the same coupler kernel):
    the same channels bit for bit, as the one-car engines."""
    p = load_scenario(BASELINE, {**TRAIN, "train.fault_car": 2, "faults.power_off_s": 0.001, "profile.start_delay_s": 0.0, "sim.duration_s": 0.4})
    a = TrainSimulation(p).run()[0]
    b = TrainSimulation(p, engine="python").run()[0]
    assert set(a) == set(b)
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert np.max(a["coupler_force_n/1"]) > 1e3  # the trailer pulled: the couplers at work


def test_a_trains_cars_share_their_substations_bus(tmp_path):
    """Three cars over sections on a weak substation (``wayside.substation_regulation_pu``): every car's inverters see
    one DC link each period, the no-load link less the drop under the current the whole train (all three cars) drew
    the period before, to the bit; the compiled train loop and the reference loop agree bit for bit. The train's
    summary has the whole train's wayside: its peak and its substation's load are the cars' summed power, its least
    link the bus's, its energy the cars' (within the 1 % a record's trapezoids differ from the loop's exact totals)."""
    from maglev_mj import metrics as mx
    from maglev_mj.channels import car_channel
    from maglev_mj.drive.bank import bus_droop_per_w
    from maglev_mj.drive.sections import BUS_FLOOR_PU
    from maglev_mj.train import run_train

    p = load_scenario(BASELINE, {**TRAIN, "coupler.length_m": 3.7, "profile.start_station_m": 18.0,
                                 "lsm.stator": "sections", "wayside.substation_rating_w": 1.0e4,
                                 "wayside.substation_regulation_pu": 0.06, "profile.start_delay_s": 0.0,
                                 "sim.duration_s": 0.4, "sim.record_every": 1})
    res = run_train(p)
    a = res.channels
    b = TrainSimulation(p, engine="python").run()[0]
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    sections = res.summary["sections"]
    nominal = sections["dc_link_v"]
    v = np.asarray(a["dc_link_v"], float)  # the lead's: every car's, below
    assert np.all(v > 0)
    current = sum(np.asarray(a[car_channel(c, "substation_power_w")], float)[:-1] * (nominal / v[:-1]) for c in range(3))
    drop = np.concatenate([[0.0], bus_droop_per_w(p) * np.maximum(0.0, current)])
    link = np.maximum(BUS_FLOOR_PU * nominal, nominal - nominal * drop)
    for c in range(3):
        np.testing.assert_array_equal(a[car_channel(c, "dc_link_v")], link, err_msg=f"car {c}")
    assert np.min(link) < 0.9 * nominal
    draws = [np.asarray(a[car_channel(c, "substation_power_w")], float) for c in range(3)]
    total = draws[0] + draws[1] + draws[2]
    assert sections["substation_power_peak_w"] == pytest.approx(np.max(total), rel=1e-12)
    assert sections["substations"]["peak_w"] == [pytest.approx(np.max(np.abs(total)), rel=1e-12)]  # one substation
    assert sections["dc_link_min_pu"] == pytest.approx(np.min(link) / nominal, rel=1e-15)
    supply = sum(mx.integral(a["time_s"], np.maximum(d, 0.0)) for d in draws) / 3.6e6
    assert sections["energy_kwh"]["supply"] == pytest.approx(supply, rel=0.01) and supply > 0
    from maglev_mj.trip_plots import wayside

    assert wayside(res, tmp_path / "wayside.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the train's power


@pytest.fixture(scope="module")
def urban_train_start():
    """The shipped 3-car train of full-size cars, its first 29 s: off station A and through the 25 m curve (the last
    car's rear leaves it at 28.4 s)."""
    from maglev_mj.train import run_train

    return run_train(load_scenario(ROOT / "scenarios" / "urban_line_train.toml", {"sim.duration_s": 29.0}))


def test_the_train_takes_the_25_m_curve_within_its_couplers_rating(urban_train_start):
    """Every car of the shipped train runs through the 25 m curve (its limit held until the last car's rear
    is out); the couplers stay within their rating and their swing within its stops there, and the cars keep
    their gaps (no car on its wheels in the curve)."""
    res = urban_train_start
    s = res.summary
    assert s["completed"], s["reason"]
    (curve,) = [row for row in s["coupler_per_place"] if row["place"].startswith("curve 25 m")]
    assert curve["samples"] > 1000 and curve["within_rating"] is True
    assert s["coupler_max_swing_rad"] < res.params.coupler.yaw_limit_rad
    assert s["coupler_max_swing_rad"] > 0.15  # the bar does swing: about half the 0.5 rad between cars 12.6 m apart
    last = car_channels(res.channels, 2)
    assert last["station_m"][-1] > 199.27 + 6.0  # the last car's rear has left the curve
    assert len(s["train"]["per_car"]) == 3 and all(c["min_lev_gap_m"] for c in s["train"]["per_car"])


def test_a_trains_cars_trip_together_on_their_shared_bus():
    """The same weak bus with the inverters' undervoltage protection at 0.9 pu (the bus falls below it): every car's
    protection sees the one link, so all three block and restart in the same periods; the compiled train loop and the
    Python engine agree bit for bit."""
    from maglev_mj.channels import car_channel

    p = load_scenario(BASELINE, {**TRAIN, "coupler.length_m": 3.7, "profile.start_station_m": 18.0,
                                 "lsm.stator": "sections", "wayside.substation_rating_w": 1.0e4,
                                 "wayside.substation_regulation_pu": 0.06, "profile.start_delay_s": 0.0,
                                 "sim.duration_s": 0.4, "sim.record_every": 1, "inverter.undervoltage_trip_pu": 0.9,
                                 "inverter.undervoltage_restart_pu": 0.95, "inverter.undervoltage_restart_s": 0.02})
    a, completed, reason = TrainSimulation(p).run()
    assert completed, reason
    b = TrainSimulation(p, engine="python").run()[0]
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    blocked = [np.asarray(a[car_channel(c, "gates_blocked")], float) for c in range(3)]
    assert a[car_channel(0, "undervoltage_trips")][-1] >= 2 and 0.0 < blocked[0].mean() < 1.0
    for c in (1, 2):
        np.testing.assert_array_equal(blocked[c], blocked[0], err_msg=f"car {c}")
        np.testing.assert_array_equal(a[car_channel(c, "undervoltage_trips")], a["undervoltage_trips"])
