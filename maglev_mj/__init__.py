"""maglev_mj: a 6-DOF MuJoCo simulator of the GA Urban Maglev test vehicle.

Halbach-array EDS levitation over a ladder track, a PM linear synchronous motor that
propels, guides and (through the inverter angle) stabilises the vehicle vertically, and
the vector controller that closes the loop at the PWM rate.
"""

import hashlib as _hashlib
import os as _os
import sys as _sys
from pathlib import Path as _Path

import numba as _numba

# the constants submodules may read from the package (tests/test_layers.py: FACADE_CONSTANTS) are
# defined before any submodule is imported
__version__ = "0.1.0"

# modules whose code never runs compiled: editing them needs no recompilation
# (channels.py is engine: the recorder's column map is compiled in)
_NOT_ENGINE = {"__init__.py", "__main__.py", "cli.py", "sweep", "pool.py", "plots.py", "viewer.py", "validate",
               "results.py", "render.py", "comfort.py", "metrics.py", "resources.py", "atomic.py",
               "output.py", "first_run.py", "guards.py", "terminal.py", "errors.py", "lift_bound.py",
               "trip_plots.py", "line_plots.py", "modes", "faults", "sections_study.py", "guideway_study.py",
               "wind_study.py", "gym_registry.py", "bench", "env"}  # the env's two kernels (observation, reward) call nothing of another file: numba's own check
#: modules inside an engine package that hold no kernel (their edits need no recompilation)
_NOT_ENGINE_FILES = {"train/line.py", "train/line_report.py"}


def _engine_digest() -> str:
    """16 hex digits of SHA-256 over the sources of every module the compiled kernels come from."""
    digest = _hashlib.sha256()
    here = _Path(__file__).resolve().parent
    for path in sorted(here.rglob("*.py")):
        if path.relative_to(here).parts[0] in _NOT_ENGINE or path.relative_to(here).as_posix() in _NOT_ENGINE_FILES:
            continue  # a top-level module or package, or a kernel-free module of an engine package
        digest.update(path.relative_to(here).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


ENGINE_DIGEST = _engine_digest()


def _numba_cache_dir() -> _Path:
    """Where numba caches the compiled kernels: one directory per version of the engine sources.

    numba's own cache notices edits to the file of a cached function but not to the files
    of the functions it calls (the compiled loop inlines the controller, the plant ...), so
    the cache is keyed by :data:`ENGINE_DIGEST`: edit any model and the next run recompiles
    (about a minute), never runs stale code. ``MAGLEV_CACHE_DIR`` moves the cache (default
    ``$XDG_CACHE_HOME/maglev_mj`` or ``~/.cache/maglev_mj``).
    """
    base = _os.environ.get("MAGLEV_CACHE_DIR") or _Path(
        _os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache") / "maglev_mj"
    return _Path(base) / f"numba-{_numba.__version__}-{ENGINE_DIGEST}"


_numba.config.CACHE_DIR = str(_numba_cache_dir())  # before any kernel module is imported

# MuJoCo picks its OpenGL backend once, when it is imported (load_scenario imports it): with no
# display GLFW cannot open a context, so default to EGL (offscreen) here, before any submodule
# imports mujoco -- else `maglev snapshot` and maglev_mj.render.snapshot fail on a headless machine.
# Only where libEGL is there: `import mujoco` with MUJOCO_GL=egl loads it, and a machine without it
# would then fail to import the package at all (the simulator needs no OpenGL; a snapshot then says so)
if ("MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY")
        and not _os.environ.get("WAYLAND_DISPLAY") and _sys.platform.startswith("linux")):
    import ctypes.util as _ctypes_util

    if _ctypes_util.find_library("EGL"):
        _os.environ["MUJOCO_GL"] = "egl"

from .params import Params, ScenarioError, load_scenario  # noqa: E402
from . import track as _track  # noqa: E402,F401  (adds the alignment check to load_scenario)
from . import irregularity as _irregularity  # noqa: E402,F401  (adds the [track.irregularity] check)
from . import lift_bound as _lift_bound  # noqa: E402,F401  (adds the mass bound to load_scenario)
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
    if name == "sweep":  # the package (its function is maglev_mj.sweep.sweep), imported on first use
        import importlib

        return importlib.import_module(".sweep", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


from . import gym_registry as _gym_registry  # noqa: E402

_gym_registry.install_hook()  # the Gymnasium tasks, if gymnasium is installed: on its import, never importing it

#: what results depend on: the release and the engine sources (sweep case keys use it)
ENGINE_VERSION = f"{__version__}+{ENGINE_DIGEST}"

__all__ = ["Params", "Result", "ScenarioError", "build_model", "load_result", "load_scenario", "run_scenario",
           "sweep", "__version__"]
