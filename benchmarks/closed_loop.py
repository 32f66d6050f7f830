"""Closed loop against bare MuJoCo stepping, on the project's own baseline model, in one run.

Prints JSON: microseconds per PWM period of
  * ``bare_python``  -- ``mujoco.mj_step`` in a Python loop (the floor the issue names), with
                        MuJoCo's profiling timers off, as the closed loop runs them,
  * ``bare_python_timers_on`` -- the same with the timers the Python bindings install (the
                        default of a plain ``mj_step`` loop; they cost a quarter of a step),
  * ``bare_c``       -- ``mj_step`` called from a compiled loop (MuJoCo's own cost), from a fresh ``MjData``
                        (the model's initial state, falling freely: nothing holds it up),
  * ``bare_c_loop_states`` -- the same from copies of the states the loop steps (one a second of the trip,
                        each held by its copied forces for 0.2 s): MuJoCo costs some 5-10 % more there than
                        from the initial state (measured), so ``ratio_vs_bare_c_loop_states`` is the part
                        of the period that is not MuJoCo's,
  * ``closed_loop``  -- the full loop (force laws, sensors, estimators, controller, inverter,
                        LSM, failure checks, recording) of ``maglev_mj.sim.Simulation``,
  * ``python_loop``  -- the same period in the Python engine (``engine="python"``: the plant
                        compiled, the built-in controller through its ``step`` from Python; the
                        engine any Python user controller runs in), on the first ``--python-s``
                        seconds of the scenario (target: 3x real time, issue #25),
  * ``reference_loop`` -- the component-by-component Python loop (``engine="reference"``, the
                        oracle) on the same seconds,
  * ``closed_loop_static`` -- the same full loop with ``magnets.eds_model = "static"`` (EQ1/EQ2 at every
                        instant) against the scenario's own EDS model (default ``"circuit"``, the ladder
                        track's currents integrated per physics step): ``eds_circuit_over_static``,
their ratios (also in CPU time: on a shared machine waiting for a core is not the loop's
cost), the real-time factors of both, and the peak memory (RSS) of a
fresh process running the baseline once, recording at 1 kHz (the default) and at the
PWM rate. The same process, model and timestep for all, so the ratios hold
on any machine.

    python benchmarks/closed_loop.py [--scenario scenarios/baseline.toml] [--repeat 3] [--python-s 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import mujoco
import numba

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from maglev_mj.params import load_scenario  # noqa: E402
from maglev_mj.sim import Simulation, _mj_step1, _mj_step2, mujoco_timers_off  # noqa: E402


@numba.njit
def _bare_c(m_ptr, d_ptr, n):
    for _ in range(n):
        _mj_step1(m_ptr, d_ptr)
        _mj_step2(m_ptr, d_ptr)


def bare_python_us(model, n):
    data = mujoco.MjData(model)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - t0) / n * 1e6


def bare_c_us(model, n):
    data = mujoco.MjData(model)
    _bare_c(model._address, data._address, 10)
    t0 = time.perf_counter()
    _bare_c(model._address, data._address, n)
    return (time.perf_counter() - t0) / n * 1e6


def loop_states(params, model, every_s=1.0):
    """Copies of the baseline's MuJoCo data every ``every_s`` of its trip (the states the loop steps)."""
    sim = Simulation(params, model=model)
    per = max(1, int(round(every_s / params.pwm_period_s)))
    states = []
    while sim.k < sim.n_periods:
        _, reason = sim.advance(per)
        if reason is not None:
            raise SystemExit(f"baseline did not complete: {reason}")
        d = mujoco.MjData(model)
        mujoco.mj_copyData(d, model, sim.data)  # xfrc_applied too: the period's last forces hold it up
        states.append(d)
    return states


def bare_c_loop_states_us(model, states, n_each=1000):
    """``bare_c_us`` from each of ``states`` (a fresh copy of each, ``n_each`` steps, 0.2 s at 5 kHz: the
    vehicle stays near the state, held by the copied forces); the mean over all of them."""
    total = 0.0
    for st in states:
        d = mujoco.MjData(model)
        mujoco.mj_copyData(d, model, st)
        _bare_c(model._address, d._address, 10)
        mujoco.mj_copyData(d, model, st)
        t0 = time.perf_counter()
        _bare_c(model._address, d._address, n_each)
        total += time.perf_counter() - t0
    return total / (n_each * len(states)) * 1e6


def _child_peak_rss_mb(scenario: str, overrides: dict) -> float:
    """Peak RSS (MB) of a fresh process that runs one scenario (imports, model, run, channels)."""
    import subprocess

    code = ("import sys, resource; sys.path.insert(0, %r); from maglev_mj import run_scenario; "
            "r = run_scenario(%r, %r); assert r.summary['completed'], r.summary['reason']; "
            "print([l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')][0])"
            ) % (str(ROOT), scenario, overrides)  # VmHWM: this process's own peak (ru_maxrss survives exec)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip().splitlines()[-1]) / 1024


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "baseline.toml"))
    ap.add_argument("--repeat", type=int, default=5, help="take the best of N interleaved timings of each")
    ap.add_argument("--python-s", type=float, default=3.0, help="simulated seconds of the Python-loop timing")
    args = ap.parse_args(argv)
    params = load_scenario(args.scenario)
    Simulation(load_scenario(args.scenario, {"sim.duration_s": 0.01})).run()  # compile outside the timing
    # interleaved, best of N: on a shared machine the minimum of each is the least disturbed
    py_params = params.replace({"sim.duration_s": min(args.python_s, params.sim.duration_s)})
    for engine in ("python", "reference"):  # their kernels, compiled
        Simulation(py_params.replace({"sim.duration_s": 0.01}), engine=engine).run()
    loops, walls, bare_py, bare_on, bare_c_, py_loops, loops_cpu, bare_cpu = [], [], [], [], [], [], [], []
    ref_loops = []
    eds = {m: params.replace({"magnets.eds_model": m}) for m in ("circuit", "static")}
    eds_wall, eds_cpu = {m: [] for m in eds}, {m: [] for m in eds}
    n = 20000
    bare_states, states, states_model = [], None, None
    for _ in range(args.repeat):
        sim = Simulation(params)
        c0 = time.process_time()
        channels, completed, reason = sim.run()
        loops_cpu.append((time.process_time() - c0) / sim.periods_run * 1e6)
        if not completed:
            raise SystemExit(f"baseline did not complete: {reason}")
        walls.append(sim.wall_time_s)
        loops.append(sim.wall_time_s / sim.periods_run * 1e6)
        bare_on.append(bare_python_us(sim.model, n))
        with mujoco_timers_off():
            c0 = time.process_time()
            bare_py.append(bare_python_us(sim.model, n))
            bare_cpu.append((time.process_time() - c0) / n * 1e6)
            bare_c_.append(bare_c_us(sim.model, n))
            if states is None:  # the trip's states, simulated once (every repeat's trip is the same)
                states_model, states = sim.model, loop_states(params, sim.model)
            bare_states.append(bare_c_loop_states_us(states_model, states))
        for m, pm in eds.items():  # the two EDS models on the same model, interleaved with the rest
            e_sim = Simulation(pm, model=sim.model)
            c0 = time.process_time()
            _, completed, reason = e_sim.run()
            if not completed:
                raise SystemExit(f"eds_model {m} did not complete: {reason}")
            eds_cpu[m].append((time.process_time() - c0) / e_sim.periods_run * 1e6)
            eds_wall[m].append(e_sim.wall_time_s / e_sim.periods_run * 1e6)
        py_sim = Simulation(py_params, model=sim.model, engine="python")
        _, completed, reason = py_sim.run()
        if not completed:
            raise SystemExit(f"Python loop did not complete: {reason}")
        py_loops.append(py_sim.wall_time_s / py_sim.periods_run * 1e6)
        ref_sim = Simulation(py_params, model=sim.model, engine="reference")
        _, completed, reason = ref_sim.run()
        if not completed:
            raise SystemExit(f"reference loop did not complete: {reason}")
        ref_loops.append(ref_sim.wall_time_s / ref_sim.periods_run * 1e6)
    bare_py, bare_c, bare_on = min(bare_py), min(bare_c_), min(bare_on)
    closed = min(loops)
    nsub = params.sim.physics_substeps
    out = {
        "scenario": params.name,
        "pwm_hz": params.inverter.pwm_hz,
        "physics_substeps": nsub,
        "sim_time_s": params.sim.duration_s,
        "bare_python_us_per_step": round(bare_py, 3),
        "bare_python_timers_on_us_per_step": round(bare_on, 3),
        "bare_c_us_per_step": round(bare_c, 3),
        "closed_loop_us_per_period": round(closed, 3),
        "ratio_vs_bare_python": round(closed / (bare_py * nsub), 3),
        "ratio_vs_bare_python_timers_on": round(closed / (bare_on * nsub), 3),
        "ratio_vs_bare_c": round(closed / (bare_c * nsub), 3),
        "bare_c_loop_states_us_per_step": round(min(bare_states), 3),
        "ratio_vs_bare_c_loop_states": round(closed / (min(bare_states) * nsub), 3),
        "closed_loop_cpu_us_per_period": round(min(loops_cpu), 3),
        "bare_python_cpu_us_per_step": round(min(bare_cpu), 3),
        "ratio_vs_bare_python_cpu": round(min(loops_cpu) / (min(bare_cpu) * nsub), 3),
        "real_time_factor": round(params.sim.duration_s / min(walls), 2),
        "python_loop_us_per_period": round(min(py_loops), 1),
        "python_loop_sim_time_s": py_params.sim.duration_s,
        "python_loop_real_time_factor": round(params.pwm_period_s * 1e6 / min(py_loops), 2),
        "python_loop_ratio_vs_closed_loop": round(min(py_loops) / closed, 2),
        "reference_loop_us_per_period": round(min(ref_loops), 1),
        "reference_loop_real_time_factor": round(params.pwm_period_s * 1e6 / min(ref_loops), 2),
        "eds_model": params.magnets.eds_model,
        "closed_loop_circuit_us_per_period": round(min(eds_wall["circuit"]), 3),
        "closed_loop_static_us_per_period": round(min(eds_wall["static"]), 3),
        "eds_circuit_over_static": round(min(eds_wall["circuit"]) / min(eds_wall["static"]), 3),
        "eds_circuit_over_static_cpu": round(min(eds_cpu["circuit"]) / min(eds_cpu["static"]), 3),
        "recorded_samples": int(len(channels["time_s"])),
        "recorded_mb": round(sum(v.nbytes for v in channels.values()) / 1e6, 1),
        "peak_rss_mb_this_process": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "peak_rss_mb_one_run_1khz": round(_child_peak_rss_mb(args.scenario, {}), 1),
        "peak_rss_mb_one_run_5khz": round(_child_peak_rss_mb(args.scenario, {"sim.record_every": 1}), 1),
        "targets": {"ratio_vs_bare_python": 2.0, "ratio_vs_bare_c": 1.5, "real_time_factor": 5.0,
                    "python_loop_real_time_factor": 3.0, "eds_circuit_over_static": 1.10},
    }
    out["meets_targets"] = (out["ratio_vs_bare_python"] <= out["targets"]["ratio_vs_bare_python"]
                            and out["ratio_vs_bare_c"] <= out["targets"]["ratio_vs_bare_c"]
                            and out["real_time_factor"] >= out["targets"]["real_time_factor"]
                            and out["python_loop_real_time_factor"]
                            >= out["targets"]["python_loop_real_time_factor"]
                            and out["eds_circuit_over_static_cpu"] <= out["targets"]["eds_circuit_over_static"])
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
