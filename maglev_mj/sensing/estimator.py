"""Position observer: smooths the 18 mm position steps into position, speed and motor angle.

The paper's "digital filter" and "position observer that weights the estimates by a
thrust/mass/acceleration comparison": a two-state (position, speed) observer whose
prediction integrates the model acceleration (commanded thrust minus estimated drag, over
the preset mass), corrected by the position marks:

* when the reading changes, the vehicle has just crossed a mark: that mark's position is a
  measurement (exact to the distance travelled in one PWM period). The correction uses
  gains placed for the time since the previous mark, so the observer keeps its bandwidth
  ``estimator_bandwidth_hz`` at any speed (deadbeat when marks are rare);
* between marks the true position lies in the cell ``[reading, reading + step)``: an
  estimate that leaves the cell is pulled back to its edge (at standstill the estimate
  cannot drift). The gated observer applies this only below the reversal speed (0.2 m/s):
  moving, a reading that stays put while the model says the vehicle has left the cell is a
  missed mark, not a stop, and pulling the estimate back would stall it (the speed dip the
  velocity loop answered in the Figure 6 case); the marks correct it instead;
* a reading that changes by more than one mark is a count jump (a 432 mm reset after
  lost marks, or a fault), not a crossing: it says which cell the vehicle is in, not where
  in it. The observer that follows every reading moves its estimate by the jump (into the
  new cell) and keeps its speed; the gated one pulls an estimate outside the new cell to
  its edge only if the model could explain it (within the gate, not backwards);
* the model weighting (optional, ``gate_fraction``): a normal mark crossing disagrees
  with the prediction by a few mm (the crossing is seen to a PWM period). An innovation
  beyond, say, a quarter mark (4.5 mm, twice the observer's worst error in a run) is
  more than the thrust over the mass could explain since the last mark -- a missing or
  spurious pulse -- and is rejected, as is a mark counted backwards while the model says
  the vehicle moves forwards (or the reverse) faster than 0.2 m/s;
* re-acquisition (gated): the model is not the vehicle (it knows no grade, no wheel drag, no drive
  that cannot deliver its command), so an estimate that has drifted past the gate would reject every
  later mark and coast on the model for good. Once readings have been rejected for ``reacquire_s``
  (0.1 s: twice the paper's 50 ms position fault, which stays rejected whole), the next mark crossing
  or count jump is believed: the estimate is put on it (and, if none comes while the estimate is at
  rest, the reading's cell: a vehicle come to rest just after a crossing that was rejected). At a
  crossing its speed is corrected too: kept, the speed the model had run up carries the estimate off again at once, and the marks are
  re-acquired every 0.1 s beside a vehicle going ever slower than its estimate (measured: 47 m/s
  estimated beside a vehicle braked to rest by it on a 15 % grade the model knows nothing of; 14 m/s
  beside 9.6 after a drop to the wheels in a voltage dip). Marks at least :data:`INTERVAL_PERIODS`
  periods apart give the speed as one mark over the time since the crossing before (the crossings
  seen to a period, so within 5 %); closer marks (faster, where the model's error moves the estimate
  less between them) leave the speed less its drift, the estimate's error over the time it was
  rejected. At a count jump the speed is kept (the jump says which cell, not when it was entered);
* a stall (gated): a vehicle that stops while its model says it moves -- its drives' gates blocked
  (a power loss, the undervoltage protection), or held on its wheels -- crosses no mark, so there is
  no crossing to re-acquire on, and the estimate would coast on the model for good (a stopped
  vehicle's estimate at 2.7 m/s and 12 m ahead, measured after a power loss). When no mark has been
  crossed for :data:`STALL_S` (0.5 s: five times the re-acquisition time, so the paper's 50 ms fault and a
  0.1 s loss of marks at speed are not stalls) while the estimate moves faster than the reversal speed
  and is outside the reading's cell, the reading is believed: the estimate is put on the cell's near
  edge and its speed held within what the cell allows, one mark over the time since the last (the
  vehicle moved less than a mark in that time).

The controller runs two: an angle observer that follows every reading (the motor angle
must track the marks), and a gated motion observer for the velocity loop. A position fault
then shifts the motor angle -- and so the normal force -- but hardly the thrust (paper Fig 6).

The motor angle is ``theta = k * x_hat`` (electrical rad), k = 2 pi / 0.432 m.
"""

from __future__ import annotations

import math

import numpy as np

from ..bundles import inlined
from ..magnetics import WAVENUMBER_PER_M


@inlined
def observer_gains(omega_rad_s, damping, interval_s):
    """Current-estimator gains (L1, L2 in 1/s) placing both error poles at s = -w(z +- j sqrt(1-z^2)).

    For the sampled double integrator with sampling interval T the error polynomial is
    z^2 - (2 - L1 - L2 T) z + (1 - L1); matched to the discrete image of the poles.
    """
    wt = omega_rad_s * interval_s
    r = math.exp(-damping * wt)
    phi = min(wt * math.sqrt(max(1.0 - damping * damping, 0.0)), math.pi)
    l1 = 1.0 - r * r
    l2 = (1.0 + r * r - 2.0 * r * math.cos(phi)) / interval_s
    return l1, l2


# state and configuration vectors of the compiled observer
# state: x_hat (m), v_hat (m/s), last reading (m), 0/1, time since a mark (s), time readings have
# been rejected (s; -1: none is)
X, V, LAST, HAS_LAST, SINCE, REJECTED = range(6)
STATE_LEN = 6
DT, OMEGA, DAMPING, CELL_L1, CELL_L2, GATE, REVERSAL, REACQUIRE = range(8)  # configuration
CONFIG_LEN = 8  # user kernels embed the configuration at this length (examples/pd_gap_compiled.py): keep it
#: gated: how long no mark may be crossed, with the estimate moving outside the reading's cell, before the reading is
#: believed (a stall, module docstring): five re-acquisition times (a 0.1 s loss of marks at speed is no stall)
STALL_S = 0.5
#: gated, re-acquiring on a crossing: marks at least this many periods apart time the speed (a crossing is seen to a
#: period: 5 % at 20, below 4.5 m/s on 18 mm marks); closer, the speed is corrected by the estimate's drift instead
INTERVAL_PERIODS = 20


@inlined
def estimator_update(st, cfg, reading_m, mark_m, accel_m_s2):
    """One period of the observer (compiled; the kernel of :meth:`PositionEstimator.update`).

    ``st`` (STATE_LEN,) is updated in place; ``cfg`` (CONFIG_LEN,). Returns (x_hat, v_hat).
    """
    dt = cfg[DT]
    x = st[X] + st[V] * dt + 0.5 * accel_m_s2 * dt * dt
    v = st[V] + accel_m_s2 * dt
    since = st[SINCE] + dt
    gated = cfg[GATE] < math.inf
    gate = cfg[GATE] * mark_m
    rejected = st[REJECTED] + dt if st[REJECTED] >= 0.0 else -1.0
    believe = rejected >= cfg[REACQUIRE]  # rejected long enough: the next crossing or jump is believed
    if st[HAS_LAST] == 0.0:
        lo = reading_m
        if not (lo <= x < lo + mark_m):
            x = lo + 0.5 * mark_m
    else:
        last = st[LAST]
        step = reading_m - last
        backward = step * v < 0.0 and abs(v) > cfg[REVERSAL]
        if reading_m != last and abs(step) <= mark_m * (1.0 + 1e-6):  # one mark crossed (or a finer reading)
            y = reading_m if reading_m > last else reading_m + mark_m  # the mark just crossed
            err = y - x
            if abs(err) <= gate and not (backward and gated):  # plausible: correct
                l1, l2 = observer_gains(cfg[OMEGA], cfg[DAMPING], max(since, dt))
                x += l1 * err
                v += l2 * err
                rejected = -1.0
            elif believe:  # re-acquire: on the mark, at the marks' speed (module docstring)
                if since >= INTERVAL_PERIODS * dt:  # marks far apart: the interval's mean speed, to a few per cent
                    v = math.copysign(mark_m / since, step)
                else:  # marks a few periods apart: the speed less the estimate's drift while it was rejected
                    v += err / rejected
                x = y
                rejected = -1.0
            elif rejected < 0.0:
                rejected = 0.0
            since = 0.0
        elif reading_m != last:  # the count jumped (a reset after lost marks, a fault): only the cell is known
            lo, hi = reading_m, reading_m + mark_m
            if gated:  # the model decides: a jump it cannot explain is ignored, the speed is kept
                err = lo - x if x < lo else (hi - x if x > hi else 0.0)
                if err != 0.0 and abs(err) <= gate and not backward:
                    x += cfg[CELL_L1] * err
                    v += cfg[CELL_L2] * err
                elif err != 0.0 and believe:  # re-acquire: into the new cell, the speed kept
                    x = min(max(x, lo), hi)
                    rejected = -1.0
                elif err != 0.0 and rejected < 0.0:
                    rejected = 0.0
            else:  # follow the count: the estimate moves with the jump (into its cell), the speed is kept
                x = min(max(x + step, lo), hi)
        else:
            lo, hi = reading_m, reading_m + mark_m
            err = lo - x if x < lo else (hi - x if x > hi else 0.0)
            if err != 0.0 and abs(err) <= gate and not (gated and abs(v) > cfg[REVERSAL]):
                x += cfg[CELL_L1] * err
                v += cfg[CELL_L2] * err
            elif err != 0.0 and gated and abs(v) > cfg[REVERSAL] and since >= STALL_S:  # a stall: no mark for long
                x = min(max(x, lo), hi)
                bound = mark_m / since
                v = min(max(v, -bound), bound)
            elif err != 0.0 and believe and abs(v) <= cfg[REVERSAL]:  # at rest, rejected long enough, no mark
                # since: re-acquire into the reading's cell (moving, the next crossing re-acquires, speed and all)
                x = min(max(x, lo), hi)
                rejected = -1.0
    st[X], st[V], st[LAST], st[HAS_LAST], st[SINCE], st[REJECTED] = x, v, reading_m, 1.0, since, rejected
    return x, v


class PositionEstimator:
    """Position, speed and motor-angle estimate from quantised position marks.

    Args:
        period_s: update period (the PWM period).
        bandwidth_hz: observer natural frequency.
        initial_position_m: where the vehicle is known to stand at start (e.g. the station stop).
        damping: observer damping ratio.
        gate_fraction: innovation (in marks) beyond which a reading is implausible for the
            thrust/mass model and is rejected (default: trust every reading).
        reacquire_s: how long readings may be rejected before the next one is believed (s).

    The arithmetic is the compiled :func:`estimator_update` on :attr:`state` and :attr:`config`.
    """

    REVERSAL_SPEED_M_S = 0.2  # gated: a mark counted backwards above this speed is implausible
    REACQUIRE_S = 0.1  # gated: twice the paper's 50 ms position fault (Figure 6), which stays rejected whole

    def __init__(self, *, period_s: float, bandwidth_hz: float, initial_position_m: float = 0.0,
                 damping: float = 0.8, gate_fraction: float = math.inf, reacquire_s: float = REACQUIRE_S):
        omega = 2.0 * math.pi * bandwidth_hz
        l1, l2 = observer_gains(omega, damping, period_s)
        self.config = np.array([period_s, omega, damping, l1, l2, gate_fraction, self.REVERSAL_SPEED_M_S,
                                reacquire_s])
        self.state = np.array([initial_position_m, 0.0, 0.0, 0.0, 0.0, -1.0])

    @property
    def x(self) -> float:
        return float(self.state[X])

    @property
    def v(self) -> float:
        return float(self.state[V])

    @property
    def angle_rad(self) -> float:
        """Estimated electrical angle theta = k x_hat (rad, not wrapped)."""
        return WAVENUMBER_PER_M * float(self.state[X])

    def update(self, reading_m: float, mark_m: float, accel_m_s2: float) -> tuple[float, float]:
        """Advance one period with model acceleration ``accel_m_s2``; returns (x_hat, v_hat)."""
        x, v = estimator_update(self.state, self.config, reading_m, mark_m, accel_m_s2)
        return float(x), float(v)
