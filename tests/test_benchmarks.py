"""The benchmark helpers that can be checked without timing anything."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
