"""Three engines, one result: the compiled loop, the Python engine and the reference loop, and the controller seam.

The reference loop (component classes glued in Python, any controller; ``engine="reference"``) is the
oracle of the compiled path: on the baseline through lift-off they must agree to rounding on every
channel. The Python engine (``engine="python"``: the plant compiled in halves around the controller's
``step``) runs the compiled loop's kernels, so with the built-in controller it must give its bits exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.control import Command, Controller, Readings, VectorController
from maglev_mj.drive.faults import TERMINALS
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation, run_scenario

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"
# lift-off of the baseline is at 4.16 s (5.05 m/s): 4.5 s covers rest, rolling, engagement and flight
THROUGH_LIFTOFF_S = 4.5


def _params(duration_s: float, **more):
    return load_scenario(BASELINE, {"sim.duration_s": duration_s, **more})


@pytest.fixture(scope="module")
def both_engines():
    p = _params(THROUGH_LIFTOFF_S)
    out = {}
    for engine in ("compiled", "python", "reference"):
        sim = Simulation(p, engine=engine)
        ch, completed, reason = sim.run()
        assert completed, reason
        assert sim.engine == engine
        out[engine] = (sim, ch)
    return out


def test_engines_agree_through_liftoff(both_engines):
    (sim_c, a), (sim_p, b) = both_engines["compiled"], both_engines["reference"]
    lev = a["levitated"][10:] > 0.5
    assert lev.any(), "the window must include the lift-off"
    assert a.keys() == b.keys() and len(a["time_s"]) == len(b["time_s"])
    worst = {}
    for name in a:
        x, y = a[name], b[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = max(np.nanmax(np.abs(x)), 1e-30) if np.any(np.isfinite(x)) else 1.0
        worst[name] = float(np.nanmax(np.abs(x - y)) / scale) if np.any(np.isfinite(x)) else 0.0
    bad = {k: v for k, v in worst.items() if v > 1e-9}
    assert not bad, f"engines differ (relative to each channel's peak): {bad}"
    for key in ("energy_in_j", "copper_loss_j", "airgap_j"):
        assert sim_p.energy[key] == pytest.approx(sim_c.energy[key], rel=1e-9)
    # the ladder track's circuit states (magnets.eds_model = "circuit", the default): one kernel in both
    # engines, so the same bits, and so the gaps and the EDS forces
    assert sim_c.params.magnets.eds_model == "circuit"
    np.testing.assert_array_equal(sim_c.plant.ladder_track.state, sim_p.plant.ladder_track.state)
    for name in ("lift_eds_n", "drag_n", "lev_gap_mean_m"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_the_python_engine_gives_the_compiled_loops_bits_through_liftoff(both_engines):
    """The same kernels in halves around a Python call of the same controller kernel: every channel, the
    energies, the ladder track's states and the last readings identical (no tolerance: any reordering of
    the arithmetic, or a command applied a period early or late, shows)."""
    (sim_c, a), (sim_p, b) = both_engines["compiled"], both_engines["python"]
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert sim_p.energy == sim_c.energy
    np.testing.assert_array_equal(sim_c.plant.ladder_track.state, sim_p.plant.ladder_track.state)
    np.testing.assert_array_equal(sim_c._drives.i_dq_a, sim_p._drives.i_dq_a)
    ra, rb = sim_c.readings, sim_p.readings
    assert (ra.time_s, ra.position_m, ra.dc_link_v, ra.pos_ref_m, ra.speed_ref_m_s, ra.accel_ref_m_s2) == (
        rb.time_s, rb.position_m, rb.dc_link_v, rb.pos_ref_m, rb.speed_ref_m_s, rb.accel_ref_m_s2)
    for name in ("lev_gap_m", "lateral_m", "line_current_a"):
        np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name), err_msg=name)


def test_last_readings_agree(both_engines):
    ra, rb = both_engines["compiled"][0].readings, both_engines["reference"][0].readings
    assert ra.time_s == rb.time_s and ra.position_m == rb.position_m and ra.dc_link_v == rb.dc_link_v
    np.testing.assert_array_equal(ra.lev_gap_m, rb.lev_gap_m)
    np.testing.assert_array_equal(ra.lateral_m, rb.lateral_m)
    np.testing.assert_array_equal(ra.line_current_a, rb.line_current_a)
    assert (ra.pos_ref_m, ra.speed_ref_m_s, ra.accel_ref_m_s2) == pytest.approx(
        (rb.pos_ref_m, rb.speed_ref_m_s, rb.accel_ref_m_s2), rel=1e-12, abs=1e-12)
    n_seg = 2 * both_engines["compiled"][0].params.magnets.segments_per_side  # one drive per segment
    assert ra.layout.n_drives == ra.line_current_a.shape[0] == ra.lev_gap_m.shape[0] == n_seg
    assert ra.speed_ref_m_s > 5.0  # the profile at 4.5 s, well past lift-off


def test_vector_controller_implements_the_protocol():
    p = _params(0.1)
    assert isinstance(VectorController(p), Controller)
    assert not isinstance(object(), Controller)


@pytest.mark.parametrize("engine", ["compiled", "python", "reference"])
def test_advance_in_pieces_and_reset_repeat_the_run(engine):
    p = _params(0.3)
    sim = Simulation(p, engine=engine)
    ref, completed, _ = sim.run()
    assert completed and sim.readings is not None
    sim.reset()
    assert sim.k == 0 and sim.readings is None and len(sim.channels()["time_s"]) == 0
    done = [sim.advance(n) for n in (1, 7, 300, 10_000)]
    assert [d for d, _ in done] == [1, 7, 300, sim.n_periods - 308]
    assert all(reason is None for _, reason in done)
    assert sim.advance(5) == (0, None)  # at the end of sim.duration_s
    again = sim.channels()
    for name in ref:
        np.testing.assert_array_equal(again[name], ref[name], err_msg=name)


class ZeroVoltage:
    """A toy controller: zero volts on every drive; records when it is called and with what."""

    def __init__(self, params):
        self.calls = []

    def reset(self, params):
        self.calls = []

    def step(self, readings: Readings) -> Command:
        self.calls.append(readings)
        return Command.zeros(readings.n_drives)


def test_toy_controller_runs_in_the_python_engine():
    p = _params(0.2)
    ctrl = ZeroVoltage(p)
    sim = Simulation(p, controller=ctrl)  # engine "compiled" asked, but a foreign controller runs in Python
    assert sim.engine == "python"
    ch, completed, reason = sim.run()
    assert completed, reason
    n = sim.n_periods
    assert len(ctrl.calls) == n
    r0, r1 = ctrl.calls[0], ctrl.calls[1]
    assert r0.time_s == 0.0 and r1.time_s == pytest.approx(p.pwm_period_s)
    n_seg = 2 * p.magnets.segments_per_side
    assert r0.lev_gap_m.shape == (n_seg,) and r0.line_current_a.shape == (n_seg,)
    assert r0.line_current_a.dtype == complex
    assert r0.pos_ref_m == p.profile.start_station_m and r0.layout.drive_names[0] == "left_0"
    # zero volts at standstill: no current (but the back-EMF of the settling, < 1 nA), no thrust,
    # the vehicle stays on its wheels
    assert np.max(np.abs(ch["drive_id_a/left_0"])) < 1e-9 and np.max(np.abs(ch["thrust_n"])) < 1e-6
    assert np.max(np.abs(ch["speed_m_s"])) < 1e-6 and np.all(ch["levitated"][10:] == 0.0)
    # the controller's internal channels are unknown; the reference is the loop's own profile
    assert np.all(np.isnan(ch["pos_est_m"])) and np.all(np.isfinite(ch["speed_ref_m_s"]))


class StepAt:
    """Zero volts, then from period ``k_on`` a constant voltage on drive 0: shows the one-period delay."""

    def __init__(self, params, k_on):
        self.k_on, self.k = k_on, 0

    def reset(self, params):
        self.k = 0

    def step(self, readings):
        v = np.zeros(readings.n_drives)
        if self.k >= self.k_on:
            v[0] = 20.0
        self.k += 1
        return Command(v, np.zeros(readings.n_drives))


def test_command_acts_one_period_after_its_samples():
    k_on = 10
    p = _params(0.01, **{"sim.record_every": 1})
    ch, completed, reason = Simulation(p, controller=StepAt(p, k_on)).run()
    assert completed, reason
    i0 = np.abs(ch["drive_id_a/left_0"]) + np.abs(ch["drive_iq_a/left_0"])
    # the command from the samples of period k_on is applied over period k_on + 1 (before it only
    # the back-EMF of the vehicle settling on its wheels drives attoamperes)
    assert np.all(i0[: k_on + 1] < 1e-12), i0[: k_on + 2]
    assert i0[k_on + 1] > 1.0 and abs(ch["drive_iq_a/left_1"][k_on + 1]) < 1e-12  # drive 0 only


class Raises(ZeroVoltage):
    def step(self, readings):
        if len(self.calls) == 50:
            raise RuntimeError("boom")
        return super().step(readings)


class WrongShape(ZeroVoltage):
    def step(self, readings):
        return Command(np.zeros(3), np.zeros(3))


class NotFinite(ZeroVoltage):
    def step(self, readings):
        c = super().step(readings)
        if len(self.calls) > 10:
            c.angle_rad[2] = np.nan
        return c


class NoCommand(ZeroVoltage):
    def step(self, readings):
        return 1.0


@pytest.mark.parametrize("engine", ["python", "reference"])
@pytest.mark.parametrize("cls, period, words", [
    (Raises, 50, "step raised RuntimeError: boom"),
    (WrongShape, 0, "command v_mag_v has shape (3,), expected (4,)"),
    (NotFinite, 10, "command angle_rad is not finite"),
    (NoCommand, 0, "returned float, not a Command"),
])
def test_bad_controller_stops_the_run_with_a_named_reason(cls, period, words, engine):
    p = _params(0.1, **{"sim.record_every": 1})
    res = run_scenario(p, controller=cls(p), engine=engine)
    assert res.summary["engine"] == engine
    s = res.summary
    assert s["completed"] is False
    reason = s["reason"]
    assert reason.startswith(f"controller {cls.__name__}: ") and words in reason, reason
    assert f"at period {period} (t = {period * p.pwm_period_s:.4f} s)" in reason, reason
    assert "\n" not in reason
    assert len(res.channels["time_s"]) == period  # what was simulated is kept


class CtrlC(ZeroVoltage):
    """Ctrl-C inside the controller's step at period 40 (as a user's Ctrl-C lands while Python runs the step)."""

    def step(self, readings):
        if len(self.calls) == 40:
            raise KeyboardInterrupt
        return super().step(readings)


@pytest.mark.parametrize("engine", ["python", "reference"])
def test_ctrl_c_in_a_python_step_stops_the_run_and_keeps_what_was_simulated(engine):
    # the Python engine calls the step back from its compiled loop: Ctrl-C raised there must reach the
    # chunk runner, not be dropped by the callback, and the periods before it must stay recorded
    p = _params(0.1, **{"sim.record_every": 1})
    res = run_scenario(p, controller=CtrlC(p), engine=engine)
    assert res.summary["completed"] is False
    assert res.summary["reason"].startswith("interrupted at t = "), res.summary["reason"]
    assert len(res.channels["time_s"]) == 40


def test_ctrl_c_at_the_callbacks_first_instruction_is_not_lost(monkeypatch, capsys):
    # a real Ctrl-C is handled at the next Python instruction, which is often the callback's first, outside
    # any try of ours: ctypes would print it and drop it; the loop's unraisable hook keeps it instead
    from maglev_mj.engine import python_loop

    calls = []
    real_step = python_loop.PythonLoop._controller_step

    def interrupted(self):
        calls.append(self._k)
        if self._k == 40:
            raise KeyboardInterrupt
        return real_step(self)

    monkeypatch.setattr(python_loop.PythonLoop, "_controller_step", interrupted)
    p = _params(0.1, **{"sim.record_every": 1})
    res = run_scenario(p, controller=ZeroVoltage(p), engine="python")
    assert res.summary["reason"].startswith("interrupted at t = "), res.summary["reason"]
    assert len(res.channels["time_s"]) == 40 and calls[-1] == 40
    assert "Exception ignored" not in capsys.readouterr().err


def test_a_python_step_that_does_not_finish_stops_the_run_named(monkeypatch):
    # anything escaping the callback is dropped by ctypes: the loop's flag, left set, stops the run
    from maglev_mj.engine import python_loop

    monkeypatch.setattr(python_loop.PythonLoop, "_controller_step", lambda self: 0)
    p = _params(0.1)
    res = run_scenario(p, controller=ZeroVoltage(p), engine="python")
    assert res.summary["completed"] is False
    assert res.summary["reason"] == "controller ZeroVoltage: its step did not return at period 0 (t = 0.0000 s)"


def test_the_python_engine_is_freed_with_its_simulation():
    # the loop's ctypes callback holds no reference back to the loop: nothing waits for the cycle collector
    import gc
    import weakref

    p = _params(0.01)
    sim = Simulation(p, controller=ZeroVoltage(p), engine="python")
    assert sim.run()[1]
    loop = weakref.ref(sim._loop)
    gc.disable()
    try:
        del sim
        assert loop() is None
    finally:
        gc.enable()


def test_bad_arguments():
    p = _params(0.1)
    with pytest.raises(ValueError, match="engine must be one of"):
        Simulation(p, engine="fast")
    with pytest.raises(TypeError, match="controller object has no step"):
        Simulation(p, controller=object())


@pytest.mark.parametrize("v_mag, angle, error", [
    ([1.0e308, 1.0e308], [0.0, 0.0], None),  # finite, but their sum overflows: the fast path defers, no error
    ([1.0, -1.0], [np.pi, -np.pi], None),
    ([1.0, np.inf], [0.0, 0.0], "command v_mag_v is not finite: [1.0, inf]"),
    ([np.inf, -np.inf], [0.0, 0.0], "command v_mag_v is not finite: [inf, -inf]"),  # a sum of nan
    ([1.0, 2.0], [0.0, np.nan], "command angle_rad is not finite: [0.0, nan]"),
    ([1.0, 2.0, 3.0], [0.0, 0.0], "command v_mag_v has shape (3,), expected (2,)"),
])
def test_the_command_check_takes_its_fast_path_only_when_the_full_check_would_pass(v_mag, angle, error):
    """check_command's shortcut for float64 (n,) arrays (their sum finite) answers as the full check does."""
    from maglev_mj.control.protocol import CommandError, check_command

    for cast in (np.array, list):  # float64 arrays (the fast path), then lists (the full check only)
        cmd = Command(cast(v_mag), cast(angle))
        if error is None:
            v, a = check_command(cmd, 2)
            assert v.dtype == np.float64 and a.dtype == np.float64
            assert np.array_equal(v, np.asarray(v_mag, float)) and np.array_equal(a, np.asarray(angle, float))
        else:
            with pytest.raises(CommandError, match=error.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
                check_command(cmd, 2)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_current_command_replaces_the_loops_and_the_current_loops_follow_it(engine):
    """The hook for callers that command currents (the Gymnasium env's actions): iq = 150 A on
    every drive from standstill, id = 0 -- the current loops (400 Hz) settle within 10 ms."""
    p = _params(0.05, **{"sim.record_every": 1})
    sim = Simulation(p, engine=engine)
    assert np.all(np.isnan(sim.controller.current_command_a))
    sim.controller.current_command_a[:] = 150j
    ch, completed, reason = sim.run()
    assert completed, reason
    late = ch["time_s"] > 0.02
    for d in sim.drive_names:  # the current sensors' noise through the 400 Hz loops: +-4 A measured
        assert np.all(np.abs(ch[f"drive_iq_a/{d}"][late] - 150.0) < 6.0), d
        assert np.all(np.abs(ch[f"drive_id_a/{d}"][late]) < 6.0), d
    assert np.allclose(ch["iq_cmd_a"], 150.0) and np.allclose(ch["id_cmd_a"], 0.0)
    assert ch["speed_m_s"][-1] > 0.0  # the thrust moves the vehicle
    sim.reset()
    assert np.all(np.isnan(sim.controller.current_command_a))


@pytest.mark.parametrize("compensation, least, most", [("predictor", -0.01, 0.03), ("none", 0.10, 0.16)])
def test_a_current_step_in_the_closed_loop_overshoots_as_its_design_says(compensation, least, most):
    """Issue 22: a 300 A q-current step on every drive at standstill through the whole loop (sensors with their
    noise, the estimated frame, the inverter's hold, the LSM windings, the one-period computation delay); the
    recorded ``drive_iq_a`` is each period's mean current. The loop designed with its delay (the current
    predictor) is first order: measured +0.3 %, the current sensors' 2 A r.m.s. noise (0.7 % of the step) and
    the within-period ripple allowed for by the 3 % bound, well inside the 10 % asked. The PI on the measured
    current (the design before) overshoots 26 % at the sampling instants (poles 0.5 +- 0.5j) and 12.4 % in
    the period mean: the band 10-16 % shows that this test fails for it. ``least, most``: the band of the
    drives' largest overshoot (fraction of the step)."""
    p = _params(0.02, **{"sim.record_every": 1, "controller.current_delay_compensation": compensation})
    sim = Simulation(p, engine="python")
    sim.controller.current_command_a[:] = 300j
    ch, completed, reason = sim.run()
    assert completed, reason
    over = max(float(np.max(ch[f"drive_iq_a/{d}"])) / 300.0 - 1.0 for d in sim.drive_names)
    assert least <= over <= most, over


# every fault of [faults] at once, early in a short run (the engines must implement them identically)
FAULT_SETS = {
    "drive_sensor_supply": {"inverter.model": "switched", "faults.inverter_level_fault_s": 0.05,
                            "faults.inverter_failed_level": 3, "faults.dc_sag_s": 0.1, "faults.dc_sag_fraction": 0.4,
                            "faults.drive_off_s": 0.15, "faults.drive_off_index": 1, "faults.gap_sensor_fault_s": 0.1,
                            "faults.gap_sensor_mode": "dead", "faults.marks_lost_s": 0.2,
                            "faults.marks_lost_duration_s": 0.2},
    "power_off_stuck_sensor": {"faults.power_off_s": 0.3, "faults.gap_sensor_fault_s": 0.1,
                               "faults.gap_sensor_index": 2, "faults.missing_pulse_period_s": 0.25},
    "substation_trip_and_reclose": {"lsm.stator": "sections", "faults.substation_trip_s": 0.3,
                                    "faults.substation_trip_duration_s": 0.15},
    "substation_trip_back_fed": {"lsm.stator": "sections", "wayside.substation_spacing_m": 40.0,
                                 "faults.substation_trip_s": 0.3, "faults.substation_trip_backfeed": True},
    # the substation's bus falls with the load (its law: tests/test_substation_bus.py), and a supply sag on top
    "substation_regulation_and_sag": {"lsm.stator": "sections", "wayside.substation_rating_w": 500.0,
                                      "wayside.substation_regulation_pu": 0.06, "faults.dc_sag_s": 0.3,
                                      "faults.dc_sag_fraction": 0.2},
    # the substations' protection (guideway/substations.py) in a cascade: the vehicle's own substation's instantaneous
    # element trips on its load at rest (over 4 pu of a 20 W rating through the 20 ms filter), its breaker opens 50 ms
    # later, its neighbour back-feeds the stretch and its overload (3 pu for 0.1 s) trips as the start draws more, and
    # the stretch goes dead
    "substation_overload_cascade": {"lsm.stator": "sections", "wayside.substation_spacing_m": 40.0,
                                    "faults.substation_trip_backfeed": True, "wayside.substation_rating_w": 20.0,
                                    "wayside.substation_overload_s": 0.1, "wayside.substation_overload_trip": True,
                                    "wayside.substation_instantaneous_pu": 4.0},
    # the drives' current limit falls with the link (the profile waits meanwhile)
    "supply_limited": {"lsm.stator": "sections", "wayside.substation_rating_w": 500.0,
                       "wayside.substation_regulation_pu": 0.06, "controller.supply_limit_from_pu": 0.9,
                       "profile.start_delay_s": 0.0},
    # the inverters' undervoltage protection trips on that bus and restarts, again and again
    "undervoltage_trips_and_restarts": {"lsm.stator": "sections", "wayside.substation_rating_w": 500.0,
                                        "wayside.substation_regulation_pu": 0.06, "inverter.undervoltage_trip_pu": 0.95,
                                        "inverter.undervoltage_restart_pu": 0.97, "inverter.undervoltage_restart_s": 0.05},
    # a 0.1 s dip to half the link on the vehicle-following drives: the protection blocks, the link returns, restart
    "dip_ridden_through": {"faults.dc_sag_s": 0.1, "faults.dc_sag_fraction": 0.5, "faults.dc_sag_duration_s": 0.1,
                           "inverter.undervoltage_trip_pu": 0.67, "inverter.undervoltage_restart_s": 0.05},
    # the power lost as the trip starts, the service recovery's triggers tight: its reference re-planned from the
    # vehicle left behind (control/recovery.py)
    "recovery_replans": {"profile.start_delay_s": 0.0, "faults.power_off_s": 0.2,
                         "controller.recovery_speed_error_m_s": 0.02, "controller.recovery_position_error_m": 0.005},
    # a crosswind (maglev_mj/wind.py): a turbulent 5 m/s toward +n and a 30 m/s gust the other way, its centre of
    # pressure ahead of the car body's centre of mass
    "crosswind_gust": {"wind.speed_m_s": 5.0, "wind.gust_peak_m_s": -30.0, "wind.gust_start_s": 0.2,
                       "wind.gust_rise_s": 0.1, "wind.gust_hold_s": 0.1, "wind.pressure_centre_ahead_m": 0.5,
                       "wind.turbulence_intensity": 0.2},
    # an oblique wind (135 deg: a head component), turbulent, with a gust, on a car body with aerodynamic drag
    "oblique_wind_gust": {"wind.speed_m_s": 8.0, "wind.angle_deg": 135.0, "wind.gust_peak_m_s": 25.0,
                          "wind.gust_start_s": 0.2, "wind.gust_rise_s": 0.1, "wind.gust_hold_s": 0.1,
                          "wind.turbulence_intensity": 0.2, "vehicle.drag_coefficient": 1.0},
    # a drive shorted (drive/faults.py) and its contactor opened 0.2 s later; another drive's gates off with the
    # active short circuit as its safe state from 0.04 m/s (the diodes below: reached at 0.27 s)
    "short_circuit_and_safe_state": {"profile.start_delay_s": 0.0, "faults.short_circuit_s": 0.1,
                                     "faults.short_circuit_index": 2, "faults.short_circuit_duration_s": 0.2,
                                     "faults.drive_off_s": 0.2, "faults.drive_off_index": 1,
                                     "inverter.safe_state": "short_circuit", "inverter.short_circuit_above_m_s": 0.04},
    # the drives' thermal protection (drive/thermal.py), its replicas made fast and low so that the start trips it: each
    # drive in turn, the one whose gates are off and shorted by the safe state as well (then its diodes)
    "thermal_trips": {"profile.start_delay_s": 0.0, "inverter.thermal_trip": True, "inverter.safe_state": "short_circuit",
                      "inverter.junction_time_constant_s": 0.05, "inverter.junction_limit_pu": 0.3,
                      "inverter.heatsink_time_constant_s": 0.5, "inverter.heatsink_limit_pu": 0.1,
                      "faults.drive_off_s": 0.1, "faults.drive_off_index": 1},
    # the drives' thermal foldback (control/foldback.py) on the same fast, low replica: it keeps them below the trip
    "thermal_foldback": {"profile.start_delay_s": 0.0, "inverter.thermal_trip": True,
                         "inverter.heatsink_time_constant_s": 0.2, "inverter.heatsink_limit_pu": 0.25,
                         "controller.thermal_foldback_pu": 0.2},
    "thermal_foldback_sections": {"lsm.stator": "sections", "profile.start_delay_s": 0.0, "inverter.thermal_trip": True,
                                  "inverter.heatsink_time_constant_s": 0.2, "inverter.heatsink_limit_pu": 0.25,
                                  "controller.thermal_foldback_pu": 0.2},
    # the eddy-current brake (maglev_mj/eddy_brake.py), its critical speed low enough for the start to feel it: applied
    # by the loss of propulsion (power off, held 50 ms) and, over sections, by the emergency trigger
    "eddy_brake_power_loss": {"profile.start_delay_s": 0.0, "faults.power_off_s": 0.2, "brake.eddy_peak_decel_m_s2": 2.0,
                              "brake.eddy_critical_speed_m_s": 0.2, "brake.eddy_detect_s": 0.05,
                              "brake.eddy_rise_s": 0.1},
    "eddy_brake_emergency_sections": {"lsm.stator": "sections", "profile.start_delay_s": 0.0,
                                      "brake.emergency_at_s": 0.3, "brake.eddy_on_emergency": True,
                                      "brake.eddy_peak_decel_m_s2": 2.0,
                                      "brake.eddy_critical_speed_m_s": 0.2, "brake.eddy_rise_s": 0.1},
    # wayside inverter 0 tripped from 0.1 s: every third left section dead as the arrays reach it; its current loop at
    # the voltage limit reports the d current it does not carry to the vertical loop's anti-windup (control/sections.py)
    "wayside_inverter_trip_sections": {"lsm.stator": "sections", "profile.start_delay_s": 0.0,
                                       "faults.drive_off_s": 0.1, "faults.drive_off_index": 0},
    # a magnet segment's arrays losing 30 % of their field over 0.2 s (maglev_mj/demagnetisation.py); over sections,
    # every propulsion array's 20 % at once (the wayside inverters' back-EMF from the weak arrays)
    "demagnetised": {"profile.start_delay_s": 0.0, "faults.demagnetisation_s": 0.1, "faults.demagnetisation_index": 1,
                     "faults.demagnetisation_fraction": 0.3, "faults.demagnetisation_ramp_s": 0.2},
    "demagnetised_sections": {"lsm.stator": "sections", "profile.start_delay_s": 0.0, "faults.demagnetisation_s": 0.1,
                              "faults.demagnetisation_index": -1, "faults.demagnetisation_fraction": 0.2,
                              "faults.demagnetisation_ramp_s": 0.0, "faults.demagnetisation_array": "propulsion"},
}


@pytest.mark.parametrize("name", sorted(FAULT_SETS))
def test_engines_agree_bit_for_bit_under_faults(name):
    p = _params(0.6, **{"sim.record_every": 1, **FAULT_SETS[name]})
    runs = {}
    for engine in ("compiled", "python", "reference"):
        sim = Simulation(p, engine=engine)
        ch, completed, reason = sim.run()
        assert completed, reason
        runs[engine] = (sim, ch)
    (sim_c, a) = runs["compiled"]
    for other in ("python", "reference"):
        sim_p, b = runs[other]
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{other}: {key}")
        assert sim_c.energy == sim_p.energy, other
    if "wayside.substation_regulation_pu" in FAULT_SETS[name]:  # the bus fell under the load (and in the sag)
        nominal = float(sim_c._drives.stator.dc_link_v)
        assert np.min(a["dc_link_v"][a["time_s"] < 0.3]) < 0.95 * nominal
        if "faults.dc_sag_s" in FAULT_SETS[name]:
            assert np.max(a["dc_link_v"][a["time_s"] >= 0.3]) <= 0.8 * nominal
    if name == "undervoltage_trips_and_restarts":  # it tripped and restarted several times
        assert a["undervoltage_trips"][-1] >= 3 and 0.2 < np.mean(a["gates_blocked"]) < 0.9
    if name == "recovery_replans":  # it re-planned: once, the reference kept within the triggers of the vehicle
        assert a["recoveries"][-1] == 1 and a["recoveries"][a["time_s"] < 0.2].max() == 0
        late = a["time_s"] > 0.3
        assert np.max(a["speed_ref_m_s"][late] - a["speed_est_m_s"][late]) < 0.1
    if name == "dip_ridden_through":  # blocked through the dip and the 50 ms after it, once
        t = a["time_s"]
        assert a["undervoltage_trips"][-1] == 1
        blocked = np.flatnonzero(a["gates_blocked"] > 0)  # from the dip's start to 50 ms after its end, within two periods
        assert len(blocked) == blocked[-1] - blocked[0] + 1  # one block
        assert t[blocked[0]] == pytest.approx(0.1, abs=5e-4) and t[blocked[-1]] == pytest.approx(0.25, abs=5e-4)
    if name == "substation_overload_cascade":  # the vehicle's substation, then the neighbour back-feeding it
        rl = sim_c._drives.stator.relay
        assert [(t["substation"], t["element"]) for t in mx.substation_trips(rl.trip_s, rl.cause)["tripped"]] == [
            (0, "instantaneous"), (1, "overload")]
        assert a["substation_trips"][-1] == 2 and a["substations_out"][-1] == 2 and a["feeding_substation"][-1] == -1
        assert a["feeding_substation"][0] == 0 and 1.0 in a["feeding_substation"]
    if name == "crosswind_gust":  # at rest the yaw is 90 deg: the gust's peak at full C_y on the 4 m x 3 m side
        hold = (a["time_s"] > 0.3) & (a["time_s"] < 0.4)
        w = a["wind_speed_m_s"][hold]  # the gust's peak and the turbulence on the mean (1 m/s r.m.s.)
        assert np.all(np.abs(w + 30.0) < 5.0) and np.ptp(w) > 0.01
        np.testing.assert_allclose(a["wind_side_force_n"][hold], -0.5 * 1.225 * 12.0 * w ** 2, rtol=1e-6)
        before = a["time_s"] < 0.2
        assert np.min(a["lateral_mean_m"][hold]) < np.min(a["lateral_mean_m"][before]) - 1e-4  # pushed toward -n
    if name == "oblique_wind_gust":  # the head component's drag on the car at rest, the across part's side force
        hold = (a["time_s"] > 0.3) & (a["time_s"] < 0.4)
        w = a["wind_speed_m_s"][hold]
        k = sim_c.plant.aero_n_s2_m2
        v = a["speed_m_s"][hold]
        np.testing.assert_allclose(np.abs(a["aero_drag_n"][hold]), k * (w * np.sqrt(0.5) + v) ** 2, rtol=1e-6)
        np.testing.assert_allclose(a["wind_side_force_n"][hold], 0.5 * 1.225 * 12.0 * (
            (w * np.sqrt(0.5) + v) ** 2 + 0.5 * w ** 2), rtol=1e-3)  # at 90 deg of yaw or above 40: full C_y
    if name == "short_circuit_and_safe_state":  # the back-EMF drove the shorted windings, the opened one carries none
        t, shorted, opened = a["time_s"], a["drive_iq_a/right_0"], a["drive_iq_a/left_1"]
        assert np.all(shorted[t > 0.3] == 0.0) and np.max(np.abs(shorted[(t > 0.15) & (t < 0.3)])) > 20.0
        assert np.max(np.abs(opened[(t > 0.21) & (t < 0.25)])) == 0.0  # off, below 0.04 m/s: the diodes block
        assert np.max(np.abs(opened[t > 0.3])) > 20.0  # off, shorted above it: its current is the back-EMF's
    if name == "thermal_trips":  # the three switching drives tripped in turn, latched, to their diodes (not to the
        # safe state's short); the one whose gates went off stays shorted, its replica below the limits
        t, trips = a["time_s"], a["thermal_trips"]
        assert trips[-1] == 3 and np.all(np.diff(trips) >= 0) and len(set(trips)) >= 3  # not all in one period
        for d in ("left_0", "right_0", "right_1"):
            state = a[f"drive_terminals/{d}"]
            k = int(np.argmax(state == TERMINALS.diodes))
            assert k > 0 and np.all(state[:k] == TERMINALS.switching) and np.all(state[k:] == TERMINALS.diodes), d
            assert max(a[f"drive_junction_pu/{d}"][k - 1] / 0.3, a[f"drive_heatsink_pu/{d}"][k - 1] / 0.1) >= 1.0, d
            assert max(a[f"drive_junction_pu/{d}"][k - 2] / 0.3, a[f"drive_heatsink_pu/{d}"][k - 2] / 0.1) < 1.0, d
        assert np.all(a["drive_terminals/left_1"][t >= 0.1] == TERMINALS.shorted)
        assert a["drive_heatsink_pu/left_1"].max() < 0.1 and a["drive_junction_pu/left_1"].max() < 0.3
    if name.startswith("thermal_foldback"):  # it acted (above its level) and kept every drive below its trip
        peaks = [a[k].max() for k in a if k.startswith("drive_heatsink_pu/")]
        assert a["thermal_trips"][-1] == 0 and 0.2 < max(peaks) < 0.25, peaks
    if name.startswith("eddy_brake"):  # applied when it should be, and it pulled
        t, dep = a["time_s"], a["eddy_brake_deployed"]
        at = 0.25 if name == "eddy_brake_power_loss" else 0.3
        assert np.all(dep[t < at - 2e-4] == 0.0) and dep[-1] == 1.0 and a["eddy_brake_n"].max() > 1e3
    if name.startswith("demagnetised"):  # at rest on its wheels the passive lift fell as the field squared
        t, lp = a["time_s"], a["lift_lsm_passive_n"]
        before, after = lp[(t > 0.08) & (t < 0.1)].mean(), lp[t > 0.35].mean()
        share = 0.25 * (1 - 0.7 ** 2) if name == "demagnetised" else 1 - 0.8 ** 2  # one segment of four, or all
        assert after == pytest.approx(before * (1 - share), rel=0.02), (before, after)
    if "faults.power_off_s" in FAULT_SETS[name]:  # the faults acted: the currents fell to zero after the gates went off
        after = a["time_s"] > 0.45
        assert np.max(np.abs(a["drive_iq_a/left_0"][after])) == 0.0


def test_the_constructor_compiles_the_loop_outside_any_timing(monkeypatch):
    """``Simulation(...)`` calls the compiled loop once for zero periods, so its compilation (or
    the load from numba's cache) is not inside ``run()``'s clock; the call changes nothing."""
    import maglev_mj.sim as sim_mod
    calls = []
    real = sim_mod.run_periods

    def spy(*args):
        calls.append((args[8], args[9]))  # k0, k1
        return real(*args)

    monkeypatch.setattr(sim_mod, "run_periods", spy)
    sim = Simulation(_params(0.01))
    assert calls == [(0, 0)]
    assert sim.k == 0 and sim.time_s == 0.0 and sim.data.time == 0.0
    sim.advance(3)
    assert sim.k == 3 and calls[-1] == (0, 3)
