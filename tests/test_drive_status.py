"""The drives' status words in the readings (drive/status.py): each drive's terminals over the period just ended and
its thermal protection's utilisation, as every engine hands them to a controller; what each fault makes of them; and
that a compiled controller gets the same numbers in its readings' tail."""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np
import pytest

from maglev_mj.control import VectorController
from maglev_mj.control.compiled import UR, UR_DRIVES, CompiledController, compiled_step, user_readings_length
from maglev_mj.control.protocol import DRIVE_TERMINALS
from maglev_mj.drive.status import status_into, thermal_utilisation
from maglev_mj.drive.thermal import TH
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation

BASELINE = str(Path(__file__).resolve().parent.parent / "scenarios" / "baseline.toml")
FAULT_S = 0.5  # s: the fault's start, 2500 periods into a 1 s run (the drives carry the start's thrust current)
T = 2e-4  # s: the 5 kHz period


class Logged(VectorController):
    """The built-in controller, keeping every period's status words as its readings gave them."""

    def reset(self, params):
        super().reset(params)
        self.log_t, self.log_terminals, self.log_load = [], [], []

    def step(self, r):
        self.log_t.append(r.time_s)
        self.log_terminals.append(r.drive_terminals.copy())
        self.log_load.append(r.drive_thermal_utilisation.copy())
        return super().step(r)


def _logged_run(over: dict, engine: str = "python", duration_s: float = 1.0):
    p = load_scenario(BASELINE, {"sim.duration_s": duration_s, **over})
    ctrl = Logged(p)
    sim = Simulation(p, controller=ctrl, engine=engine)
    done, reason = sim.advance(sim.n_periods)
    assert reason is None and done == sim.n_periods
    return sim, np.array(ctrl.log_t), np.array(ctrl.log_terminals), np.array(ctrl.log_load)


@pytest.mark.parametrize(("over", "hit", "others"), [
    ({"faults.drive_off_s": FAULT_S, "faults.drive_off_index": 1}, DRIVE_TERMINALS.diodes, DRIVE_TERMINALS.switching),
    ({"faults.power_off_s": FAULT_S}, DRIVE_TERMINALS.diodes, DRIVE_TERMINALS.diodes),
    ({"faults.power_off_s": FAULT_S, "inverter.safe_state": "short_circuit"}, DRIVE_TERMINALS.shorted,
     DRIVE_TERMINALS.shorted),
    ({"faults.short_circuit_s": FAULT_S, "faults.short_circuit_index": 1, "faults.short_circuit_duration_s": 0.2},
     DRIVE_TERMINALS.shorted, DRIVE_TERMINALS.switching),
], ids=["drive_off", "power_off", "power_off_safe_short", "short_then_open"])
def test_each_fault_shows_in_the_terminals_of_the_period_after_it_began(over, hit, others):
    """Switching everywhere before the fault; from the first sample after the fault's first period, the faulted
    drive (index 1, or every drive) in its fault's state and the rest still switching. A short's contactor opens
    after ``short_circuit_duration_s``: open from the period after that."""
    _, t, term, _ = _logged_run(over)
    assert term.shape == (len(t), 4) and term.dtype == np.int64
    before, after = t <= FAULT_S + 1e-9, t >= FAULT_S + T + 1e-9  # the sample at the fault's start: the period before
    assert np.all(term[before] == DRIVE_TERMINALS.switching)
    if "faults.short_circuit_duration_s" in over:
        opened = t >= FAULT_S + over["faults.short_circuit_duration_s"] + T + 1e-9
        assert np.all(term[after & ~opened, 1] == hit) and np.all(term[opened, 1] == DRIVE_TERMINALS.open)
        assert opened.sum() > 1000
    else:
        assert np.all(term[after, 1] == hit)
    assert np.all(term[after][:, [0, 2, 3]] == others)


def test_the_thermal_utilisation_is_the_larger_replica_over_its_limit_and_reaches_one_at_the_trip():
    """A junction limit low enough for the start's current to trip it (0.4 pu, thermal trip on; they trip at 1.64 s):
    each drive's load starts at 0, reaches 1.0 in the period of its trip, from the period after the trip its terminals
    are on the diodes, and with its current gone its load falls as the junction's lag, ``exp(-t / 1 s)``. The load
    is the junction replica over its limit squared (the heatsink's, 300 s, lags far behind)."""
    sim, t, term, load = _logged_run({"inverter.junction_limit_pu": 0.4, "inverter.thermal_trip": True},
                                     duration_s=2.0)
    assert load[0].tolist() == [0.0] * 4
    tripped = term == DRIVE_TERMINALS.diodes
    assert tripped[-1].all(), "every drive must trip for this test to say anything"
    for j in range(4):
        first = int(np.argmax(tripped[:, j]))
        assert load[first - 1, j] >= 1.0 > load[first - 2, j]  # the period of the trip's update, then dead
        assert np.all(tripped[first:, j])
        decay = math.exp(-(t[-1] - t[first - 1]) / 1.0)  # the diodes' current is gone within a few ms
        assert load[-1, j] == pytest.approx(load[first - 1, j] * decay, rel=0.02)
    db = sim._drives
    final = db.thermal[TH.junction_pu2] / 0.4 ** 2
    assert final.tolist() == [thermal_utilisation.py_func(db, j) for j in range(4)]
    assert np.all(db.thermal[TH.heatsink_pu2] / db.thermal_limit_pu2[1] < final)


def test_status_into_lays_out_terminals_then_loads():
    p = load_scenario(BASELINE, {"sim.duration_s": 0.01})
    sim = Simulation(p)
    db = sim._drives
    db.terminals[:] = [0, 1, 2, 3]
    db.thermal[TH.junction_pu2] = [0.0, 1.0, 4.0, 0.5]
    db.thermal[TH.heatsink_pu2] = [0.6, 0.0, 0.0, 0.0]
    out = np.full(2 + 8, np.nan)
    status_into.py_func(db, out, 2)
    lj, lh = db.thermal_limit_pu2
    assert math.isnan(out[0]) and math.isnan(out[1])
    assert out[2:6].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert out[6:].tolist() == [max(0.0, 0.6 / lh), 1.0 / lj, 4.0 / lj, 0.5 / lj]


@pytest.fixture(scope="module")
def three_engines():
    """The drive-off fault through each engine with the logging controller (the compiled engine runs it from
    Python as well: a subclass of the built-in controller is stepped like any Python controller), and the
    built-in controller itself in the compiled loop."""
    over = {"faults.drive_off_s": 0.3, "faults.drive_off_index": 2}
    runs = {e: _logged_run(over, e, 0.5) for e in ("python", "reference")}
    p = load_scenario(BASELINE, {"sim.duration_s": 0.5, **over})
    sim_c = Simulation(p, engine="compiled")
    sim_c.advance(sim_c.n_periods)
    return runs, sim_c


def test_the_engines_hand_the_same_status_words(three_engines):
    """Bit for bit: the reference loop (its kernels' ``py_func``) and the Python engine (the compiled halves) give
    every period the same terminals and loads, and the compiled loop's last readings hold the last of them."""
    runs, sim_c = three_engines
    (sim_p, tp, termp, loadp), (sim_r, tr, termr, loadr) = runs["python"], runs["reference"]
    np.testing.assert_array_equal(tp, tr)
    np.testing.assert_array_equal(termp, termr)
    np.testing.assert_array_equal(loadp, loadr)
    assert (termp[-1] == [0, 0, 1, 0]).all()
    assert 0.0 < loadp[-1, 2] < loadp[-1, [0, 1, 3]].min()  # off since 0.3 s, its replica cooling, the others' rising
    rc, rp = sim_c.readings, sim_p.readings
    assert rc.time_s == rp.time_s == tp[-1]
    np.testing.assert_array_equal(rc.drive_terminals, termp[-1])
    np.testing.assert_array_equal(rc.drive_thermal_utilisation, loadp[-1])
    np.testing.assert_array_equal(sim_r.readings.drive_thermal_utilisation, loadp[-1])


@numba.njit(inline="always")
def _note_status(rd, state):
    n = (rd.shape[0] - UR_DRIVES) // 2
    for j in range(n):  # the worst terminal state seen, and the last load, per drive
        state[j] = max(state[j], rd[UR_DRIVES + j])
        state[n + j] = rd[UR_DRIVES + n + j]
    state[2 * n] = rd[UR.time_s]


@compiled_step
def _status_step(rd, gaps, lateral, currents, state, command):
    """No voltage (the vehicle rests on its wheels); the status words noted in the state."""
    _note_status(rd, state)
    for j in range(command.shape[1]):
        command[0, j] = 0.0
        command[1, j] = 0.0


class StatusNoter(CompiledController):
    kernel = _status_step

    def initial_state(self, params):
        return np.zeros(2 * 4 + 1)


def test_a_compiled_controller_reads_the_status_in_its_readings_tail():
    """The compiled loop's readings vector ends in the drives' status words (UR_DRIVES on); the same kernel
    stepped from Python (its Python twin, fed from :class:`Readings`) sees the same: a drive off at 0.2 s shows
    as the diodes, the others switching; with zero volts commanded no drive heats to speak of."""
    over = {"sim.duration_s": 0.3, "faults.drive_off_s": 0.2, "faults.drive_off_index": 3}
    states = {}
    for engine in ("compiled", "python"):
        p = load_scenario(BASELINE, over)
        ctrl = StatusNoter(p)
        sim = Simulation(p, controller=ctrl, engine=engine)
        assert sim.advance(sim.n_periods) == (sim.n_periods, None)
        states[engine] = ctrl.state.copy()
        assert len(sim.readings.drive_terminals) == 4
    np.testing.assert_array_equal(states["compiled"], states["python"])
    s = states["compiled"]
    assert s[:4].tolist() == [0.0, 0.0, 0.0, float(DRIVE_TERMINALS.diodes)]
    assert np.all(s[4:8] >= 0.0) and np.all(s[4:8] < 1e-5)  # zero volts: only the settling's back-EMF's current
    assert s[8] == pytest.approx(0.3 - T)
    assert user_readings_length(4) == UR_DRIVES + 8 == 16


def test_over_stator_sections_a_dead_sections_inverter_reports_its_terminals_open():
    """The long stator (``lsm.stator = "sections"``): the drives are the wayside inverters, and their status words
    are theirs. The left section holding 30 m has its feeder open from 0.5 s: one inverter, a left one (0), reports
    open, and only while the vehicle's arrays are over that section (their centre within the array's length and a
    section's of 30 m; measured 25.9-32.8 m); no other inverter, and none before."""
    sim, t, term, _ = _logged_run({"lsm.stator": "sections", "faults.wayside_fault_station_m": 30.0,
                                   "faults.feeder_fault_s": 0.5}, duration_s=10.0)
    assert term.shape[1] == sim.n_drives == 6  # the wayside inverters (three sets a side), not the four segments
    opened = term == DRIVE_TERMINALS.open
    assert opened[:, 1:].sum() == 0 and opened[:, 0].sum() > 1000
    ch = sim.channels()
    at = np.interp(t[opened[:, 0]], ch["time_s"], ch["station_m"])  # the array's centre while it is open
    m = sim.params.magnets
    section = m.array_length_m * 0.6  # lsm.section_length_m = 0: 0.6 of the array
    assert at.min() < 30.0 < at.max() and m.array_length_m < at.max() - at.min() < m.array_length_m + 2 * section
    assert not opened[t < 5.0].any()
