"""The command line as a new user meets it: the README's commands on a headless machine, and the
bad inputs a first-time user types (each one line naming what is wrong, exit code 2)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _maglev(*args: str, env_drop: tuple[str, ...] = (), cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``python -m maglev_mj ARGS`` in a fresh process (``env_drop``: variables removed from its environment)."""
    env = {k: v for k, v in os.environ.items() if k not in env_drop}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "maglev_mj", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=300)


def test_snapshot_renders_offscreen_on_a_machine_without_a_display(tmp_path):
    # the README's `maglev snapshot` with neither DISPLAY nor MUJOCO_GL set (a server, a container, CI):
    # MuJoCo chooses its OpenGL backend on import, which load_scenario triggers before rendering,
    # so the package must pick EGL first; it used to fail with GLFW warnings and "cannot render"
    out = tmp_path / "curve.png"
    proc = _maglev("snapshot", "baseline", "--station", "60", "--out", str(out),
                   env_drop=("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(out)
    assert "GLFW" not in proc.stderr and proc.stderr.strip() == "", proc.stderr
    assert out.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_a_fault_case_line_rounds_its_numbers_and_says_whether_the_break_is_known():
    # `maglev faults` printed each broken limit with the full repr of a float
    # ("peak_decel_along_g = 0.43604068163539517") and did not say whether the break is one the
    # catalogue knows (as_catalogued) or a new finding
    from maglev_mj.faults.catalogue import CASES, check_limits, outcome_line

    case = next(c for c in CASES if c.name == "marks_lost_cruise")  # knows peak_decel_along_g broken
    row = {"case": case.name, "stayed_on_guideway": True, "least_lsm_gap_m": 0.0165, "least_lateral_clearance_m": 0.01,
           "peak_decel_along_g": 0.5395086006982162, "peak_accel_across_g": 0.2935, "peak_wheel_weights": 0.4}
    broken = check_limits(case, row)
    assert broken == ["peak_decel_along_g = 0.5395, needs <= 0.35: no harder than the EDS drag peak alone brakes"]
    known = {**row, "limits_hold": False, "limits_broken": broken[0], "as_catalogued": True}
    assert outcome_line(known) == f"marks_lost_cruise: {broken[0]} [as catalogued]"
    row["least_lateral_clearance_m"] = -0.007905344474170923  # a break the catalogue does not list
    broken = check_limits(case, row)
    assert broken[0] == ("least_lateral_clearance_m = -0.007905, needs >= 0: "
                         "the arrays stay within the guidance wheels' travel")
    new = {**row, "limits_hold": False, "limits_broken": "; ".join(broken), "as_catalogued": False}
    assert outcome_line(new).endswith("[not as catalogued]") and "\n" not in outcome_line(new)
    assert outcome_line({"case": "nominal", "limits_hold": True, "as_catalogued": True}) == "nominal: limits hold"


def _one_error_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("maglev: error: "), err
    return err[0]


@pytest.mark.parametrize("args", [
    ["run", "baseline", "--out", "{file}/run"],                       # a file in the way
    ["run", "baseline", "--out", "{file}/deeper/run"],                # ... further up
    ["run", "baseline", "--out", "{tmp}/new/run", "--rerun", "{file}/rec.rrd"],
    ["snapshot", "baseline", "--out", "{file}/shot.png"],
    ["sweep", "baseline", "--grid", "vehicle.mass_kg=6000,7000", "--out", "{file}/sweep"],
    ["modes", "baseline", "--speeds", "2", "--out", "{file}/modes"],
], ids=["run", "run-deeper", "rerun", "snapshot", "sweep", "modes"])
def test_an_out_path_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys, args):
    # these used to run the whole simulation and then fail at the write with a traceback
    # (FileExistsError / FileNotFoundError from mkdir or mkstemp) and exit code 1
    from maglev_mj.cli import main

    (tmp_path / "notes.txt").write_text("mine")
    argv = [a.format(file=tmp_path / "notes.txt", tmp=tmp_path) for a in args]
    assert main(argv) == 2
    line = _one_error_line(capsys)
    assert f"{tmp_path / 'notes.txt'} is not a directory" in line and "cannot be written" in line, line
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "new").exists()  # refused before anything was made


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc (nothing can be created in it)")
def test_an_out_path_in_a_place_nothing_can_be_created_is_refused(capsys):
    from maglev_mj.cli import main

    assert main(["run", "baseline", "--out", "/proc/maglev_mj_out"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("maglev: error: --out /proc/maglev_mj_out: cannot be written: nothing can be created in /proc")
    assert main(["run", "baseline", "--out", "/proc/maglev_mj_out", "--rerun", "/proc/x.rrd"]) == 2
    assert "--out /proc/maglev_mj_out" in _one_error_line(capsys)  # the first path refused is named


def test_list_of_a_directory_that_is_not_there_is_an_error(tmp_path, capsys):
    # `maglev list --dir /typo` printed "no scenarios in /typo" and exited 0
    from maglev_mj.cli import main

    assert main(["list", "--dir", str(tmp_path / "nope")]) == 2
    assert _one_error_line(capsys) == f"maglev: error: --dir {tmp_path / 'nope'}: no such directory"
    (tmp_path / "f.toml").write_text("")
    assert main(["list", "--dir", str(tmp_path / "f.toml")]) == 2
    assert _one_error_line(capsys).endswith("f.toml: not a directory")
    (tmp_path / "empty").mkdir()
    assert main(["list", "--dir", str(tmp_path / "empty")]) == 0  # a directory without scenarios is not an error
    assert capsys.readouterr().out.strip() == f"no scenarios in {tmp_path / 'empty'}"


@pytest.mark.parametrize("station, says", [("1e6", "leaves no room to run"), ("nan", "must be finite")])
def test_a_snapshot_station_off_the_track_is_named_as_typed(tmp_path, capsys, station, says):
    # was "maglev: error: shot.png: cannot render: ...profile.start_station_m = ...", as if OpenGL had failed
    from maglev_mj.cli import main

    assert main(["snapshot", "baseline", "--station", station, "--out", str(tmp_path / "shot.png")]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"maglev: error: --station {float(station):g}: ") and says in line, line
    assert "cannot render" not in line and not (tmp_path / "shot.png").exists()


def test_the_help_reads_as_plain_text_and_states_the_exit_codes(capsys):
    # `maglev --help` showed the module docstring's reST (``maglev``), and `maglev run --help` gave
    # exit code 1 only for a run that stopped early, not for one that did not do its trip
    from maglev_mj.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    top = capsys.readouterr().out
    assert "``" not in top and "Exit codes: 0" in top and "did not do its trip" in top
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    run_help = " ".join(capsys.readouterr().out.split())
    assert "without doing the trip" in run_help and "2: bad input" in run_help
    with pytest.raises(SystemExit):
        main(["snapshot", "--help"])
    assert "default: runs/snapshot.png" in " ".join(capsys.readouterr().out.split())


def test_a_directory_given_as_the_scenario_is_named_as_one(tmp_path, monkeypatch, capsys):
    # was "mydir: no such scenario file or shipped scenario", though mydir exists
    from maglev_mj.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "mydir" / "sub").mkdir(parents=True)
    for arg in ("mydir", "mydir/sub"):
        assert main(["check", arg]) == 2
        assert _one_error_line(capsys).startswith(f"maglev: error: {arg}: is a directory, not a scenario file")
    (tmp_path / "baseline").mkdir()  # a directory of the shipped scenario's name (say, an --out): the shipped one runs
    assert main(["check", "baseline"]) == 0
    assert capsys.readouterr().out.startswith("# baseline (")


def test_a_fault_case_the_scenario_cannot_have_says_why(tmp_path, capsys):
    # the N-1 case needs a neighbouring substation: on the test track (one) it is not "unknown", it needs two
    from maglev_mj.cli import main

    assert main(["faults", "baseline", "--cases", "substation_trip_back_fed_top_speed", "--out",
                 str(tmp_path / "f")]) == 2
    line = _one_error_line(capsys)
    assert "substation_trip_back_fed_top_speed needs 2 substations" in line and "has one" in line
    assert not (tmp_path / "f").exists()
