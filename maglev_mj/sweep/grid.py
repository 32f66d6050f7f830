"""The design of a sweep: the swept axes (parsed from ``--grid`` values) and the cases over them.

VALUES is a comma list of items, each a TOML literal (``0,0.005,0.01``, ``y,delta``) or an
inclusive range ``start:stop:step`` (``6000:11500:500``; ``stop`` is included when it lands
on the grid, computed in decimal so ``0:0.3:0.1`` ends at exactly 0.3) or ``start:stop`` with
a step of 1 (``track.irregularity.seed=0:20``: the 21 seeds 0 to 20). Several axes form
the full factorial (the first varies slowest). With ``sample=N`` a Latin hypercube
(:class:`scipy.stats.qmc.LatinHypercube`) of N cases is drawn instead: a float parameter given
as one range is sampled uniformly over ``[start, stop]`` (rounded to 6 significant digits, the
step unused); any other axis (a list, an integer range) is sampled over its values, each
equally likely.
"""

from __future__ import annotations

import decimal
import itertools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..params import Params, ScenarioError, value_at

__all__ = ["MAX_CASES", "Axis", "axes_from", "check_axes", "check_design", "fmt", "make_cases", "parse_grid",
           "parse_values"]

#: Most cases one sweep may have (a typo in a range should not start a million runs).
MAX_CASES = 100_000


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its dotted key and its values.

    ``values``: the discrete values in order (a grid uses them all). ``interval``: ``(start,
    stop)`` when the axis was given as a single range, which a Latin-hypercube sample of a
    float parameter draws from continuously. ``spec``: the text it was given as.
    """

    key: str
    values: tuple
    interval: tuple[float, float] | None = None
    spec: str = ""


def _split_items(text: str) -> list[str]:
    """Split on commas outside brackets (a list-valued item ``[1, 2]`` stays whole)."""
    items, depth, start = [], 0, 0
    for i, c in enumerate(text):
        if c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [s.strip() for s in items]


def _literal(raw: str, where: str) -> Any:
    """A TOML literal; a plain decimal number TOML refuses (``.5``); a bare word as a string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        d = decimal.Decimal(raw)
    except decimal.InvalidOperation:
        d = None
    if d is not None and d.is_finite():
        return float(d)
    if raw and all(c.isalnum() or c in "_-." for c in raw):
        return raw
    raise ScenarioError(f"{where}: {raw!r} is not a TOML value")


def _decimal(part: str, where: str) -> decimal.Decimal:
    try:
        d = decimal.Decimal(part.strip().replace("_", ""))
    except decimal.InvalidOperation:
        raise ScenarioError(f"{where}: {part.strip()!r} is not a number") from None
    if not d.is_finite():
        raise ScenarioError(f"{where}: {part.strip()!r} is not a finite number")
    return d


def _range_values(item: str, where: str) -> tuple[list, tuple[float, float]]:
    parts = item.split(":")
    if len(parts) == 2:  # start:stop, step 1 (seeds: 0:20)
        parts.append("1")
    if len(parts) != 3:
        raise ScenarioError(f"{where}: range {item!r}: expected start:stop:step or start:stop")
    start, stop, step = (_decimal(p, where) for p in parts)
    if step == 0:
        raise ScenarioError(f"{where}: range {item!r}: the step must not be 0")
    span = stop - start
    if span != 0 and (span > 0) != (step > 0):
        raise ScenarioError(f"{where}: range {item!r}: a step of {step} never reaches {stop} from {start}")
    count = int(span / step) + 1  # exact in decimal: stop is included when it lands on the grid
    if count > MAX_CASES:
        raise ScenarioError(f"{where}: range {item!r} has {count} values; at most {MAX_CASES}")
    integral = all(("." not in p and "e" not in p.lower()) for p in parts)
    values = [start + i * step for i in range(count)]
    values = [int(v) for v in values] if integral else [float(v) for v in values]
    return values, (float(start), float(stop))


def parse_values(text: str, *, where: str = "--grid") -> tuple[list, tuple[float, float] | None]:
    """Parse VALUES -> (values, interval).

    ``text``: comma-separated items, each a TOML literal or an inclusive range
    ``start:stop:step``. ``interval`` is ``(start, stop)`` if ``text`` is one range, else
    ``None``. ``where`` prefixes error messages (:class:`ScenarioError`, one line).
    """
    if not text.strip():
        raise ScenarioError(f"{where}: no values")
    values: list = []
    interval = None
    items = _split_items(text)
    for item in items:
        if not item:
            raise ScenarioError(f"{where}: empty item in {text!r}")
        if ":" in item and not item.startswith(("[", "{", '"', "'")):
            vals, interval = _range_values(item, where)
            values.extend(vals)
        else:
            values.append(_literal(item, where))
    if len(items) > 1:
        interval = None
    return values, interval


def parse_grid(item: str, *, option: str = "--grid") -> Axis:
    """Parse one ``section.key=VALUES`` option -> :class:`Axis` (the key is checked later)."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"{option} {item}: expected section.key=VALUES")
    values, interval = parse_values(raw, where=f"{option} {item}")
    return Axis(key=key, values=tuple(values), interval=interval, spec=raw.strip())


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars (the parameter validation wants int/float/str/bool)."""
    item = getattr(value, "item", None)
    if callable(item) and not isinstance(value, (list, tuple, str)):
        try:
            return item()
        except (TypeError, ValueError):
            return value
    return value


def axes_from(grid: Mapping[str, Any] | Sequence[str] | str) -> list[Axis]:
    """The axes of ``grid``: ``{"section.key": VALUES or [values]}``, ``["section.key=VALUES", ...]``
    or one such string. Refuses (one line) no axis and an axis given twice."""
    if isinstance(grid, str):
        grid = [grid]
    axes: list[Axis] = []
    if isinstance(grid, Mapping):
        for key, spec in grid.items():
            if isinstance(spec, str):
                values, interval = parse_values(spec, where=f"grid {key}")
                axes.append(Axis(str(key), tuple(values), interval, spec))
            else:
                values = tuple(_plain(v) for v in spec)
                if not values:
                    raise ScenarioError(f"grid {key}: no values")
                axes.append(Axis(str(key), values, None, ",".join(map(str, values))))
    else:
        axes = [a if isinstance(a, Axis) else parse_grid(a) for a in grid]
    if not axes:
        raise ScenarioError("--grid: give at least one section.key=VALUES")
    seen = set()
    for a in axes:
        if a.key in seen:
            raise ScenarioError(f"--grid {a.key}={a.spec}: {a.key} is swept twice")
        seen.add(a.key)
    return axes


def _field_default(base: Params, axis: Axis) -> Any:
    """The value of ``axis.key`` (``section.key`` or ``section.table.key``) in ``base``."""
    sec, dot, name = axis.key.partition(".")
    table = base.to_dict()
    where = f"--grid {axis.key}={axis.spec}"
    if not dot or sec not in table:
        raise ScenarioError(f"{where}: unknown section {sec!r} (known: {', '.join(table)})")
    sub, dot, key = name.partition(".")
    if sub not in table[sec] or (dot and not isinstance(table[sec][sub], dict)):
        raise ScenarioError(f"{where}: unknown key {sub!r} in [{sec}] (known: {', '.join(table[sec])})")
    if dot and key not in table[sec][sub]:
        raise ScenarioError(f"{where}: unknown key {key!r} in [{sec}.{sub}] (known: {', '.join(table[sec][sub])})")
    if not dot and isinstance(table[sec][sub], dict):
        raise ScenarioError(f"{where}: [{sec}.{sub}] is a table: sweep one of its keys ({sec}.{sub}.KEY)")
    return value_at(table, axis.key)


def check_axes(base: Params, axes: Sequence[Axis], overrides: Mapping[str, Any] | None, *,
               sample: int | None = None) -> None:
    """Refuse (:class:`ScenarioError`, one line) an axis ``base`` has no field for, or one also overridden; and,
    without ``sample``, a float parameter given a range without its step (``6000:11500``: step 1, thousands of
    cases, is a forgotten step; ``start:stop`` is for integers such as seeds, or the interval a sample draws from)."""
    for a in axes:
        default = _field_default(base, a)
        if overrides and a.key in overrides:
            raise ScenarioError(f"--grid {a.key}={a.spec}: {a.key} is also set with --set")
        two_part = [it for it in _split_items(a.spec) if ":" in it and not it.startswith(("[", "{", '"', "'"))
                    and len(it.split(":")) == 2]
        if sample is None and isinstance(default, float) and two_part:
            raise ScenarioError(f"--grid {a.key}={a.spec}: range {two_part[0]!r} has no step, and {a.key} is a "
                                "float: give start:stop:step (start:stop steps by 1, for integers such as seeds)")


def check_design(axes: Sequence[Axis], *, sample: int | None, seed: int | None) -> int:
    """Refuse a bad ``sample``/``seed`` or a factorial over :data:`MAX_CASES`; returns the seed to use (default 0)."""
    if sample is not None:
        if isinstance(sample, bool) or not isinstance(sample, int) or sample < 1:
            raise ScenarioError(f"--sample {sample}: expected a number of cases >= 1")
        if sample > MAX_CASES:
            raise ScenarioError(f"--sample {sample}: at most {MAX_CASES} cases")
    elif seed is not None:
        raise ScenarioError(f"--seed {seed}: only with --sample")
    seed = 0 if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"--seed {seed}: expected an integer >= 0")
    n_combos = math.prod(len(a.values) for a in axes)
    if sample is None and n_combos > MAX_CASES:
        raise ScenarioError(f"--grid: {n_combos} cases; at most {MAX_CASES} (or use --sample)")
    return seed


def _sig6(x: float) -> float:
    return float(f"{x:.6g}")


def make_cases(axes: Sequence[Axis], *, sample: int | None = None, seed: int = 0,
               base: Params | None = None) -> list[dict[str, Any]]:
    """The overrides of every case: the full factorial of ``axes``, or an ``sample``-point
    Latin hypercube (seeded by ``seed``) when ``sample`` is given.

    The first axis varies slowest. In a sample, a float parameter (its type read from
    ``base``, default :class:`Params`) whose axis is one range is drawn uniformly over the
    range; every other axis picks among its values.
    """
    base = base or Params()
    if sample is None:
        return [dict(zip([a.key for a in axes], combo)) for combo in itertools.product(*[a.values for a in axes])]
    from scipy.stats import qmc

    try:
        engine = qmc.LatinHypercube(d=len(axes), rng=seed)
    except TypeError:  # scipy < 1.15
        engine = qmc.LatinHypercube(d=len(axes), seed=seed)
    u = engine.random(sample)
    continuous = [a.interval is not None and isinstance(_field_default(base, a), float) for a in axes]
    cases = []
    for row in u:
        case = {}
        for a, x, cont in zip(axes, row, continuous):
            if cont:
                lo, hi = a.interval
                case[a.key] = _sig6(lo + float(x) * (hi - lo))
            else:
                case[a.key] = a.values[min(int(x * len(a.values)), len(a.values) - 1)]
        cases.append(case)
    return cases



def fmt(v: Any) -> str:
    """A parameter value as the command line would give it (``6000``, ``0.005``, ``delta``)."""
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str):
        return json.dumps(v) if (not v or any(c.isspace() for c in v)) else v
    return json.dumps(v)
