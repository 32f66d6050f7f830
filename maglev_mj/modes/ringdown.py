"""Ringdowns: the least damping of the closed loop measured in the nonlinear time domain, sections included.

Why not the eigenvalues. :func:`~maglev_mj.modes.linearise.linearise` differentiates one PWM
period at a trim; with guideway-fixed stator sections (``lsm.stator = "sections"``) the period map
is not the same from one period to the next: the overlaps of the segments with the sections change
with every millimetre of travel, the switchgear moves an inverter to a new section at every
boundary. A Jacobian at one station (a frozen-time linearisation) is no proof of stability for such
a map. What is is the decay of a disturbance over many sections: its asymptotic rate is the largest
Floquet exponent of the (space-periodic) loop. So the sections study measures it.

The experiment (:func:`ringdown`). The scenario on a perfect straight with noise-free sensors and no
faults (:func:`~maglev_mj.modes.trim.trim_params`), a constant-speed reference from t = 0 and the
vehicle started at that speed (:func:`~maglev_mj.modes.trim._start_at_speed`), the compiled loop as
it runs (the 18 mm position marks included: only the noise is off). It runs ``settle_s`` (3 s: the
start's transients are gone by 2.75 s on the baseline); then the primary's free joint is kicked -- its
vertical velocity by :data:`KICKS` ``heave`` (m/s), or its roll or pitch rate (rad/s), about the
vehicle's centre of mass (:func:`_kick`) -- and it runs ``ring_s`` more. The same run without the kick is the datum:
both are deterministic and identical to the last bit up to the kick, so the difference of their
levitation gaps is the response to the kick alone (the boundaries' own periodic forcing cancels).
Per magnet module the gap differences of its segments are fitted by a plane (heave, and the slopes
along and across: pitch and roll, rad), and each kick's own coordinate of each module is fitted by
:func:`decay_fit` from :data:`SKIP_S` after the kick on: the matrix pencil method
(:func:`pencil_poles`) decomposes the response into damped oscillations, and of those with at least
:data:`DOMINANT` of the largest one's amplitude the least damped is the kick's. Below that the
difference holds quasi-periodic pieces of near-zero damping that are no mode: now and then the kicked
run and its datum count a mark, and so switch a section, a PWM period apart (the kick moves the vehicle
along by up to a millimetre; at 10 m/s a period is 2 mm of travel), each a short burst; and the speed
loop's limit cycle on the marks, whose phase the kick shifts and which never returns to the datum's
(a limit cycle's phase is neutral). The method cannot tell a lightly damped mode of small amplitude
from those: its verdict is on the motions that dominate the response.

Trust: on the vehicle-following drives the ringdown is checked against ``maglev modes``' eigenvalue
of the same mode (tests/test_sections.py; docs/guide/sections.md gives the numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import Params
from ..sim import Simulation
from .trim import _start_at_speed, trim_overrides, trim_params

__all__ = ["KICKS", "SKIP_S", "DOMINANT", "DecayFit", "decay_fit", "pencil_poles", "ringdown", "module_planes"]

#: the kicks: (the primary free joint's velocity index, its increment): 80 mm/s of heave, 40 mrad/s of roll and
#: pitch -- about 0.25 mm and 0.2-0.3 mrad at the gaps, linear (the force laws' decay length is ~5 mm). Not
#: smaller: the bursts where the kicked run switches a section a period from its datum (module docstring) are
#: of a fixed size, the response grows with the kick; at a quarter of these, 1.5 m sections showed a burst-fed
#: 5.5 Hz pitch piece of "damping" 0.05 above :data:`DOMINANT`, at these the secondary's sway (0.19) as the
#: vehicle-following drives do
KICKS = {"heave": (2, 0.08), "roll": (3, 0.04), "pitch": (4, 0.04)}
#: the ringdown's first 0.25 s are not fitted: the kick's impact on the magnet modules' own heave, pitch and
#: roll (4-5 Hz at damping 0.7-0.8 over the vehicle-following drives: e^-4.7 by then) would mix with the slow
#: motions; what rings on after it is the least damped motion the kick excites (a module's own, if sections
#: leave it lightly damped, included)
SKIP_S = 0.25
#: the pencil's model order (damped exponentials; complex pairs count two) and its resampling rate: 10 holds the
#: car body's and the modules' motions, the speed loop's and the bursts; 200 Hz is 40x the modules' 4-5 Hz
#: (50 Hz gives the same least damping to 3 digits on 4.5 m sections, 0.0185 at 5.57 Hz, and a matrix a
#: sixteenth the size: LAPACK's threads wait for each other on a loaded two-core host, a second per fit)
PENCIL_ORDER, PENCIL_RATE_HZ = 10, 200.0
#: a motion is judged when its amplitude is at least this fraction of the largest one's (module docstring)
DOMINANT = 0.25
_COORD = {"heave": 0, "pitch": 1, "roll": 2}


@dataclass(frozen=True)
class DecayFit:
    """A ringdown's least-damped dominant motion: ``sigma_1_s`` (its rate, < 0 decaying), ``omega_rad_s``,
    ``damping_ratio``, ``cycles`` (of it in the window fitted), ``peak`` (the largest |y| fitted, the signal's unit)."""

    sigma_1_s: float
    omega_rad_s: float
    damping_ratio: float
    cycles: float
    peak: float

    @property
    def frequency_hz(self) -> float:
        return self.omega_rad_s / (2.0 * math.pi)


def pencil_poles(t_s: np.ndarray, y: np.ndarray, *, order: int = PENCIL_ORDER, rate_hz: float = PENCIL_RATE_HZ
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The matrix pencil of ``y`` (n,) against ``t_s`` (n,): ``(s, amplitude)``, ``order`` continuous poles
    (1/s, complex) and each one's amplitude (``y``'s unit) of the sum of damped exponentials that fits ``y``
    resampled at ``rate_hz`` (Hua & Sarkar, IEEE Trans. ASSP 38(5), 1990: the Hankel matrix of the samples,
    its ``order`` leading right singular vectors, the eigenvalues of their shifted pencil)."""
    t0 = float(t_s[0])
    n = int((float(t_s[-1]) - t0) * rate_hz)
    yy = np.interp(t0 + np.arange(n) / rate_hz, t_s, y)
    rows = np.lib.stride_tricks.sliding_window_view(yy, n // 3 + 1)
    # the leading right singular vectors, as eigenvectors of the Gram matrix (the same subspace, at a tenth of
    # LAPACK's SVD time)
    vt = np.linalg.eigh(rows.T @ rows)[1][:, ::-1][:, :order]
    z = np.linalg.eigvals(np.linalg.pinv(vt[:-1]) @ vt[1:])
    amp = np.linalg.lstsq(z[None, :] ** np.arange(n)[:, None], yy.astype(complex), rcond=None)[0]
    return np.log(z.astype(complex)) * rate_hz, np.abs(amp)


def decay_fit(t_s: np.ndarray, y: np.ndarray, *, skip_s: float = 0.0, dominant: float = DOMINANT) -> DecayFit:
    """The least-damped dominant motion of ``y`` (n,) against ``t_s`` (n,) from ``skip_s`` after ``t_s[0]`` on:
    of the oscillating poles of :func:`pencil_poles` (above 0.3 Hz) whose amplitude is at least ``dominant`` of
    the largest, the one of least damping ratio (nan if there is none)."""
    t_s, y = np.asarray(t_s, float), np.asarray(y, float)
    late = t_s >= t_s[0] + skip_s if t_s.size else np.zeros(0, bool)
    t, y = t_s[late], y[late]
    peak = float(np.abs(y).max()) if y.size else 0.0
    if peak == 0.0 or t.size < 2 or (t[-1] - t[0]) * PENCIL_RATE_HZ < 3 * PENCIL_ORDER:
        return DecayFit(math.nan, math.nan, math.nan, 0.0, peak)
    s, amp = pencil_poles(t, y)
    osc = s.imag > 2 * math.pi * 0.3
    if not osc.any():
        return DecayFit(math.nan, math.nan, math.nan, 0.0, peak)
    s, amp = s[osc], amp[osc]
    big = amp >= dominant * amp.max()
    zeta = -s.real / np.abs(s)
    k = int(np.flatnonzero(big)[np.argmin(zeta[big])])
    return DecayFit(float(s[k].real), float(s[k].imag), float(zeta[k]), float(s[k].imag * (t[-1] - t[0]) / (2 * math.pi)),
                    peak)


def module_planes(sim: Simulation, gaps_m: np.ndarray) -> np.ndarray:
    """(n, n_modules, 3): per magnet module the plane through its segments' gaps (n, n_seg): mean gap (m),
    the slope along (pitch, rad) and across (roll, rad)."""
    lay = sim.layout
    mos = lay.module_of_segment if lay.module_of_segment is not None else np.zeros(lay.n_segments, int)
    xy = lay.segment_module_xy_m if lay.segment_module_xy_m is not None else lay.segment_xy_m
    out = np.empty((gaps_m.shape[0], int(mos.max()) + 1, 3))
    for m in range(out.shape[1]):
        sel = np.flatnonzero(mos == m)
        fit = np.linalg.pinv(np.column_stack([np.ones(sel.size), xy[sel]]))
        out[:, m, :] = gaps_m[:, sel] @ fit.T
    return out


def _gaps(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    ch = sim.channels()
    names = [f"lev_gap_m/{s}" for s in sim.layout.segment_names]
    return ch["time_s"], np.column_stack([ch[n] for n in names])


def _run(params: Params, model, speed_m_s: float, n_settle: int, n_ring: int, kick: str | None) -> Simulation:
    sim = Simulation(params, model=model)
    _start_at_speed(sim, speed_m_s, 0.0, sim.controller.profile.start_station_m)
    for n, k in ((n_settle, kick), (n_ring, None)):
        done, reason = sim.advance(n)
        if reason is not None:
            raise RuntimeError(f"ringdown at {speed_m_s:g} m/s: {reason}")
        if k is not None:
            _kick(sim, k)
    return sim


def _kick(sim: Simulation, kick: str) -> None:
    """Add :data:`KICKS` ``kick`` to the primary's free-joint velocity. A roll or pitch rate turns the vehicle
    about its centre of mass, not the primary's frame origin (the linear velocity corrected by ``-w x r``): a
    pitch rate about the primary's origin would push the car body above it forward (40 mm/s per metre of height
    at 40 mrad/s), and the speed loop's limit cycle on the 18 mm marks, shifted in phase, never returns to the
    datum's (a limit cycle's phase is neutral)."""
    idx, dv = KICKS[kick]
    d = sim.data
    d.qvel[idx] += dv
    if idx >= 3:
        body = sim.plant.body_id
        w_world = d.xmat[body].reshape(3, 3) @ (dv * np.eye(3)[idx - 3])
        d.qvel[0:3] -= np.cross(w_world, d.subtree_com[body] - d.xpos[body])


def ringdown(scenario: str | Path | Params, *, speed_m_s: float, overrides: dict | None = None, settle_s: float = 3.0,
             ring_s: float = 3.0, kicks=tuple(KICKS)) -> dict:
    """The ringdowns of ``scenario`` at ``speed_m_s`` (module docstring).

    Returns ``{"kicks": {kick: [DecayFit per module]}, "least": (damping ratio, frequency Hz, kick, module)}``:
    ``least`` the least damping over the kicks and the modules (nan if nothing could be fitted).
    """
    if isinstance(scenario, Params):
        probe = scenario.replace(dict(overrides or {}))
        params = probe.replace(trim_overrides(probe, speed_m_s=speed_m_s, max_settle_s=settle_s + ring_s))
    else:
        params = trim_params(scenario, speed_m_s=speed_m_s, max_settle_s=settle_s + ring_s, overrides=overrides)
    from ..model import build_model
    from ..track import Alignment

    model = build_model(params, alignment=Alignment.from_params(params.track))
    period = params.pwm_period_s
    n_settle, n_ring = int(round(settle_s / period)), int(round(ring_s / period))
    ref = _run(params, model, speed_m_s, n_settle, n_ring, None)
    t, g_ref = _gaps(ref)
    after = t > t[0] + (n_settle - 0.5) * period  # the samples after the kick
    planes_ref = module_planes(ref, g_ref)
    out, least = {}, (math.nan, math.nan, "", -1)
    for k in kicks:
        sim = _run(params, model, speed_m_s, n_settle, n_ring, k)
        tk, g = _gaps(sim)
        dev = module_planes(sim, g) - planes_ref
        if np.abs(dev[~after]).max() != 0.0:  # the datum: identical up to the kick
            raise RuntimeError(f"ringdown: the run differs from its datum before the {k} kick")
        fits = [decay_fit(tk[after] - tk[after][0], dev[after, m, _COORD[k]], skip_s=SKIP_S)
                for m in range(dev.shape[1])]
        out[k] = fits
        for m, f in enumerate(fits):
            if f.damping_ratio == f.damping_ratio and not (f.damping_ratio >= least[0]):
                least = (f.damping_ratio, f.frequency_hz, k, m)
    return {"kicks": out, "least": least}
