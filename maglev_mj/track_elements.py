"""The plan elements of an alignment (straight, arc, clothoid; vertical curves) and those of a
scenario's ``[[track.elements]]``, resolved and checked for continuity (:mod:`maglev_mj.track`
builds the alignment from them).

Each table is one element (:class:`maglev_mj.params.ElementParams`) in travel order:

* ``type = "straight"``: ``length_m``;
* ``type = "arc"``: ``length_m``, ``radius_m``, ``turn`` (left/right), ``cant_rad`` (>= 0,
  raising the outer rail);
* ``type = "clothoid"``: ``length_m``; its curvature runs linearly from the previous
  element's end curvature to the next one's start curvature, unless
  ``start_curvature_1_m`` / ``end_curvature_1_m`` (+ left) are given; its roll ramps linearly
  between its neighbours' (a run of clothoids ramps linearly over the whole run, from the
  roll of the element before it to that of the element after it; 0 at the track ends).

Continuity: the heading is continuous by construction (each element starts where the last
ended, on its tangent). A curvature step between elements (an arc straight after a straight)
is refused unless ``track.allow_curvature_step = true``; a cant step always. The one-line
errors name the element and key, ``track.elements[3].radius_m = 50.0: ...``. Signs as in
:mod:`maglev_mj.track`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Union

from .params import ElementParams, TrackParams

__all__ = ["Straight", "Arc", "Clothoid", "Element", "VerticalCurve", "CurveSpan", "elements_from_params"]

STEP_TOL = 1e-12  # curvature (1/m), roll (rad) and grade steps below this are continuous


def check_length(name: str, value: float, *, positive: bool = False) -> None:
    """ValueError unless ``value`` is finite and >= 0 (> 0 with ``positive``), naming ``name``."""
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise ValueError(f"{name} = {value!r}: must be finite and {'> 0' if positive else '>= 0'}")


@dataclass(frozen=True)
class Straight:
    """Straight of plan length ``length_m`` (m); curvature 0, no cant."""

    length_m: float

    def __post_init__(self) -> None:
        check_length("length_m", self.length_m)

    kappa_start = kappa_end = property(lambda self: 0.0, doc="Curvature at the element ends (1/m): 0.")
    roll_start_rad = roll_end_rad = property(lambda self: 0.0, doc="Roll at the element ends (rad): 0.")


@dataclass(frozen=True)
class Arc:
    """Circular arc of plan length ``length_m`` (m) and radius ``radius_m`` (m).

    ``turn`` = +1 turns left (curvature +1/R), -1 turns right (curvature -1/R).
    ``cant_rad`` (rad, >= 0): superelevation, raising the outer rail.
    """

    length_m: float
    radius_m: float
    turn: int = 1
    cant_rad: float = 0.0

    def __post_init__(self) -> None:
        check_length("length_m", self.length_m)
        check_length("radius_m", self.radius_m, positive=True)
        if self.turn not in (1, -1):
            raise ValueError(f"turn = {self.turn!r}: must be +1 (left) or -1 (right)")
        check_length("cant_rad", self.cant_rad)

    @property
    def kappa_start(self) -> float:
        """Curvature at the element start (1/m)."""
        return self.turn / self.radius_m

    @property
    def kappa_end(self) -> float:
        """Curvature at the element end (1/m)."""
        return self.turn / self.radius_m

    @property
    def roll_start_rad(self) -> float:
        """Roll of the guideway frame about t (rad, + raises the left side) at the start."""
        return -self.turn * self.cant_rad if self.cant_rad else 0.0

    roll_end_rad = roll_start_rad


@dataclass(frozen=True)
class Clothoid:
    """Transition of plan length ``length_m`` (m), curvature linear in s (1/m) from
    ``kappa_start`` to ``kappa_end``; the roll of the guideway frame (rad, signed as in the
    module docstring: + raises the left side) linear in s from ``roll_start_rad`` to
    ``roll_end_rad`` (the cant ramp from one curve to the next)."""

    length_m: float
    kappa_start: float
    kappa_end: float
    roll_start_rad: float = 0.0
    roll_end_rad: float = 0.0

    def __post_init__(self) -> None:
        check_length("length_m", self.length_m)
        if not all(map(math.isfinite, (self.kappa_start, self.kappa_end, self.roll_start_rad, self.roll_end_rad))):
            raise ValueError("clothoid curvatures and rolls must be finite")


Element = Union[Straight, Arc, Clothoid]


@dataclass(frozen=True)
class VerticalCurve:
    """A point of vertical intersection: from ``station_m`` (m) on the tangent grade is
    ``grade`` (rise over run); the previous grade turns into it over a parabolic vertical
    curve of radius ``radius_m`` (m) centred on ``station_m``, of plan length
    ``radius_m * |grade - previous grade|``. ``radius_m = 0``: no curve (only for equal grades)."""

    station_m: float
    grade: float
    radius_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.station_m) and math.isfinite(self.grade)):
            raise ValueError(f"station_m = {self.station_m!r}, grade = {self.grade!r}: must be finite")
        check_length("radius_m", self.radius_m)


class CurveSpan(NamedTuple):
    """A curve of the alignment for the trip planner's curve limits (:meth:`Alignment.curves`)."""

    from_m: float             #: station where the curvature starts (m)
    to_m: float               #: station where it ends (m)
    radius_m: float           #: tightest radius (m)
    cant_rad: float           #: cant at the tightest element (rad, >= 0)
    entry_clothoid_m: float   #: length of the clothoid leading into the curve (m), 0 if none
    arc_from_m: float         #: where its tightest element starts (m): the arc of clothoid-arc-clothoid
    arc_to_m: float           #: where that element ends (m)



def _bad(i: int, key: str, value, why: str) -> ValueError:
    return ValueError(f"track.elements[{i}].{key} = {value!r}: {why}")


def _check_keys(i: int, e: ElementParams) -> None:
    """Keys that the element's type does not take."""
    if e.type != "clothoid":
        for key in ("start_curvature_1_m", "end_curvature_1_m"):
            if getattr(e, key) is not None:
                raise _bad(i, key, getattr(e, key), "only a clothoid takes it")
    if e.type != "arc" and e.cant_rad:
        why = ("a clothoid's cant ramps between its neighbours': give cant_rad on the arcs" if e.type == "clothoid"
               else "a straight has no outer rail: cant goes on arcs")
        raise _bad(i, "cant_rad", e.cant_rad, why)
    if e.type == "arc" and e.radius_m <= 0:
        raise _bad(i, "radius_m", e.radius_m, "an arc needs radius_m > 0")


def _ends(table: list[ElementParams]) -> list[list]:
    """[start curvature, end curvature] (1/m) per element, None where a clothoid takes its neighbour's."""
    out = []
    for e in table:
        if e.type == "arc":
            k = (1.0 if e.turn == "left" else -1.0) / e.radius_m
            out.append([k, k])
        elif e.type == "straight":
            out.append([0.0, 0.0])
        else:
            out.append([e.start_curvature_1_m, e.end_curvature_1_m])
    return out


def _resolve_curvatures(table: list[ElementParams]) -> list[list[float]]:
    ends = _ends(table)
    n = len(table)
    for i, e in enumerate(table):
        if e.type != "clothoid":
            continue
        for side, j, other in ((0, i - 1, 1), (1, i + 1, 0)):
            if ends[i][side] is not None:
                continue
            if not 0 <= j < n:
                ends[i][side] = 0.0                      # the track ends on a straight extension
            elif ends[j][other] is None:
                key = ("start_curvature_1_m", "end_curvature_1_m")[side]
                raise ValueError(f"track.elements[{i}].{key}: missing: between two clothoids give the "
                                 "curvature at their joint")
            else:
                ends[i][side] = ends[j][other]
    return ends


def _rolls(table: list[ElementParams], lengths: list[float]) -> list[tuple[float, float]]:
    """(start, end) roll (rad) per element: arcs' from their cant, runs of clothoids ramped
    linearly between the rolls of the elements around the run."""
    fixed = [(-(1.0 if e.turn == "left" else -1.0) * e.cant_rad if e.type == "arc" and e.cant_rad else 0.0)
             for e in table]
    starts = [0.0]
    for length in lengths:
        starts.append(starts[-1] + length)
    rolls = [(r, r) for r in fixed]
    i, n = 0, len(table)
    while i < n:
        if table[i].type != "clothoid":
            i += 1
            continue
        j = i
        while j + 1 < n and table[j + 1].type == "clothoid":
            j += 1
        left = fixed[i - 1] if i > 0 else 0.0
        right = fixed[j + 1] if j + 1 < n else 0.0
        span = starts[j + 1] - starts[i]
        at = [left + (right - left) * (starts[k] - starts[i]) / span if span else left for k in range(i, j + 2)]
        for k in range(i, j + 1):
            rolls[k] = (at[k - i], at[k - i + 1])
        i = j + 1
    return rolls


def _joint_key(table: list[ElementParams], i: int, what: str) -> tuple[int, str, object]:
    """(element, key, value) to name for a step of ``what`` at the joint before element ``i``:
    the later element's key that sets it, else the earlier one's, else the later's type."""
    keys = {"curvature": {"arc": "radius_m", "clothoid": ("start_curvature_1_m", "end_curvature_1_m")},
            "cant": {"arc": "cant_rad"}}[what]
    for k, side in ((i, 0), (i - 1, 1)):
        key = keys.get(table[k].type)
        if isinstance(key, tuple):
            key = key[side]
        if key is not None:
            return k, key, getattr(table[k], key)
    return i, "type", table[i].type


def _check_steps(track: TrackParams, ends, rolls) -> None:
    table = track.elements
    s = 0.0
    for i in range(1, len(table)):
        s += table[i - 1].length_m
        dk = ends[i][0] - ends[i - 1][1]
        if abs(dk) > STEP_TOL and not track.allow_curvature_step:
            k, key, value = _joint_key(table, i, "curvature")
            raise _bad(k, key, value, f"the curvature steps from {ends[i - 1][1]:.6g} to {ends[i][0]:.6g} 1/m at "
                                      f"station {s:g} m (insert a clothoid, or set track.allow_curvature_step = true)")
        if abs(rolls[i][0] - rolls[i - 1][1]) > STEP_TOL:
            k, key, value = _joint_key(table, i, "cant")
            raise _bad(k, key, value, f"the cant steps from {abs(rolls[i - 1][1]):.6g} to {abs(rolls[i][0]):.6g} rad "
                                      f"at station {s:g} m (ramp it on a clothoid)")


def elements_from_params(track: TrackParams) -> list[Element]:
    """The :mod:`maglev_mj.track` elements of ``track.elements``, resolved (clothoid
    curvatures and rolls from their neighbours) and checked for continuity.

    Raises ValueError with a one-line message naming the element and key.
    """
    table = list(track.elements)
    for i, e in enumerate(table):
        _check_keys(i, e)
    ends = _resolve_curvatures(table)
    rolls = _rolls(table, [e.length_m for e in table])
    _check_steps(track, ends, rolls)
    out: list[Element] = []
    for e, (k0, k1), (r0, r1) in zip(table, ends, rolls):
        if e.type == "straight":
            out.append(Straight(e.length_m))
        elif e.type == "arc":
            out.append(Arc(e.length_m, e.radius_m, 1 if e.turn == "left" else -1, e.cant_rad))
        else:
            if not (math.isfinite(k0) and math.isfinite(k1)):
                raise ValueError(f"track.elements: clothoid curvatures must be finite, not {k0!r}, {k1!r}")
            out.append(Clothoid(e.length_m, k0, k1, r0, r1))
    return out
