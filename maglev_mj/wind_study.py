"""The crosswind study (``maglev wind``): the characteristic wind curve, the largest gust the vehicle takes at each
speed without the wind bringing a wheel onto its face.

EN 14067-6's characteristic wind curve (CWC) gives, against the vehicle's speed, the gust peak at which a train
reaches its limit (90 % wheel unloading). A maglev vehicle that wraps its guideway does not overturn. Its limit is
where its magnetic guidance gives out and the wind puts it on its guidance or vertical limiting wheels. So that is
the criterion here (:func:`maglev_mj.metrics.wind_exceeds`):

* by default, *contact*: any wheel in contact longer within the gust's window than in the calm run at the same
  speed (:data:`maglev_mj.metrics.WIND_CONTACT_TOLERANCE_S`);
* with ``wheel_force_limit_n``, *load*: any wheel's peak force above the calm run's by more than that;
* either way, a run that stops (diverged, an array through the track, the vehicle off the beam) exceeds it.

A calm run already on a guidance or vertical limiting wheel (a tight curve's chord puts the wheels of a long chassis
on the beam) leaves the contact criterion nothing to judge: its row says so, and the load criterion is the one to use.

For each speed the scenario's vehicle runs on a straight (``track.elements`` replaced by one straight long enough)
with that profile top speed; or, with ``radius_m``, through a left-hand arc of that radius (and ``cant_rad``) where
the gust meets it, :data:`CURVE_LEAD_S` after it entered the arc. The gust (``wind.gust_*`` of the scenario, its
peak the unknown) starts :data:`GUST_AFTER_CRUISE_S` after the vehicle reaches its speed (and the lead), and the run
ends :data:`maglev_mj.metrics.WIND_SETTLE_S` after the gust. The gust's peak is bisected between the scenario's mean
wind and ``max_gust_m_s`` to ``tolerance_m_s``: on a straight toward the track's +n (the vehicle is symmetric), in
a curve both ways, toward its outside and its inside, the lower of the two the curve's. With ``angles_deg`` the whole
is done at each wind angle to the track (``wind.angle_deg``; EN 14067-6 rates a vehicle over its wind angles), and
:func:`worst_angles` gives each speed's worst. Output::

    out/wind.parquet, out/wind.csv   a row per speed and wind angle (:data:`COLUMNS` first)
    out/wind.png                     the characteristic wind curve (per angle, and the worst's envelope), and the
                                     yaw angle of the relative wind at it
    out/cases/v<speed>_g<gust>.json  each run's metrics, written as it finishes: a rerun of the same study reuses them
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .atomic import atomic_file, write_study_files
from .params import Params, ScenarioError

__all__ = ["COLUMNS", "GUST_AFTER_CRUISE_S", "run_wind_study", "speed_params", "gust_params", "speed_case",
           "worst_angles", "write_study"]

#: the table's leading columns
COLUMNS = ("speed_m_s", "angle_deg", "cwc_gust_m_s", "exceeded_gust_m_s", "limit", "yaw_deg", "max_lateral_m",
           "min_lev_gap_m", "peak_side_force_n", "max_guidance_wheel_force_n")
GUST_AFTER_CRUISE_S = 1.0  #: the gust starts this long after the profile reaches its top speed (its jerk settled)
TABLE_FILE, CSV_FILE, PLOT_FILE = "wind.parquet", "wind.csv", "wind.png"


RUN_TAIL_S = 0.05  #: the run ends this long after the gust's window (its last samples inside it)
CURVE_LEAD_S = 2.0  #: in a curve, the vehicle is in the arc this long before the gust starts (its curving settled)


def _track(params: Params, length_m: float, curve: tuple[float, float, float, float, float] | None) -> Params:
    """``params`` on a straight of ``length_m``, or with ``curve = (arc_from_m, arc_to_m, clothoid_m, radius_m,
    cant_rad)`` a left-hand arc over those stations, entered and left by clothoids of ``clothoid_m``."""
    if curve is None:
        elements = [{"type": "straight", "length_m": float(length_m)}]
    else:
        a, b, c, radius, cant = curve
        elements = [{"type": "straight", "length_m": float(a - c)}, {"type": "clothoid", "length_m": float(c)},
                    {"type": "arc", "length_m": float(b - a), "radius_m": float(radius), "turn": "left",
                     "cant_rad": float(cant)},
                    {"type": "clothoid", "length_m": float(c)},
                    {"type": "straight", "length_m": float(length_m - b - c)}]
    return params.replace({"track.elements": elements, "track.vertical": [], "track.grade": 0.0})


def speed_params(params: Params, speed_m_s: float, *, radius_m: float = 0.0, cant_rad: float = 0.0) -> Params:
    """``params`` on a straight at the profile top speed ``speed_m_s``, the gust timed into its cruise, the run's
    duration to the gust window's end (the gust's peak left as the scenario gives it). With ``radius_m`` the gust
    meets the vehicle in a left-hand arc of that radius and cant (:data:`CURVE_LEAD_S` after it entered the arc,
    clothoids in and out), which it runs at the same speed."""
    from .control.profile import Profile
    from .metrics import WIND_SETTLE_S

    if params.train.cars > 1:
        raise ScenarioError(f"{params.source}: train.cars = {params.train.cars}: the wind study runs one car "
                            "(each car of a train takes the same wind: no shielding is modelled)")
    if params.route.stops or params.route.speed_limits:
        raise ScenarioError(f"{params.source}: route: the wind study runs the vehicle on a straight at each speed; "
                            "give a scenario without [[route.stops]] or [[route.speed_limits]]")
    w = params.wind
    v = float(speed_m_s)
    p = params.replace({"profile.v_max_m_s": v})
    gust_s = 2 * w.gust_rise_s + w.gust_hold_s + WIND_SETTLE_S
    lead = CURVE_LEAD_S if radius_m > 0 else 0.0
    length = 1e4
    for _ in range(6):  # the track: the cruise must last through the lead and the gust window before braking
        prof = Profile.from_params(_track(p, length, None))
        start = prof.segment_times_s[3] + GUST_AFTER_CRUISE_S + lead  # the top speed reached (its jerk ended)
        end = start + gust_s
        station = float(prof.sample(end)[0])
        need = station + (v ** 2 / (2 * p.profile.a_max_m_s2) + v * p.profile.a_max_m_s2 / p.profile.jerk_m_s3
                          + p.profile.stop_margin_m + 5.0)
        if abs(need - length) < 1.0:
            break
        length = need
    length = math.ceil(length)
    prof = Profile.from_params(_track(p, length, None))
    start = prof.segment_times_s[3] + GUST_AFTER_CRUISE_S + lead
    if prof.segment_times_s[4] < start + gust_s:
        raise ScenarioError(f"{params.source}: the straight for {v:g} m/s gives no cruise through the gust")
    curve = None
    if radius_m > 0:  # the arc from the lead's start to the window's end (the profile's stations are the track's)
        half = p.vehicle.length_m / 2
        a, b = float(prof.sample(start - lead)[0]) - half, float(prof.sample(start + gust_s + RUN_TAIL_S)[0]) + half
        c = (b - a) / 6  # each clothoid a sixth of the arc (1.1-1.3 s at the speed)
        if a - c < 1.0:
            raise ScenarioError(f"{params.source}: at {v:g} m/s the vehicle is in the curve's place before it has "
                                "its speed (profile.start_station_m too close): give a higher speed")
        curve = (a, b, c, float(radius_m), float(cant_rad))
    q = _track(p, length, curve)
    return q.replace({"wind.gust_start_s": start, "sim.duration_s": start + gust_s + RUN_TAIL_S})


def gust_params(base: Params, gust_m_s: float) -> Params:
    """``base`` (from :func:`speed_params`) with the gust's peak ``gust_m_s`` (m/s)."""
    return base.replace({"wind.gust_peak_m_s": float(gust_m_s)})


def run_gust(p: Params, window: Params) -> dict:
    """One run of ``p``: :func:`maglev_mj.metrics.wind_metrics` over ``window``'s gust window, with its stop."""
    from .metrics import wind_metrics
    from .sim import Simulation

    sim = Simulation(p)
    ch, completed, reason = sim.run()
    m = wind_metrics(window, ch)
    m["stopped"] = None if completed else str(reason)
    m["time_s"] = float(ch["time_s"][-1]) if len(ch["time_s"]) else 0.0
    return m


def _case_file(out: Path | None, speed: float, gust: float, angle_deg: float = 90.0) -> Path | None:
    angle = "" if angle_deg == 90.0 else f"_a{angle_deg:g}"
    return None if out is None else out / "cases" / f"v{speed:g}{angle}_g{gust:.4g}.json"


def _cached_gust(base: Params, gust: float, out: Path | None, window: Params) -> dict:
    p = gust_params(base, gust)
    stamp = json.dumps(p.to_dict(), sort_keys=True, default=str)
    f = _case_file(out, base.profile.v_max_m_s, gust, base.wind.angle_deg)
    if f is not None and f.exists():
        try:
            saved = json.loads(f.read_text())
            if saved.get("params") == stamp:
                return saved["metrics"]
        except (OSError, ValueError):
            pass
    m = run_gust(p, window)
    if f is not None:
        f.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(f) as tmp:
            Path(tmp).write_text(json.dumps({"params": stamp, "metrics": m}))
    return m


def _bisect(base: Params, sign: float, calm: dict, lo: float, hi: float, tolerance_m_s: float, out, window,
            wheel_force_limit_n: float) -> dict:
    """The gust's peak toward ``sign`` x n bisected between ``lo`` (within the limit: the calm run) and ``hi``:
    the largest within, the first beyond, why, the metrics of the largest within, the runs made."""
    from .metrics import wind_exceeds

    def verdict(m):
        if m["stopped"]:
            return f"stopped: {m['stopped']}"
        return wind_exceeds(m, calm, wheel_force_limit_n=wheel_force_limit_n)

    m = _cached_gust(base, sign * hi, out, window)
    runs, why = 1, verdict(m)
    if why is None:  # within the limit at the largest gust asked for
        return {"within": hi, "beyond": None, "why": f"none up to {hi:g} m/s", "best": m, "runs": runs}
    best = calm
    while hi - lo > tolerance_m_s:
        mid = 0.5 * (lo + hi)
        m = _cached_gust(base, sign * mid, out, window)
        runs += 1
        v = verdict(m)
        if v is None:
            lo, best = mid, m
        else:
            hi, why = mid, v
    return {"within": lo, "beyond": hi, "why": why, "best": best, "runs": runs}


def speed_case(params: Params, speed_m_s: float, *, max_gust_m_s: float = 40.0, tolerance_m_s: float = 0.5,
               wheel_force_limit_n: float = 0.0, radius_m: float = 0.0, cant_rad: float = 0.0,
               angle_deg: float | None = None, out: str | Path | None = None) -> dict:
    """One speed's row: the bisected gust (module docstring) and the runs at the largest gust within the limit. On
    a straight the wind blows toward +n (the vehicle is symmetric); in a curve (``radius_m``, a left turn) both ways,
    toward its outside (-n) and its inside (+n), and the row's curve is the lower of the two. ``angle_deg``: the
    wind's angle to the track (``wind.angle_deg``; None: the scenario's); the vehicle runs toward increasing
    station, so below 90 the wind has a tail component, above 90 a head one."""
    from .metrics import WIND_CONTACT_TOLERANCE_S
    from .wind import wind_angle_cos_sin

    out = None if out is None else Path(out)
    if angle_deg is not None:
        params = params.replace({"wind.angle_deg": float(angle_deg)})
    angle = params.wind.angle_deg
    base = speed_params(params, speed_m_s, radius_m=radius_m, cant_rad=cant_rad)
    window = gust_params(base, max_gust_m_s)  # the calm run is judged over the same window
    calm = _cached_gust(base, base.wind.speed_m_s, out, window)  # the mean wind alone (no gust above it)
    row = {"speed_m_s": float(speed_m_s), "angle_deg": float(angle), "radius_m": float(radius_m),
           "cant_rad": float(cant_rad),
           "calm_max_lateral_m": calm.get("wind_max_lateral_m"),
           "criterion": "load" if wheel_force_limit_n > 0 else "contact", "runs": 1}
    if calm["stopped"]:
        row.update({"cwc_gust_m_s": None, "exceeded_gust_m_s": None, "limit": f"calm run stopped: {calm['stopped']}"})
        return row
    riding = {k: t for k, t in (calm.get("wind_wheel_contact_s") or {}).items()
              if t > WIND_CONTACT_TOLERANCE_S and "start_off_" not in k}
    if riding and wheel_force_limit_n <= 0:  # a limiting wheel already on its face without wind (a tight curve)
        k = max(riding, key=riding.get)
        row.update({"cwc_gust_m_s": None, "exceeded_gust_m_s": None,
                    "limit": f"calm run already on {k} ({riding[k]:.2f} s of the window): judge by "
                             "--wheel-force-limit"})
        return row
    sides = {"outward": -1.0, "inward": 1.0} if radius_m > 0 else {"": 1.0}
    found = {}
    for name, sign in sides.items():  # from the mean wind on that side (a mean the other way: from calm)
        found[name] = _bisect(base, sign, calm, max(0.0, sign * base.wind.speed_m_s), max_gust_m_s, tolerance_m_s,
                              out, window, wheel_force_limit_n)
        row["runs"] += found[name]["runs"]
        if name:
            row[f"cwc_{name}_gust_m_s"], row[f"exceeded_{name}_gust_m_s"] = found[name]["within"], found[name]["beyond"]
            row[f"limit_{name}"] = found[name]["why"]
    worst_side = min(found, key=lambda k: found[k]["within"])
    r = found[worst_side]
    row.update({"cwc_gust_m_s": r["within"], "exceeded_gust_m_s": r["beyond"],
                "limit": f"{worst_side}: {r['why']}" if worst_side else r["why"]})
    w, best = row["cwc_gust_m_s"], r["best"]
    cos_a, sin_a = wind_angle_cos_sin(angle)  # the relative wind's yaw (maglev_mj.wind.relative_wind)
    row["yaw_deg"] = math.degrees(math.atan2(abs(w * sin_a), abs(w * cos_a - speed_m_s)))
    row.update({"max_lateral_m": best.get("wind_max_lateral_m"), "min_lev_gap_m": best.get("wind_min_lev_gap_m"),
                "peak_side_force_n": best.get("wind_peak_side_force_n"),
                "max_guidance_wheel_force_n": best.get("wind_max_guidance_wheel_force_n")})
    return row


def run_wind_study(params: Params, speeds_m_s: Sequence[float], out: str | Path, *, max_gust_m_s: float = 40.0,
                   tolerance_m_s: float = 0.5, wheel_force_limit_n: float = 0.0, radius_m: float = 0.0,
                   cant_rad: float = 0.0, angles_deg: Sequence[float] | None = None, workers: int = 2,
                   progress: Callable[[dict], None] | None = None) -> list[dict]:
    """Every speed's row at each wind angle (``angles_deg``; None: the scenario's ``wind.angle_deg``), angle by
    angle in speed order, the cases in parallel; finished runs in ``out/cases`` are reused."""
    from .pool import Pool
    from .sim import Simulation
    from .validate.runs import forks

    out = Path(out)
    (out / "cases").mkdir(parents=True, exist_ok=True)
    first = speed_params(params, speeds_m_s[0], radius_m=radius_m, cant_rad=cant_rad)
    Simulation(first.replace({"sim.duration_s": 0.01})).run()  # compile (or load) before forking
    angles = [float(a) for a in angles_deg] if angles_deg else [params.wind.angle_deg]
    jobs = [(float(v), params, max_gust_m_s, tolerance_m_s, wheel_force_limit_n, radius_m, cant_rad, a, str(out))
            for a in angles for v in speeds_m_s]
    rows = {}
    with Pool(min(workers, len(jobs)) if workers > 0 else 0, start_method="fork" if forks() else None,
              preload=("maglev_mj.sim",), name="wind speed") as pool:
        for done in pool.imap_unordered(_run_job, jobs):
            v, a = done.item[0], done.item[7]
            rows[v, a] = done.value if done.failure is None else {
                "speed_m_s": v, "angle_deg": a, "cwc_gust_m_s": None, "limit": f"case failed: {done.failure.error}"}
            if progress is not None:
                progress(rows[v, a])
    return [rows[float(v), a] for a in angles for v in speeds_m_s]


def _run_job(job):
    v, params, g, tol, lim, radius, cant, angle, out = job
    return speed_case(params, v, max_gust_m_s=g, tolerance_m_s=tol, wheel_force_limit_n=lim, radius_m=radius,
                      cant_rad=cant, angle_deg=angle, out=out)


def worst_angles(rows: Sequence[dict]) -> list[dict]:
    """At each speed the row of the wind angle whose characteristic wind is the lowest (EN 14067-6 rates a vehicle
    by its worst angle), speed order; a speed without a curve at any angle is left out."""
    best: dict[float, dict] = {}
    for r in rows:
        w = r.get("cwc_gust_m_s")
        if w is None:
            continue
        v = r["speed_m_s"]
        if v not in best or w < best[v]["cwc_gust_m_s"]:
            best[v] = r
    return [best[v] for v in sorted(best)]


def write_study(rows: Sequence[dict], params: Params, out: str | Path) -> Path:
    """``out/wind.parquet``, ``.csv`` and ``.png`` (module docstring); the case files stay."""
    return write_study_files(rows, COLUMNS, out, (TABLE_FILE, CSV_FILE, PLOT_FILE),
                             lambda r, path: study_figure(r, params, path))


def study_figure(rows: Sequence[dict], params: Params, path) -> None:
    """The characteristic wind curve (the largest gust within the limit and the first beyond it, against speed)
    and the relative wind's yaw angle at it; with several wind angles, a curve per angle and the worst angle's
    envelope (:func:`worst_angles`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def col(rs, key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in rs], dtype=float)

    angles = sorted({r.get("angle_deg", 90.0) for r in rows})
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    radius = rows[0].get("radius_m", 0.0) if rows else 0.0
    if len(angles) == 1:
        v = col(rows, "speed_m_s")
        ok, bad = col(rows, "cwc_gust_m_s"), col(rows, "exceeded_gust_m_s")
        a1.fill_between(v, ok, bad, color="tab:orange", alpha=0.25, label="bisection interval")
        a1.plot(v, ok, "o-", color="tab:blue", label="largest gust within the limit")
        a1.plot(v, bad, "v--", color="tab:red", lw=1, label="first gust beyond it")
        if radius:  # in a curve, each side's curve (the row's is the lower)
            a1.plot(v, col(rows, "cwc_outward_gust_m_s"), "s:", color="tab:purple", lw=1,
                    label="toward the curve's outside")
            a1.plot(v, col(rows, "cwc_inward_gust_m_s"), "^:", color="tab:cyan", lw=1, label="toward its inside")
        a2.plot(v, col(rows, "yaw_deg"), "o-", color="tab:green")
    else:
        colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(angles)))
        for a, c in zip(angles, colours):
            rs = [r for r in rows if r.get("angle_deg", 90.0) == a]
            v = col(rs, "speed_m_s")
            a1.plot(v, col(rs, "cwc_gust_m_s"), "o-", color=c, lw=1, ms=4, label=f"wind at {a:g} deg")
            a2.plot(v, col(rs, "yaw_deg"), "o-", color=c, lw=1, ms=4)
        worst = worst_angles(rows)
        a1.plot(col(worst, "speed_m_s"), col(worst, "cwc_gust_m_s"), "-", color="black", lw=2.5, alpha=0.5,
                label="the worst angle's (the curve)")
    crit = rows[0].get("criterion", "contact") if rows else "contact"
    a1.set_ylabel("gust peak (m/s)" if len(angles) > 1 or angles[0] != 90.0 else "gust peak across the track (m/s)")
    cant = rows[0].get("cant_rad", 0.0) if rows else 0.0
    where = (f" in a {radius:g} m curve" + (f", cant {cant:g} rad" if cant else "")) if radius else ""
    at = "" if angles == [90.0] else (f", wind at {angles[0]:g} deg" if len(angles) == 1 else "")
    a1.set_title(f"{params.name}: characteristic wind curve{where}{at} ({crit}: "
                 + ("a wheel brought onto its face" if crit == "contact" else "a wheel's added load") + ")",
                 fontsize=10)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.set_ylabel("yaw of the relative\nwind at it (deg)", fontsize=9)
    a2.set_xlabel("vehicle speed (m/s)")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)
