"""Where the shipped files are: the MJCF models and the scenarios.

The repository's top-level ``models/`` and ``scenarios/`` are their only source. The build
maps them into the package (``maglev_mj/models``, ``maglev_mj/scenarios`` in the wheel; see
``[tool.setuptools]`` in pyproject.toml), where :mod:`importlib.resources` finds them after
an ordinary install. Running from a source checkout (an editable install, or the repository
on ``sys.path``) the repository's own folders are used, so an edited model or scenario takes
effect at once and no stale copy can shadow it.

Every user of the models and scenarios goes through this module.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from .errors import ScenarioError

__all__ = ["models_dir", "resolve_scenario", "scenario_names", "scenario_path", "scenarios_dir", "scene_xml"]

_PACKAGE = Path(__file__).resolve().parent


def _shipped(name: str) -> Path:
    """The folder ``name`` (``"models"`` or ``"scenarios"``): the checkout's or the installed package's."""
    checkout = _PACKAGE.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / name).is_dir():
        return checkout / name
    # an installed wheel is unpacked on disk, so the resource is a real directory
    return Path(str(importlib.resources.files(__package__) / name))


def models_dir() -> Path:
    """The directory of the MJCF files (``scene.xml`` includes ``vehicle.xml``)."""
    return _shipped("models")


def scene_xml() -> Path:
    """The MJCF scene every model is built from."""
    return models_dir() / "scene.xml"


def scenarios_dir() -> Path:
    """The directory of the shipped scenario TOML files."""
    return _shipped("scenarios")


def scenario_names() -> list[str]:
    """The shipped scenarios' names (file stems), sorted."""
    return sorted(path.stem for path in scenarios_dir().glob("*.toml"))


def scenario_path(name: str) -> Path:
    """The file of the shipped scenario ``name`` (``"baseline"`` or ``"baseline.toml"``).

    Raises :class:`~maglev_mj.errors.ScenarioError` (one line listing the shipped names) if
    there is none of that name.
    """
    stem = name[: -len(".toml")] if name.endswith(".toml") else name
    path = scenarios_dir() / f"{stem}.toml"
    if "/" in stem or "\\" in stem or not path.is_file():
        raise ScenarioError(f"{name}: no such scenario file or shipped scenario; shipped: "
                            f"{', '.join(scenario_names()) or '(none)'}")
    return path


def resolve_scenario(name_or_path: str | Path) -> Path:
    """A scenario argument as a file: an existing path as given, else the shipped scenario of that name.

    ``"scenarios/baseline.toml"`` (a file that exists) -> that file; ``"baseline"`` -> the
    shipped ``baseline.toml``; anything else raises :class:`~maglev_mj.errors.ScenarioError`.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    what = "is a directory, not a scenario file" if path.is_dir() else "no such scenario file"
    if path.suffix not in ("", ".toml") or len(path.parts) > 1:
        raise ScenarioError(f"{name_or_path}: {what}; shipped scenarios: {', '.join(scenario_names()) or '(none)'}")
    if path.is_dir() and not (scenarios_dir() / f"{path.stem}.toml").is_file():  # a shipped name wins over a directory
        raise ScenarioError(f"{name_or_path}: {what} (nor a shipped scenario's name); shipped: "
                            f"{', '.join(scenario_names()) or '(none)'}")
    return scenario_path(str(name_or_path))
