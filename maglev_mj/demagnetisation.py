"""A magnet segment's arrays losing part of their field (``faults.demagnetisation_*``).

Why: a Halbach array's field is its magnets' remanence. NdFeB loses 0.11-0.12 % of it per kelvin reversibly, and
irreversibly several per cent once its grade's maximum working temperature is exceeded, or where a block cracks or
comes loose. The vehicle's controller is not told: it finds the lift it lost in its gaps.

**What is modelled.** From ``faults.demagnetisation_s`` the field of one segment's arrays (or of every segment's,
index -1) falls to ``b = 1 - faults.demagnetisation_fraction`` of its value, linearly over
``faults.demagnetisation_ramp_s`` (a hot spot heats over seconds; 0: at once, a block lost). With the field's
scale ``b`` (a force between the magnets and a conductor or iron goes as the field times what the field induces in
it, a force on a current as the field):

* levitation array (EQ1-EQ2): the ladder track's currents are induced by the field, so the EDS lift and drag go as
  ``b^2``. The circuits' normalised state is left as it is: the currents follow the field at once, which holds for
  a change slower than their 18.5 ms time constant; a sudden loss's circuit transient is not modelled;
* propulsion array: its attraction to the LSM iron, the passive lift (EQ8) and guidance (EQ6), as ``b^2``; the
  thrust per unit q current (EQ4), the active lift and guidance per unit d current (EQ5, EQ7) and the winding's
  back-EMF constant (the thrust law by power balance) as ``b``, so the drives see the weaker back-EMF and the
  energy balance holds.

``faults.demagnetisation_array`` picks the arrays (both, levitation, propulsion). The plant's truth alone changes:
the controller's own force laws, and every linearisation (``maglev modes``), keep the healthy field.

:func:`field_now` is stepped once a period at the period's time, before the plant's sensing, by both engines and
the reference loop (its ``py_func``), so they agree bit for bit; without the fault it is never called and the
field stays 1, so every run without it is the same to the bit as before.
"""

from __future__ import annotations

import numpy as np

from .bundles import index_map, inlined

__all__ = ["FC", "FIELD", "field_constants", "field_rows", "field_now", "field_scale"]

#: ``PlantKernel.field_c``: ``start_s`` (0: no fault), ``index`` (the segment; -1 every one), ``fraction`` (of the
#: field lost), ``ramp_s``, ``levitation`` and ``propulsion`` (1.0: that array loses it)
FC = index_map("FieldConstants", ("start_s", "index", "fraction", "ramp_s", "levitation", "propulsion"))
#: rows of ``PlantKernel.field`` (4, n_seg): each segment's levitation array's field scale and its square, its
#: propulsion array's and its square
FIELD = index_map("FieldRows", ("levitation", "levitation_sq", "propulsion", "propulsion_sq"))


def field_constants(params) -> np.ndarray:
    """:data:`FC` from ``params.faults``."""
    f = params.faults
    return np.array([f.demagnetisation_s, float(f.demagnetisation_index), f.demagnetisation_fraction,
                     f.demagnetisation_ramp_s, 1.0 if f.demagnetisation_array in ("both", "levitation") else 0.0,
                     1.0 if f.demagnetisation_array in ("both", "propulsion") else 0.0])


def field_rows(n_seg: int) -> np.ndarray:
    """The healthy field: :data:`FIELD` rows (4, n_seg) of ones."""
    return np.ones((len(FIELD), n_seg))


@inlined
def field_scale(c, t):
    """The demagnetised arrays' field scale at ``t`` (s): 1 before ``start_s``, falling linearly over ``ramp_s`` to
    ``1 - fraction``."""
    s = c[FC.start_s]
    if s <= 0.0 or t < s:
        return 1.0
    r = c[FC.ramp_s]
    x = 1.0 if r <= 0.0 or t >= s + r else (t - s) / r
    return 1.0 - c[FC.fraction] * x


@inlined
def field_now(c, field, t):
    """Each segment's field scales at the period's time ``t`` (s) into ``field`` (:data:`FIELD` rows; stateless: any
    ``t`` in any order)."""
    b = field_scale(c, t)
    idx = int(c[FC.index])
    for j in range(field.shape[1]):
        if idx < 0 or j == idx:
            if c[FC.levitation] != 0.0:
                field[FIELD.levitation, j] = b
                field[FIELD.levitation_sq, j] = b * b
            if c[FC.propulsion] != 0.0:
                field[FIELD.propulsion, j] = b
                field[FIELD.propulsion_sq, j] = b * b
