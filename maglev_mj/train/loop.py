"""The train's periods: every car's closed loop for one PWM period, then the couplers, compiled.

:func:`run_train_periods` runs the one-car loop :func:`maglev_mj.sim.run_periods` (inlined) for one period
of each car in turn (compiled: nothing of Python between cars or periods), then
:func:`~maglev_mj.train.coupler.coupler_forces` for the force the couplers put on the cars over the
next period. The Python reference engine does the same with each car's
:class:`~maglev_mj.engine.reference.ReferenceLoop` (:meth:`maglev_mj.train.TrainSimulation.advance`),
so the two agree bit for bit as the one-car engines do.
"""

from __future__ import annotations

import numba

from ..plant import FAIL_NONE
from ..sim import run_periods
from .coupler import coupler_forces, coupler_record

__all__ = ["run_train_periods"]

#: the one-car loop :func:`~maglev_mj.sim.run_periods` (its own Python function: what it does, this does) inlined
#: into the train's loop. Called, each call of one period per car passed every array of the car's bundles as
#: arguments (numba flattens them into scalars: a few thousand per call) and the train paid that per period and car
#: on top of the single car's period; inlined, the car's bundles stay where they are. Its body calls the period's
#: two compiled halves (:mod:`maglev_mj.engine.period`), so what compiles a second time is only the controller step.
_car_periods = numba.njit(inline="always", _nrt=False)(getattr(run_periods, "py_func", run_periods))  # no JIT: itself


@numba.njit(cache=True, _nrt=False)
def run_train_periods(cars, links, ck, k0, k1, n_recs, noise_bases, every, dt, fail):
    """Periods ``k0 .. k1 - 1`` of a train.

    ``cars``: a tuple, lead first, of each car's ``(mj, pk, sk, vk, db, rec, scratch, state)`` (the
    arguments of :func:`~maglev_mj.sim.run_periods`); ``links``: their
    :class:`~maglev_mj.train.coupler.CarLink`; ``ck`` the
    :class:`~maglev_mj.train.coupler.CouplerKernel`; ``n_recs`` (n_cars,) int64 rows recorded per car
    (updated); ``noise_bases`` (n_cars,) each car's noise block; ``every`` periods per recorded row;
    ``dt`` the couplers' extrapolation (s); ``fail`` (3,) int64: car, code, segment of a failure (set
    when one stops the train). Returns the next period to run.
    """
    n = len(cars)
    for k in range(k0, k1):
        row = n_recs[0]
        for c in range(n):
            mj, pk, sk, vk, db, rec, scratch, state = cars[c]
            _, n_rec, code, idx = _car_periods(mj, pk, sk, vk, db, rec, scratch, state, k, k + 1, n_recs[c],
                                               noise_bases[c])
            n_recs[c] = n_rec
            if code != FAIL_NONE:
                fail[0], fail[1], fail[2] = c, code, idx
                if k % every != 0:
                    coupler_record(ck, row)
                return k + 1
        if k % every == 0:  # the couplers' force over this period, in the cars' row of it
            coupler_record(ck, row)
        coupler_forces(links, ck, dt)
    return k1
