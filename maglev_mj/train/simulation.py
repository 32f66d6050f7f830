"""A train's closed loop: one :class:`~maglev_mj.sim.Simulation` per car, stepped together, coupled.

:class:`TrainSimulation` builds each car's simulation from :func:`~maglev_mj.train.consist.car_params`
(its own MuJoCo model with coupler mounts, plant, sensors, drives and controller), the couplers
(:class:`~maglev_mj.train.coupler.Couplers`), and runs them period by period: compiled
(:func:`~maglev_mj.train.loop.run_train_periods`) or from Python, each car's period in its own engine's loop (the
Python engine's, :class:`~maglev_mj.engine.python_loop.PythonLoop`, for a Python controller; the reference loop,
:class:`~maglev_mj.engine.reference.ReferenceLoop`, with ``engine="reference"``), then the same coupler kernel. A
failure of any
car (diverged, off the guideway, a controller's error) stops the train, the reason naming the car.
"""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np

from ..bundles import bundle
from ..control.controller import VectorController
from ..engine.chunks import run_in_chunks
from ..engine.compiling import compile_once
from ..engine.mujoco_api import mujoco_timers_off
from ..engine.mujoco_warnings import mujoco_warnings_counted
from ..model import COUPLER_MOUNTS
from ..params import Params
from ..sim import Simulation
from .consist import car_offsets_m, car_params, check_consist
from .coupler import CarLink, Couplers, coupler_forces, coupler_record
from .loop import run_train_periods

__all__ = ["TrainSimulation", "run_train"]


class TrainSimulation:
    """The closed loop of a consist of ``params.train.cars`` (> 1) cars.

    ``cars``: each car's :class:`~maglev_mj.sim.Simulation`, lead first; ``couplers``: the
    :class:`~maglev_mj.train.coupler.Couplers`. :meth:`advance` (n periods), :meth:`run` (to
    ``sim.duration_s``), :meth:`channels` (each car's, and the couplers').
    ``controllers``: one per car (default: each its built-in controller), as for ``Simulation``.
    ``models``: one compiled model per car, lead first, each of that car's parameters
    (:func:`~maglev_mj.train.consist.car_params`: built, or edited with :func:`maglev_mj.model.edit_model`, for
    them; a sweep's worker keeps them); default: each car's built here.
    """

    def __init__(self, params: Params, *, engine: str = "compiled", controllers=None, models=None):
        check_consist(params)
        self.params = params
        n = params.train.cars
        self.car_params = [car_params(params, i) for i in range(n)]
        ctrls = list(controllers) if controllers is not None else [None] * n
        models = list(models) if models is not None else [None] * n
        if len(models) != n or len(ctrls) != n:
            raise ValueError(f"a {n}-car train needs {n} controllers and models, not {len(ctrls)} and {len(models)}")

        def cars(eng):
            return [Simulation(cp, model=m, controller=c, engine=eng)
                    for cp, m, c in zip(self.car_params, models, ctrls)]

        self.cars = cars(engine)
        engines = {s.engine for s in self.cars}
        self.engine = "compiled" if engines == {"compiled"} else "python"
        if self.engine == "python" and engines != {"python"}:  # one engine for all: a foreign controller in one car
            self.cars = cars("python")
        lead = self.cars[0]
        self.n_periods = lead.n_periods
        self.period_s = lead.period_s
        self.couplers = Couplers(params, n_cars=n, n_rows=lead._rows.shape[0])
        self._dt = float(params.timestep_s)
        self.reset()

    def reset(self) -> None:
        """Every car back to t = 0 (:meth:`Simulation.reset`), the couplers' first force from the cars at rest."""
        for s in self.cars:
            if s.k:
                s.reset()
        lead_ctrl = self.cars[0].controller
        if isinstance(lead_ctrl, VectorController):  # the train's one ATO: the lead's schedule delay and recovery
            for s, off in zip(self.cars[1:], car_offsets_m(self.params)[1:]):
                if isinstance(s.controller, VectorController):
                    s.controller.follow_train_ato(lead_ctrl, off)
        bus = np.zeros(2)  # the cars' inverter sets on one substation's bus: each adds its draw, the last closes the sum
        sub = self.cars[0]._drives.stator  # and on the line's substations: one outage table, one overload protection
        for i, s in enumerate(self.cars):
            stator = s._drives.stator._replace(out_from_s=sub.out_from_s, out_to_s=sub.out_to_s, relay=sub.relay)
            s._drives = s._drives._replace(bus_w=bus, bus_roll=i == len(self.cars) - 1, stator=stator)
        self.links = tuple(_car_link(s) for s in self.cars)
        self.couplers.kernel.rows[:] = np.nan
        coupler_forces(self.links, self.couplers.kernel, self._dt)
        self.k = 0
        self.failure: str | None = None
        self.wall_time_s = 0.0
        if self.engine == "compiled":
            self._bundles = tuple((s._mj, s.plant.kernel, s.sensors.kernel, s.controller.kernel, s._drives,
                                   s._recorder, s._scratch, s._state) for s in self.cars)

    @property
    def time_s(self) -> float:
        return self.cars[0].time_s

    def advance(self, n_periods: int) -> tuple[int, str | None]:
        """Up to ``n_periods`` more periods of every car; ``(periods_done, failure_reason_or_None)``."""
        if self.failure is not None:
            return 0, self.failure
        k0 = self.k
        k1 = min(k0 + max(int(n_periods), 0), self.n_periods)
        if k1 <= k0:
            return 0, None
        with mujoco_timers_off(), contextlib.ExitStack() as stack:
            for s in self.cars:  # each car counts MuJoCo's warnings (the hook is process-wide: every car's)
                stack.enter_context(mujoco_warnings_counted(s.mujoco_warnings))
            if self.engine == "compiled":
                k, car, reason = self._compiled(k0, k1)
            else:
                k, car, reason = self._python(k0, k1)
        for i, s in enumerate(self.cars):
            _, why = s.settle(k0, k, reason if i == car else None)
            if why is not None and reason is None:
                car, reason = i, why
        self.k = k
        if reason is not None:
            reason = f"car {car}: {reason}"
        self.failure = reason
        return k - k0, reason

    def _compiled(self, k0: int, k1: int) -> tuple[int, int, str | None]:
        k = k0
        n_recs = np.array([s._n_rec for s in self.cars], dtype=np.int64)
        fail = np.full(3, -1, dtype=np.int64)
        every = self.params.record_every_periods
        while k < k1 and fail[0] < 0:
            for s in self.cars:
                if k >= s.sensors.noise_base + s.sensors.noise_block_periods:
                    s.sensors.next_noise_block()
            bases = np.array([s.sensors.noise_base for s in self.cars], dtype=np.int64)
            end = min(k1, min(s.sensors.noise_base + s.sensors.noise_block_periods for s in self.cars))
            with compile_once(run_train_periods):
                k = run_train_periods(self._bundles, self.links, self.couplers.kernel, k, end, n_recs, bases, every,
                                      self._dt, fail)
        for s, n_rec in zip(self.cars, n_recs):
            s._n_rec = int(n_rec)
        car = int(fail[0])
        reasons = [s.compiled_done(k, int(fail[1]) if i == car else 0, int(fail[2])) for i, s in enumerate(self.cars)]
        return k, car, reasons[car] if car >= 0 else None

    def _python(self, k0: int, k1: int) -> tuple[int, int, str | None]:
        ck, every = self.couplers.kernel, self.params.record_every_periods
        for k in range(k0, k1):
            row = self.cars[0]._n_rec
            for c, s in enumerate(self.cars):
                k_next, reason = s._loop.periods(s, k, k + 1)
                if reason is not None:
                    if k % every != 0:
                        coupler_record(ck, row)
                    return k_next, c, reason
            if k % every == 0:
                coupler_record(ck, row)
            coupler_forces(self.links, ck, self._dt)
        return k1, -1, None

    def run(self, *, progress=None, chunk_s: float = 0.1) -> tuple[dict[str, np.ndarray], bool, str | None]:
        """Run to ``sim.duration_s``: ``(channels, completed, reason)``, as :meth:`Simulation.run`."""
        reason = run_in_chunks(self, progress=progress, chunk_s=chunk_s)
        return self.channels(), reason is None, reason

    def car_channels(self) -> list[dict[str, np.ndarray]]:
        """Each car's recorded channels, lead first, cut to the rows every car has."""
        per_car = [s.channels() for s in self.cars]
        n = min(len(ch["time_s"]) for ch in per_car)
        return [{name: x[:n] for name, x in ch.items()} for ch in per_car]

    def coupler_channels(self, n_rows: int) -> dict[str, np.ndarray]:
        """The couplers' recorded channels (:meth:`Couplers.channel_names`), ``n_rows`` rows."""
        rows = self.couplers.kernel.rows
        return {name: rows[:n_rows, j].copy() for j, name in enumerate(self.couplers.channel_names())}

    def channels(self) -> dict[str, np.ndarray]:
        """The train's channels: the lead car's under their own names, car i's as ``car<i>/<name>``, and the
        couplers' (:func:`maglev_mj.channels.car_channel`)."""
        from ..channels import car_channel

        per_car = self.car_channels()
        out = dict(per_car[0])
        for i, ch in enumerate(per_car[1:], start=1):
            out.update({car_channel(i, name): x for name, x in ch.items()})
        out.update(self.coupler_channels(len(out["time_s"])))
        return out


def _car_link(sim: Simulation) -> CarLink:
    m, d = sim.model, sim.data
    front, rear = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) for name in COUPLER_MOUNTS)
    if front < 0 or rear < 0:
        raise ValueError("a car of a train needs its coupler mounts: build its model with train.cars > 1")
    return bundle(CarLink, xpos=d.xpos, xmat=d.xmat, cvel=d.cvel, subtree_com=d.subtree_com,
                  xfrc_applied=d.xfrc_applied, front=front, rear=rear, root=int(m.body_rootid[front]))


def run_train(params: Params, *, engine: str = "compiled", progress=None, controller=None, models=None):
    """Simulate and summarise a train (``train.cars > 1``): a :class:`~maglev_mj.results.Result` whose channels
    are :meth:`TrainSimulation.channels` and whose summary is :func:`maglev_mj.train.report.train_summary`.
    ``controller``: None (each car its built-in controller) or a function of a car's parameters returning that
    car's controller (each car its own instance, on its own readings). ``models``: each car's compiled model, as
    for :class:`TrainSimulation`."""
    from ..guards import check_run_resources
    from ..results import Result
    from .report import train_summary

    check_run_resources(params)
    ctrls = None if controller is None else [controller(car_params(params, i)) for i in range(params.train.cars)]
    sim = TrainSimulation(params, engine=engine, controllers=ctrls, models=models)
    channels, completed, reason = sim.run(progress=progress)
    summary = train_summary(sim, channels, completed=completed, reason=reason)
    return Result(params=params, channels=channels, summary=summary)
