"""The wheel carries the models and scenarios, and an installed package finds them from anywhere."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from maglev_mj import resources
from maglev_mj.params import ScenarioError

ROOT = Path(__file__).resolve().parent.parent
MODELS = sorted(p.name for p in (ROOT / "models").glob("*.xml"))
SCENARIOS = sorted(p.name for p in (ROOT / "scenarios").glob("*.toml"))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the sources (the build never writes into the checkout)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for folder in ("maglev_mj", "models", "scenarios"):
        shutil.copytree(ROOT / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (whl,) = out.glob("maglev_mj-*.whl")
    return whl


def test_the_wheel_holds_every_model_scenario_and_module(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert MODELS and SCENARIOS
    for name in MODELS:
        assert f"maglev_mj/models/{name}" in names, name
    for name in SCENARIOS:
        assert f"maglev_mj/scenarios/{name}" in names, name
    for path in (ROOT / "maglev_mj").rglob("*.py"):
        assert path.relative_to(ROOT).as_posix() in names, path
    assert not any(n.startswith(("models/", "scenarios/", "tests/")) for n in names)  # nothing at the top level


def test_an_installed_package_finds_its_files_from_any_directory(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)  # what pip puts in site-packages
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "MPLBACKEND": "Agg"}
    code = ("import maglev_mj.resources as r, sys; "
            "print(r.models_dir()); print(r.scenarios_dir()); print(r.resolve_scenario('baseline'))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    models, scenarios, baseline = map(Path, proc.stdout.split())
    assert models == site / "maglev_mj" / "models" and scenarios == site / "maglev_mj" / "scenarios"
    assert baseline == scenarios / "baseline.toml"
    listing = subprocess.run([sys.executable, "-m", "maglev_mj", "list"], cwd=elsewhere, env=env,
                             capture_output=True, text=True)
    assert listing.returncode == 0, listing.stderr
    assert [line.split()[0] for line in listing.stdout.splitlines()] == [Path(n).stem for n in SCENARIOS]
    check = subprocess.run([sys.executable, "-m", "maglev_mj", "check", "baseline", "--set", "vehicle.mass_kg=6000"],
                           cwd=elsewhere, env=env, capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert "mass_kg = 6000.0" in check.stdout


def test_a_checkout_uses_its_own_folders():
    # editable install or the repository on sys.path: the top-level folders, never a copy
    assert resources.models_dir() == ROOT / "models"
    assert resources.scene_xml() == ROOT / "models" / "scene.xml"
    assert resources.scenarios_dir() == ROOT / "scenarios"
    assert resources.scenario_names() == [Path(n).stem for n in SCENARIOS]


def test_a_scenario_by_name_by_path_or_neither(tmp_path):
    assert resources.resolve_scenario("baseline") == ROOT / "scenarios" / "baseline.toml"
    assert resources.resolve_scenario("baseline.toml") == ROOT / "scenarios" / "baseline.toml"
    own = tmp_path / "mine.toml"
    own.write_text("[vehicle]\nmass_kg = 7000.0\n")
    assert resources.resolve_scenario(own) == own
    for bad in ("nosuch", "scenarios/nosuch.toml", "baseline.txt"):
        with pytest.raises(ScenarioError) as err:
            resources.resolve_scenario(bad)
        msg = str(err.value)
        assert msg.startswith(f"{bad}: ") and "\n" not in msg
        assert ", ".join(n.removesuffix(".toml") for n in SCENARIOS) in msg  # the shipped names
