"""Parameter sweeps: grid/range parsing, cases and keys, the process pool and a Dask cluster,
resume, failing cases, Ctrl-C, the table and the plots.

Real simulations (a 0.2 s run of the baseline) only where the engines are under test: the
2 x 2 grid through the pool and through a Dask ``LocalCluster``. Everything else uses
:func:`fake_run`, a picklable stand-in that returns a tiny Result at once (or raises, or
kills its worker) and leaves a marker file per call so a test counts what was computed.
"""

from __future__ import annotations

import functools
import json
import math
import os
import select
import signal
import subprocess
import sys
import time
import uuid
from io import BytesIO, StringIO
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import maglev_mj
from maglev_mj.cli import main
from maglev_mj.params import Params, ScenarioError, load_scenario
from maglev_mj.results import Result, summarize
from maglev_mj.sweep import (
    PLOT_METRICS,
    Axis,
    SweepCounts,
    SweepInterrupted,
    SweepProgress,
    case_key,
    make_cases,
    parse_grid,
    parse_values,
    plot_metric,
    sweep,
)

pytestmark = pytest.mark.xdist_group("sweep")

ROOT = Path(__file__).resolve().parent.parent
BASELINE = str(ROOT / "scenarios" / "baseline.toml")
SHORT = {"sim.duration_s": 0.2}
GRID = {"vehicle.mass_kg": "6000,9000", "wheels.shim_m": "0,0.005"}
GRID_ARGS = ["--grid", "vehicle.mass_kg=6000,9000", "--grid", "wheels.shim_m=0,0.005"]


# --------------------------------------------------------------------------- a fake engine


def fake_run(params: Params, *, marker_dir: str | None = None, sleep_s: float = 0.0, fail_mass: float | None = None,
             die_mass: float | None = None, stop_shim: float | None = None, hold_after_first: str | None = None) -> Result:
    """A tiny Result for ``params`` (peak current = mass / 9000), a marker file per call.

    Raises at ``vehicle.mass_kg == fail_mass``, kills the worker process at ``die_mass``,
    reports a run that stopped early at ``wheels.shim_m == stop_shim``. With ``hold_after_first``
    (a directory) the first call to claim it runs and every later one waits there until
    interrupted (at most 5 min): a sweep interrupted after its first case has exactly one done,
    however slowly the interrupt arrives.
    """
    mass, shim = params.vehicle.mass_kg, params.wheels.shim_m
    if marker_dir is not None:
        Path(marker_dir, f"{mass:g}_{shim:g}_{uuid.uuid4().hex}").touch()
    if hold_after_first is not None:
        try:
            os.close(os.open(Path(hold_after_first, "first"), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            deadline = time.monotonic() + 300.0
            while time.monotonic() < deadline:
                time.sleep(0.05)
    if sleep_s:
        time.sleep(sleep_s)
    if fail_mass is not None and mass == fail_mass:
        raise RuntimeError(f"injected failure at mass {mass:g} kg\nsecond line")
    if die_mass is not None and mass == die_mass:
        os._exit(3)
    t = np.arange(1, 21) * 1e-3
    channels = {"time_s": t, "speed_m_s": t * 10.0, "current_pu": np.full(t.size, mass / 9000.0),
                "power_w": np.full(t.size, 1000.0 + shim * 1e5)}
    stopped = stop_shim is not None and shim == stop_shim
    summary = summarize(params, channels, completed=not stopped, reason="fake divergence at t = 0.02 s" if stopped
                        else None, wall_time_s=0.01)
    return Result(params=params, channels=channels, summary=summary)


def plotted_metrics() -> list[str]:
    """The metrics of PLOT_METRICS that a run's summary has (a metric is plotted once the summary defines it)."""
    summary = fake_run(load_scenario(BASELINE, SHORT)).summary
    metrics = [m for m, *_ in PLOT_METRICS if m in summary]
    assert {"completed", "liftoff_speed_m_s", "peak_current_pu", "ride_comfort_av_m_s2"} <= set(metrics)
    return metrics


def markers(directory: Path) -> list[str]:
    return sorted(p.name.rsplit("_", 1)[0] for p in directory.iterdir())


def table(out: Path) -> list[dict]:
    return pq.read_table(out / "cases.parquet").to_pylist()


# --------------------------------------------------------------------------- parsing


def test_values_lists_ranges_and_their_mix():
    assert parse_values("0,0.005,0.01") == ([0, 0.005, 0.01], None)
    values, interval = parse_values("6000:11500:500")
    assert values == list(range(6000, 11501, 500)) and len(values) == 12 and interval == (6000.0, 11500.0)
    assert all(isinstance(v, int) for v in values)
    assert parse_values("0:0.3:0.1")[0] == [0.0, 0.1, 0.2, 0.3]  # decimal steps: exactly 0.3, stop included
    assert parse_values("0:0.01:0.004")[0] == [0.0, 0.004, 0.008]  # stop not on the grid: not included
    assert parse_values("1:0:-0.5")[0] == [1.0, 0.5, 0.0]
    assert parse_values("5:5:1")[0] == [5]
    assert parse_values("0:20")[0] == list(range(21))  # start:stop, step 1: the seeds of a Monte Carlo sweep
    assert parse_values("1e-3:3e-3:1e-3")[0] == [0.001, 0.002, 0.003]
    assert parse_values("0:2:1,10") == ([0, 1, 2, 10], None)  # a list of items, ranges among them
    assert parse_values("y, delta") == (["y", "delta"], None)
    assert parse_values('"a b",.5,true') == (["a b", 0.5, True], None)
    assert parse_values("[0.017, 0.027],[0.02]") == ([[0.017, 0.027], [0.02]], None)
    axis = parse_grid("wheels.shim_m=0,0.005")
    assert axis == Axis("wheels.shim_m", (0, 0.005), None, "0,0.005")


@pytest.mark.parametrize("text, words", [
    ("", ["no values"]),
    ("1,,2", ["empty item"]),
    ("1:2:3:4", ["start:stop:step or start:stop"]),
    ("1:2:0", ["step must not be 0"]),
    ("6000:5000:500", ["never reaches"]),
    ("1:x:1", ["'x' is not a number"]),
    ("0:inf:1", ["not a finite number"]),
    ("0:1e9:1", ["at most"]),
    ("a b", ["not a TOML value"]),
])
def test_bad_values_are_one_line_errors(text, words):
    with pytest.raises(ScenarioError) as err:
        parse_values(text, where="--grid k=" + text)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("--grid k=")
    for w in words:
        assert w in msg


@pytest.mark.parametrize("argv, words", [
    (["--grid", "vehicle.mass_kg=6000:5000:500"], ["--grid vehicle.mass_kg=6000:5000:500", "never reaches"]),
    (["--grid", "vehicle.mass_kg=1:2:0"], ["--grid vehicle.mass_kg=1:2:0", "step must not be 0"]),
    (["--grid", "vehicle.mass_kg="], ["--grid vehicle.mass_kg=", "no values"]),
    (["--grid", "vehicle.mass_kg"], ["--grid vehicle.mass_kg", "section.key=VALUES"]),
    (["--grid", "vehicle.mas_kg=1,2"], ["--grid vehicle.mas_kg=1,2", "unknown key 'mas_kg'", "mass_kg"]),
    (["--grid", "vehicel.mass_kg=1"], ["--grid vehicel.mass_kg=1", "unknown section"]),
    (["--grid", "vehicle.mass_kg=1000,9000"], ["--grid", "vehicle.mass_kg=1000", "primary_mass_kg"]),
    (["--grid", "wheels.shim_m=0,0.03"], ["--grid", "wheels.shim_m=0.03", "vertical_travel_m"]),
    (["--grid", "vehicle.mass_kg=a,b"], ["vehicle.mass_kg=a", "expected a number"]),
    (["--grid", "vehicle.mass_kg=6000", "--grid", "vehicle.mass_kg=7000"], ["vehicle.mass_kg", "swept twice"]),
    (["--grid", "sim.duration_s=0.1,0.2"], ["--grid sim.duration_s", "also set with --set"]),
    (["--grid", "vehicle.mass_kg=6000", "--workers", "0"], ["--workers 0", ">= 1"]),
    (["--grid", "vehicle.mass_kg=6000", "--workers", "two"], ["--workers", "'two'"]),
    (["--grid", "vehicle.mass_kg=6000", "--seed", "3"], ["--seed 3", "only with --sample"]),
    (["--grid", "vehicle.mass_kg=6000:9000:1000", "--sample", "0"], ["--sample 0", ">= 1"]),
    (["--grid", "vehicle.mass_kg=6000", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     ["--workers 2", "not with --scheduler"]),
    (["--grid", "vehicle.mass_kg=6000:11500:0.01", "--grid", "wheels.shim_m=0:0.01:0.0001"], ["--grid", "at most"]),
    # a float's range without its step (5501 cases of 1 kg): a forgotten step, not a design
    (["--grid", "vehicle.mass_kg=6000:11500"], ["--grid vehicle.mass_kg=6000:11500", "has no step", "start:stop:step"]),
])
def test_cli_bad_input_is_one_line_and_exit_2(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["sweep", BASELINE, "--set", "sim.duration_s=0.2", *argv])
    except SystemExit as exc:  # argparse's own errors (a non-integer --workers)
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "runs").exists()  # nothing ran, nothing written


def test_cli_missing_grid_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", BASELINE])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--grid" in err


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("maglev_mj.sweep.engine.CONNECT_TIMEOUT_S", 1.0)
    code = main(["sweep", BASELINE, "--grid", "vehicle.mass_kg=6000", "--out", str(tmp_path / "s"),
                 "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("maglev: error: --scheduler tcp://127.0.0.1:9: cannot connect")


# --------------------------------------------------------------------------- cases and keys


def test_factorial_order_and_latin_hypercube():
    axes = [parse_grid("vehicle.mass_kg=6000:11500:500"), parse_grid("wheels.shim_m=0,0.005,0.01")]
    grid = make_cases(axes)
    assert len(grid) == 36 and grid[0] == {"vehicle.mass_kg": 6000, "wheels.shim_m": 0}
    assert grid[1] == {"vehicle.mass_kg": 6000, "wheels.shim_m": 0.005}  # first axis slowest

    n = 20
    sample = make_cases(axes, sample=n, seed=7)
    assert sample == make_cases(axes, sample=n, seed=7) and sample != make_cases(axes, sample=n, seed=8)
    mass = np.array([c["vehicle.mass_kg"] for c in sample])
    assert np.all((mass >= 6000) & (mass <= 11500)) and len(set(mass)) == n  # continuous over the float range
    strata = np.floor((mass - 6000) / 5500 * n).astype(int)
    assert sorted(strata) == list(range(n))  # a Latin hypercube: one draw per stratum
    shims = [c["wheels.shim_m"] for c in sample]
    assert set(shims) <= {0, 0.005, 0.01} and min(shims.count(v) for v in (0, 0.005, 0.01)) >= 6  # even levels

    ints = make_cases([parse_grid("magnets.segments_per_side=1:4:1")], sample=8, seed=0)
    assert {c["magnets.segments_per_side"] for c in ints} == {1, 2, 3, 4}  # an integer field keeps its values


def test_case_key_is_the_resolved_parameters_and_the_version():
    a = load_scenario(BASELINE, {"vehicle.mass_kg": 6000})
    b = load_scenario(BASELINE, {"vehicle.mass_kg": 6000.0})
    assert case_key(a) == case_key(b) and len(case_key(a)) == 16  # resolved: 6000 and 6000.0 alike
    assert case_key(a) != case_key(a.replace({"vehicle.mass_kg": 6001}))
    assert case_key(a, "0.1.0") != case_key(a, "0.2.0")
    assert case_key(a) == case_key(a, maglev_mj.ENGINE_VERSION)  # the release and the engine sources
    assert maglev_mj.ENGINE_VERSION.startswith(maglev_mj.__version__ + "+")


def test_sweep_is_a_package_and_its_function_is_sweep_sweep():
    import types

    code = ("import maglev_mj, inspect, types; p = maglev_mj.sweep; import maglev_mj.cli; "
            "assert isinstance(p, types.ModuleType) and maglev_mj.sweep is p; "
            "assert 'grid' in inspect.signature(p.sweep).parameters")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    assert isinstance(maglev_mj.sweep, types.ModuleType) and maglev_mj.sweep.sweep is sweep
    assert maglev_mj.ENGINE_DIGEST == maglev_mj._engine_digest()  # the sweep package is no engine source


# --------------------------------------------------------------------------- the real engines


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    """The 2 x 2 grid of a 0.2 s baseline run, through ``maglev sweep`` on a 2-process pool."""
    out = tmp_path_factory.mktemp("pool") / "sweep"
    import contextlib
    import io

    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        code = main(["sweep", BASELINE, *GRID_ARGS, "--set", "sim.duration_s=0.2", "--out", str(out),
                     "--workers", "2", "--no-case-plots"])
    return out, code, std.getvalue(), err.getvalue()


def test_pool_grid_writes_table_cases_and_plots(pool_sweep):
    out, code, stdout, stderr = pool_sweep
    assert code == 0, stderr
    lines = dict(line.split(": ", 1) for line in stdout.strip().splitlines())
    assert lines["table"] == str(out / "cases.parquet") and lines["csv"] == str(out / "cases.csv")
    assert lines["done"].startswith("4 of 4 (4 completed, 0 stopped, 0 failed; 0 reused)")

    rows = table(out)
    assert [r["case"] for r in rows] == [0, 1, 2, 3]
    assert [(r["vehicle.mass_kg"], r["wheels.shim_m"]) for r in rows] == [
        (6000.0, 0.0), (6000.0, 0.005), (9000.0, 0.0), (9000.0, 0.005)]
    cols = list(rows[0])
    assert cols[:6] == ["case", "key", "vehicle.mass_kg", "wheels.shim_m", "status", "reused"]
    for m in plotted_metrics() + ["reason", "peak_thrust_n", "energy_in_j", "sim_time_s"]:
        assert m in cols
    assert all(r["status"] == "completed" and r["completed"] and not r["reused"] for r in rows)
    assert len({r["key"] for r in rows}) == 4
    csv_lines = (out / "cases.csv").read_text().strip().splitlines()
    assert len(csv_lines) == 5 and csv_lines[0].startswith('"case","key","vehicle.mass_kg"')

    for r in rows:
        case = out / "cases" / r["key"]
        assert {p.name for p in case.iterdir()} == {"summary.json", "channels.parquet", "scenario.toml", ".maglev_mj"}
        summary = json.loads((case / "summary.json").read_text())
        assert summary["params"]["vehicle"]["mass_kg"] == r["vehicle.mass_kg"]
        assert summary["peak_current_pu"] == r["peak_current_pu"]
        assert summary["sim_time_s"] == pytest.approx(0.2, abs=1e-3)
        assert case_key(load_scenario(case / "scenario.toml")) == r["key"]
    assert sorted(p.name for p in (out / "plots").iterdir()) == sorted(f"{m}.png" for m in plotted_metrics())
    spec = json.loads((out / "sweep.json").read_text())
    assert [c["key"] for c in spec["cases"]] == [r["key"] for r in rows]

    # not a terminal: one parseable key=value line per case on stderr
    case_lines = [ln for ln in stderr.splitlines() if ln.startswith("sweep: ") and " case=" in ln]
    assert len(case_lines) == 4, stderr
    fields = dict(f.split("=", 1) for f in case_lines[-1].split() if "=" in f)
    assert fields["failed"] == "0" and fields["eta_s"] == "0" and fields["key"] in {r["key"] for r in rows}
    assert case_lines[-1].startswith("sweep: 4/4 completed")


def _flat(summary: dict, prefix: str = "") -> dict:
    """Every scalar of a summary, nested tables as dotted keys (what a row holds, written out again here)."""
    out = {}
    for k, v in summary.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif v is None or isinstance(v, (bool, int, float, str)):
            out[f"{prefix}{k}"] = v
    return out


def test_a_single_vehicle_table_is_its_summaries_and_nothing_more(pool_sweep):
    """A sweep of single vehicles has the columns and values it had before trains could be swept: case, key, the
    swept values, status, reused, then its case summaries' scalars, exactly (no train or coupler column: those
    come only with a train case, tests/test_train_sweep.py)."""
    out = pool_sweep[0]
    for r in table(out):
        summary = json.loads((out / "cases" / r["key"] / "summary.json").read_text())
        flat = _flat({k: v for k, v in summary.items() if k != "params"})
        assert list(r) == ["case", "key", "vehicle.mass_kg", "wheels.shim_m", "status", "reused", *flat]
        assert {k: r[k] for k in flat} == flat
        assert not any(k.startswith(("train", "coupler")) for k in r)


def test_dask_local_cluster_runs_the_same_cases(pool_sweep, tmp_path):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = sweep(BASELINE, GRID, overrides=SHORT, out=out, scheduler=cluster.scheduler_address,
                    summaries_only=True, progress=False, plots=False)
    assert res.n_done == 4 and res.n_completed == 4 and not res.interrupted
    pool_rows = {r["key"]: r for r in table(pool_sweep[0])}
    for r in table(out):
        assert r["key"] in pool_rows  # same parameters, same version: same keys
        for m in ("peak_current_pu", "peak_power_w", "max_lateral_displacement_m", "min_lev_gap_m"):
            want = pool_rows[r["key"]][m]
            if want is None or (isinstance(want, float) and math.isnan(want)):  # undefined (no sustained flight)
                assert r[m] is None or (isinstance(r[m], float) and math.isnan(r[m])), m
            else:
                assert r[m] == pytest.approx(want, rel=1e-6, abs=1e-12), m
        assert sorted(p.name for p in (out / "cases" / r["key"]).iterdir()) == [".maglev_mj", "summary.json"]  # by the client


# --------------------------------------------------------------------------- resume, failures, Ctrl-C


def test_resume_recomputes_only_the_missing_case(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    run = functools.partial(fake_run, marker_dir=str(marks))
    out = tmp_path / "s"
    first = sweep(BASELINE, GRID, overrides=SHORT, out=out, workers=2, run=run, progress=False, plots=False,
                  case_plots=False)
    assert first.n_completed == 4 and len(markers(marks)) == 4
    gone = first.rows[2]["key"]
    for p in (out / "cases" / gone).iterdir():
        p.unlink()
    (out / "cases" / gone).rmdir()
    for p in marks.iterdir():
        p.unlink()

    again = sweep(BASELINE, GRID, overrides=SHORT, out=out, workers=2, run=run, progress=False, plots=False,
                  case_plots=False)
    assert markers(marks) == ["9000_0"]  # only the deleted case ran
    assert [r["reused"] for r in again.rows] == [True, True, False, True] and again.n_completed == 4
    assert [r["peak_current_pu"] for r in table(out)] == [r["peak_current_pu"] for r in first.rows]

    # a summaries-only case is not a full result: without --summaries-only it runs again
    sweep(BASELINE, {"vehicle.mass_kg": "7000"}, overrides=SHORT, out=out, workers=1, run=run, progress=False,
          plots=False, summaries_only=True)
    sweep(BASELINE, {"vehicle.mass_kg": "7000"}, overrides=SHORT, out=out, workers=1, run=run, progress=False,
          plots=False, summaries_only=True)
    full = sweep(BASELINE, {"vehicle.mass_kg": "7000"}, overrides=SHORT, out=out, workers=1, run=run,
                 progress=False, plots=False, case_plots=False)
    assert markers(marks) == ["7000_0.005", "7000_0.005", "9000_0"] and not full.rows[0]["reused"]


def test_failing_case_is_recorded_and_the_sweep_goes_on(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    run = functools.partial(fake_run, marker_dir=str(marks), fail_mass=7000.0, stop_shim=0.01)
    grid = {"vehicle.mass_kg": "6000:8000:1000", "wheels.shim_m": [0, 0.01]}
    out = tmp_path / "s"
    res = sweep(BASELINE, grid, overrides=SHORT, out=out, workers=2, run=run, progress=False, case_plots=False)
    rows = table(out)
    assert len(rows) == 6 and res.n_failed == 2 and res.n_stopped == 2 and res.n_completed == 2
    for r in rows:
        if r["vehicle.mass_kg"] == 7000.0:
            assert r["status"] == "failed" and r["completed"] is False
            assert r["reason"] == "RuntimeError: injected failure at mass 7000 kg second line"  # one line
            assert "Traceback" in (out / "cases" / r["key"] / "error.txt").read_text()
            assert not (out / "cases" / r["key"] / "summary.json").exists()
            assert r["peak_current_pu"] is None
        elif r["wheels.shim_m"] == 0.01:
            assert r["status"] == "stopped" and r["reason"] == "fake divergence at t = 0.02 s"
        else:
            assert r["status"] == "completed" and r["reason"] is None
    assert (out / "plots" / "completed.png").is_file()

    # a failure is not a result: the re-run tries the failed cases again, reuses the stopped ones
    for p in marks.iterdir():
        p.unlink()
    again = sweep(BASELINE, grid, overrides=SHORT, out=out, workers=2, run=run, progress=False, plots=False)
    assert markers(marks) == ["7000_0", "7000_0.01"]
    assert again.n_failed == 2 and again.n_reused == 4


def test_a_worker_that_dies_is_replaced_and_its_case_recorded(tmp_path):
    run = functools.partial(fake_run, die_mass=7000.0)
    res = sweep(BASELINE, {"vehicle.mass_kg": "6000:9000:1000"}, overrides=SHORT, out=tmp_path / "s", workers=2,
                run=run, progress=False, plots=False, case_plots=False)
    status = {r["vehicle.mass_kg"]: (r["status"], r["reason"]) for r in res.rows}
    assert status[7000.0] == ("failed", "a worker process died while running this case (twice)")
    assert all(status[m][0] == "completed" for m in (6000.0, 8000.0, 9000.0))


def test_interrupt_keeps_what_finished_and_resumes(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    hold = tmp_path / "hold"
    hold.mkdir()
    # the next case is still running (held until the worker is stopped), however slow the machine
    run = functools.partial(fake_run, marker_dir=str(marks), hold_after_first=str(hold))
    out = tmp_path / "s"

    def stop_after_first(outcome, counts):
        if not outcome.reused:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as exc:
        sweep(BASELINE, GRID, overrides=SHORT, out=out, workers=1, run=run, progress=stop_after_first,
              case_plots=False)
    res = exc.value.result
    assert res.interrupted and res.n_cases == 4 and res.n_done == 1 and len(table(out)) == 1
    assert not (out / "plots").exists()
    done_key = res.rows[0]["key"]
    time.sleep(1.2)  # a case the stopped worker had started must not have been written
    assert sorted(p.name for p in (out / "cases").iterdir()) == [done_key]

    for p in marks.iterdir():
        p.unlink()
    run = functools.partial(fake_run, marker_dir=str(marks))
    again = sweep(BASELINE, GRID, overrides=SHORT, out=out, workers=2, run=run, progress=False, plots=False)
    assert len(markers(marks)) == 3 and again.n_done == 4 and again.n_reused == 1


SIGINT_SCRIPT = """
import functools, sys
sys.path.insert(0, {tests!r})
import maglev_mj.sweep.engine
import test_sweep
maglev_mj.sweep.engine.default_run = functools.partial(test_sweep.fake_run, hold_after_first={hold!r})
from maglev_mj.cli import main
sys.exit(main({argv!r}))
"""


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="needs process groups")
def test_ctrl_c_on_the_command_line(tmp_path):
    out = tmp_path / "s"
    argv = ["sweep", BASELINE, "--grid", "vehicle.mass_kg=6000:11000:1000", "--set", "sim.duration_s=0.2",
            "--out", str(out), "--workers", "1", "--no-case-plots"]
    hold = tmp_path / "hold"
    hold.mkdir()
    # the second case waits until the interrupt: no race between the sweep and this test's signal
    script = SIGINT_SCRIPT.format(tests=str(ROOT / "tests"), argv=argv, hold=str(hold))
    # a session of its own: Ctrl-C at a terminal signals the whole process group, workers included
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, cwd=tmp_path, text=True)
    err_lines = []
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            ready, _, _ = select.select([proc.stderr], [], [], 1.0)
            if ready:
                line = proc.stderr.readline()
                err_lines.append(line)
                if line.startswith("sweep: 1/6 completed") or not line:
                    break
        assert err_lines and err_lines[-1].startswith("sweep: 1/6"), err_lines
        os.killpg(proc.pid, signal.SIGINT)
        # 120 s, not 30: a clean clone's CI once took longer than 30 s to wind up at the end of a loaded suite
        try:
            _, rest = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, rest = proc.communicate()
            raise AssertionError(f"the sweep did not end within 120 s of Ctrl-C; its stderr: {''.join(err_lines)}{rest}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    err = "".join(err_lines) + rest
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("maglev: sweep interrupted: ") and "run the same command again to resume" in last
    assert "Traceback" not in err
    rows = table(out)
    assert len(rows) == 1 and rows[0]["status"] == "completed"
    assert sorted(p.name for p in (out / "cases").iterdir() if not p.name.startswith(".")) == sorted(
        r["key"] for r in rows)


# --------------------------------------------------------------------------- plots and progress


def test_one_parameter_and_sampled_sweeps_plot(tmp_path):
    res = sweep(BASELINE, ["vehicle.mass_kg=6000:11500:1100"], overrides=SHORT, out=tmp_path / "line", workers=2,
                run=fake_run, progress=False, case_plots=False)
    assert res.n_done == 6 and len(res.plot_paths) == len(plotted_metrics())
    assert [r["peak_current_pu"] for r in res.rows] == pytest.approx([m / 9000 for m in range(6000, 11501, 1100)])

    res = sweep(BASELINE, ["vehicle.mass_kg=6000:11500:500", "wheels.shim_m=0,0.005,0.01"], overrides=SHORT,
                out=tmp_path / "lhs", workers=2, sample=9, seed=1, run=fake_run, progress=False,
                summaries_only=True)
    masses = [r["vehicle.mass_kg"] for r in res.rows]
    assert len(masses) == 9 and all(6000 <= m <= 11500 for m in masses)
    assert sorted({r["wheels.shim_m"] for r in res.rows}) == [0.0, 0.005, 0.01]
    assert all(p.stat().st_size > 1000 for p in res.plot_paths)
    spec = json.loads((tmp_path / "lhs" / "sweep.json").read_text())
    assert spec["sample"] == 9 and spec["seed"] == 1


def test_plot_metric_gives_figures_for_every_shape():
    from matplotlib.figure import Figure

    rows = []
    for i, (m, s) in enumerate([(6000.0, 0.0), (6000.0, 0.005), (9000.0, 0.0), (9000.0, 0.005)]):
        ok = i != 3
        rows.append({"case": i, "vehicle.mass_kg": m, "wheels.shim_m": s, "lsm.connection": "y" if i % 2 else "delta",
                     "status": "completed" if ok else "stopped", "completed": ok,
                     "peak_current_pu": None if i == 2 else 1.0 + i / 10})
    for keys, sampled in [(["vehicle.mass_kg", "wheels.shim_m"], False), (["vehicle.mass_kg", "wheels.shim_m"], True),
                          (["lsm.connection"], False), (["vehicle.mass_kg", "wheels.shim_m", "lsm.connection"], False),
                          (["lsm.connection", "vehicle.mass_kg"], False)]:
        for metric in ("peak_current_pu", "completed"):
            fig = plot_metric(rows, keys, metric, sampled=sampled)
            assert isinstance(fig, Figure)
            fig.savefig(BytesIO(), format="png")


def test_progress_bar_on_a_terminal_and_lines_otherwise():
    from maglev_mj.sweep import CaseOutcome

    counts = SweepCounts(total=10, done=4, failed=1, reused=2, elapsed_s=20.0)
    assert counts.eta_s == pytest.approx(6 * 20.0 / 2)
    tty = StringIO()
    bar = SweepProgress(tty, tty=True)
    outcome = CaseOutcome(3, "abc", {"vehicle.mass_kg": 6000.0}, "failed", {"completed": False, "reason": "boom"})
    bar(outcome, counts)
    bar.finish()
    text = tty.getvalue()
    assert "4/10 done  1 failed  2 reused" in text and "ETA 1:00" in text and " 40%|" in text
    assert "case 3 failed: boom" in text

    plain = StringIO()
    SweepProgress(plain, tty=False)(outcome, counts)
    line = plain.getvalue()
    assert line.count("\n") == 1 and "\r" not in line
    assert line.startswith("sweep: 4/10 failed case=3 key=abc vehicle.mass_kg=6000 failed=1 reused=2")
    assert 'reason="boom"' in line and "eta_s=60" in line
    assert not math.isnan(counts.elapsed_s)


# --------------------------------------------------------------------------- table columns, warm models


def fake_run_with_verdicts(params: Params) -> Result:
    """:func:`fake_run` with the trip verdict keys and a nested table in its summary."""
    res = fake_run(params)
    heavy = params.vehicle.mass_kg > 8000
    res.summary.update(trip_completed=not heavy, trip_reason="stalled at 11.4 m" if heavy else None,
                       verdict={"margin_m": 1.5, "notes": {"by": "test"}}, profile_points=[1.0, 2.0])
    return res


def test_every_scalar_summary_key_becomes_a_column(tmp_path):
    res = sweep(BASELINE, {"vehicle.mass_kg": "6000,9000"}, overrides=SHORT, out=tmp_path / "s", workers=1,
                run=fake_run_with_verdicts, progress=False, summaries_only=True)
    rows = table(tmp_path / "s")
    assert [(r["trip_completed"], r["trip_reason"]) for r in rows] == [(True, None), (False, "stalled at 11.4 m")]
    assert [r["verdict.margin_m"] for r in rows] == [1.5, 1.5] and rows[0]["verdict.notes.by"] == "test"
    assert "profile_points" not in rows[0] and "params" not in rows[0]  # not scalars
    schema = pq.read_schema(tmp_path / "s" / "cases.parquet")
    assert str(schema.field("trip_completed").type) == "bool" and str(schema.field("trip_reason").type) == "string"
    header = (tmp_path / "s" / "cases.csv").read_text().splitlines()[0]
    assert '"trip_completed","trip_reason"' in header
    assert (tmp_path / "s" / "plots" / "trip_completed.png") in res.plot_paths


def test_a_worker_keeps_a_model_per_geometry_and_edits_it(monkeypatch):
    from collections import OrderedDict

    import maglev_mj.model as model
    from maglev_mj.sim import run_scenario
    from maglev_mj.sweep import engine

    built = []
    real_build = model.build_model
    monkeypatch.setattr(model, "build_model", lambda p, **kw: built.append(p.wheels.shim_m) or real_build(p, **kw))
    monkeypatch.setattr(engine, "_MODELS", OrderedDict())
    base = load_scenario(BASELINE, {"sim.duration_s": 0.3})
    for mass, shim in [(6000.0, 0.0), (6000.0, 0.005), (9000.0, 0.0), (9000.0, 0.005)]:
        engine.default_run(base.replace({"vehicle.mass_kg": mass, "wheels.shim_m": shim}))
    assert built == [0.0, 0.005]  # the second mass edits the model of its shim
    case = base.replace({"vehicle.mass_kg": 7000.0, "wheels.shim_m": 0.0})
    kept = engine.default_run(case).summary
    fresh = run_scenario(case).summary  # a model built for the case alone
    timing = {"wall_time_s", "real_time_factor"}
    assert {k: v for k, v in kept.items() if k not in timing} == {k: v for k, v in fresh.items() if k not in timing}
    assert built == [0.0, 0.005] and len(engine._MODELS) == 2


def test_a_sweep_with_a_case_too_large_for_memory_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "huge"
    with pytest.raises(ScenarioError) as err:
        sweep(BASELINE, grid=["sim.duration_s=1,1e9"], out=out, workers=1)
    msg = str(err.value)
    assert "\n" not in msg and "sim.duration_s" in msg and "shorten sim.duration_s" in msg
    assert not out.exists()  # nothing written
