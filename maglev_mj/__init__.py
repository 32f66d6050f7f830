"""maglev_mj: a 6-DOF MuJoCo simulator of the GA Urban Maglev test vehicle.

Halbach-array EDS levitation over a ladder track, a PM linear synchronous motor that
propels, guides and (through the inverter angle) stabilises the vehicle vertically, and
the vector controller that closes the loop at the PWM rate.
"""

from .params import Params, ScenarioError, load_scenario

__version__ = "0.1.0"

__all__ = ["Params", "ScenarioError", "load_scenario", "__version__"]
