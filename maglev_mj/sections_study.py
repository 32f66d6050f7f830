"""``maglev sections``: how long may a stator section be? One closed-loop run of a scenario per section length.

Per length (``lsm.stator = "sections"``, ``lsm.section_length_m``; the inverters per side the
fewest the length needs unless the scenario sets them): the run's outcome (completed, trip done),
the largest pitch and roll (a section as long as an array leaves one current for its front and
rear, and the pitch the vertical loop held with id runs away), the boundary thrust ripple
(:func:`~maglev_mj.metrics.boundary_thrust_ripple`), the wayside energy (section copper, feeder,
inverter, from the supply), and the inverter rating the run needed (peak current and voltage of any
inverter, and their three-phase product).

The least damping is measured by ringdowns (:func:`maglev_mj.modes.ringdown.ringdown`): at the
line's cruise speed (``profile.v_max_m_s``, or ``speed_m_s``) on a perfect straight, the vehicle over
the sections is kicked in heave, pitch and roll, and the decay of each magnet module's response,
over the many section boundaries it crosses, is fitted (the logarithmic decrement). The period map
over sections varies with the station (the overlaps change with every millimetre, an inverter is
moved at every boundary), so its eigenvalues at one station prove nothing; the decay over many
sections is the closed loop's real damping. Columns ``least_damping_ratio`` (over the kicks and
the modules), ``least_damped_hz``, ``least_damped_kick`` and per kick ``heave_damping_ratio``,
``pitch_damping_ratio``, ``roll_damping_ratio`` (the least over the modules). ``stable``: a
completed run whose largest pitch and roll stay below :data:`STABLE_ATTITUDE_RAD`, and a positive
least damping.

Output directory: ``sections.parquet`` and ``sections.csv`` (a row per length), ``sections.png``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .atomic import atomic_directory, atomic_file
from .params import Params, ScenarioError

__all__ = ["STABLE_ATTITUDE_RAD", "parse_lengths", "length_row", "run_study", "write_study"]

#: largest |pitch| and |roll| (rad) of a run called stable: 10 mm of gap difference over the 3.9 m
#: arrays is 2.6 mrad; 20 mrad is a vehicle that has lost its attitude (its wheels touch at ~5 mrad)
STABLE_ATTITUDE_RAD = 0.02
TABLE_FILE, CSV_FILE, PLOT_FILE = "sections.parquet", "sections.csv", "sections.png"


def parse_lengths(text: str) -> list[float]:
    """``A:B:STEP`` (m) -> the lengths A, A + STEP, ... up to B (inclusive to 1e-9); ScenarioError if malformed."""
    try:
        a, b, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise ScenarioError(f"--lengths {text}: expected A:B:STEP in metres, e.g. 1.0:4.0:0.5") from None
    if not (a > 0 and b >= a and step > 0):
        raise ScenarioError(f"--lengths {text}: need 0 < A <= B and STEP > 0")
    n = int(math.floor((b - a) / step + 1e-9)) + 1
    if n > 200:
        raise ScenarioError(f"--lengths {text}: {n} lengths; at most 200")
    return [round(a + i * step, 9) for i in range(n)]


def length_row(params: Params, length_m: float, *, speed_m_s: float | None = None,
               ringdown_s: tuple[float, float] = (3.0, 3.0), kicks: Sequence[str] = ("heave", "pitch", "roll")) -> dict:
    """Run ``params`` over sections of ``length_m`` and summarise it (module docstring); the ringdowns at
    ``speed_m_s`` (default the profile's v max), ``ringdown_s`` = (settle, ring) seconds, of ``kicks``."""
    from .guideway.stator import inverters_per_side
    from .modes.ringdown import ringdown
    from .sim import run_scenario

    p = params.replace({"lsm.stator": "sections", "lsm.section_length_m": float(length_m)})
    res = run_scenario(p)
    v = float(speed_m_s if speed_m_s is not None else p.profile.v_max_m_s)
    try:
        rd = ringdown(p, speed_m_s=v, settle_s=ringdown_s[0], ring_s=ringdown_s[1], kicks=tuple(kicks))
        rd_error = ""
    except RuntimeError as exc:  # the ringdown's run stopped (diverged, off the guideway): no damping
        rd, rd_error = {"kicks": {}, "least": (math.nan, math.nan, "", -1)}, str(exc)
    zeta, f_hz, kick, _ = rd["least"]
    per_kick = {k: min((f.damping_ratio for f in fits if f.damping_ratio == f.damping_ratio), default=math.nan)
                for k, fits in rd["kicks"].items()}
    s, ch = res.summary, res.channels
    sec = s.get("sections") or {}
    rip, e = sec.get("ripple") or {}, sec.get("energy_kwh") or {}
    pitch = np.abs(np.asarray(ch.get("pitch_rad", [np.nan]), float))
    roll = np.abs(np.asarray(ch.get("roll_rad", [np.nan]), float))
    i_pk = float(np.nanmax(ch["current_pu"])) * p.lsm.i_ref_a if len(ch.get("current_pu", [])) else math.nan
    v_pk = float(np.nanmax(ch["voltage_v"])) if len(ch.get("voltage_v", [])) else math.nan
    max_pitch, max_roll = float(np.nanmax(pitch)), float(np.nanmax(roll))
    done = bool(s.get("completed"))
    return {"section_length_m": float(length_m), "inverters_per_side": inverters_per_side(p),
            "completed": done, "trip_completed": bool(s.get("trip_completed")), "reason": s.get("reason") or "",
            "stable": done and max_pitch < STABLE_ATTITUDE_RAD and max_roll < STABLE_ATTITUDE_RAD and zeta > 0,
            "max_abs_pitch_rad": max_pitch, "max_abs_roll_rad": max_roll,
            "ringdown_speed_m_s": v, "least_damping_ratio": zeta, "least_damped_hz": f_hz,
            "least_damped_kick": kick, "ringdown_error": rd_error,
            **{f"{k}_damping_ratio": per_kick.get(k, math.nan) for k in ("heave", "pitch", "roll")},
            "crossings": int(rip.get("crossings", 0)), "boundary_ripple_rms_n": rip.get("boundary_rms_n", math.nan),
            "boundary_ripple_peak_n": rip.get("boundary_peak_n", math.nan),
            "background_ripple_rms_n": rip.get("background_rms_n", math.nan),
            "thrust_rms_n": rip.get("thrust_rms_n", math.nan),
            "section_copper_kwh": e.get("section_copper", math.nan), "feeder_kwh": e.get("feeder", math.nan),
            "inverter_loss_kwh": e.get("inverter", math.nan), "supply_kwh": e.get("supply", math.nan),
            "regenerated_kwh": e.get("regenerated", math.nan),
            "inverter_peak_current_a": i_pk, "inverter_peak_voltage_v": v_pk,
            "inverter_rating_kva": 1.5 * i_pk * v_pk / 1e3, "dc_link_v": sec.get("dc_link_v", math.nan)}


def run_study(params: Params, lengths: Sequence[float], *, progress: Callable[[dict], None] | None = None,
              speed_m_s: float | None = None, ringdown_s: tuple[float, float] = (3.0, 3.0),
              kicks: Sequence[str] = ("heave", "pitch", "roll")) -> list[dict]:
    """:func:`length_row` for each of ``lengths`` in turn (``progress`` called with each row)."""
    rows = []
    for length in lengths:
        row = length_row(params, length, speed_m_s=speed_m_s, ringdown_s=ringdown_s, kicks=kicks)
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def _figure(rows: Sequence[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["section_length_m"] for r in rows])
    col = lambda k: np.array([r[k] for r in rows], float)  # noqa: E731
    fig, ax = plt.subplots(2, 3, figsize=(14, 7), sharex=True)
    a = ax[0, 0]
    a.plot(x, col("boundary_ripple_rms_n"), "o-", label="at boundaries, r.m.s.")
    a.plot(x, col("boundary_ripple_peak_n"), "s--", label="at boundaries, peak")
    a.plot(x, col("background_ripple_rms_n"), "^:", label="elsewhere, r.m.s.")
    a.set_ylabel("thrust ripple (N)")
    a.legend(fontsize=8)
    a = ax[0, 1]
    for k, lab in (("section_copper_kwh", "section copper"), ("feeder_kwh", "feeder"),
                   ("inverter_loss_kwh", "inverter")):
        a.plot(x, col(k), "o-", label=lab)
    a.set_ylabel("energy (kWh)")
    a.legend(fontsize=8)
    a = ax[0, 2]
    a.plot(x, col("inverter_rating_kva"), "o-")
    a.set_ylabel("inverter rating needed (kVA)")
    a = ax[1, 0]
    stable = np.array([r["stable"] for r in rows])
    for k, mk, name in (("max_abs_pitch_rad", "o", "pitch"), ("max_abs_roll_rad", "s", "roll")):
        a.semilogy(x, col(k), "k-", lw=0.8)
        a.semilogy(x[stable], col(k)[stable], "g" + mk, label=f"{name}, stable")
        a.semilogy(x[~stable], col(k)[~stable], "r" + mk, mfc="none", label=f"{name}, not stable")
    a.axhline(STABLE_ATTITUDE_RAD, color="r", lw=0.6, ls="--",
              label=f"stable: both below {STABLE_ATTITUDE_RAD * 1e3:g} mrad")
    a.set_ylabel("largest |pitch|, |roll| over the trip (rad)")
    a.set_xlabel("section length (m)")
    a.legend(fontsize=8)
    a = ax[1, 1]
    a.plot(x, col("least_damping_ratio"), "ko-", lw=1.5, label="least (ringdowns)")
    for k, mk in (("heave", "^"), ("pitch", "s"), ("roll", "v")):
        a.plot(x, col(f"{k}_damping_ratio"), mk + ":", label=f"{k} kick")
    a.axhline(0.0, color="r", lw=0.8, label="no damping")
    speed = rows[0]["ringdown_speed_m_s"] if rows else math.nan
    a.set_ylabel(f"damping ratio at {speed:g} m/s")
    a.set_xlabel("section length (m)")
    a.legend(fontsize=8)
    a = ax[1, 2]
    a.plot(x, col("least_damped_hz"), "ko-")
    a.set_ylabel("least damped motion's frequency (Hz)")
    a.set_xlabel("section length (m)")
    fig.suptitle("Stator section length study")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_study(rows: Sequence[dict], out: str | Path, *, force: bool = False) -> Path:
    """The output directory ``out`` (module docstring), atomically."""
    import pyarrow as pa
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    out = Path(out)
    table = pa.Table.from_pylist([dict(r) for r in rows])
    with atomic_directory(out, kind="sections", force=force) as tmp:
        for name, write in ((TABLE_FILE, lambda p: pq.write_table(table, p)),
                            (CSV_FILE, lambda p: pcsv.write_csv(table, p))):
            with atomic_file(tmp / name) as f:
                write(str(f))
        _figure(rows, tmp / PLOT_FILE)
    return out
