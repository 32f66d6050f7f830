"""Trains: several cars coupled on one line (issue 24).

A consist of ``train.cars`` cars is run as that many one-car simulations
(:class:`~maglev_mj.sim.Simulation`, each its own MuJoCo model: its magnet modules, suspension,
sensors, drives and built-in controller), stepped period by period together, and joined by the
couplers' force law (:mod:`maglev_mj.train.coupler`), which acts on massless mounts fixed in each
car body at its coupler pivots. :mod:`~maglev_mj.train.consist` derives each car's parameters
from the scenario (the lead's trip, followed a fixed distance behind), :mod:`~maglev_mj.train.loop`
steps the cars (compiled, or the Python reference loop) and :mod:`~maglev_mj.train.report` makes
the train's channels and summary.
"""

from .consist import car_offsets_m, car_params
from .simulation import TrainSimulation, run_train

__all__ = ["TrainSimulation", "run_train", "car_params", "car_offsets_m"]
