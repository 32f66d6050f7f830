"""The resource guard: its memory estimate against a measured run, and the runs it refuses."""

from __future__ import annotations

import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from maglev_mj import load_scenario, run_scenario
from maglev_mj.guards import (check_run_resources, estimate_run_memory_bytes, n_channels,
                              run_memory_breakdown)
from maglev_mj.params import ScenarioError
from maglev_mj.sim import Simulation

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"


def _baseline(**overrides):
    return load_scenario(BASELINE, {f"sim.{k}" if "." not in k else k: v for k, v in overrides.items()})


def _traced_peak_bytes(params) -> int:
    """Peak bytes Python and numpy allocate while building and running ``params`` (tracemalloc)."""
    tracemalloc.start()
    try:
        sim = Simulation(params)
        channels, _, _ = sim.run()
        n_periods = round(params.sim.duration_s * params.inverter.pwm_hz)
        assert channels["time_s"].size == -(-n_periods // params.sim.record_every)  # one row per recorded period
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.fixture(scope="module")
def measured():
    Simulation(_baseline(duration_s=0.01)).run()  # the compiled loop loaded before measuring
    short, long = _baseline(duration_s=1.0, record_every=1), _baseline(duration_s=3.0, record_every=1)
    return {"short": (short, _traced_peak_bytes(short)), "long": (long, _traced_peak_bytes(long))}


def _variable(params) -> int:
    parts = run_memory_breakdown(params)
    return parts["recording"] + parts["noise"]


def test_what_grows_with_the_run_is_estimated_to_within_20_percent(measured):
    (short, peak_short), (long, peak_long) = measured["short"], measured["long"]
    grown, estimated = peak_long - peak_short, _variable(long) - _variable(short)
    assert grown > 10e6  # 2 s at 5 kHz, every period recorded: the recording dominates
    assert 0.8 < grown / estimated < 1.25, (grown, estimated)


def test_the_estimate_bounds_the_measured_peak_within_a_factor_two(measured):
    # tracemalloc misses MuJoCo's own model and data (C malloc), which the fixed term covers
    for params, peak in measured.values():
        est = estimate_run_memory_bytes(params)
        assert peak < est < 2.0 * peak + run_memory_breakdown(params)["fixed"], (peak, est)


def test_the_recording_scales_with_rows_and_channels():
    p = _baseline(duration_s=2.0, record_every=1)
    rows = 2.0 * 5000 + 1
    assert run_memory_breakdown(p)["recording"] == 2 * rows * n_channels(p) * 8
    assert n_channels(p) == len(Simulation(_baseline(duration_s=0.001)).channel_names)
    thin = _baseline(duration_s=2.0, record_every=10)
    assert run_memory_breakdown(thin)["recording"] == 2 * (10000 // 10 + 1) * n_channels(p) * 8
    assert run_memory_breakdown(thin)["noise"] == run_memory_breakdown(p)["noise"]  # noise is per period


def test_a_cap_refuses_what_the_machine_would_allow():
    p = _baseline()
    need = estimate_run_memory_bytes(p)
    check_run_resources(p.replace({"sim.memory_limit_bytes": need}))
    with pytest.raises(ScenarioError) as err:
        check_run_resources(p.replace({"sim.memory_limit_bytes": need - 1}), source="x.toml")
    msg = str(err.value)
    assert msg.startswith("x.toml: sim.duration_s = 21 with inverter.pwm_hz = 5000") and "\n" not in msg
    assert f"sim.memory_limit_bytes = {need - 1}" in msg


@pytest.mark.parametrize("overrides, names, advice", [
    ({"sim.duration_s": 1e9, "sim.max_record_rows": 0}, ["sim.duration_s = 1e9", "inverter.pwm_hz = 5000"],
     "raise sim.record_every"),
    ({"sim.duration_s": 1e9}, ["sim.duration_s = 1e9"], "sensor noise"),  # the row cap bounds the recording
    ({"inverter.pwm_hz": 1e9}, ["sim.duration_s = 21", "inverter.pwm_hz = 1e9"], "lower inverter.pwm_hz"),
    ({"sim.duration_s": 1e9, "sim.record_every": 1000}, ["sim.duration_s = 1e9"], "sensor noise"),
])
def test_runs_that_cannot_fit_are_refused_by_name(overrides, names, advice):
    with pytest.raises(ScenarioError) as err:
        run_scenario(BASELINE, overrides)
    msg = str(err.value)
    assert "\n" not in msg and "available" in msg and advice in msg, msg
    for name in names:
        assert name in msg, msg


def test_the_locked_rotor_stand_is_guarded_too():
    p = load_scenario(ROOT / "scenarios" / "locked_rotor.toml", {"inverter.pwm_hz": 1e9})
    with pytest.raises(ScenarioError, match="stand.settle_s = 0.06 with inverter.pwm_hz = 1e9"):
        check_run_resources(p)
    check_run_resources(load_scenario(ROOT / "scenarios" / "locked_rotor.toml"))


@pytest.mark.parametrize("setting", ["sim.duration_s=1e9", "inverter.pwm_hz=1e9"])
def test_the_command_line_refuses_before_anything_heavy(setting, tmp_path):
    # an empty compile cache stays empty: the refusal comes before the loop is loaded or compiled
    cache = tmp_path / "cache"
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "MAGLEV_CACHE_DIR": str(cache),
           "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-m", "maglev_mj", "run", "baseline", "--set", setting,
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "needs" in err, err
    assert err.startswith(f"maglev: error: {BASELINE}: ")
    assert proc.stdout == "" and not (tmp_path / "out").exists()
    assert not any(cache.rglob("*.nbi")), "the loop was compiled before the refusal"
