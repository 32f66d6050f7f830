"""What the reconstructed laws and the geometry predict, and signal helpers: passive lift and
its lift-off speed, the wheel frequencies, the guidance limits in the flat turn, the energy
accounts of a trip. Functions of parameters and channels; no simulation."""

from __future__ import annotations

import math

import numpy as np

from ..metrics import energy_in_j, integral, mechanical_energy_change_j
from .core import G
from .core import laws as force_laws

def passive_liftoff_speed_m_s(params) -> float | None:
    """Speed at which EDS lift + Lp at the shimmed rest gap equal the weight (the laws alone)."""
    laws = force_laws()
    g1 = params.magnets.lev_gap_rest_m + params.wheels.shim_m
    g3 = params.magnets.gap_sum_m - g1
    w = params.vehicle.mass_kg * G
    if laws.eds_lift_n(g1, 1.0e4) + laws.lift_lsm_passive_n(g3, 0.0) < w:
        return None
    lo, hi = 0.0, 1.0e4
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if laws.eds_lift_n(g1, mid) + laws.lift_lsm_passive_n(g3, 0.0) < w:
            lo = mid
        else:
            hi = mid
    return hi


def passive_lift_n(params, lev_gap_m, speed_m_s):
    """EDS lift + Lp (N, up) at levitation gap(s) ``lev_gap_m`` and speed, d = 0, no current."""
    laws = force_laws()
    g1 = np.asarray(lev_gap_m, float)
    return laws.eds_lift_n(g1, speed_m_s) + laws.lift_lsm_passive_n(params.magnets.gap_sum_m - g1, 0.0)


def dominant_hz(x: np.ndarray, fs: float, lo: float, hi: float) -> float:
    x = np.asarray(x, float) - np.mean(x)
    n_fft = 1 << max(13, int(math.ceil(math.log2(len(x)))) + 3)
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n_fft))
    f = np.fft.rfftfreq(n_fft, 1.0 / fs)
    band = (f >= lo) & (f <= hi)
    return float(f[band][np.argmax(spec[band])])


def accel(t: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.gradient(np.gradient(np.asarray(z, float), t), t)


def highpass(x: np.ndarray, fs: float, f_hz: float) -> np.ndarray:
    from scipy import signal

    sos = signal.butter(4, f_hz, "highpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, float))


def wheel_frequencies_hz(params) -> dict[str, float]:
    """Natural and damped heave frequencies (Hz) of the vehicle on its four start-off wheels.

    ``whole``: the whole mass on the wheels; ``primary``: the primary alone (the secondary's
    1.2 Hz suspension isolates it at the wheel frequency). Damping as in
    :class:`maglev_mj.plant.Plant` (ratio ``wheels.damping_ratio`` on a quarter of the vehicle mass).
    """
    w = params.wheels
    k = 4.0 * w.start_off_stiffness_n_m
    c = 4.0 * 2.0 * w.damping_ratio * math.sqrt(w.start_off_stiffness_n_m * params.vehicle.mass_kg / 4.0)
    out = {}
    for name, m in (("whole", params.vehicle.mass_kg), ("primary", params.vehicle.primary_mass_kg)):
        fn = math.sqrt(k / m) / (2 * math.pi)
        zeta = c / (2.0 * math.sqrt(k * m))
        out[f"{name}_fn"] = fn
        out[f"{name}_zeta"] = zeta
        out[f"{name}_fd"] = fn * math.sqrt(max(1.0 - zeta * zeta, 0.0))
    return out


def step_time(t: np.ndarray, x: np.ndarray, start: int, lo: float, hi: float) -> float | None:
    """Time from the first crossing of ``lo`` to the first of ``hi`` after ``start`` (either direction)."""
    y = x[start:]
    up = hi > lo
    i_lo = np.flatnonzero(y >= lo if up else y <= lo)
    i_hi = np.flatnonzero(y >= hi if up else y <= hi)
    if not i_lo.size or not i_hi.size:
        return None
    return float(t[start + i_hi[0]] - t[start + i_lo[0]])


def guidance_limits(params, lsm_gap_m: float, lateral_travel_m: float | None = None) -> dict[str, float]:
    """What the reconstructed passive guidance (EQ6) can do in the 50 m flat turn.

    Returns the centripetal force at v_max, the largest passive guidance |Gp| (at d* where it
    peaks) and |Gp| at the guidance-wheel travel, the speeds at which each equals the
    centripetal need, the stiffness at d = 0, the sagitta of the guidance wheels relative to
    the magnet segments, the travel left, and the onset speeds it predicts: static
    (``v_static``) and for a curvature step (no transition: a step response peaks at twice
    the static offset, ``v_step``).
    """
    from ..model import Layout

    laws = force_laws()
    c = laws.coefficients
    m = params.vehicle.mass_kg
    r = params.track.arc_radius_m
    travel = params.wheels.guidance_travel_m if lateral_travel_m is None else lateral_travel_m
    g3 = lsm_gap_m
    d_star = math.sqrt(-c.bp1_kn_mm / (3.0 * c.bp3_kn_mm3)) / 1e3  # m
    gp_max = abs(float(laws.guidance_passive_n(g3, d_star)))
    gp_travel = abs(float(laws.guidance_passive_n(g3, travel)))
    k0 = abs(float(laws.lateral_gradients_n_m(g3, 0.0)[3]))
    lay = Layout.from_params(params)
    x_w = lay.wheel_x_m
    x_s = max(abs(x) for x in lay.segment_x_m)
    sag = (x_w ** 2 - x_s ** 2) / (2.0 * r)
    margin = travel - sag
    v_max = params.profile.v_max_m_s
    out = dict(centripetal_n=m * v_max ** 2 / r, gp_max_n=gp_max, d_star_m=d_star, gp_travel_n=gp_travel,
               v_hold_max=math.sqrt(gp_max * r / m), v_hold_travel=math.sqrt(gp_travel * r / m), k0_n_m=k0,
               sagitta_m=sag, margin_m=margin, lsm_gap_m=g3)
    out["v_static"] = math.sqrt(max(margin, 0.0) * k0 * r / m)
    out["v_step"] = out["v_static"] / math.sqrt(2.0)
    return out


def wheel_x(params) -> float:
    return params.wheels.wheelbase_m / 2.0


def energy_balance(run) -> dict[str, float]:
    """Electrical and mechanical energy accounts of a trip (J), from the simulation and its channels."""
    from ..model import suspension_constants

    p, ch, e = run.params, run.channels, run.energy
    t = np.asarray(ch["time_s"])
    v = np.asarray(ch["speed_m_s"])
    out = dict(e_in=e["energy_in_j"], e_cu=e["copper_loss_j"], e_ag=e["airgap_j"], e_st=e["stored_j"])
    out["e_in_channels"] = energy_in_j(ch)
    out["w_thrust"] = integral(t, np.asarray(ch["thrust_n"]) * v)
    out["w_drag"] = integral(t, np.asarray(ch["drag_n"]) * np.abs(v))
    mech = mechanical_energy_change_j(p, ch)
    out["d_ke"], out["d_pe"] = mech["kinetic"], mech["potential"]
    # secondary suspension: relative motion in the primary frame from the recorded poses
    rp = quat_mat(*(np.asarray(ch[f"primary_q{c}"]) for c in "wxyz"))
    rs = quat_mat(*(np.asarray(ch[f"secondary_q{c}"]) for c in "wxyz"))
    dpos = np.stack([np.asarray(ch[f"secondary_{c}_m"]) - np.asarray(ch[f"primary_{c}_m"]) for c in "xyz"], -1)
    rel = np.einsum("nji,nj->ni", rp, dpos)
    rrel = np.einsum("nji,njk->nik", rp, rs)
    roll = np.arctan2(rrel[:, 2, 1], rrel[:, 2, 2])
    pitch = np.arcsin(np.clip(-rrel[:, 2, 0], -1.0, 1.0))
    sc = suspension_constants(p)
    susp = {}
    for joint, q in (("susp_vertical", rel[:, 2]), ("susp_lateral", rel[:, 1]), ("susp_roll", roll),
                     ("susp_pitch", pitch)):
        susp[joint] = sc[joint][1] * integral(t, np.gradient(q, t) ** 2)
    out["e_susp"] = float(sum(susp.values()))
    out.update({f"e_{k}": v_ for k, v_ in susp.items()})
    out["residual"] = out["w_thrust"] - out["w_drag"] - out["d_ke"] - out["d_pe"] - out["e_susp"]
    return out


def quat_mat(w, x, y, z) -> np.ndarray:
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)
