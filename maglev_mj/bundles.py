"""Named bundles for the compiled kernels: built by keyword, checked against their field types.

Each subsystem hands the compiled loop one :class:`typing.NamedTuple` of its arrays and
constants (numba passes NamedTuples of arrays and scalars as one argument and reads their
fields by name, at no cost). The fields are annotated with numba types, e.g.
``seg: float64[:, :]``; :func:`bundle` builds one by keyword and checks every field before
anything is compiled or run, so a missing field, a stray one, or an array of the wrong dtype
or dimension is a one-line :class:`TypeError` naming the bundle and the field -- never a
silently different specialisation of the kernel.

:func:`index_map` turns a tuple of names into a NamedTuple of their positions: the named
columns and rows of a status or record vector (``tot[TOT.centre_station_m]``), which numba
reads as compile-time constants.
"""

from __future__ import annotations

import sys
from typing import NamedTuple

import numba
import numpy as np
from numba import types as nt

__all__ = ["bundle", "index_map", "field_types", "named_vector", "inlined"]

#: The decorator of a compiled kernel that the loops call (``@inlined``): compiled once per signature and
#: cached, allocating nothing (``_nrt=False``), its machine code inlined by LLVM into each caller
#: (``forceinline``), so a loop runs it without a call. numba's own inlining (``inline="always"``) typed
#: the callee again inside every caller, and typed the whole caller again at every inlined call: the
#: compiled loop took 139 s of CPU to compile that way, 54 s this way, at the same speed and to the same
#: bits (docs/guide/performance.md, "Compile time"). A kernel that returns an array it did not get as an
#: argument (a field of a bundle) cannot be compiled without reference counting: it stays numba-inlined.
inlined = numba.njit(cache=True, _nrt=False, forceinline=True)


def index_map(type_name: str, names) -> NamedTuple:
    """A NamedTuple ``type_name`` whose fields are ``names`` and whose values are 0, 1, 2, ..."""
    names = list(names)
    return NamedTuple(type_name, [(n, int) for n in names])(*range(len(names)))


def named_vector(index: NamedTuple, **values: float) -> np.ndarray:
    """A float vector laid out by ``index`` (an :func:`index_map`), every entry given by name."""
    names = index._fields
    if set(values) != set(names):
        raise TypeError(f"{type(index).__name__}: missing {sorted(set(names) - set(values))}, "
                        f"unknown {sorted(set(values) - set(names))}")
    return np.array([float(values[n]) for n in names])


def field_types(cls) -> dict[str, object]:
    """Field name -> declared numba type (or nested bundle class) of a bundle class."""
    cached = cls.__dict__.get("_numba_field_types")
    if cached is None:
        namespace = dict(vars(nt))
        namespace.update(vars(sys.modules[cls.__module__]))
        cached = {}
        for name in cls._fields:
            hint = cls.__annotations__[name]
            text = getattr(hint, "__forward_arg__", hint)  # NamedTuple keeps string annotations as ForwardRef
            cached[name] = eval(text, namespace) if isinstance(text, str) else text
        type.__setattr__(cls, "_numba_field_types", cached)
    return cached


def _check(cls_name: str, name: str, expected, value):
    where = f"{cls_name}.{name}"
    if isinstance(expected, type) and issubclass(expected, tuple) and hasattr(expected, "_fields"):
        if not isinstance(value, expected):
            raise TypeError(f"{where}: expected a {expected.__name__} bundle, got {type(value).__name__}")
        return value
    if isinstance(expected, nt.Array):
        if not isinstance(value, np.ndarray):
            raise TypeError(f"{where}: expected an array of {expected.dtype}, got {type(value).__name__}")
        if value.dtype != np.dtype(str(expected.dtype)) or value.ndim != expected.ndim:
            raise TypeError(f"{where}: expected {expected.ndim}-d {expected.dtype}, "
                            f"got {value.ndim}-d {value.dtype} of shape {value.shape}")
        return value
    if expected == nt.boolean:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{where}: expected a bool, got {value!r}")
        return bool(value)
    if isinstance(expected, nt.Integer):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"{where}: expected an integer, got {value!r}")
        return int(value)
    if isinstance(expected, nt.Complex):
        if not isinstance(value, (int, float, complex, np.number)) or isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{where}: expected a complex number, got {value!r}")
        return complex(value)
    if isinstance(expected, nt.Float):
        if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{where}: expected a float, got {value!r}")
        return float(value)
    raise TypeError(f"{where}: unsupported declared type {expected!r}")


def bundle(cls, **fields):
    """``cls(**fields)`` after checking that every field is given, and is of its declared type.

    Arrays must match the declared dtype and dimension exactly (they are not copied: the
    kernels update many in place); scalars are converted to the declared float, int,
    complex or bool. Raises :class:`TypeError` naming the bundle and the field.
    """
    types_ = field_types(cls)
    missing = [n for n in types_ if n not in fields]
    extra = [n for n in fields if n not in types_]
    if missing or extra:
        raise TypeError(f"{cls.__name__}: missing fields {missing}, unknown fields {extra}")
    return cls(**{n: _check(cls.__name__, n, t, fields[n]) for n, t in types_.items()})

