"""Item 5: Figure 6 -- missing position pulses, the faulted run against the baseline (same seed)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial

import numpy as np

from ...magnetics import WAVENUMBER_PER_M
from ...metrics import cruise_mask
from .. import figures
from ..core import Check, Item, Table
from ..runs import RunData

#: Time after a missing-pulse fault ends that its window keeps (the loops' recovery), s.
FAULT_RECOVERY_S = 0.3


def item_missing_pulses(runs: Mapping[str, RunData]) -> Item:
    nom, flt = runs["baseline"], runs["missing_pulses"]
    f = flt.params.faults
    cn, cf = nom.channels, flt.channels
    n = min(len(cn["time_s"]), len(cf["time_s"]))
    t = np.asarray(cn["time_s"])[:n]

    checks = [Check("fig6.both_complete", "both runs complete", f"baseline {nom.completed}, faulted {flt.completed} "
                    f"({flt.reason or 'ok'})", "both", nom.completed and flt.completed, kind="model"),
              Check("fig6.same_seed",
                    "same seed, same scenario but the fault", f"seed {nom.params.sim.seed} / {flt.params.sim.seed}",
                    "equal", nom.params.sim.seed == flt.params.sim.seed, kind="model")]
    period, dur = f.missing_pulse_period_s, f.missing_pulse_duration_s
    speed = np.asarray(cn["speed_m_s"])[:n]
    wins = []
    for k in range(1, int(t[-1] / period) + 1):
        tk = k * period
        during = (t >= tk) & (t < tk + dur)
        after = (t >= tk + dur) & (t < tk + dur + FAULT_RECOVERY_S)
        if during.any() and speed[during].min() > 0.5:
            wins.append((tk, during, after))
    if not wins:
        checks.append(Check("fig6.fault_windows", "fault windows while moving", "none", ">= 1", False, kind="model"))
        return Item("missing_pulses", 5, "Figure 6: missing position pulses", "Sec 3.5.1; Figure 6", [], checks)
    d_th, d_la, d_cmd, d_vest, d_err = (_diff(cf, cn, x, n) for x in ("thrust_n", "lift_lsm_active_n", "thrust_cmd_n",
                                                          "speed_est_m_s", "angle_error_rad"))
    th_n = np.asarray(cn["thrust_n"][:n])
    dur_m = np.logical_or.reduce([w_[1] for w_ in wins])
    aft_m = np.logical_or.reduce([w_[2] for w_ in wins])
    all_m = dur_m | aft_m

    rel_rms = _rms(d_th[dur_m]) / _rms(th_n[dur_m])
    la_th = _rms(d_la[dur_m]) / _rms(d_th[dur_m])
    err_expected = WAVENUMBER_PER_M * f.missing_pulse_error_m
    err_meas = float(np.abs(d_err[all_m]).max())
    rows = []
    for tk, dm, am in wins:
        wm = dm | am
        la_f = np.asarray(cf["lift_lsm_active_n"][:n])[wm]
        rows.append([f"{tk:g}", f"{speed[dm].mean():.1f}", f"{np.abs(d_err[wm]).max():.3f}",
                     f"{np.abs(th_n[dm]).mean() / 1e3:.1f}", f"{np.abs(d_th[dm]).max() / 1e3:.2f}",
                     f"{np.abs(d_th[am]).max() / 1e3:.2f}", f"{d_la[wm].min() / 1e3:+.1f} .. {d_la[wm].max() / 1e3:+.1f}",
                     f"{la_f.min() / 1e3:+.1f} .. {la_f.max() / 1e3:+.1f}"])
    checks += [
        Check("fig6.angle_error", "the fault reaches the motor angle", f"largest added angle error {err_meas:.3f} rad",
              f"k x {f.missing_pulse_error_m * 1e3:g} mm = {err_expected:.3f} rad, within x0.5 - x1.5",
              0.5 * err_expected <= err_meas <= 1.5 * err_expected, kind="model", value=err_meas),
        Check("fig6.thrust_change_small", "changes in the motor thrust are small (while the position is wrong)",
              f"r.m.s. thrust change {rel_rms:.1%} of the r.m.s. thrust (largest {np.abs(d_th[dur_m]).max() / 1e3:.1f} "
              "kN)", "r.m.s. <= 10 %", rel_rms <= 0.10, value=rel_rms,
              why=f"the velocity loop's motion observer weights each count against the thrust/mass model and "
                  f"coasts on the model through the faulted count (its speed estimate differs from the "
                  f"baseline's by up to {np.abs(d_vest[dur_m]).max():.3f} m/s, the thrust command by up to "
                  f"{np.abs(d_cmd[dur_m]).max() / 1e3:.1f} kN); the rest is the motor-angle error itself, "
                  f"{err_meas:.2f} rad: cos - 1 = {math.cos(err_meas) - 1:+.1%} of a held iq, plus sin x id "
                  "(the active-force current, up to twice iq in cruise) turned into thrust"),
        Check("fig6.normal_force_swings",
              "the normal force swings from minus to plus", f"change of La {d_la[all_m].min() / 1e3:+.1f} .. "
              f"{d_la[all_m].max() / 1e3:+.1f} kN", "both signs, each beyond 2 kN",
              d_la[all_m].min() < -2000 and d_la[all_m].max() > 2000, value=float(np.ptp(d_la[all_m]))),
        Check("fig6.normal_force_more_significant",
              "the effect on the normal force is more significant (while the position is wrong)",
              f"r.m.s. change of La {_rms(d_la[dur_m]) / 1e3:.1f} kN = {la_th:.1f} x that of the thrust", ">= 2 x",
              la_th >= 2.0, value=la_th),
        Check("fig6.recovery", f"recovery ({FAULT_RECOVERY_S * 1e3:g} ms after the error)", f"r.m.s. change of thrust "
              f"{_rms(d_th[aft_m]) / 1e3:.1f} kN (largest {np.abs(d_th[aft_m]).max() / 1e3:.1f} kN), of La "
              f"{_rms(d_la[aft_m]) / 1e3:.1f} kN", "", True, kind="info"),
    ]
    table = Table(f"Fault windows ({f.missing_pulse_error_m * 1e3:g} mm for {dur * 1e3:g} ms every {period:g} s, "
                  f"while moving; 'after' = the {FAULT_RECOVERY_S * 1e3:g} ms that follow)",
                  ["t [s]", "speed [m/s]", "max added angle error [rad]", "mean thrust [kN]",
                   "max |dThrust| during [kN]", "max |dThrust| after [kN]", "dLa range [kN]",
                   "La range, faulted [kN]"], rows)
    w = nom.params.vehicle.weight_n
    cruise = cruise_mask(cn, nom.params.profile.v_max_m_s)[:n]

    return Item("missing_pulses", 5, "Figure 6: missing position pulses", "Sec 3.5.1; Figure 6", [
        "Note that changes in the motor thrust are small for relatively large position errors. However, the effect "
        "of a position error on the normal force is more significant as the normal force could oscillate from a minus "
        "to plus value while the position j itters about zero.",
        "Figure 6. Simulation of Missing Position Location Pulses Every 2 seconds. Error Size: 20mm, offset duration: "
        "50 ms, Vmax: 10 m/s, accelmax: 1.6 m/s2, mass: 9000 kg"],
        checks, [table],
        notes=["scenarios/missing_pulses.toml against the baseline, the same seed: the differences are the fault's "
               "alone (in the 50 m curve the two runs also drift apart slightly, outside the windows). The normal "
               "force is the LSM active vertical force La (EQ5); in cruise the baseline's La is already "
               f"{np.mean(np.asarray(cn['lift_lsm_active_n'][:n])[cruise]) / 1e3:+.1f} kN ({np.mean(np.asarray(cn['lift_lsm_active_n'][:n])[cruise]) / w:+.0%} "
               "of the weight, item 3), so it is its change that swings both ways; the table shows whether the "
               "faulted La itself changes sign."],
        figures={"fig6_missing_pulses.png": partial(
            figures.missing_pulses, t=t, err_faulted=cf["angle_error_rad"][:n], err_base=cn["angle_error_rad"][:n],
            d_thrust_n=d_th, d_la_n=d_la, windows_s=[tk for tk, _, _ in wins], fault_s=dur,
            recovery_s=FAULT_RECOVERY_S)},
        metrics={"thrust_rel_rms": rel_rms, "la_over_thrust_rms": la_th, "dla_min_n": float(d_la[all_m].min()),
                 "dla_max_n": float(d_la[all_m].max()), "angle_error_rad": err_meas})



def _diff(faulted, nominal, name: str, n: int) -> np.ndarray:
    """Faulted minus nominal channel ``name`` over the first ``n`` samples."""
    return np.asarray(faulted[name][:n]) - np.asarray(nominal[name][:n])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2)))
