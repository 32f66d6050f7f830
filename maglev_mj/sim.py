"""The closed loop: MuJoCo physics, force laws, drive and controller, one PWM period at a time.

One period ``[t_k, t_k + T]`` reads like the physics::

    mj_step1                      positions and velocities at t_k
    plant.sense                   gaps, offsets, speeds per segment (truth)
    sensors.read                  what the controller may see at t_k
    controller.step               -> command for the NEXT period (one-period computation delay)
    inverter.period               the command computed last period, as voltage intervals
    lsm.step                      winding currents integrated exactly over the period
    plant.apply_forces            force laws at the period-mean currents -> xfrc_applied
    mj_step2                      integrate to t_k + T (physics_substeps steps per period); a flexible
                                  guideway's girders advance over each step under its loads
    recorder                      one row every Params.record_every_periods (sim.record_every, capped rows)

Three engines run that period (``Simulation(..., engine=)``): ``"compiled"``, the built-in
:class:`~maglev_mj.control.VectorController` inlined into the compiled :func:`run_periods`
(the speed path; a user's compiled step through :func:`~maglev_mj.engine.period.run_user_periods`);
``"python"``, the same compiled periods calling any
:class:`~maglev_mj.control.protocol.Controller`'s ``step`` from Python
(:mod:`maglev_mj.engine.python_loop`); and ``"reference"``, the component-by-component loop of
:mod:`maglev_mj.engine.reference`, the oracle. All write their rows with the same record kernel;
with the built-in controller they agree bit for bit (tests/test_engines.py).

Drive topology (``lsm.drives``): ``"single"`` is the paper's one inverter feeding every
segment (common id, iq); ``"segment"`` gives each magnet segment's stator section its own
inverter, each the single drive scaled by its share 1/N (R, L, psi and DC link), so that
id can hold pitch and roll as well as heave. With the vehicle level and centred the two
are identical.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Callable, Mapping

import mujoco
import numba
import numpy as np

from .bundles import bundle, named_vector
from .control.compiled import UR, UR_DRIVES, is_compiled, user_readings_length
from .control.controller import CS, OUT, RD, VectorController, controller_step
from .control.emergency import emergency_trigger_s
from .control.profile import Profile
from .control.protocol import Command, CommandError, Readings, check_command
from .drive.bank import bus_droop_per_w, drive_bank
from .drive.inverter import Inverter
from .drive.lsm import LSM
from .guideway.stator import stator_map
from .engine.chunks import run_in_chunks
from .engine.compiling import compile_once
from .engine.failure import FAIL_COMMAND, failure_reason
from .engine.loop_state import ENERGY_KEYS, LS, SECTION_ENERGY_KEYS, loop_scratch
from .engine.mujoco_api import mj_arrays, mj_step1, mj_step2, mujoco_timers_off
from .engine.mujoco_warnings import bad_state_warnings, mujoco_warnings_counted
from .engine.period import period_act, period_sense, run_user_periods
from .engine.python_loop import PythonLoop, foreign_signals, loop_readings
from .engine.record import ControllerSignals, Recorder, channel_names, secondary_height_m
from .engine.reference import ReferenceLoop
from .model import build_model
from .params import Params, load_scenario
from .plant import FAIL_NONE, Plant, wheel_names
from .sensing.sensors import Sensors
from .track import Alignment
from .vehicle_design import DriveLayout, drive_assignment, initial_station_m  # noqa: F401  (drive_assignment re-exported)

__all__ = ["Simulation", "run_scenario", "drive_assignment", "ENGINES"]

ProgressFn = Callable[[float, float], None]
ENGINES = ("compiled", "python", "reference")
_mj_step1, _mj_step2 = mj_step1, mj_step2  # the names benchmarks/closed_loop.py imports


class Simulation:
    """One scenario's closed loop, ready to run or to step.

    Args:
        params: the scenario.
        model: a compiled model of it (default: :func:`maglev_mj.model.build_model`).
        controller: any :class:`~maglev_mj.control.protocol.Controller` (default: the built-in
            :class:`~maglev_mj.control.VectorController` of ``params``).
        engine: ``"compiled"`` (the built-in controller, and a user controller with a compiled step,
            :mod:`maglev_mj.control.compiled`, run compiled; any other controller runs in the Python
            engine), ``"python"`` (the plant compiled, the controller's ``step`` called from Python:
            :mod:`maglev_mj.engine.python_loop`) or ``"reference"`` (the component-by-component
            Python loop, :mod:`maglev_mj.engine.reference`: the oracle, and what :mod:`maglev_mj.modes`
            perturbs period by period).

    Stepping: :meth:`reset` (back to t = 0, same noise), :meth:`advance` (n periods),
    :attr:`readings` (what the controller saw last), :meth:`channels` (recorded so far).
    :meth:`run` advances to ``sim.duration_s``. :attr:`engine` says which engine runs.
    :attr:`mujoco_warnings`: MuJoCo's warnings since the last reset, text -> times, counted
    instead of printed (:mod:`maglev_mj.engine.mujoco_warnings`); one after which MuJoCo reset
    its state (a non-finite or huge acceleration) stops the run as diverged.
    """

    def __init__(self, params: Params, *, model: mujoco.MjModel | None = None, controller=None,
                 engine: str = "compiled"):
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, not {engine!r}")
        if controller is not None and not (callable(getattr(controller, "step", None))
                                           and callable(getattr(controller, "reset", None))):
            raise TypeError(f"controller {type(controller).__name__} has no step(readings) and reset(params) methods")
        self.params = params
        self.alignment = Alignment.from_params(params.track)
        self.model = model if model is not None else build_model(params, alignment=self.alignment)
        self.data = mujoco.MjData(self.model)
        self.controller = controller if controller is not None else VectorController(params)
        builtin = type(self.controller) is VectorController
        self._user_compiled = engine == "compiled" and not builtin and is_compiled(self.controller)
        self.engine = "compiled" if (engine == "compiled" and (builtin or self._user_compiled)) else \
            ("reference" if engine == "reference" else "python")
        self.layout = DriveLayout.from_params(params)
        self.n_seg = self.layout.n_segments
        self.drive_of_segment = self.layout.drive_of_segment
        self.n_drives = self.layout.n_drives
        self.share = self.layout.drive_share
        self.drive_names = list(self.layout.drive_names)
        self.period_s = params.pwm_period_s
        self.n_periods = int(round(params.sim.duration_s / self.period_s))
        self.channel_names = channel_names(self.layout.segment_names, self.drive_names,
                                           wheel_names(params.vehicle.modules), n_modules=params.vehicle.modules,
                                           girder=params.guideway.model == "flexible")
        # (3, n_seg): (mean, d/dx, d/dy) of a per-segment quantity; gaps -> heave, pitch (nose up), roll (left up)
        self._plane_fit = np.linalg.pinv(np.column_stack([np.ones(self.n_seg), self.layout.segment_xy_m]))
        self._rows = np.full((self.n_periods // params.record_every_periods + 1, len(self.channel_names)), np.nan)
        self.mujoco_warnings: Counter = Counter()
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        """Back to t = 0: MuJoCo's initial state, every component's initial state, the same noise.

        No model rebuild: ``mj_resetData`` and fresh component states (the sensors redraw
        their noise from ``sim.seed``), so a reset run repeats the first to the last bit.
        """
        p, m, d = self.params, self.model, self.data
        self.mujoco_warnings.clear()
        with mujoco_warnings_counted(self.mujoco_warnings):
            mujoco.mj_resetData(m, d)
            mujoco.mj_forward(m, d)
        self.plant = plant = Plant(m, p, alignment=self.alignment)
        if p.brake.eddy_peak_decel_m_s2 > 0 and p.brake.eddy_on_emergency:  # the eddy-current brake's trigger
            plant.set_emergency(emergency_trigger_s(p, Profile.from_params(p)))
        lsm_p = p.lsm
        self.stator = stator = stator_map(p)
        if stator.enabled:  # the wayside inverters' sections (their R and L: the section's, feeder aside)
            self.lsm = [LSM(dataclasses.replace(lsm_p, resistance_ohm=stator.r_section_ohm,
                                                inductance_h=stator.l_section_h)) for _ in self.share]
        else:
            self.lsm = [LSM(dataclasses.replace(lsm_p, resistance_ohm=lsm_p.resistance_ohm * s,
                                                inductance_h=lsm_p.inductance_h * s)) for s in self.share]
        self.inverters = [Inverter(p.inverter) for _ in range(self.n_drives)]
        self.sensors = Sensors(p, n_segments=self.n_seg, n_drives=self.n_drives, n_periods=self.n_periods)
        self.controller.reset(p)
        plant.sense(d)
        sec_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "secondary_accel")
        self._mj = mj_arrays(m, d, substeps=p.sim.physics_substeps, primary_id=plant.body_id,
                             secondary_id=plant.secondary_id, secondary_site=sec_site,
                             module_ids=plant.module_ids[1:])
        self._state = named_vector(LS, time_s=d.time, **{name: 0.0 for name in ENERGY_KEYS + SECTION_ENERGY_KEYS})
        history = np.array([d.site_xpos[sec_site]] * 2)  # the secondary site one and two periods back
        self._rows[:] = np.nan
        self._recorder = bundle(Recorder, rows=self._rows, every_periods=p.record_every_periods,
                                plane_fit=self._plane_fit, rest_lev_gap_m=float(plant.state.lev_gap_m.mean()),
                                secondary_h0_m=secondary_height_m(plant.kernel, d.xpos[plant.secondary_id]),
                                secondary_history_m=history)
        self._drives = drive_bank(self.lsm, p.inverter, drive_of_segment=self.drive_of_segment,
                                  drive_share=self.share, i_ref_a=lsm_p.i_ref_a, faults=p.faults,
                                  stator=stator if stator.enabled else None, position_m=initial_station_m(p),
                                  bus_droop_per_w=bus_droop_per_w(p), period_s=p.pwm_period_s)
        self.k = 0  # periods done
        self._n_rec = 0
        self.failure = None
        self.energy = dict(energy_in_j=0.0, copper_loss_j=0.0, airgap_j=0.0)
        self.wall_time_s = 0.0
        self._scratch = loop_scratch(self.n_seg, self.n_drives)
        self._profile = Profile.from_params(p)
        if self._user_compiled:
            self._user = _UserCompiled(self)
            self._user.periods(self, 0, 0)  # zero periods: the loop compiled (once per machine) or loaded
        elif self.engine == "compiled":
            self._compiled_periods(0, 0)  # zero periods: compiles (once per process) outside any timing
        elif self.engine == "python":
            self._loop = PythonLoop(self)
        else:
            self._loop = ReferenceLoop(self)

    @property
    def periods_run(self) -> int:
        return self.k

    @property
    def time_s(self) -> float:
        """Simulated time reached (s)."""
        return float(self._state[LS.time_s])

    def channels(self) -> dict[str, np.ndarray]:
        """Every channel recorded so far: name -> (n_recorded,) copy."""
        n = self._n_rec
        return {name: self._rows[:n, i].copy() for i, name in enumerate(self.channel_names)}

    @property
    def readings(self) -> Readings | None:
        """The last :class:`~maglev_mj.control.protocol.Readings` the controller saw (None before the first)."""
        if self.k == 0:
            return None
        if self.engine != "compiled":
            return self._loop.readings
        if self._user_compiled:
            return self._user.readings(self)
        rd, cs = self._scratch.readings, self.controller.status
        ur = np.empty(user_readings_length(self._drives.terminals.shape[0]))
        ur[[UR.time_s, UR.position_m, UR.position_mark_m, UR.dc_link_v, UR.gates_blocked]] = rd[
            [RD.time_s, RD.position_m, RD.position_mark_m, RD.dc_link_v, RD.gates_blocked]]
        ur[[UR.pos_ref_m, UR.speed_ref_m_s, UR.accel_ref_m_s2]] = cs[[CS.x_ref_m, CS.v_ref_m_s, CS.a_ref_m_s2]]
        ur[UR_DRIVES:] = self._scratch.drive_status  # the drives' status words sampled with the readings
        return loop_readings(self, ur)  # the scalars as the Python engine holds them, the arrays from the scratch

    # ------------------------------------------------------------------ stepping

    def advance(self, n_periods: int) -> tuple[int, str | None]:
        """Run up to ``n_periods`` more PWM periods (not beyond ``sim.duration_s``), recording as it goes.

        Returns ``(periods_done, failure_reason_or_None)``. After a failure (diverged,
        off the guideway, a controller error) the simulation stays stopped: further calls
        return ``(0, reason)``.
        """
        if self.failure is not None:
            return 0, self.failure
        k0 = self.k
        k1 = min(k0 + max(int(n_periods), 0), self.n_periods)
        if k1 <= k0:
            return 0, None
        with mujoco_timers_off(), mujoco_warnings_counted(self.mujoco_warnings):  # timers: a quarter of a step
            if self._user_compiled:
                k, reason = self._user.periods(self, k0, k1)
            elif self.engine == "compiled":
                k, reason = self._compiled_periods(k0, k1)
            else:
                k, reason = self._loop.periods(self, k0, k1)
        return self.settle(k0, k, reason)

    def settle(self, k0: int, k: int, reason: str | None) -> tuple[int, str | None]:
        """After periods ``k0 .. k - 1`` ran (by :meth:`advance`, or a train's loop): the stop reason (MuJoCo's
        reset of a diverged state included), the periods done and the energy totals; ``(k - k0, reason)``."""
        bad = bad_state_warnings(self.mujoco_warnings)
        if reason is None and bad:
            reason = (f"MuJoCo reset the simulation to its initial state by t = {self.time_s:.4f} s after: "
                      f"{'; '.join(bad)} (the state diverged)")
        if self.engine != "reference":  # the drives' currents, advanced in the compiled kernels, into the LSMs
            for j, lsm in enumerate(self.lsm):
                lsm.i_dq = complex(self._drives.i_dq_a[j])
        self.k = k
        self.failure = reason
        keys = ENERGY_KEYS + (SECTION_ENERGY_KEYS if self.stator.enabled else ())
        self.energy = {name: float(self._state[getattr(LS, name)]) for name in keys}
        return k - k0, reason

    def run(self, *, progress: ProgressFn | None = None, chunk_s: float = 0.1
            ) -> tuple[dict[str, np.ndarray], bool, str | None]:
        """Run to ``sim.duration_s``; returns (channels, completed, reason).

        A loop over :meth:`advance`, ``chunk_s`` of simulated time per call, so progress is
        reported and Ctrl-C is honoured between chunks. A diverging state, a vehicle leaving
        the guideway, a failing controller or Ctrl-C stop the run early with ``completed =
        False`` and a reason naming what, where and when; what was simulated up to then is
        returned.
        """
        reason = run_in_chunks(self, progress=progress, chunk_s=chunk_s)
        return self.channels(), reason is None, reason

    # ------------------------------------------------------------------ the compiled engine

    def _compiled_periods(self, k0: int, k1: int) -> tuple[int, str | None]:
        sensors, k, code, idx = self.sensors, k0, FAIL_NONE, -1
        if k1 <= k0:  # zero periods: the call compiles run_periods (or loads it from the cache) and does nothing
            with compile_once(run_periods):  # (the constructor's call: every later one finds it compiled)
                run_periods(self._mj, self.plant.kernel, sensors.kernel, self.controller.kernel, self._drives,
                            self._recorder, self._scratch, self._state, k0, k0, self._n_rec, sensors.noise_base)
            return k0, None
        while k < k1 and code == FAIL_NONE:  # block by block of the sensors' pre-drawn noise
            if k >= sensors.noise_base + sensors.noise_block_periods:
                sensors.next_noise_block()
            end = min(k1, sensors.noise_base + sensors.noise_block_periods)
            k, self._n_rec, code, idx = run_periods(self._mj, self.plant.kernel, sensors.kernel,
                                                    self.controller.kernel, self._drives, self._recorder,
                                                    self._scratch, self._state, k, end, self._n_rec,
                                                    sensors.noise_base)
        return k, self.compiled_done(k, code, idx)

    def compiled_done(self, k: int, code: int, idx: int) -> str | None:
        """After compiled periods up to ``k``: the drives' currents back into the LSM objects, the reason of a
        failure ``code`` at segment ``idx`` (None for none)."""
        for j, lsm in enumerate(self.lsm):
            lsm.i_dq = complex(self._drives.i_dq_a[j])
        return failure_reason(self.plant, code, idx, self.data.time)


class _UserCompiled:
    """A user controller's compiled step closing the compiled loop (:func:`~maglev_mj.engine.period.run_user_periods`)."""

    def __init__(self, sim: Simulation):
        self.signals = foreign_signals(sim.n_drives)
        self.user_readings = np.zeros(user_readings_length(sim._drives.terminals.shape[0]))
        self.command = np.zeros((2, sim.n_drives))

    def readings(self, sim: Simulation) -> Readings:
        return loop_readings(sim, self.user_readings)

    def periods(self, sim: Simulation, k0: int, k1: int) -> tuple[int, str | None]:
        """Periods ``k0 .. k1 - 1`` (none: only loads the loop); ``(k_next, failure_reason_or_None)``."""
        ctrl, sens = sim.controller, sim.sensors
        state = ctrl.compiled_state
        if state.dtype != np.float64 or state.ndim != 1 or not state.flags.c_contiguous:
            raise TypeError(f"controller {type(ctrl).__name__}: compiled_state must be a C-contiguous float64 vector, "
                            f"not {state.dtype} of shape {state.shape}")
        k, code, idx = k0, FAIL_NONE, -1
        while True:  # block by block of the sensors' pre-drawn noise (once with k0 == k1: the loop loaded)
            if k >= sens.noise_base + sens.noise_block_periods:
                sens.next_noise_block()
            end = min(k1, sens.noise_base + sens.noise_block_periods)
            with compile_once(run_user_periods):
                k, sim._n_rec, code, idx = run_user_periods(
                    (ctrl.compiled_step, state), sim._mj, sim.plant.kernel, sens.kernel, sim._drives, sim._recorder,
                    sim._scratch, sim._state, self.signals, (sim._profile.table, sim._profile.start_station_m),
                    (self.user_readings, self.command), k, end, sim._n_rec, sens.noise_base)
            if k >= k1 or code != FAIL_NONE:
                break
        if code == FAIL_COMMAND:
            try:
                check_command(Command(self.command[0], self.command[1]), sim.n_drives)
            except CommandError as exc:
                t = float(self.user_readings[UR.time_s])
                return k, f"controller {type(ctrl).__name__}: {exc} at period {k} (t = {t:.4f} s)"
        return k, sim.compiled_done(k, code, idx)


# _nrt=False: no reference counting in the loop. Every array it touches is owned by the caller
# for the whole call, and it allocates nothing, so numba's atomic incref/decref pairs on each
# array view and inlined argument (a fifth of the period's time, measured with perf) buy nothing.
@numba.njit(cache=True, _nrt=False)  # compiled once per machine (about a minute), then loaded from numba's cache
def run_periods(mj, pk, sk, vk, db, rec, scratch, state, k0, k1, n_rec, noise_base):
    """Periods ``k0 .. k1 - 1`` of the closed loop, compiled, MuJoCo stepped through its C API.

    One period: mj_step1 -> plant_sense -> sensors -> controller_step -> inverter_period and
    lsm_step per drive (the previous period's command) -> plant_forces -> mj_step2 (and the
    extra physics substeps) -> failure check -> record. Bundles: ``mj``
    :class:`~maglev_mj.engine.mujoco_api.MjArrays`, ``pk`` :class:`~maglev_mj.plant.PlantKernel`,
    ``sk`` :class:`~maglev_mj.sensing.sensors.SensorKernel`, ``vk``
    :class:`~maglev_mj.control.controller.VectorKernel`, ``db``
    :class:`~maglev_mj.drive.bank.DriveBank`, ``rec`` :class:`~maglev_mj.engine.record.Recorder`,
    ``scratch`` :class:`LoopScratch`; ``state`` (:data:`LS`) the running totals; ``noise_base``
    the first period of the sensors' noise block (``k0 .. k1`` inside it). Returns
    ``(k_next, n_rec, code, segment)`` with ``code`` a :data:`~maglev_mj.plant.FAIL_NONE`-style
    failure code. Compiled without reference counting, so nothing it calls may return a new
    array (all return scalars or tuples).
    """
    out = vk.out
    sc = scratch
    signals = ControllerSignals(status=vk.status, out=out, out_vdq_v=vk.out_vdq_v)
    t = state[LS.time_s]
    for k in range(k0, k1):
        sensed = period_sense(mj, pk, sk, db, sc, k, noise_base, t)
        controller_step(vk, sc.readings, sc.gap_reading_m, sc.lateral_reading_m, sc.line_current_reading_a)
        n_rec, code, idx, t = period_act(mj, pk, db, rec, sc, state, signals, out[OUT.v_mag_v], out[OUT.angle_rad],
                                         k, t, sensed, n_rec)
        if code != FAIL_NONE:
            return k + 1, n_rec, code, idx
    return k1, n_rec, FAIL_NONE, -1


def run_scenario(path_or_params: str | Path | Params, overrides: Mapping | None = None, *, controller=None,
                 engine: str = "compiled", progress: ProgressFn | None = None, model: mujoco.MjModel | None = None):
    """Load (if a path), simulate and summarise a scenario; returns a :class:`~maglev_mj.results.Result`.

    ``controller``, ``engine``: as for :class:`Simulation`. ``model``: a compiled model of
    these parameters to reuse (e.g. built once and updated with
    :func:`maglev_mj.model.edit_model`); default: built here.
    """
    from .guards import check_run_resources
    from .results import Result, summarize

    if isinstance(path_or_params, Params):
        params = path_or_params.replace(dict(overrides)) if overrides else path_or_params
    else:
        params = load_scenario(path_or_params, overrides)
    check_run_resources(params)  # a run that cannot fit in memory is refused before it allocates
    if params.train.cars > 1:
        from .errors import ScenarioError

        raise ScenarioError(f"{params.source}: train.cars = {params.train.cars}: a train runs with "
                            "maglev_mj.train.run_train (as maglev run and maglev sweep do), not as one vehicle")
    if params.line.trains > 1:
        from .errors import ScenarioError

        raise ScenarioError(f"{params.source}: line.trains = {params.line.trains}: a line runs with "
                            "maglev_mj.train.line.run_line (as maglev run does), not as one vehicle")
    mode = params.scenario.mode
    if mode != "run":
        from .test_stand import run_test_stand

        return run_test_stand(params, progress=progress)
    sim = Simulation(params, model=model, controller=controller, engine=engine)
    channels, completed, reason = sim.run(progress=progress)
    wall_time_s, energy = sim.wall_time_s, dict(sim.energy)
    ran = {"controller": type(sim.controller).__name__, "engine": sim.engine}  # what closed the loop
    curves = sim.alignment.curves()
    # MuJoCo's warnings, most frequent first, as a list (a sweep's table keeps the count, not a column per text)
    warned = [{"text": text, "count": n} for text, n in sim.mujoco_warnings.most_common()]
    if sim.stator.enabled:  # the section map, the boundary ripple and the wayside's exact energy totals
        from .guideway.report import section_summary

        ran["sections"] = section_summary(params, [channels], [energy], relay=sim._drives.stator.relay)
    del sim  # its recording buffer: the channels are copies, so the summary's peak memory is theirs alone
    summary = summarize(params, channels, completed=completed, reason=reason, wall_time_s=wall_time_s,
                        extra={"energy": energy, **ran, "mujoco_warnings": warned,
                               "mujoco_warning_count": sum(w["count"] for w in warned)}, curves=curves)
    return Result(params=params, channels=channels, summary=summary)
