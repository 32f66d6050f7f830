"""maglev_mj: a 6-DOF MuJoCo simulator of the GA Urban Maglev test vehicle.

Halbach-array EDS levitation over a ladder track, a PM linear synchronous motor that
propels, guides and (through the inverter angle) stabilises the vehicle vertically, and
the vector controller that closes the loop at the PWM rate.
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

import numba as _numba


def _numba_cache_dir() -> _Path:
    """Where numba caches the compiled kernels: one directory per version of the sources.

    numba's own cache notices edits to the file of a cached function but not to the files
    of the functions it calls (the compiled loop inlines the controller, the plant ...), so
    the cache is keyed by a hash of every source file of the package: edit any model and
    the next run recompiles (about a minute), never runs stale code. ``MAGLEV_CACHE_DIR``
    moves the cache (default ``$XDG_CACHE_HOME/maglev_mj`` or ``~/.cache/maglev_mj``).
    """
    digest = _hashlib.sha256()
    here = _Path(__file__).resolve().parent
    for path in sorted(here.rglob("*.py")):
        digest.update(path.relative_to(here).as_posix().encode())
        digest.update(path.read_bytes())
    base = _os.environ.get("MAGLEV_CACHE_DIR") or _Path(
        _os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache") / "maglev_mj"
    return _Path(base) / f"numba-{_numba.__version__}-{digest.hexdigest()[:16]}"


_numba.config.CACHE_DIR = str(_numba_cache_dir())  # before any kernel module is imported

from .params import Params, ScenarioError, load_scenario  # noqa: E402
from .results import Result, load_result  # noqa: E402


def build_model(params: Params):
    """Compile the MuJoCo model (vehicle + guideway) for ``params`` -> ``mujoco.MjModel``."""
    from .model import build_model as _build

    return _build(params)


def __getattr__(name: str):
    # run_scenario lives in .sim, which imports the whole simulator: load it on first use
    if name == "run_scenario":
        from .sim import run_scenario

        return run_scenario
    if name == "sweep":
        # importing the submodule binds maglev_mj.sweep to the module: bind the function over it
        from .sweep import sweep

        globals()["sweep"] = sweep
        return sweep
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = ["Params", "Result", "ScenarioError", "build_model", "load_result", "load_scenario", "run_scenario",
           "sweep", "__version__"]
