"""The benchmarks: their helpers checked without timing anything, and every script still running, each at its
smallest sizes on a shortened scenario.

The benchmarks are where the speed and memory targets live (never timed unit tests), so nothing here judges a
timing: each script's ``main`` runs in this process on a scenario cut to a fraction of a second, and its JSON must
hold every figure it reports, finite, its times positive. What this catches is a benchmark broken by a change to
the code it drives (``period_breakdown.py`` stopped with a ``TypeError`` for two sessions once ``PeriodSample``
gained a field, and nobody ran it).

Not run here: ``compile_time.py`` (it measures compilation from empty numba caches in fresh processes: minutes by
design) and ``profile_loop.py`` (it needs ``py-spy``, the ``bench`` extra, and runs the scenario under it; its
reading of py-spy's samples is checked below).
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

from maglev_mj import load_scenario
from maglev_mj.results import write_scenario_toml

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
NOT_RUN = {"compile_time", "profile_loop"}  # the module docstring says why


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _short(tmp_path, scenario, seconds, **overrides):
    """The shipped ``scenario`` resolved with ``sim.duration_s = seconds``, as a scenario file of its own."""
    params = load_scenario(ROOT / "scenarios" / f"{scenario}.toml", {"sim.duration_s": seconds, **overrides})
    return str(write_scenario_toml(params, tmp_path / f"{scenario}_short.toml"))


#: each benchmark's arguments at its smallest sizes (scenario files written into the test's directory)
ARGS = {
    "closed_loop": lambda tmp: ["--scenario", _short(tmp, "baseline", 1.2), "--repeat", "1", "--python-s", "0.02"],
    "compiled_controller": lambda tmp: ["--scenario", _short(tmp, "baseline", 0.2), "--repeat", "1",
                                        "--python-s", "0.02"],
    "env_steps": lambda tmp: ["--steps", "20", "--repeat", "1"],
    "guideway": lambda tmp: ["--scenario", _short(tmp, "elevated", 1.0), "--repeat", "1", "--from", "0.1",
                             "--duration", "0.05"],
    "period_breakdown": lambda tmp: ["--scenario", _short(tmp, "baseline", 1.0), "--at-s", "0.5", "--n", "20",
                                     "--repeat", "1"],
    "sweep_throughput": lambda tmp: ["--scenario", _short(tmp, "baseline", 0.05), "--workers", "1",
                                     "--repeats", "1"],
    "train_cost": lambda tmp: ["--cars", "2", "--seconds", "0.02", "--repeat", "1"],
    "trip_line": lambda tmp: ["--set", "sim.duration_s=0.2"],
}


def _numbers(value, path=""):
    """``(path, number)`` for every number in a JSON value, nested."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, (int, float)):
        yield path, value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{path}[{i}]")


def test_every_benchmark_is_smoke_run_or_said_why_not():
    assert {p.stem for p in BENCHMARKS.glob("*.py")} == set(ARGS) | NOT_RUN


@pytest.mark.parametrize("name", sorted(ARGS))
def test_the_benchmark_runs_and_reports_finite_figures(name, tmp_path, capsys):
    _load(name).main(ARGS[name](tmp_path))
    out = capsys.readouterr().out
    report = json.loads(out[out.index("{"):])
    numbers = list(_numbers(report))
    assert len(numbers) >= 5, report
    for path, x in numbers:
        assert math.isfinite(x), (path, x)
        difference = any(w in path for w in ("overhead", "unattributed", "budget"))  # may come out below zero
        if path.endswith(("_us", "_us_per_period", "_us_per_step", "_mb", "wall_s", "cpu_s")) and not difference:
            assert x >= 0, (path, x)


def test_profile_split_counts_only_the_timed_run_by_where_the_cpu_was():
    summarize = _load("profile_loop").summarize
    run = "<module> (run.py:14);timed_run (run.py:10);Simulation.run (maglev_mj/sim.py:191)"
    lines = [
        f"{run};0x5632171 (?);mj_step2 (mujoco/libmujoco.so.4.0.1);mj_factorI (mujoco/libmujoco.so.4.0.1) 50",
        f"{run};0x5632171 (?) 30",
        f"{run};0x5632171 (?);__ieee754_exp_fma (libm.so.6) 15",
        f"{run};Dispatcher_call (numba/_dispatcher.so) 5",
        # the warm-up run outside timed_run, and a malformed line: not counted
        "<module> (run.py:6);Simulation.run (maglev_mj/sim.py:191);0x5632171 (?) 1000",
        "garbage",
    ]
    out = summarize(lines)
    assert out["samples"] == 100
    assert out["share"] == {"mujoco": 0.5, "compiled": 0.3, "libm": 0.15, "python": 0.05}
    assert list(out["top_native"])[0] == "mj_factorI"
    with pytest.raises(SystemExit):
        summarize(lines[-2:])


def test_trip_line_parses_its_settings_as_maglev_set_does():
    parse_sets = _load("trip_line").parse_sets
    assert parse_sets(["profile.v_max_m_s=10", "route.curve_limits = false", "scenario.description=\"x\""]) == {
        "profile.v_max_m_s": 10, "route.curve_limits": False, "scenario.description": "x"}
