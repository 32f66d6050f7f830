"""Vehicle control: the controller protocol, the built-in vector controller and its loops.

* :mod:`.protocol` -- :class:`Controller` (``reset(params)``, ``step(readings) -> command``),
  :class:`Readings`, :class:`Command`: the seam any controller plugs into.
* :mod:`.controller` -- :class:`VectorController`, the paper's Figure 7 controller.
* :mod:`.current` -- :class:`CurrentController`, the base of a controller at current level (id, iq
  per drive through the built-in current loops).
* :mod:`.loops` -- its building blocks (velocity, vertical, current loops); the position
  observers are in :mod:`maglev_mj.sensing.estimator`; :mod:`.profile` the trip profile.
"""

from .controller import VectorController
from .current import CurrentController
from .protocol import Command, Controller, DriveLayout, Readings

__all__ = ["Command", "Controller", "CurrentController", "DriveLayout", "Readings", "VectorController"]
