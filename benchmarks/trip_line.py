"""The urban line end to end: real-time factor of a long trip, its recording's size, its trip report.

Runs a scenario with a route (default ``scenarios/urban_line.toml``) once in this process --
the compiled loop is compiled or loaded before the clock starts -- and prints JSON:

  * ``sim_time_s``, ``wall_s``, ``cpu_s``: simulated time, wall-clock and CPU time of the run
    (``Simulation.run``: the loop, the recording; not the model build or the summary);
  * ``real_time_factor`` (sim / wall) and ``real_time_factor_cpu`` (sim / CPU time: one core's
    rate, what the run costs on a machine whose other core is busy), against ``target`` (20x)
    and ``meets_target`` (on the CPU-time factor);
  * ``period_cpu_us`` (CPU time per PWM period), ``bare_mj_step_us`` (a bare ``mj_step`` of the same
    model, best of three, measured after the run: the host's speed) and ``period_per_bare_step``
    (their ratio, which a busy host moves much less than the real-time factor);
  * ``record_every_periods``, ``rows``, ``sample_rate_hz``: the recording the row cap chose
    (``sim.max_record_rows``), ``recording_mb`` (its buffer in memory), ``peak_rss_mb`` (the
    process's peak resident memory), ``channels_parquet_mb`` and ``summary_kb`` (the results
    files, written to a temporary directory);
  * the trip report's main keys (``trip_completed``, ``trip_reason``, ``trip_time_s``,
    ``energy_kwh``, ``energy_kwh_per_km``, ...), so the run can be judged at a glance.

It runs whatever vehicle the scenario has: the test vehicle until the full-size one is merged
into the line (``--set profile.v_max_m_s=10`` keeps the test vehicle within its drive).

    python benchmarks/trip_line.py [--scenario scenarios/urban_line.toml] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import resource
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from maglev_mj.params import load_scenario  # noqa: E402
from maglev_mj.results import CHANNELS_FILE, SUMMARY_FILE, Result, summarize  # noqa: E402
from maglev_mj.sim import Simulation  # noqa: E402

TARGET = 20.0
REPORT_KEYS = ("trip_completed", "trip_reason", "final_station_m", "max_speed_m_s", "trip_time_s", "energy_in_kwh",
               "energy_recovered_kwh", "energy_kwh", "energy_kwh_per_km", "energy_kwh_per_pax_km", "peak_power_w",
               "time_above_rated_current_s", "lateral_accel_max_m_s2", "lateral_jerk_max_m_s3")


def parse_sets(items) -> dict:
    """``["a.b=1", ...]`` -> ``{"a.b": 1}``, values parsed as TOML literals (as ``maglev --set``)."""
    out = {}
    for item in items:
        key, _, text = item.partition("=")
        out[key.strip()] = tomllib.loads(f"v = {text.strip()}")["v"]
    return out


def bare_step_us(model, data, *, steps: int = 20000, repeats: int = 3) -> float:
    """CPU time (us) of one ``mj_step`` of ``model`` from a copy of ``data`` (the best of
    ``repeats`` runs of ``steps`` steps: the floor, least disturbed by the host)."""
    import mujoco
    d = copy.copy(data)
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(model, d)
        best = min(best, (time.process_time() - t0) / steps)
    return best * 1e6


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "urban_line.toml"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    params = load_scenario(args.scenario, parse_sets(args.set))
    sim = Simulation(params)                     # builds the model, compiles or loads the loop
    cpu0 = time.process_time()
    channels, completed, reason = sim.run()
    cpu = time.process_time() - cpu0
    wall = sim.wall_time_s
    rows = sim._rows
    curves = sim.alignment.curves()
    summary = summarize(params, channels, completed=completed, reason=reason, wall_time_s=wall,
                        extra={"energy": dict(sim.energy)}, curves=curves)
    out = {"scenario": params.name, "vehicle_mass_kg": params.vehicle.mass_kg, "sim_time_s": sim.time_s,
           "wall_s": wall, "cpu_s": cpu, "real_time_factor": sim.time_s / wall if wall > 0 else None,
           "real_time_factor_cpu": sim.time_s / cpu if cpu > 0 else None, "target": TARGET,
           "record_every_periods": params.record_every_periods, "rows": summary["samples"],
           "sample_rate_hz": summary["sample_rate_hz"], "recording_mb": rows.nbytes / 1e6}
    out["meets_target"] = bool(out["real_time_factor_cpu"] and out["real_time_factor_cpu"] >= TARGET)
    # the host's speed in the same run: a bare mj_step of the same model, so a slow run can be told
    # from a slow host (the loop's period against the floor MuJoCo sets)
    out["period_cpu_us"] = cpu / max(sim.periods_run, 1) * 1e6
    out["bare_mj_step_us"] = bare_step_us(sim.model, sim.data)
    out["period_per_bare_step"] = out["period_cpu_us"] / out["bare_mj_step_us"]
    del sim, rows
    with tempfile.TemporaryDirectory() as tmp:
        Result(params=params, channels=channels, summary=summary).save(Path(tmp) / "run")
        out["channels_parquet_mb"] = (Path(tmp) / "run" / CHANNELS_FILE).stat().st_size / 1e6
        out["summary_kb"] = (Path(tmp) / "run" / SUMMARY_FILE).stat().st_size / 1e3
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    out.update({k: summary.get(k) for k in REPORT_KEYS})
    e = summary["energy"]
    out["energy_in_exact_kwh"] = e["energy_in_j"] / 3.6e6    # the loop's exact running total, for the sampling error
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
