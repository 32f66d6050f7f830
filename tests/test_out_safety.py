"""Nothing lost: ``--out`` replaces only a directory maglev_mj wrote (its ``.maglev_mj`` marker), ``--force`` or not.

The command-line cases run the static-lift stand (no compiled loop, about a second) or are refused
before any work; every refusal is one line on stderr with exit code 2, and what was there is left
byte for byte as it was.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from maglev_mj.atomic import (MARKER_FILE, OutputRefused, atomic_directory, claim_directory, results_kind,
                              write_marker)
from maglev_mj.cli import main

pytestmark = pytest.mark.xdist_group("cli")


def run(*args: str) -> list[str]:
    return ["run", "static_lift", "--no-plots", *args]


def one_error_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith("maglev: error: ")
    return err[0]


def snapshot_of(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------------- the command line

@pytest.mark.parametrize("command", [
    run("--force"),
    ["validate", "--quick", "--force"],
    ["modes", "baseline", "--speeds", "2", "--force"],
    ["faults", "baseline", "--force"],
    ["sweep", "baseline", "--grid", "vehicle.mass_kg=6000,9000"],
    ["guideway", "elevated", "--speeds", "20", "--force"],
    ["sections", "baseline", "--lengths", "2:3:1", "--force"],
    ["bench", "--tasks", "baseline", "--force"],
])
def test_a_regular_file_given_as_out_is_refused_and_kept(tmp_path, capsys, command):
    victim = tmp_path / "victim.txt"
    victim.write_text("my notes\n")
    assert main([*command, "--out", str(victim)]) == 2
    line = one_error_line(capsys)
    assert str(victim) in line and "is a file" in line
    assert victim.read_text() == "my notes\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["victim.txt"]  # no temporary left either


@pytest.mark.parametrize("force", [False, True])
def test_a_non_empty_directory_of_the_users_is_never_replaced(tmp_path, capsys, force):
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "keep.txt").write_text("keep")
    (mine / "sub" / "data.csv").write_text("1,2\n")
    before = snapshot_of(mine)
    assert main(run("--out", str(mine), *(["--force"] if force else []))) == 2
    line = one_error_line(capsys)
    assert "not a directory maglev_mj wrote" in line and MARKER_FILE in line
    assert snapshot_of(mine) == before


def test_its_own_results_directory_is_replaced_with_force_only(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(run("--out", str(out))) == 0
    marker = json.loads((out / MARKER_FILE).read_text())
    assert marker["kind"] == "run" and marker["maglev_mj"]
    capsys.readouterr()
    (out / "summary.json").write_text("{}")  # to see it replaced
    assert main(run("--out", str(out))) == 2
    assert "use --force" in one_error_line(capsys)
    assert (out / "summary.json").read_text() == "{}"
    assert main(run("--out", str(out), "--force")) == 0
    assert json.loads((out / "summary.json").read_text())["completed"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # the old one is gone, no temporary left


def test_an_empty_directory_is_filled_without_force(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert main(run("--out", str(out))) == 0
    assert (out / "summary.json").is_file() and results_kind(out) == "run"


def test_a_results_directory_of_another_kind_is_not_replaced(tmp_path, capsys):
    sweep_dir = tmp_path / "sweep"
    sweep_dir.mkdir()
    write_marker(sweep_dir, "sweep")
    (sweep_dir / "cases.csv").write_text("hours of work\n")
    assert main(run("--out", str(sweep_dir), "--force")) == 2
    assert "sweep directory, not a results directory" in one_error_line(capsys)
    assert (sweep_dir / "cases.csv").read_text() == "hours of work\n"


def test_a_recording_and_a_snapshot_replace_only_their_own_files(tmp_path, capsys):
    rrd = tmp_path / "notes.rrd"
    rrd.write_text("not a recording")
    assert main(run("--out", str(tmp_path / "r"), "--rerun", str(rrd), "--force")) == 2
    assert "not a rerun recording maglev_mj wrote" in one_error_line(capsys)
    assert rrd.read_text() == "not a recording"
    png = tmp_path / "photo.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n my holiday")
    assert main(["snapshot", "baseline", "--out", str(png), "--force"]) == 2
    assert "not a snapshot maglev_mj wrote" in one_error_line(capsys)
    assert png.read_bytes() == b"\x89PNG\r\n\x1a\n my holiday"
    assert main(["snapshot", "baseline", "--out", str(tmp_path / "shot.jpg")]) == 2
    assert "must end in .png" in one_error_line(capsys)


# --------------------------------------------------------------------------- the rule itself

LEGACY_RUN = ("summary.json", "channels.parquet", "scenario.toml", "figure5.png", "recording.rrd")


def test_results_directories_from_before_the_marker_are_recognised_by_their_layout(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    for name in LEGACY_RUN:
        (old / name).write_text("x")
    assert results_kind(old) == "run"
    assert claim_directory(old, kind="run", force=True) == old
    # a file of the user's beside them makes the directory theirs
    (old / "notes.txt").write_text("mine")
    assert results_kind(old) is None
    with pytest.raises(OutputRefused, match="not a directory maglev_mj wrote"):
        claim_directory(old, kind="run", force=True)
    # and an older sweep directory (sweep.json, tables, cases/, plots/) is one
    sweep = tmp_path / "sweep"
    (sweep / "cases" / "abc").mkdir(parents=True)
    (sweep / "plots").mkdir()
    for name in ("sweep.json", "cases.csv", "cases.parquet"):
        (sweep / name).write_text("x")
    assert results_kind(sweep) == "sweep"


def test_a_symbolic_link_and_an_unreadable_marker_are_refused(tmp_path):
    target = tmp_path / "target"
    target.mkdir()
    (target / "keep.txt").write_text("keep")
    link = tmp_path / "link"
    link.symlink_to(target)
    with pytest.raises(OutputRefused, match="symbolic link"):
        claim_directory(link, kind="run", force=True)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / MARKER_FILE).write_text("not json")
    (bad / "keep.txt").write_text("keep")
    with pytest.raises(OutputRefused, match="not a directory maglev_mj wrote"):
        claim_directory(bad, kind="run", force=True)


def test_the_marker_is_written_with_the_rest_and_a_failed_write_leaves_the_old_directory(tmp_path):
    out = tmp_path / "modes"
    with atomic_directory(out, kind="modes") as tmp:
        assert (tmp / MARKER_FILE).is_file()  # in the temporary: renamed into place with the rest
        (tmp / "modes.csv").write_text("a\n")
    assert results_kind(out) == "modes"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_directory(out, kind="modes", force=True) as tmp:
            (tmp / "modes.csv").write_text("b\n")
            raise RuntimeError("boom")
    assert (out / "modes.csv").read_text() == "a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["modes"]


@pytest.mark.parametrize("command", [["guideway", "elevated", "--speeds", "20"],
                                     ["sections", "baseline", "--lengths", "2:3:1"]])
def test_the_studies_never_replace_a_directory_of_the_users(tmp_path, capsys, command):
    """The guideway and sections studies' --force (their own directories only) leaves a user's directory alone."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("keep")
    before = snapshot_of(mine)
    assert main([*command, "--out", str(mine), "--force"]) == 2
    line = one_error_line(capsys)
    assert "not a directory maglev_mj wrote" in line
    assert snapshot_of(mine) == before
