"""`maglev run` end to end on a shortened baseline, and the runner's failure behaviour."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from maglev_mj import load_result, load_scenario, run_scenario
from maglev_mj.cli import main

ROOT = Path(__file__).resolve().parent.parent
BASELINE = str(ROOT / "scenarios" / "baseline.toml")
pytestmark = pytest.mark.xdist_group("cli")

KEYS = ["completed", "reason", "scenario", "sim_time_s", "wall_time_s", "real_time_factor", "final_station_m",
        "max_speed_m_s", "max_abs_speed_error_m_s", "liftoff_speed_m_s", "touchdown_speed_m_s", "min_lev_gap_m",
        "max_lev_gap_m", "peak_current_pu", "peak_current_speed_m_s", "time_above_rated_current_s",
        "peak_thrust_n", "peak_power_w", "max_lateral_displacement_m", "max_guidance_wheel_force_n",
        "guidance_wheel_contact_time_s", "vertical_limit_contact_time_s", "ride_comfort_av_m_s2", "params"]


def test_run_writes_the_results_directory_and_says_where(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", BASELINE, "--set", "sim.duration_s=1.5", "--out", str(out), "--rerun"])
    # 1.5 s of a 21 s trip: the simulation ran to its end, the trip was not done -> exit 1, saying why
    assert code == 1
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.strip().splitlines())
    assert lines["completed"] == "true" and lines["trip_completed"] == "false"
    assert "before the profile did" in lines["trip_reason"]
    assert Path(lines["summary"]) == out / "summary.json"
    summary = json.loads((out / "summary.json").read_text())
    for key in KEYS:
        assert key in summary, key
        v = summary[key]
        assert v is None or not isinstance(v, float) or math.isfinite(v), key
    assert summary["sim_time_s"] == pytest.approx(1.5, abs=0.002)
    assert summary["liftoff_speed_m_s"] is None  # 1.5 s is still on the wheels
    assert summary["controller"] == "VectorController" and summary["engine"] == "compiled"
    table = pq.read_table(out / "channels.parquet")
    assert table.schema.field("speed_m_s").metadata[b"unit"] == b"m/s"
    assert table.num_rows == summary["samples"]
    for png in ("figure5.png", "drive.png", "lateral.png"):
        assert (out / png).stat().st_size > 10_000
    assert Path(lines["rrd"]).stat().st_size > 0
    # the directory loads back, and the resolved scenario re-runs to the same result
    res = load_result(out)
    assert np.array_equal(res.channels["station_m"], table.column("station_m").to_numpy())
    again = run_scenario(load_scenario(out / "scenario.toml"))
    assert np.array_equal(again.channels["station_m"], res.channels["station_m"])
    # an existing directory is never overwritten without --force
    assert main(["run", BASELINE, "--set", "sim.duration_s=0.1", "--out", str(out)]) == 2
    assert "use --force" in capsys.readouterr().err


def test_same_inputs_give_the_same_summary():
    a = run_scenario(BASELINE, {"sim.duration_s": 1.0, "sim.seed": 3}).summary
    b = run_scenario(BASELINE, {"sim.duration_s": 1.0, "sim.seed": 3}).summary
    for key in ("wall_time_s", "real_time_factor"):
        a.pop(key), b.pop(key)
    assert a == b


def test_a_diverging_run_stops_with_what_where_and_when(tmp_path, capsys):
    # start-off wheels too soft to carry the vehicle: the arrays sink into the ladder track
    out = tmp_path / "sink"
    code = main(["run", BASELINE, "--set", "sim.duration_s=2.0", "--set", "wheels.start_off_stiffness_n_m=1000.0",
                 "--out", str(out), "--no-plots"])
    assert code == 1
    text = capsys.readouterr().out
    assert "completed: false" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert "levitation gap" in summary["reason"] and "segment" in summary["reason"] and "t = " in summary["reason"]
    assert summary["sim_time_s"] < 2.0  # stopped early, and kept what it simulated


def test_ctrl_c_keeps_what_was_simulated():
    calls = []

    def progress(t, total):
        calls.append(t)
        if t > 0.25:
            raise KeyboardInterrupt

    res = run_scenario(BASELINE, {"sim.duration_s": 5.0}, progress=progress)
    assert res.summary["completed"] is False
    assert res.summary["reason"].startswith("interrupted at t = ")
    assert 0.25 < res.summary["sim_time_s"] < 1.0
    assert len(res.channels["time_s"]) > 100


def test_bad_input_is_one_line_exit_2_without_traceback():
    for args in (["--set", "vehicle.mass_kg=heavy"], ["--set", "vehicle.mass_kg=-1.0"],
                 ["--set", "vehicle.no_such_key=1"], ["--set", "__import__('os')"]):
        proc = subprocess.run([sys.executable, "-m", "maglev_mj", "run", BASELINE, *args, "--out", "/nonexistent/x"],
                              capture_output=True, text=True)
        assert proc.returncode == 2, (args, proc.stderr)
        err = proc.stderr.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err


SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
SHORT = {"run": {"sim.duration_s": 0.3},
         "locked_rotor": {"stand.angle_step_deg": 90.0, "stand.settle_s": 0.02},
         "static_lift": {}}


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_runs_finite_and_deterministic(path):
    params = load_scenario(path)
    mode = params.scenario.mode
    run = run_scenario
    if params.train.cars > 1:  # a train: maglev run's runner for it
        from maglev_mj.train import run_train

        def run(path, overrides):
            return run_train(load_scenario(path, overrides))
    line = params.line.trains > 1
    if line:  # several trains on one line: maglev run's runner for it
        from maglev_mj.train.line import run_line

        def run(path, overrides):  # 0.5 s apart and no supervision: both trains run the 0.3 s (no idle line time)
            return run_line(load_scenario(path, {**overrides, "line.headway_s": 0.5, "line.supervision": "none"}))
    a = run(path, SHORT[mode])
    # a line is run once here (two full-size models to build, 5 s): each train's run is a single vehicle's,
    # whose determinism the other scenarios show, and tests/test_line.py compares a follower's with its twin's
    b = a if line else run(path, SHORT[mode])
    assert a.summary["completed"], a.summary["reason"]
    assert a.channels, "no channels"
    for name, values in a.channels.items():
        assert np.all(np.isfinite(values)), name
        assert np.array_equal(values, b.channels[name]), f"{name} differs between two identical runs"
    if mode != "run":
        assert a.summary["table"] == b.summary["table"] and len(a.summary["table"]) > 2


def test_a_shipped_scenario_runs_by_name_from_any_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no scenarios/ here
    assert main(["run", "baseline", "--set", "sim.duration_s=0.2", "--out", "by_name", "--no-plots"]) == 1  # trip not done
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.strip().splitlines())
    assert lines["completed"] == "true" and Path(lines["summary"]) == Path("by_name") / "summary.json"
    assert load_scenario(tmp_path / "by_name" / "scenario.toml").vehicle.mass_kg == 9000.0
    assert main(["run", "no_such_scenario", "--out", "x"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("maglev: error: no_such_scenario: ")
    assert f"shipped: {', '.join(p.stem for p in SCENARIOS)}" in err and not Path("x").exists()


def _loop_cached(env_extra: dict) -> str:
    code = ("import sys; from maglev_mj.first_run import loop_is_compiled, announce_compile; "
            "print(loop_is_compiled()); announce_compile(sys.stdout)")
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_extra}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_the_compile_notice_shows_only_when_the_loop_is_not_cached(tmp_path):
    from maglev_mj.first_run import COMPILE_MESSAGE

    run_scenario(BASELINE, {"sim.duration_s": 0.01})  # this process's cache now holds the loop
    assert _loop_cached({}) == "True\n"
    assert _loop_cached({"MAGLEV_CACHE_DIR": str(tmp_path / "empty")}) == f"False\n{COMPILE_MESSAGE}\n"


def test_the_progress_rate_counts_from_after_the_compile(monkeypatch):
    import io

    from maglev_mj import cli

    clock = iter([100.0, 101.0, 103.0])  # the first report comes after 100 s of build and compile
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(clock))
    stream = io.StringIO()
    progress = cli.Progress(stream)
    progress(0.1, 21.0)
    assert progress.bar.format_dict["initial"] == 0.1  # tqdm's rate: (n - initial) / time since here
    progress(1.1, 21.0)
    assert cli.real_time_factor(1.1, 101.0, progress.origin) == pytest.approx(1.0)  # not 1.1 / 101
    progress(6.1, 21.0)
    assert "2.00x real time" in str(progress.bar) and progress.bar.n == pytest.approx(6.1)  # 6 s in 3 s
    progress.finish()


def test_the_progress_of_a_trip_shows_its_leg_and_station():
    import io

    from maglev_mj import cli
    from maglev_mj.control.trip import Trip

    trip = Trip.from_params(load_scenario(ROOT / "scenarios" / "urban_line.toml"))
    progress = cli.Progress(io.StringIO(), trip=trip)
    progress(0.1, 255.0)
    progress(100.0, 255.0)   # on the second leg, 900 -> 3500 m
    assert "leg 2/3 900->3500 m at " in str(progress.bar)
    progress(75.0, 255.0)    # standing at the first stop
    assert "dwell at 900 m" in str(progress.bar)
    progress.finish()


def test_a_run_that_stalls_on_a_weak_supply_ran_to_its_end_but_did_not_do_its_trip(tmp_path, capsys):
    code = main(["run", BASELINE, "--set", "faults.dc_sag_s=1.0", "--set", "faults.dc_sag_fraction=0.6",
                 "--out", str(tmp_path / "stall"), "--no-plots"])
    assert code == 1
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.strip().splitlines())
    assert lines["completed"] == "true" and lines["trip_completed"] == "false"
    assert lines["trip_reason"].startswith("stalled at ")


@pytest.mark.parametrize("rating_w, verdict", [(1e3, "false"), (1e7, "true")])
def test_a_run_over_rated_substations_says_whether_they_are_within_it(tmp_path, capsys, rating_w, verdict):
    """The test track's substation rated 1 kW (the vehicle draws hundreds) or 10 MW: the verdict line, from the
    summary's sections.substations; a verdict, not a stop (the exit code is the trip's)."""
    code = main(["run", BASELINE, "--set", "lsm.stator=sections", "--set", f"wayside.substation_rating_w={rating_w}",
                 "--set", "sim.duration_s=0.6", "--set", "profile.start_delay_s=0", "--out", str(tmp_path / "r"),
                 "--no-plots"])
    assert code == 1  # 0.6 s of the trip
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.strip().splitlines())
    assert lines["substations_within_rating"] == verdict
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["sections"]["substations"]["within_rating"] is (verdict == "true")
