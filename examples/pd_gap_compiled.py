"""The PD gap controller of ``examples/pd_gap_controller.py``, compiled: its period runs inside the compiled loop.

    maglev run scenarios/baseline.toml --controller examples/pd_gap_compiled.py:PDGapCompiled

The same arithmetic as :class:`PDGapController` (PI speed on an observer, a PD with a slow integral on
each drive's sensed gap plus the mass preset, a dq current loop per drive), written as one
``numba.cfunc`` step over the documented arrays (``maglev_mj.control.compiled``;
docs/guide/compiled_controllers.md): the readings as the compiled loop holds them in, the command array
out. Its state vector is laid out below (:data:`H`, :data:`D`); ``initial_state`` fills it from a
:class:`PDGapController` of the same parameters, so both share every design number. Run by the compiled
engine it gives its Python twin's result bit for bit (tests/test_compiled_controllers.py), at about the
built-in controller's speed (benchmarks/compiled_controller.py).
"""

from __future__ import annotations

import cmath
import importlib.util
import math
import sys
from pathlib import Path

import numba
import numpy as np

from maglev_mj.bundles import index_map
from maglev_mj.control.compiled import UR, CompiledController, compiled_step
from maglev_mj.control.loops import current_update, limit_currents
from maglev_mj.magnetics import WAVENUMBER_PER_M
from maglev_mj.sensing.estimator import estimator_update

try:  # the Python twin, beside this file (loaded as a file by --controller, imported as a module by tests)
    from pd_gap_controller import PDGapController
except ImportError:
    _spec = importlib.util.spec_from_file_location("pd_gap_controller", Path(__file__).with_name("pd_gap_controller.py"))
    _twin = importlib.util.module_from_spec(_spec)
    sys.modules["pd_gap_controller"] = _twin
    _spec.loader.exec_module(_twin)
    PDGapController = _twin.PDGapController

#: the scalars at the head of the state vector: design constants, the force laws' constants (EQ1, EQ2,
#: EQ4, EQ5, EQ8 as ``ForceLaws`` holds them), then the memory (engaged, g_start, the model acceleration)
H = index_map("PDHeader", (
    "T", "gap_sum", "i_ref", "mass", "weight", "g_fly", "kv", "kx", "v_engage", "wf2", "zwf", "v_fac_re", "v_fac_im",
    "i_fac_re", "i_fac_im", "v_fac_abs", "release", "ramp", "limit", "a1", "a2", "a3sq", "k2", "b1sq", "b2sq", "b3",
    "th0", "th2", "thg", "lp0", "lp2", "lpg", "la0", "la2", "lag", "engaged", "g_start", "accel"))
EST_CONFIG, EST_STATE = len(H), len(H) + 8  # the position observer's config (8) and state (6)
PER_DRIVE = len(H) + 14  # then one row of n_drives per D field, then the drive of each segment (n_seg)
#: the per-drive rows: share, the gap loop's gains and memory, the current loop's gains and memory
D = index_map("PDPerDrive", ("share", "kp", "kd", "ki", "gap_f", "rate_f", "integral", "c_kp", "c_ki", "c_l", "c_r",
                             "c_dt", "c_predict", "c_int_re", "c_int_im", "c_vlast_re", "c_vlast_im"))


@numba.njit(inline="always")
def _even(c0, c2, cg, g3):
    """``ForceLaws._even`` at zero lateral offset (the same operations, so the same bits)."""
    return (c0 + c2 * 0.0 * 0.0) * math.exp(cg * g3)


@numba.njit(inline="always")
def _eds_lift(s, g, v):
    amp = s[H.a1] * math.exp(-s[H.k2] * g) - s[H.a2]
    v2 = v * v
    return (0.0 if 0.0 > amp else amp) * v2 / (v2 + s[H.a3sq])


@numba.njit(inline="always")
def _eds_drag(s, g, v):
    amp = s[H.b1sq] * math.exp(-s[H.k2] * g) - s[H.b2sq]
    av = abs(v)
    return (0.0 if 0.0 > amp else amp) * s[H.b3] * av / (av * av + s[H.b3] * s[H.b3])


@numba.njit(inline="always")
def _passive_lift(s, g, v):
    return _eds_lift(s, g, v) + _even(s[H.lp0], s[H.lp2], s[H.lpg], s[H.gap_sum] - g)


@compiled_step
def pd_gap_step(rd, gaps, lateral, currents, s, command):
    """One period of :class:`PDGapController`'s ``step`` on the arrays (``maglev_mj.control.compiled``)."""
    nd, n_seg = command.shape[1], gaps.shape[0]
    T, g_sum, i_ref = s[H.T], s[H.gap_sum], s[H.i_ref]
    row = PER_DRIVE
    x, v = estimator_update(s[EST_STATE:EST_STATE + 6], s[EST_CONFIG:EST_CONFIG + 8], rd[UR.position_m],
                            rd[UR.position_mark_m], s[H.accel])
    total = 0.0
    for j in range(n_seg):
        total += gaps[j]
    g_mean, speed = total / n_seg, abs(v)
    engaged = s[H.engaged] > 0.5
    if not engaged and speed >= s[H.v_engage]:
        engaged, s[H.g_start] = True, g_mean + 0.001
        for k in range(nd):
            s[row + D.integral * nd + k] = 0.0
    elif engaged and speed < s[H.v_engage] - s[H.release]:
        engaged = False
    s[H.engaged] = 1.0 if engaged else 0.0
    ramp = (speed - s[H.v_engage]) / s[H.ramp]
    ramp = 0.0 if 0.0 > ramp else ramp  # Python's max(ramp, 0.0), then min(., 1.0)
    ramp = 1.0 if 1.0 < ramp else ramp
    g_ref = s[H.g_start] + (s[H.g_fly] - s[H.g_start]) * ramp
    preset = s[H.weight] - _passive_lift(s, g_ref, speed) if engaged else 0.0
    drag = math.copysign(_eds_drag(s, g_mean, v), v)
    force = s[H.mass] * (rd[UR.accel_ref_m_s2] + s[H.kv] * (rd[UR.speed_ref_m_s] - v)
                         + s[H.kx] * (rd[UR.pos_ref_m] - x)) + drag
    th_pu = _even(s[H.th0], s[H.th2], s[H.thg], g_sum - g_mean)
    theta, omega = WAVENUMBER_PER_M * x, WAVENUMBER_PER_M * v
    v_fac, i_fac = complex(s[H.v_fac_re], s[H.v_fac_im]), complex(s[H.i_fac_re], s[H.i_fac_im])
    to_rotor = cmath.exp(-1j * theta) / i_fac
    to_pole = cmath.exp(1j * (theta + 1.5 * omega * T)) / v_fac
    v_cap = rd[UR.dc_link_v] / math.sqrt(3.0) * s[H.v_fac_abs]
    iq_applied = 0.0
    dos = s[row + len(D) * nd:]
    for k in range(nd):
        p = row + k
        sh = s[p + D.share * nd]
        total, count = 0.0, 0
        for j in range(n_seg):  # sensed gap of the drive's segments (in segment order, as the twin sums them)
            if dos[j] == k:
                total += gaps[j]
                count += 1
        gap = total / count
        s[p + D.rate_f * nd] += T * (s[H.wf2] * (gap - s[p + D.gap_f * nd]) - s[H.zwf] * s[p + D.rate_f * nd])
        s[p + D.gap_f * nd] += T * s[p + D.rate_f * nd]
        s[p + D.integral * nd] += T * (g_ref - gap) if engaged else 0.0
        lift_n = (sh * preset + s[p + D.kp * nd] * (g_ref - gap) + s[p + D.ki * nd] * s[p + D.integral * nd]
                  - s[p + D.kd * nd] * s[p + D.rate_f * nd]) if engaged else 0.0
        i_d, i_q = limit_currents(lift_n / (_even(s[H.la0], s[H.la2], s[H.lag], g_sum - gap) * sh), force / th_pu,
                                  s[H.limit])
        iq_applied += i_q * sh
        psi = _even(s[H.th0], s[H.th2], s[H.thg], g_sum - gap) * sh / (1.5 * WAVENUMBER_PER_M * i_ref)
        v_last = complex(s[p + D.c_vlast_re * nd], s[p + D.c_vlast_im * nd])
        v_dq, integral, _ = current_update(
            s[p + D.c_kp * nd], s[p + D.c_ki * nd], s[p + D.c_l * nd], s[p + D.c_r * nd], s[p + D.c_dt * nd],
            s[p + D.c_predict * nd], complex(s[p + D.c_int_re * nd], s[p + D.c_int_im * nd]), v_last,
            complex(i_d, i_q) * i_ref, currents[k] * to_rotor, omega, psi, v_cap * sh)
        s[p + D.c_int_re * nd], s[p + D.c_int_im * nd] = integral.real, integral.imag
        s[p + D.c_vlast_re * nd], s[p + D.c_vlast_im * nd] = v_dq.real, v_dq.imag
        command[0, k], command[1, k] = cmath.polar(v_dq * to_pole)
    s[H.accel] = (iq_applied * th_pu - drag) / s[H.mass]


class PDGapCompiled(CompiledController):
    """:class:`PDGapController`, its period compiled; ``PDGapCompiled(params)``."""

    kernel = pd_gap_step

    def initial_state(self, params) -> np.ndarray:
        c = PDGapController(params)  # its design numbers, one source for both
        laws, nd = c.laws, len(c.cur)
        head = dict(T=c.T, gap_sum=c.gap_sum, i_ref=c.i_ref, mass=c.mass, weight=c.weight, g_fly=c.g_fly, kv=c.kv,
                    kx=c.kx, v_engage=c.v_engage, wf2=c.wf2, zwf=c.zwf, v_fac_re=complex(c.v_fac).real,
                    v_fac_im=complex(c.v_fac).imag, i_fac_re=complex(c.i_fac).real, i_fac_im=complex(c.i_fac).imag,
                    v_fac_abs=abs(c.v_fac), release=c.RELEASE_M_S, ramp=c.RAMP_M_S, limit=c.LIMIT_PU,
                    engaged=float(c.engaged), g_start=c.g_start, accel=c.accel,
                    **{name: getattr(laws, "_" + name) for name in (
                        "a1", "a2", "a3sq", "k2", "b1sq", "b2sq", "b3", "th0", "th2", "thg", "lp0", "lp2", "lpg",
                        "la0", "la2", "lag")})
        rows = dict(share=c.share, kp=c.kp, kd=c.kd, ki=c.ki, gap_f=c.gap_f, rate_f=c.rate_f, integral=c.integral,
                    c_kp=[lp.kp for lp in c.cur], c_ki=[lp.ki for lp in c.cur], c_l=[lp.l for lp in c.cur],
                    c_r=[lp.r for lp in c.cur], c_dt=[lp.dt for lp in c.cur], c_predict=[lp.predict for lp in c.cur],
                    c_int_re=[lp.integral.real for lp in c.cur], c_int_im=[lp.integral.imag for lp in c.cur],
                    c_vlast_re=[lp.v_last.real for lp in c.cur], c_vlast_im=[lp.v_last.imag for lp in c.cur])
        dos = np.zeros(sum(len(segs) for segs in c.segments))
        for k, segs in enumerate(c.segments):
            dos[segs] = k
        return np.concatenate([[head[name] for name in H._fields], c.est.config, c.est.state,
                               np.array([rows[name] for name in D._fields], float).reshape(-1), dos])
