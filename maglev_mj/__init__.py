"""maglev_mj: a 6-DOF MuJoCo simulator of the GA Urban Maglev test vehicle.

Halbach-array EDS levitation over a ladder track, a PM linear synchronous motor that
propels, guides and (through the inverter angle) stabilises the vehicle vertically, and
the vector controller that closes the loop at the PWM rate.
"""

from .params import Params, ScenarioError, load_scenario


def build_model(params: Params):
    """Compile the MuJoCo model (vehicle + guideway) for ``params`` -> ``mujoco.MjModel``."""
    from .model import build_model as _build

    return _build(params)

__version__ = "0.1.0"

__all__ = ["Params", "ScenarioError", "build_model", "load_scenario", "__version__"]
