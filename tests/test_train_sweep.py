"""Sweeps over trains: a train case runs the train (maglev run's runner), its row has the train's columns (the
summary's own numbers), a grid over ``train.cars`` keeps the single vehicle's case as it was, resume, the worker's
kept models, and the refusals (a line; a train in the validation).

Every consist here is three test vehicles (the compiled train loop is typed by the number of cars: three is the
one tests/test_train.py compiles for the suite) on the baseline's straight, for a few simulated seconds, on one
worker process.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from maglev_mj import metrics as mx
from maglev_mj.cli import main
from maglev_mj.params import ScenarioError, load_scenario
from maglev_mj.results import read_channels
from maglev_mj.sweep import sweep

pytestmark = pytest.mark.xdist_group("sweep")

ROOT = Path(__file__).resolve().parent.parent
BASELINE = str(ROOT / "scenarios" / "baseline.toml")
#: the lead 14 m in, so the last of three cars (9.2 m behind) starts on the guideway (as tests/test_train.py)
START = {"profile.start_station_m": 14.0}
#: three test vehicles at 1.0 m/s^2, the last one's power off from the start (a trailer on frictionless wheels,
#: pulled by its coupler alone: tests/test_train.py's trailer_train); 2.5 s: the jerk phase, then constant
#: acceleration, before lift-off
TRAILER = {**START, "train.cars": 3, "train.fault_car": 2, "faults.power_off_s": 0.001, "profile.a_max_m_s2": 1.0,
           "sim.duration_s": 2.5}
MASSES = {"vehicle.mass_kg": "6000,9000"}
TIMING = {"wall_time_s", "real_time_factor"}


def _table(out: Path) -> list[dict]:
    return pq.read_table(out / "cases.parquet").to_pylist()


def _summary(out: Path, key: str) -> dict:
    return json.loads((out / "cases" / key / "summary.json").read_text())


def _empty(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


@pytest.fixture(scope="module")
def trailer_sweep(tmp_path_factory):
    """The trailer train at two masses, full results (channels) and the sweep plots, on one worker."""
    out = tmp_path_factory.mktemp("trains") / "mass"
    res = sweep(BASELINE, MASSES, overrides=TRAILER, out=out, workers=1, progress=False, case_plots=False)
    return out, res


def test_a_train_case_runs_the_train_and_its_row_is_its_summary(trailer_sweep):
    out, res = trailer_sweep
    assert res.n_done == 2 and res.n_completed == 2, [r["reason"] for r in res.rows]
    rows = _table(out)
    for r in rows:
        s = _summary(out, r["key"])
        assert s["params"]["train"]["cars"] == 3 and len(s["train"]["per_car"]) == 3  # the train ran, not one car
        assert r["train.cars"] == 3
        assert {p.name for p in (out / "cases" / r["key"]).iterdir()} == {
            "summary.json", "channels.parquet", "scenario.toml", ".maglev_mj"}
        for k in ("coupler_max_tension_n", "coupler_max_compression_n", "coupler_max_tension_of_rating",
                  "coupler_max_compression_of_rating", "coupler_within_rating", "trip_completed"):
            assert r[k] == s[k], k
        for k in ("trip_time_s", "train_energy_kwh", "train_energy_kwh_per_train_km"):
            assert _empty(r[f"train.{k}"]) if s["train"][k] is None else r[f"train.{k}"] == s["train"][k], k
        per_car = s["train"]["per_car"]
        for k, largest in mx.TRAIN_WORST_KEYS.items():  # the worst car, as the cars' own summaries have it
            vals = [c[k] for c in per_car if c[k] is not None]
            if not vals:
                assert _empty(r[f"train.worst.{k}"]), k
                continue
            want = max(vals) if largest else min(vals)
            assert r[f"train.worst.{k}"] == want and per_car[r[f"train.worst_car.{k}"]][k] == want, k
        # the train's energy is its cars' (each car's own trip report)
        assert r["train.train_energy_kwh"] == pytest.approx(sum(c["energy_kwh"] for c in per_car), rel=1e-12)
        # the couplers' peaks are those of the recorded coupler forces, and their fractions of the ratings
        ch = read_channels(out / "cases" / r["key"] / "channels.parquet")
        f = np.vstack([ch["coupler_force_n/0"], ch["coupler_force_n/1"]])
        assert r["coupler_max_tension_n"] == pytest.approx(max(0.0, np.nanmax(f)), rel=1e-12)
        assert r["coupler_max_compression_n"] == pytest.approx(max(0.0, -np.nanmin(f)), rel=1e-12)
        c = load_scenario(BASELINE).coupler
        assert r["coupler_max_tension_of_rating"] == pytest.approx(r["coupler_max_tension_n"] / c.tension_rating_n)
        assert r["coupler_max_compression_of_rating"] == pytest.approx(
            r["coupler_max_compression_n"] / c.compression_rating_n)


def test_a_heavier_train_pulls_its_trailer_harder_and_draws_more_energy(trailer_sweep):
    """Physics across the two cases. The trailer is accelerated by its coupler alone (frictionless wheels, level
    track) at the profile's 1.0 m/s^2 (within 10 %: tests/test_train.py) against its EDS drag, so the coupler's
    mean pull is its m a plus that drag (within 2 %, tests/test_train.py) and the peak at least that: at least
    0.9 of m a (measured: 3.8 and 3.2 m a, the drag near its low-speed peak and the gear's ringing). The heavier
    trailer needs the larger pull (its m a and its drag both grow with the mass), and the heavier train draws more
    net energy (kinetic energy and copper losses both grow with the mass: measured 0.0307 and 0.0418 kWh)."""
    out, res = trailer_sweep
    light, heavy = sorted(_table(out), key=lambda r: r["vehicle.mass_kg"])
    for r in (light, heavy):
        assert r["coupler_max_tension_n"] >= 0.9 * r["vehicle.mass_kg"] * 1.0
        assert r["coupler_within_rating"] is True
    assert heavy["coupler_max_tension_n"] > light["coupler_max_tension_n"]
    assert heavy["train.train_energy_kwh"] > light["train.train_energy_kwh"] > 0


def test_the_train_plots_are_drawn(trailer_sweep):
    out, res = trailer_sweep
    names = {p.name for p in res.plot_paths}
    for m in ("coupler_max_tension_n", "coupler_max_compression_n", "train.worst.min_lev_gap_m",
              "train.train_energy_kwh", "train.worst.ride_sperling_wz_z"):
        assert f"{m}.png" in names, m
    assert all(p.stat().st_size > 1000 for p in res.plot_paths)


def test_a_train_sweep_resumes(trailer_sweep):
    out, first = trailer_sweep
    again = sweep(BASELINE, MASSES, overrides=TRAILER, out=out, workers=1, progress=False, case_plots=False,
                  plots=False)
    assert again.n_done == 2 and again.n_reused == 2
    assert [r["coupler_max_tension_n"] for r in again.rows] == [r["coupler_max_tension_n"] for r in first.rows]


def test_a_grid_over_the_cars_keeps_the_single_vehicle_case_as_it_was(tmp_path):
    """``train.cars = 1,3``: the one-car case is the single vehicle's run (``run_scenario``, as before trains could be
    swept: every channel and every summary number the same), its row has the train's columns as a train of one and
    no coupler; the three cars' train draws three times its energy within 3 % (each car runs the same trip: only
    the cars' own sensor noise and the couplers differ; measured 0.9 % more)."""
    from maglev_mj.sim import run_scenario

    out = tmp_path / "cars"
    overrides = {**START, "sim.duration_s": 1.0}
    res = sweep(BASELINE, {"train.cars": "1,3"}, overrides=overrides, out=out, workers=1, progress=False,
                case_plots=False, plots=False)
    assert res.n_completed == 2
    one, three = _table(out)
    assert (one["train.cars"], three["train.cars"]) == (1, 3)
    plain = run_scenario(load_scenario(BASELINE, {**overrides, "train.cars": 1}))
    case = out / "cases" / one["key"]
    stored = _summary(out, one["key"])
    assert {k: v for k, v in stored.items() if k not in TIMING} == \
        {k: v for k, v in json.loads(json.dumps(plain.summary)).items() if k not in TIMING}
    assert "train" not in stored and "coupler_max_tension_n" not in stored  # its case is the single vehicle's
    ch = read_channels(case / "channels.parquet")
    assert set(ch) == set(plain.channels)
    for name, x in plain.channels.items():
        assert np.array_equal(ch[name], x, equal_nan=True), name
    # the row: a train of one, no couplers
    for k in ("coupler_max_tension_n", "coupler_max_compression_n", "coupler_max_tension_of_rating"):
        assert _empty(one[k]) and not _empty(three[k]), k
    assert one["train.train_energy_kwh"] == one["energy_kwh"]
    assert one["train.worst.ride_sperling_wz_z"] == one["ride_sperling_wz_z"]
    assert one["train.worst_car.ride_sperling_wz_z"] == 0
    assert one["train.length_m"] == pytest.approx(load_scenario(BASELINE).vehicle.length_m)
    assert three["train.train_energy_kwh"] == pytest.approx(3 * one["train.train_energy_kwh"], rel=0.03)


def test_a_worker_keeps_each_cars_model_and_never_a_one_car_model_for_a_train(monkeypatch):
    """In a worker: a train's second mass edits its cars' kept models (one per car: each car's own start), with the
    result of models built for it alone; a single vehicle's model is never a car's (their structure keys differ)."""
    from collections import OrderedDict

    import maglev_mj.model as model
    from maglev_mj.sweep import engine
    from maglev_mj.train import run_train

    built = []
    real_build = model.build_model
    monkeypatch.setattr(model, "build_model", lambda p, **kw: built.append(p.train.cars) or real_build(p, **kw))
    monkeypatch.setattr(engine, "_MODELS", OrderedDict())
    base = load_scenario(BASELINE, {**START, "sim.duration_s": 0.3})
    engine.default_run(base)
    assert built == [1]
    train = base.replace({"train.cars": 3, "vehicle.mass_kg": 6000.0})
    engine.default_run(train)
    assert built == [1, 3, 3, 3]  # the one-car model is not reused for any car
    heavier = train.replace({"vehicle.mass_kg": 8000.0})
    kept = engine.default_run(heavier).summary
    assert built == [1, 3, 3, 3] and len(engine._MODELS) == 4
    fresh = run_train(heavier).summary
    assert {k: v for k, v in kept.items() if k not in TIMING} == {k: v for k, v in fresh.items() if k not in TIMING}


def test_a_kept_model_of_a_full_size_car_has_the_cases_masses(monkeypatch):
    """The full-size car (three magnet modules) is rebuilt, not edited, for another mass (``edit_model``): the kept
    model must be that rebuilt one, array for array a model built for the case (before, the worker kept and ran the
    first case's model, with its masses, for every later mass of that geometry)."""
    from collections import OrderedDict

    from maglev_mj.model import build_model
    from maglev_mj.sweep import engine
    from maglev_mj.train import car_params

    monkeypatch.setattr(engine, "_MODELS", OrderedDict())
    train = load_scenario(ROOT / "scenarios" / "urban_line_train.toml")
    assert train.vehicle.modules == 3 and train.train.cars == 3
    for mass in (16000.0, 20000.0):
        p = car_params(train.replace({"vehicle.mass_kg": mass}), 2)
        kept, fresh = engine._kept_model(p, keep=4), build_model(p)
        for name in ("body_mass", "body_inertia", "jnt_stiffness", "dof_damping", "qpos_spring"):
            assert np.array_equal(getattr(kept, name), getattr(fresh, name)), (mass, name)
    assert len(engine._MODELS) == 1  # the second mass found the first's geometry


def test_a_line_is_refused_in_one_line_with_exit_2(tmp_path):
    out = tmp_path / "line"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["sweep", "urban_line_two_trains", "--grid", "vehicle.mass_kg=18000,19000", "--out", str(out)])
    msg = err.getvalue().strip()
    assert code == 2 and "\n" not in msg and "Traceback" not in msg, msg
    assert "line.trains = 2" in msg and "single vehicles and trains" in msg and "not lines" in msg
    assert not out.exists()  # refused before anything was written
    with pytest.raises(ScenarioError, match="not lines"):
        sweep(BASELINE, {"line.trains": "1,2"}, out=tmp_path / "l2", workers=1, progress=False)


def test_a_train_that_does_not_fit_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(ScenarioError) as err:  # the default start (4 m) leaves no room behind the lead
        sweep(BASELINE, {"train.cars": "1,3"}, out=tmp_path / "t", workers=1, progress=False)
    msg = str(err.value)
    assert "\n" not in msg and "case train.cars=3" in msg and "start_station_m" in msg


def test_the_validation_refuses_a_train_in_one_line():
    from maglev_mj.validate.runs import RunSpec, execute

    for key, n in (("train.cars", 3), ("line.trains", 2)):
        with pytest.raises(ScenarioError) as err:
            execute(RunSpec("t", "baseline.toml", ((key, n),)))
        msg = str(err.value)
        assert "\n" not in msg and f"{key} = {n}" in msg and "one vehicle against the paper" in msg
