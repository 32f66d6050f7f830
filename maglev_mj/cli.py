"""The ``maglev`` command line: scenario runner, checks, validation and sweeps.

Every user error (bad scenario file, bad option) prints one line naming the file, the
key and the value, and exits with code 2 -- never a traceback.

``maglev run`` exits 0 when the run completed and did its trip, 1 when it stopped early
(diverged, left the guideway, interrupted: its results are still written, marked
incomplete) or ran to its end without doing the trip (``trip_completed: false`` in the
summary, e.g. stalled on a grade), and 2 for bad input (including an existing output
directory without ``--force``, and an ``--out`` that is not a directory maglev_mj wrote:
a file, a directory of your own; those are never replaced, ``--force`` or not).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__
from .params import ScenarioError, describe, load_scenario, parse_override, value_at
from .resources import resolve_scenario, scenarios_dir
from .terminal import tqdm_size, trip_status

EXIT_USAGE = 2
EXIT_STOPPED = 1


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors on one line with exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _overrides(items: list[str] | None) -> dict:
    out = {}
    for item in items or []:
        key, value = parse_override(item)
        out[key] = value
    return out


def _params(args):
    """The parameters of ``args.scenario`` (a file, or a shipped scenario's name) with ``args.set`` applied."""
    return load_scenario(args.scenario, _overrides(args.set))


def _claim_out(out: Path, *, kind: str, force: bool) -> None:
    """Refuse (one line) an ``--out`` that the command may not write, before any work is done
    (:func:`maglev_mj.atomic.claim_directory`: a file, a directory maglev_mj did not write, ...)."""
    from .atomic import OutputRefused, claim_directory

    try:
        claim_directory(out, kind=kind, force=force)
    except OutputRefused as exc:
        raise ScenarioError(f"--out {exc}") from None


def cmd_check(args) -> int:
    params = _params(args)
    scenario = load_scenario(args.scenario).to_dict()  # the values the --set keys replace, marked in the listing
    print(describe(params, replaced={k: value_at(scenario, k) for k in _overrides(args.set)}))
    return 0


def cmd_list(args) -> int:
    import tomllib

    directory = Path(args.dir) if args.dir else scenarios_dir()
    if not directory.is_dir():
        raise ScenarioError(f"--dir {directory}: {'not a directory' if directory.exists() else 'no such directory'}")
    files = sorted(directory.glob("*.toml"))
    if not files:
        print(f"no scenarios in {directory}")
        return 0
    width = max(len(f.stem) for f in files)
    for f in files:
        try:
            desc = tomllib.loads(f.read_text()).get("scenario", {}).get("description", "")
        except (OSError, tomllib.TOMLDecodeError) as exc:
            desc = f"(unreadable: {exc})"
        print(f"{f.stem:<{width}}  {desc}")
    return 0


def cmd_snapshot(args) -> int:
    from .atomic import OutputRefused
    from .render import claim_snapshot, snapshot

    params = _params(args)
    if args.station is not None:  # checked as the scenario's start station, named as the user gave it
        try:
            params = params.replace({"profile.start_station_m": float(args.station)}, source=params.source)
        except ScenarioError as exc:
            raise ScenarioError(f"--station {args.station:g}: {exc}") from None
    try:
        claim_snapshot(args.out, force=args.force)
    except OutputRefused as exc:
        raise ScenarioError(f"--out {exc}") from None
    try:
        out = snapshot(params, args.out)
    except Exception as exc:  # no OpenGL on this machine, unwritable path...
        raise ScenarioError(f"{args.out}: cannot render: {exc}") from None
    print(out)
    return 0


class Progress:
    """Progress bar of a run on a terminal (tqdm, stderr): simulated time, real-time factor, ETA.

    Called as ``progress(sim_time_s, duration_s)`` by the simulation after each chunk of
    periods. The bar starts at the first call, so its rate and ETA count from there: the
    model build and the loop's compilation (before the first chunk) are not in them.
    ``trip``: a planned :class:`~maglev_mj.control.trip.Trip`; the bar then also shows the leg
    and the station (:func:`maglev_mj.terminal.trip_status`). :meth:`finish` closes it.
    """

    BAR_FORMAT = "{percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated{postfix}  ETA {remaining}"

    def __init__(self, stream=None, *, trip=None):
        self.stream = stream if stream is not None else sys.stderr
        self.bar = None
        self.origin = (0.0, 0.0)  # (wall clock, simulated time) at the first call
        self.trip = trip

    def __call__(self, sim_time_s: float, duration_s: float) -> None:
        from tqdm import tqdm

        now = time.perf_counter()
        if self.bar is None:
            # smoothing=0: tqdm's rate is (n - initial) / elapsed, the mean since this first call
            self.bar = tqdm(total=duration_s, initial=sim_time_s, file=self.stream, bar_format=self.BAR_FORMAT,
                            smoothing=0, mininterval=0.1, leave=False, **tqdm_size())
            self.bar.set_postfix_str("  --.--x real time")  # no rate yet: the same width as the rate to come
            self.origin = (now, sim_time_s)
            return
        where = f", {trip_status(self.trip, sim_time_s)}" if self.trip is not None else ""
        self.bar.set_postfix_str(f"{real_time_factor(sim_time_s, now, self.origin):6.2f}x real time{where}",
                                 refresh=False)
        self.bar.update(min(sim_time_s, duration_s) - self.bar.n)

    def finish(self) -> None:
        if self.bar is not None:
            self.bar.close()


def real_time_factor(sim_time_s: float, wall_s: float, origin: tuple[float, float]) -> float:
    """Simulated seconds per wall-clock second since ``origin`` = (wall clock, simulated time); 0 at the origin."""
    wall = wall_s - origin[0]
    return (sim_time_s - origin[1]) / wall if wall > 0 else 0.0


def cmd_run(args) -> int:
    from .atomic import OutputRefused
    from .guards import check_run_resources
    from .output import save_run
    from .results import CHANNELS_FILE, RECORDING_FILE, SUMMARY_FILE, default_run_dir

    params = _params(args)
    check_run_resources(params)
    out = Path(args.out) if args.out else default_run_dir(params.name)
    rrd_inside = args.rerun == ""  # --rerun without a file: into the results directory
    rrd_file = Path(args.rerun) if args.rerun else None
    _claim_out(out, kind="run", force=args.force)
    if rrd_file is not None:
        from .viewer import claim_recording

        try:
            claim_recording(rrd_file, force=args.force)
        except OutputRefused as exc:
            raise ScenarioError(f"--rerun {exc}") from None

    from .first_run import announce_compile
    from .sim import run_scenario
    from .control.loading import load_controller

    controller = load_controller(args.controller, params) if args.controller and params.train.cars == 1 else None
    if params.scenario.mode == "run":
        announce_compile()
    trip = None
    if params.scenario.mode == "run" and params.route.planned:
        from .control.trip import Trip

        trip = Trip.from_params(params)
    progress = Progress(trip=trip) if sys.stderr.isatty() else None
    try:
        if params.line.trains > 1:  # several trains on one line, the wayside shared (maglev_mj.train.line)
            from .train.line import run_line

            result = run_line(params, progress=progress, engine=args.engine)
        elif params.train.cars > 1:  # a consist: one simulation per car, coupled (maglev_mj.train)
            from .train import run_train

            result = run_train(params, progress=progress, engine=args.engine,
                               controller=(lambda cp: load_controller(args.controller, cp)) if args.controller else None)
        else:
            result = run_scenario(params, progress=progress, controller=controller, engine=args.engine)
    finally:
        if progress is not None:
            progress.finish()
    if progress is not None:
        print(f"writing {out} ...", file=sys.stderr, flush=True)
    try:
        save_run(result, out, force=args.force, plots=not args.no_plots, recording=rrd_inside)
    except OutputRefused as exc:  # what is at --out changed while the run ran
        raise ScenarioError(f"--out {exc}") from None
    rrd = out / RECORDING_FILE if rrd_inside else None
    if rrd_file is not None:
        from .viewer import record

        rrd = record(result, rrd_path=rrd_file)
    if args.spawn:
        from .viewer import record

        try:
            record(result, spawn=True)
        except Exception as exc:  # no viewer executable, no display...
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            print(f"maglev: warning: cannot spawn the rerun viewer: {first}", file=sys.stderr)

    print(f"summary: {out / SUMMARY_FILE}")
    print(f"channels: {out / CHANNELS_FILE}")
    if not args.no_plots:
        print(f"plots: {out}")
    if rrd is not None:
        print(f"rrd: {rrd}")
    print(f"completed: {'true' if result.completed else 'false'}")
    _report_mujoco_warnings(result.summary)
    prot = ((result.summary.get("line") or {}).get("protection")
            or (result.summary.get("sections") or {}).get("protection"))
    if prot:  # the substations' overload protection (wayside.substation_overload_trip): also why a run stopped
        from .guideway.stator import substation_spacing_m

        d = substation_spacing_m(result.params)  # each named by its stretch: unambiguous, whatever one counts from
        tripped = ", ".join(f"the {t['substation'] * d:g}-{(t['substation'] + 1) * d:g} m one at {t['time_s']:.2f} s"
                            + (", instantaneous" if t.get("element") == "instantaneous" else "")
                            for t in prot["tripped"])
        print(f"substation_trips: {prot['trips']}" + (f" ({tripped})" if tripped else ""))
    if not result.completed:
        reason = " ".join(str(result.summary.get("reason") or "unknown").split())  # one line
        print(f"reason: {reason}")
        return EXIT_STOPPED
    trip = result.summary.get("trip_completed")
    if trip is not None:  # the test stands have no trip
        print(f"trip_completed: {'true' if trip else 'false'}")
    loads = ((result.summary.get("line") or {}).get("substations")
             or (result.summary.get("sections") or {}).get("substations") or {})
    if loads.get("within_rating") is not None:  # rated substations (wayside.substation_rating_w): a verdict, not a stop
        print(f"substations_within_rating: {'true' if loads['within_rating'] else 'false'}")
    low = (result.summary.get("sections") or {}).get("dc_link_min_pu")
    if result.params.wayside.substation_regulation_pu > 0 and low is not None:  # the bus fell with the load
        print(f"dc_link_min_pu: {low:.3g}")
    uv = result.summary.get("undervoltage")
    if uv:  # the inverters' undervoltage protection (inverter.undervoltage_trip_pu)
        first = f", first at {uv['first_trip_s']:.3f} s, blocked {uv['blocked_s']:.3g} s" if uv["trips"] else ""
        print(f"undervoltage_trips: {uv['trips']}{first}")
    heat = result.summary.get("drive_thermal")
    if heat and not heat["within_rating"]:  # a drive beyond its thermal rating (inverter.junction_*, heatsink_*)
        n = heat["trips"]
        tripped = f", {n} trip{'s' if n > 1 else ''}, the first at {heat['first_trip_s']:.3f} s" if n else ""
        print(f"drive_thermal: beyond rating (junction {heat['junction_peak_pu']:.3g} pu of "
              f"{heat['junction_limit_pu']:.3g}, heatsink {heat['heatsink_peak_pu']:.3g} pu of "
              f"{heat['heatsink_limit_pu']:.3g}{tripped})")
    eddy = result.summary.get("eddy_brake")
    if eddy and eddy["applied_s"] is not None:  # the eddy-current brake applied (brake.eddy_*)
        print(f"eddy_brake: applied at {eddy['applied_s']:.3f} s, peak {eddy['peak_force_n'] / 1e3:.3g} kN "
              f"({eddy['peak_decel_m_s2']:.3g} m/s^2), {eddy['energy_j'] / 1e3:.3g} kJ into the fin, "
              f"which it warms by up to {eddy['fin_temperature_rise_k']:.2g} K")
    wind = result.summary.get("wind")
    if wind and wind.get("wind_peak_m_s") is not None:  # a crosswind (wind.*): its peak and what it brought onto a face
        print(f"wind: peak {wind['wind_peak_m_s']:.3g} m/s, side force {wind['wind_peak_side_force_n'] / 1e3:.3g} kN, "
              f"lateral {wind['wind_max_lateral_m'] * 1e3:.3g} mm, guidance wheels {wind['wind_guidance_contact_s']:.3g} s")
    retries = result.summary.get("liftoff_retries")
    if retries:  # the vertical loop gave a lift-off up (magnets weaker than its laws: control/loops.py, VerticalLoop)
        flew = result.summary.get("liftoff_speed_m_s")
        print(f"liftoff_retries: {retries} (a lift-off given up: less lift than the controller's laws; "
              + (f"lifted off at {flew:.2f} m/s)" if flew is not None else "never lifted off: the trip on its wheels)"))
    sched = result.summary.get("schedule")
    if sched:  # a schedule that may run late (controller.recovery_speed_error_m_s, supply_limit_from_pu)
        print(f"schedule_delay_s: {sched['delay_s']:.2f} ({sched['recoveries']} recoveries)")
    else:  # the profile waited for a vehicle held back (controller.held_back_pu): said when it did
        from .metrics import schedule

        late = schedule(result.channels) if getattr(result, "channels", None) is not None else None
        if late and late["delay_s"] > 0.0:
            print(f"schedule_delay_s: {late['delay_s']:.2f} (the profile waited for the vehicle held back)")
    if trip is False:
        reason = " ".join(str(result.summary.get("trip_reason") or "unknown").split())
        print(f"trip_reason: {reason}")
        return EXIT_STOPPED
    return 0


def _report_mujoco_warnings(summary: dict) -> None:
    """One stderr line with MuJoCo's warnings and their counts, if it warned (never one line per step)."""
    from .engine.mujoco_warnings import describe_warnings

    line = describe_warnings(summary.get("mujoco_warnings") or [])
    if line:
        print(f"maglev: warning: {line}; counted in summary.json (mujoco_warnings)", file=sys.stderr)


def cmd_sweep(args) -> int:
    from .sweep import SweepInterrupted, describe_result, sweep

    try:
        res = sweep(resolve_scenario(args.scenario), grid=args.grid, overrides=_overrides(args.set), out=args.out,
                    workers=args.workers, scheduler=args.scheduler, sample=args.sample, seed=args.seed,
                    summaries_only=args.summaries_only, case_plots=not args.no_case_plots)
    except SweepInterrupted as exc:
        res = exc.result
        print(f"maglev: sweep interrupted: {res.n_done} of {res.n_cases} cases done, kept in {res.out}; "
              f"table: {res.table_path}; run the same command again to resume", file=sys.stderr)
        return EXIT_STOPPED
    for line in describe_result(res):
        print(line)
    return 0


def cmd_validate(args) -> int:
    from .atomic import OutputRefused
    from .first_run import announce_compile
    from .validate import default_out_dir, describe, evaluate, write_report

    out = Path(args.out) if args.out else default_out_dir()
    _claim_out(out, kind="validation", force=args.force)
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers {args.workers}: must be at least 1")
    announce_compile()
    bar = _validate_bar(quick=args.quick) if sys.stderr.isatty() else None

    def progress(done: int, total: int, run) -> None:
        if bar is not None:
            bar.total = total
            bar.set_postfix_str(f"{run.key} {run.wall_s:.1f} s" + ("" if run.completed else " (stopped early)"),
                                refresh=False)
            bar.update(done - bar.n)

    try:
        report = evaluate(quick=args.quick, workers=args.workers or 2, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    try:
        write_report(report, out, force=args.force)
    except OutputRefused as exc:  # what is at --out changed while the runs ran
        raise ScenarioError(f"--out {exc}") from None
    for line in describe(report):
        print(line)
    print(f"report: {out / 'report.md'}")
    print(f"wall time: {report.wall_s:.0f} s")
    return 0


SCENARIO_HELP = "scenario TOML file, or the name of a shipped scenario (maglev list)"


def _validate_bar(*, quick: bool):
    """The validation's progress bar (tqdm, stderr): runs done of all, the last one and its wall time."""
    from tqdm import tqdm

    return tqdm(total=0, desc=f"validating ({'quick' if quick else 'full'})", unit="run", file=sys.stderr,
                bar_format="{desc}: {n}/{total} runs |{bar}| {elapsed}{postfix}", **tqdm_size())


def cmd_modes(args) -> int:
    from .modes import TrimError, run_modes
    from .sweep.grid import parse_values

    speeds, _ = parse_values(args.speeds, where="--speeds")
    if any(not isinstance(v, (int, float)) or v < 0 for v in speeds):
        raise ScenarioError(f"--speeds {args.speeds}: speeds must be numbers >= 0 (m/s)")
    if args.radius is not None and args.radius <= 0:
        raise ScenarioError(f"--radius {args.radius}: must be > 0 (m)")
    if args.fresp and (args.open_loop or args.radius is not None or any(v <= 0 for v in speeds)):
        raise ScenarioError(f"--fresp: the frequency response is of the closed loop on a straight at speeds > 0 "
                            f"(given --speeds {args.speeds}{' --open-loop' if args.open_loop else ''}"
                            f"{f' --radius {args.radius:g}' if args.radius is not None else ''})")
    _claim_out(Path(args.out), kind="modes", force=args.force)
    try:
        df = run_modes(resolve_scenario(args.scenario), speeds_m_s=speeds, out=args.out, radius_m=args.radius,
                       open_loop=args.open_loop, overrides=_overrides(args.set), force=args.force,
                       progress=lambda v, n: print(f"speed {v:g} m/s: {n} modes", flush=True),
                       compare_static=not args.no_static)
        if args.fresp:
            from .modes.frequency_response import run_fresp

            fr = run_fresp(resolve_scenario(args.scenario), speeds_m_s=speeds, out=args.out,
                           overrides=_overrides(args.set))
            print(f"wrote: {Path(args.out) / 'fresp.csv'} ({len(fr)} rows)")
    except TrimError as exc:
        raise ScenarioError(f"{args.scenario}: {exc}") from None
    print(f"wrote: {args.out} ({len(df)} rows)")
    return 0


def cmd_faults(args) -> int:
    from .faults import catalogue_for, run_catalogue, write_catalogue
    from .faults.catalogue import catalogue_reference, catalogued_on, outcome_line
    from .first_run import announce_compile

    if args.settle is not None and not args.settle > 0:
        raise ScenarioError(f"--settle {args.settle}: must be > 0 (s)")
    if args.workers is not None and args.workers < 0:
        raise ScenarioError(f"--workers {args.workers}: must be at least 0")
    params = _params(args)
    catalogue = catalogue_for(params)  # a train's cases for a train scenario
    names = [c.name for c in catalogue]
    cases = catalogue
    if args.cases:
        asked = [n.strip() for n in args.cases.split(",") if n.strip()]
        bad = [n for n in asked if n not in names]
        from .faults import CASES

        needs = [c for c in CASES if c.name in bad and c.min_substations > 1 and params.train.cars == 1]
        if needs:  # a known case this scenario cannot have
            raise ScenarioError(f"--cases {args.cases}: {needs[0].name} needs {needs[0].min_substations} substations "
                                f"or more; {params.track.length_m:g} m of track at wayside.substation_spacing_m = "
                                f"{params.wayside.substation_spacing_m:g} has one")
        if bad or not asked:
            raise ScenarioError(f"--cases {args.cases}: unknown case {', '.join(bad) or '(none)'}; "
                                f"cases: {', '.join(names)}")
        cases = tuple(c for c in catalogue if c.name in asked or c.nominal)  # the nominal run gives the places
    _claim_out(Path(args.out), kind="faults", force=args.force)
    differs = catalogued_on(params)
    if differs:  # the known breaks are the test vehicle's: say so once, before the marks that compare with them
        name, over = catalogue_reference(params)
        on = name + (" with " + ", ".join(f"{k}={v}" for k, v in over.items()) if over else "")
        print(f"note: the catalogue's known breaks were measured on {on}; this scenario's [{differs}] differs, so "
              f"[not as catalogued] marks where it differs from those findings", flush=True)
    announce_compile()
    rows, plots = run_catalogue(params, settle_s=args.settle, workers=2 if args.workers is None else args.workers,
                                cases=cases, progress=lambda r: print(outcome_line(r), flush=True))
    write_catalogue(rows, plots, args.out, force=args.force)
    print(f"wrote: {args.out} ({len(rows)} cases)")
    return 0


def _speeds(args) -> list[float]:
    """``--speeds`` (m/s, each > 0) and ``--workers`` (>= 0) of a study over speeds, checked."""
    from .sweep.grid import parse_values

    speeds, _ = parse_values(args.speeds, where="--speeds")
    if not speeds or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 for v in speeds):
        raise ScenarioError(f"--speeds {args.speeds}: speeds must be numbers > 0 (m/s)")
    if args.workers is not None and args.workers < 0:
        raise ScenarioError(f"--workers {args.workers}: must be at least 0")
    return [float(v) for v in speeds]


def _speed_study_dir(args, kind: str, speeds, speed_params, check=None):
    """The parameters and the output directory of a study over speeds that resumes in place (``maglev guideway``,
    ``maglev wind``): ``--out`` absent, empty or a ``kind`` study of ours (anything else refused); the scenario,
    ``check(params)`` and every speed's ``speed_params`` checked before anything runs; with ``--force`` the
    finished cases run again. Returns ``(params, out)``."""
    import shutil

    from .atomic import write_marker
    from .first_run import announce_compile

    out = Path(args.out)
    _claim_out(out, kind=kind, force=True)
    params = _params(args)
    if check is not None:
        check(params)
    for v in speeds:
        speed_params(params, v)
    if args.force and (out / "cases").is_dir():
        shutil.rmtree(out / "cases")
    out.mkdir(parents=True, exist_ok=True)
    write_marker(out, kind)
    announce_compile()
    return params, out


def cmd_guideway(args) -> int:
    from .guideway_study import TABLE_FILE, run_guideway_study, speed_params, write_study

    speeds = _speeds(args)
    params, out = _speed_study_dir(args, "guideway", speeds, speed_params)

    def report(r):
        nan = float("nan")
        stopped = "" if r.get("completed", True) else f" (stopped: {r.get('stop_reason')})"
        print(f"{r['speed_m_s']:g} m/s: largest sag {(r.get('max_deflection_m') or nan) * 1e3:.2f} mm, "
              f"amplification {r.get('dynamic_amplification') or nan:.3f}{stopped}", flush=True)

    rows = run_guideway_study(params, speeds, out, workers=2 if args.workers is None else args.workers,
                              progress=report)
    write_study(rows, params, out)
    print(f"wrote: {out / TABLE_FILE} ({len(rows)} speeds)")
    return 0


def cmd_wind(args) -> int:
    from .wind_study import TABLE_FILE, run_wind_study, speed_params, worst_angles, write_study

    speeds = _speeds(args)
    if not 0 < args.max_gust <= 80:
        raise ScenarioError(f"--max-gust {args.max_gust:g}: must be above 0 and at most 80 m/s (wind.gust_peak_m_s)")
    if not 0 < args.tolerance <= args.max_gust:
        raise ScenarioError(f"--tolerance {args.tolerance:g}: must be above 0 and at most --max-gust")
    if args.wheel_force_limit < 0:
        raise ScenarioError(f"--wheel-force-limit {args.wheel_force_limit:g}: must be at least 0 N")
    if args.radius is not None and not args.radius > 0:
        raise ScenarioError(f"--radius {args.radius:g}: must be above 0 m")
    if args.cant is not None and (args.radius is None or not 0 <= args.cant <= 0.3):
        raise ScenarioError(f"--cant {args.cant:g}: needs --radius and must be within 0-0.3 rad")
    curve = {"radius_m": args.radius or 0.0, "cant_rad": args.cant or 0.0}
    angles = None
    if args.angles is not None:
        try:
            angles = [float(a) for a in args.angles.split(",")]
        except ValueError:
            angles = []
        if not angles or not all(0 <= a <= 180 for a in angles) or len(set(angles)) != len(angles):
            raise ScenarioError(f"--angles {args.angles}: a comma list of distinct wind angles to the track, 0-180 "
                                "deg (90: across)")

    def check(params):
        if params.wind.speed_m_s >= args.max_gust:
            raise ScenarioError(f"--max-gust {args.max_gust:g}: must be above the scenario's mean wind "
                                f"(wind.speed_m_s = {params.wind.speed_m_s:g})")

    params, out = _speed_study_dir(args, "wind", speeds, lambda p, v: speed_params(p, v, **curve), check)

    def report(r):
        w = r.get("cwc_gust_m_s")
        gust = f"gust up to {w:.3g} m/s" if w is not None else "no gust"
        at = f" at {r['angle_deg']:g} deg" if angles else ""
        print(f"{r['speed_m_s']:g} m/s{at}: {gust} within the limit ({r.get('limit')}; {r.get('runs', 0)} runs)",
              flush=True)

    rows = run_wind_study(params, speeds, out, max_gust_m_s=args.max_gust, tolerance_m_s=args.tolerance,
                          wheel_force_limit_n=args.wheel_force_limit, **curve, angles_deg=angles,
                          workers=2 if args.workers is None else args.workers, progress=report)
    write_study(rows, params, out)
    if angles and len(angles) > 1:
        for r in worst_angles(rows):
            print(f"{r['speed_m_s']:g} m/s: the worst wind angle {r['angle_deg']:g} deg, gust up to "
                  f"{r['cwc_gust_m_s']:.3g} m/s")
    n = f"{len(speeds)} speeds" + (f" x {len(angles)} angles" if angles and len(angles) > 1 else "")
    print(f"wrote: {out / TABLE_FILE} ({n})")
    return 0


def cmd_sections(args) -> int:
    from .first_run import announce_compile
    from .sections_study import parse_lengths, run_study, write_study

    lengths = parse_lengths(args.lengths)
    _claim_out(Path(args.out), kind="sections", force=args.force)
    params = _params(args)
    announce_compile()
    def report(r):
        ripple = r.get("boundary_ripple_rms_n")  # None: no boundary crossed in the run
        zeta = r.get("least_damping_ratio")
        damping = (f"least damping {zeta:.3f} ({r['least_damped_kick']}, {r['least_damped_hz']:.2f} Hz)"
                   if zeta == zeta else f"no damping measured ({r.get('ringdown_error') or 'no decay fitted'})")
        print(f"{r['section_length_m']:g} m, {r['inverters_per_side']} inverters per side: "
              f"{'stable' if r['stable'] else 'NOT stable'}, {damping}, boundary ripple "
              f"{'none crossed' if ripple is None else f'{ripple:.0f} N r.m.s.'}", flush=True)

    rows = run_study(params, lengths, progress=report)
    write_study(rows, args.out, force=args.force)
    print(f"wrote: {args.out} ({len(rows)} lengths)")
    return 0


def cmd_bench(args) -> int:
    from .atomic import OutputRefused
    from .bench import parse_controllers, run_bench, select_tasks, write_bench
    from .first_run import announce_compile

    controllers = parse_controllers(args.controller)
    tasks = select_tasks(args.tasks)
    if args.workers is not None and args.workers < 0:
        raise ScenarioError(f"--workers {args.workers}: must be at least 0")
    _claim_out(Path(args.out), kind="bench", force=args.force)
    announce_compile()

    def report(r) -> None:
        print(f"{r['controller']} {r['task']}: {r['score']:.1f}"
              f"{'' if r['trip_completed'] else ' (trip not completed: ' + ' '.join(str(r['reason']).split()) + ')'}"
              f", {r['wall_time_s'] or 0:.0f} s", flush=True)

    res = run_bench(controllers, tasks, overrides=_overrides(args.set),
                    workers=2 if args.workers is None else args.workers, progress=report)
    try:
        write_bench(res, args.out, force=args.force)
    except OutputRefused as exc:  # what is at --out changed while the runs ran
        raise ScenarioError(f"--out {exc}") from None
    for label, score in res.record["overall"].items():
        print(f"overall {label}: {'incomplete' if score is None else f'{score:.1f}'}")
    print(f"wrote: {args.out} ({len(res.rows)} cases)")
    if res.interrupted:
        print(f"maglev: bench interrupted: {len(res.rows)} cases done, kept in {args.out}", file=sys.stderr)
        return EXIT_STOPPED
    return 0


#: ``maglev --help``: plain text (the module docstring's first line is reST)
MAIN_DESCRIPTION = ("The maglev_mj simulator of the GA Urban Maglev vehicle: run a scenario, check it, validate "
                    "against the paper, sweep parameters, and the studies (modes, faults, guideway, wind, sections, bench).")
MAIN_EPILOG = ("Exit codes: 0 done; 1 a run stopped early or did not do its trip, or a sweep or bench was "
               "interrupted (what finished is written); 2 bad input (one line naming the file, key or value). "
               "'maglev COMMAND --help' for each command.")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maglev", description=MAIN_DESCRIPTION, epilog=MAIN_EPILOG)
    parser.add_argument("--version", action="version", version=f"maglev_mj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p_run = sub.add_parser(
        "run", help="simulate a scenario and write its results directory (summary, channels, plots)",
        description="Simulate a scenario; write summary.json, channels.parquet, scenario.toml and PNG plots "
                    "into the output directory. Exit code 0: completed and did its trip; 1: stopped early, or ran to "
                    "its end without doing the trip (trip_completed false; results written either way); "
                    "2: bad input.")
    p_run.add_argument("scenario", help=SCENARIO_HELP)
    p_run.add_argument("--out", metavar="DIR", help="results directory (default: runs/<scenario>-<timestamp>)")
    p_run.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                       help="override a parameter (value is a TOML literal); repeatable")
    viewer = p_run.add_mutually_exclusive_group()
    viewer.add_argument("--rerun", nargs="?", const="", metavar="FILE.rrd",
                        help="write a rerun recording to FILE.rrd (without FILE: recording.rrd in the results "
                             "directory)")
    viewer.add_argument("--spawn", action="store_true", help="open the recording in a rerun viewer")
    p_run.add_argument("--force", action="store_true", help="replace a results directory or .rrd file that maglev_mj wrote (never anything else)")
    p_run.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p_run.add_argument("--controller", metavar="FILE.py:CLASS",
                       help="run your own controller, FILE.py:ClassName or package.module:ClassName, constructed as "
                            "ClassName(params) (the protocol: maglev_mj.control.Controller); default: the built-in")
    p_run.add_argument("--engine", choices=("compiled", "python", "reference"), default="compiled",
                       help="compiled: the built-in controller and a compiled --controller "
                            "(maglev_mj.control.compiled) run compiled (default); python: the plant compiled, the "
                            "controller's step in Python (any other --controller runs there); reference: the "
                            "component-by-component Python loop, the oracle")
    p_run.set_defaults(func=cmd_run)

    p_sweep = sub.add_parser(
        "sweep", help="run a scenario over a parameter grid or sample; table, heat maps, each case's results",
        description="Run SCENARIO for every combination of the --grid values (full factorial) or for a "
                    "Latin-hypercube --sample of them, on a local process pool (default: every core) or a Dask "
                    "cluster (--scheduler). Writes DIR/cases.parquet and DIR/cases.csv (one row per case: "
                    "parameters and summary metrics), DIR/plots/*.png and DIR/cases/<key>/. Re-running the same "
                    "command reuses the finished cases. Exit code 0: every case ran (cases that stopped early "
                    "or failed are rows of the table); 1: interrupted (finished cases kept); 2: bad input. A train "
                    "(train.cars > 1) runs as maglev run runs it, its rows with the train's columns (couplers, worst "
                    "car, trip time, energy); a line (line.trains > 1) is refused.")
    p_sweep.add_argument("scenario", help=SCENARIO_HELP)
    p_sweep.add_argument("--grid", action="append", required=True, metavar="SECTION.KEY=VALUES",
                         help="a swept parameter; VALUES: a comma list of TOML values (0,0.005,0.01) or an "
                              "inclusive range start:stop:step (6000:11500:500); repeatable (full factorial)")
    p_sweep.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                         help="override a parameter of every case (value is a TOML literal); repeatable")
    p_sweep.add_argument("--out", metavar="DIR",
                         help="sweep directory (default: runs/sweep-<scenario>-<hash of the cases>)")
    p_sweep.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: every core)")
    p_sweep.add_argument("--scheduler", metavar="ADDRESS",
                         help="run on a Dask distributed scheduler, e.g. tcp://host:8786 (needs the cluster extra)")
    p_sweep.add_argument("--sample", type=int, metavar="N",
                         help="a Latin-hypercube sample of N cases instead of the full factorial: a float "
                              "parameter given as one range is sampled continuously over it, lists and integer "
                              "parameters by value")
    p_sweep.add_argument("--seed", type=int, metavar="S", help="seed of the --sample (default 0)")
    p_sweep.add_argument("--summaries-only", action="store_true",
                         help="keep only each case's summary.json (no channels, no per-case plots)")
    p_sweep.add_argument("--no-case-plots", action="store_true", help="do not write each case's PNG plots")
    p_sweep.set_defaults(func=cmd_sweep)

    p_val = sub.add_parser(
        "validate", help="validate the simulator against the GA paper; writes a Markdown report with figures",
        description="Run the validation against the GA Urban Maglev paper (Figures 5, 6, 8-10, the drag peak, "
                    "the 3D curve, the mass trend, ISO 2631 ride quality, convergence and energy balance) and "
                    "write DIR/report.md and its PNG figures: for each item the paper's statement, the simulator's "
                    "result and a verdict (PASS / PARTIAL / FAIL) with its tolerance. Exit code 0: report written "
                    "(whatever the verdicts); 2: bad input.")
    p_val.add_argument("--out", metavar="DIR", help="report directory (default: runs/validation-<timestamp>)")
    p_val.add_argument("--quick", action="store_true",
                       help="fewer curve speeds, masses and convergence points, shorter convergence runs")
    p_val.add_argument("--workers", type=int, metavar="N", help="worker processes for the runs (default 2)")
    p_val.add_argument("--force", action="store_true", help="replace a directory of the same kind that maglev_mj wrote (never anything else)")
    p_val.set_defaults(func=cmd_validate)

    p_modes = sub.add_parser(
        "modes", help="linearise the closed loop at trimmed steady speeds; modes, damping, critical speeds",
        description="For each speed trim the vehicle in steady motion on a straight (or an arc of --radius), "
                    "linearise one PWM period of the closed loop by central differences and write DIR/modes.parquet, "
                    "DIR/modes.csv (a row per speed and mode), DIR/damping.png, DIR/root_locus.png, DIR/report.md. "
                    "Exit code 0: written (a speed that did not trim is named in the report); 2: bad input or no "
                    "speed trimmed.")
    p_modes.add_argument("scenario", help=SCENARIO_HELP)
    p_modes.add_argument("--speeds", required=True, metavar="VALUES",
                         help="speeds (m/s): a list 2,6,10 or an inclusive range start:stop:step (0:10:0.5)")
    p_modes.add_argument("--radius", type=float, metavar="R", help="trim on an arc of radius R m (default: straight)")
    p_modes.add_argument("--open-loop", action="store_true", help="hold the segment currents at their trim values")
    p_modes.add_argument("--no-static", action="store_true",
                         help="skip the comparison with magnets.eds_model = static (the circuit model's report)")
    p_modes.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_modes.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_modes.add_argument("--force", action="store_true", help="replace a directory of the same kind that maglev_mj wrote (never anything else)")
    p_modes.add_argument("--fresp", action="store_true",
                         help="also the frequency response guideway irregularity -> secondary acceleration at each "
                              "speed (closed loop, straight): DIR/fresp.parquet, DIR/fresp.csv, DIR/fresp.png")
    p_modes.set_defaults(func=cmd_modes)

    p_faults = sub.add_parser(
        "faults", help="run the fault catalogue: each fault where it hurts most; table and figures",
        description="Run SCENARIO fault-free, then once per fault of the catalogue (power loss, one drive off, a "
                    "gap sensor dead or stuck, position marks lost, a DC-link sag, a failed inverter level, a "
                    "drive shorted, weak magnets, the long stator's wayside faults), each from where it hurts most (the drag peak, top speed, cruise, the curve), "
                    "on a local process pool. Writes DIR/faults.parquet and DIR/faults.csv (a row per case: the "
                    "fault, where, stayed on the guideway, peak wheel forces, peak decelerations in g, least "
                    "clearances, landing speed, peak current, thermal utilisation, when the eddy-current brake "
                    "applied, distance to rest, trip done, the limits broken), DIR/summary.png and "
                    "DIR/cases/<case>.png. Exit code 0: written; 2: bad input.")
    p_faults.add_argument("scenario", help=SCENARIO_HELP)
    p_faults.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_faults.add_argument("--cases", metavar="NAMES", help="a comma list of case names (default: every case)")
    p_faults.add_argument("--settle", type=float, metavar="S",
                          help="simulate only S seconds after each fault (default: the whole trip)")
    p_faults.add_argument("--workers", type=int, metavar="N", help="worker processes (default 2; 0: in this one)")
    p_faults.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_faults.add_argument("--force", action="store_true", help="replace a directory of the same kind that maglev_mj wrote (never anything else)")
    p_faults.set_defaults(func=cmd_faults)

    p_gw = sub.add_parser(
        "guideway", help="cross the flexible girders at each speed: deflection, amplification, girder "
                         "acceleration, ride; table and plots",
        description="For each speed run SCENARIO (its [guideway] flexible) with that profile top speed, and "
                    "again on a rigid guideway, and write DIR/guideway.parquet and DIR/guideway.csv (a row per "
                    "speed: speed_m_s, max_deflection_m, dynamic_amplification, girder_accel_max_m_s2, "
                    "ride_sperling_wz_z, min_lev_gap_m, then the rigid reference and the rest) and "
                    "DIR/guideway.png (each against speed, resonance speeds f1 L / n and L/3800 marked). "
                    "Re-running the same command reuses the finished speeds (DIR/cases). Exit code 0: written; "
                    "2: bad input.")
    p_gw.add_argument("scenario", help=SCENARIO_HELP)
    p_gw.add_argument("--speeds", required=True, metavar="VALUES",
                      help="speeds (m/s): a list 20,30,44.4 or an inclusive range start:stop:step (10:44:2)")
    p_gw.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_gw.add_argument("--workers", type=int, metavar="N", help="worker processes (default 2; 0: in this one)")
    p_gw.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_gw.add_argument("--force", action="store_true", help="run the finished speeds of our own study in DIR again")
    p_gw.set_defaults(func=cmd_guideway)

    p_wind = sub.add_parser(
        "wind", help="the characteristic wind curve: at each speed the largest crosswind gust within the limit; "
                     "table and plot",
        description="For each speed run SCENARIO's vehicle on a straight (or, with --radius, in a curve, the wind then "
                    "both ways) at that top speed through a 1-cos crosswind "
                    "gust (its [wind] gust_rise_s, gust_hold_s, coefficients), and bisect the gust's peak for the "
                    "largest one that brings no wheel onto its face for longer than the calm run does (or, with "
                    "--wheel-force-limit, that loads no wheel by more than that). Writes DIR/wind.parquet and "
                    "DIR/wind.csv (a row per speed and wind angle: speed_m_s, angle_deg, cwc_gust_m_s, "
                    "exceeded_gust_m_s, limit, yaw_deg, "
                    "max_lateral_m, min_lev_gap_m, peak_side_force_n, max_guidance_wheel_force_n, then the rest) and "
                    "DIR/wind.png. Re-running the same command reuses the finished runs (DIR/cases). Exit code 0: "
                    "written; 2: bad input.")
    p_wind.add_argument("scenario", help=SCENARIO_HELP)
    p_wind.add_argument("--speeds", required=True, metavar="VALUES",
                        help="speeds (m/s): a list 4,7,10 or an inclusive range start:stop:step (10:44:10)")
    p_wind.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_wind.add_argument("--max-gust", type=float, default=40.0, metavar="M_S",
                        help="the bisection's upper end, the gust peak (m/s; default 40)")
    p_wind.add_argument("--tolerance", type=float, default=0.5, metavar="M_S",
                        help="bisect the gust peak to this (m/s; default 0.5)")
    p_wind.add_argument("--wheel-force-limit", type=float, default=0.0, metavar="N",
                        help="judge by a wheel's added peak force above this (N) instead of its contact (default 0: "
                             "contact)")
    p_wind.add_argument("--radius", type=float, metavar="R",
                        help="meet the gust in a left-hand curve of radius R m (default: on a straight); the wind is "
                             "then bisected both ways, toward the curve's outside and its inside")
    p_wind.add_argument("--cant", type=float, metavar="RAD", help="the curve's cant (rad; with --radius; default 0)")
    p_wind.add_argument("--angles", metavar="DEGREES",
                        help="the wind's angles to the track, a comma list (0-180 deg: 90 across, below it a tail "
                             "component, above a head one; default the scenario's wind.angle_deg): a curve per "
                             "angle, and at each speed the worst")
    p_wind.add_argument("--workers", type=int, metavar="N", help="worker processes (default 2; 0: in this one)")
    p_wind.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_wind.add_argument("--force", action="store_true", help="run the finished runs of our own study in DIR again")
    p_wind.set_defaults(func=cmd_wind)
    p_sec = sub.add_parser(
        "sections", help="how long may a stator section be: one run per section length; table and figure",
        description="Run SCENARIO over guideway-fixed stator sections (lsm.stator = sections) once per section "
                    "length of --lengths A:B:STEP (m). Writes DIR/sections.parquet and DIR/sections.csv (a row per "
                    "length: inverters per side, stable, least damping (ringdowns at the line's top speed), largest "
                    "pitch and roll, boundary thrust ripple r.m.s. and "
                    "peak, section copper, feeder and inverter energy, the inverter rating needed) and "
                    "DIR/sections.png (docs/guide/sections.md). Exit code 0: written; 2: bad input.")
    p_sec.add_argument("scenario", help=SCENARIO_HELP)
    p_sec.add_argument("--lengths", required=True, metavar="A:B:STEP", help="section lengths (m)")
    p_sec.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_sec.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_sec.add_argument("--force", action="store_true", help="replace an existing output directory")
    p_sec.set_defaults(func=cmd_sections)

    p_bench = sub.add_parser(
        "bench", help="score controllers on the fixed, versioned task suite; table and a comparison plot",
        description="Run every --controller on every task of the bench suite (the baseline trip, heavy and light "
                    "vehicles, the irregular guideway, a curve at its speed limit, the urban line, three faults; "
                    "docs/guide/bench.md) on a local process pool and score each run from its summary. Writes "
                    "DIR/bench.parquet and DIR/bench.csv (a row per controller and task), DIR/bench.json (suite "
                    "version, task digests, seeds, package versions, weights, overall scores), DIR/bench.png and "
                    "DIR/cases/<controller>/<task>.json. Exit code 0: written; 1: interrupted (finished cases "
                    "written); 2: bad input.")
    p_bench.add_argument("--controller", action="append", metavar="[LABEL=]SPEC",
                         help="a controller to score: builtin (the built-in vector controller, compiled), "
                              "FILE.py:ClassName or package.module:ClassName; repeatable (default: builtin)")
    p_bench.add_argument("--tasks", metavar="NAMES", help="a comma list of task names (default: the whole suite)")
    p_bench.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p_bench.add_argument("--workers", type=int, metavar="N", help="worker processes (default 2; 0: in this one)")
    p_bench.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                         help="override a parameter of every task (the bench is then not the official suite)")
    p_bench.add_argument("--force", action="store_true",
                         help="replace a bench directory that maglev_mj wrote (never anything else)")
    p_bench.set_defaults(func=cmd_bench)

    p_check = sub.add_parser("check", help="validate a scenario file and print the resolved parameters")
    p_check.add_argument("scenario", help=SCENARIO_HELP)
    p_check.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                         help="override a parameter (value is a TOML literal); repeatable")
    p_check.set_defaults(func=cmd_check)

    p_snap = sub.add_parser("snapshot", help="render the vehicle on its guideway to a PNG (offscreen)")
    p_snap.add_argument("scenario", help=SCENARIO_HELP)
    p_snap.add_argument("--out", default="runs/snapshot.png", metavar="FILE.png",
                        help="PNG file to write (default: runs/snapshot.png)")
    p_snap.add_argument("--station", type=float, help="station of the vehicle centre, m (default: start)")
    p_snap.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_snap.add_argument("--force", action="store_true", help="replace a snapshot PNG maglev_mj wrote before")
    p_snap.set_defaults(func=cmd_snapshot)

    p_list = sub.add_parser("list", help="list the shipped scenarios with their descriptions")
    p_list.add_argument("--dir", help="scenario directory (default: the shipped scenarios/)")
    p_list.set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"maglev: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("maglev: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
