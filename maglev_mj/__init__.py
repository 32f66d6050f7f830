"""maglev_mj: a 6-DOF MuJoCo simulator of the GA Urban Maglev test vehicle.

Halbach-array EDS levitation over a ladder track, a PM linear synchronous motor that
propels, guides and (through the inverter angle) stabilises the vehicle vertically, and
the vector controller that closes the loop at the PWM rate.
"""

from .params import Params, ScenarioError, load_scenario
from .results import Result, load_result


def build_model(params: Params):
    """Compile the MuJoCo model (vehicle + guideway) for ``params`` -> ``mujoco.MjModel``."""
    from .model import build_model as _build

    return _build(params)


def __getattr__(name: str):
    # run_scenario lives in .sim, which imports the whole simulator: load it on first use
    if name == "run_scenario":
        from .sim import run_scenario

        return run_scenario
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = ["Params", "Result", "ScenarioError", "build_model", "load_result", "load_scenario", "run_scenario",
           "__version__"]
