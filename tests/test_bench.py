"""``maglev bench``: the scores as pure functions of a summary, the suite's tasks, one short bench run.

The scoring tests use synthetic summaries (no simulation). The end-to-end test runs the CLI once
(module fixture) on two tasks shortened to a fraction of a second, the built-in and the PD example.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from maglev_mj.atomic import MARKER_FILE, results_kind
from maglev_mj.bench import METRICS, SUITE_VERSION, TASKS, select_tasks, task_score
from maglev_mj.bench.run import parse_controllers
from maglev_mj.bench.scoring import COMPLETED_FLOOR, FAILED_CEILING, metric_score, overall_score, quality
from maglev_mj.bench.suite import digest, fault_time_s, resolve
from maglev_mj.cli import main
from maglev_mj.control.profile import Profile
from maglev_mj.params import ScenarioError
from maglev_mj.track import Alignment

ROOT = Path(__file__).resolve().parent.parent
PD = f"{ROOT / 'examples' / 'pd_gap_controller.py'}:PDGapController"
pytestmark = pytest.mark.xdist_group("cli")


def summary(completed: bool = True, *, sim_time_s: float = 21.0, duration_s: float = 21.0, **values) -> dict:
    """A synthetic run summary: every scored metric at its half value unless given."""
    s = {m.key: m.half for m in METRICS}
    s.update(values)
    s.update(trip_completed=completed, sim_time_s=sim_time_s, params={"sim": {"duration_s": duration_s}})
    return s


# --------------------------------------------------------------------------- scoring


def test_weights_sum_to_one_and_every_metric_is_a_summary_key():
    from maglev_mj.results import summarize  # the keys it documents

    assert math.isclose(sum(m.weight for m in METRICS), 1.0, abs_tol=1e-12)
    assert all(m.weight > 0 and m.half > 0 and m.why for m in METRICS)
    for m in METRICS:
        assert m.key in summarize.__doc__ or m.key == "energy_kwh_per_km", m.key  # energy: the trip report's key
    assert math.isclose(quality(summary()), 0.5)  # every metric at its half value


@pytest.mark.parametrize("metric", METRICS, ids=[m.key for m in METRICS])
def test_each_metric_scores_monotone_half_at_half_and_missing_worst(metric):
    values = [metric.half * f for f in (0.01, 0.1, 0.5, 1.0, 2.0, 5.0, 50.0)]
    scores = [metric_score(metric, v) for v in values]
    pairs = list(zip(scores, scores[1:]))
    assert all(b > a for a, b in pairs) if metric.larger_is_better else all(b < a for a, b in pairs)
    assert metric_score(metric, metric.half) == pytest.approx(0.5)
    assert all(0.0 < s < 1.0 for s in scores)
    for missing in (None, float("nan"), float("inf"), "x", True):
        assert metric_score(metric, missing) == 0.0
    # the task score follows the metric the same way, completed or not
    for completed in (True, False):
        task = [task_score(summary(completed, **{metric.key: v})) for v in values]
        steps = list(zip(task, task[1:]))
        assert all(b > a for a, b in steps) if metric.larger_is_better else all(b < a for a, b in steps)


def test_a_failed_trip_scores_below_any_completed_one():
    ideal = {m.key: (1e9 if m.larger_is_better else 0.0) for m in METRICS}
    worst = dict.fromkeys((m.key for m in METRICS), None)
    best_failed = task_score(summary(False, **ideal))
    worst_completed = task_score(summary(True, **worst))
    assert best_failed == pytest.approx(FAILED_CEILING, rel=1e-6) and worst_completed == COMPLETED_FLOOR
    assert best_failed < worst_completed
    assert task_score(summary(True, **ideal)) == pytest.approx(100.0, rel=1e-6)
    # a run that stopped early is credited for the time it ran: halfway, half the failed score
    full = task_score(summary(False))
    assert task_score(summary(False, sim_time_s=10.5)) == pytest.approx(0.5 * full)
    assert task_score(summary(False, sim_time_s=0.0)) == 0.0
    assert overall_score([40.0, 80.0]) == 60.0 and overall_score([]) is None


# --------------------------------------------------------------------------- the suite


def test_suite_covers_the_issue_and_fault_places_come_from_the_reference():
    names = [t.name for t in TASKS]
    scenarios = {t.scenario for t in TASKS}
    assert {"baseline", "mass_11500", "mass_6000", "irregular", "urban_line"} <= scenarios
    assert sum(t.fault_case is not None for t in TASKS) == 3 and len(set(names)) == len(names)
    assert SUITE_VERSION == "1"
    p = resolve(select_tasks("fault_drive_off_curve")[0])
    curve = Alignment.from_params(p.track).curves()[0]
    # the fault time is where the reference reaches the curve's full curvature, to the bisection's 1e-12 s
    assert Profile.from_params(p).sample(p.faults.drive_off_s)[0] == pytest.approx(curve[0] + curve[4], abs=1e-9)
    top = fault_time_s(p, "top_speed")
    assert resolve(select_tasks("fault_dc_sag_top_speed")[0]).faults.dc_sag_s == top
    assert Profile.from_params(p).sample(top)[1] == pytest.approx(p.profile.v_max_m_s, abs=1e-9)
    # the curve task binds a derived curve limit below v_max, and ends at rest within its duration
    c = resolve(select_tasks("curve_limit")[0])
    trip = Profile.from_params(c)
    assert c.route.curve_limits and trip.end_time_s < c.sim.duration_s - 2.0
    # digests: stable, and different for different tasks
    assert digest(resolve(TASKS[0])) == digest(resolve(TASKS[0]))
    assert len({digest(resolve(t)) for t in TASKS}) == len(TASKS)


def test_bad_task_and_controller_names_are_one_line_errors():
    with pytest.raises(ScenarioError, match="unknown task nope; tasks: baseline"):
        select_tasks("baseline,nope")
    for bad in ("", "a b=builtin", "x=", "builtin,builtin".split(",")):
        with pytest.raises(ScenarioError):
            parse_controllers(bad if isinstance(bad, list) else [bad])
    assert [c.label for c in parse_controllers(["builtin", f"pd={PD}", PD])] == ["builtin", "pd", "PDGapController"]


# --------------------------------------------------------------------------- the command

TASK_SUBSET = "baseline,fault_dc_sag_top_speed"
SHORT = "sim.duration_s=0.3"  # a fraction of a second: the vehicle is still on its wheels


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "out"
    code = main(["bench", "--controller", "builtin", "--controller", f"pd={PD}", "--tasks", TASK_SUBSET,
                 "--set", SHORT, "--set", "faults.dc_sag_s=0.1", "--out", str(out), "--workers", "2"])
    return code, out


def test_bench_writes_table_plot_marker_and_record(bench_dir):
    code, out = bench_dir
    assert code == 0
    assert results_kind(out) == "bench" and (out / MARKER_FILE).is_file()
    rows = pq.read_table(out / "bench.parquet").to_pylist()
    assert [(r["controller"], r["task"]) for r in rows] == [
        (c, t) for c in ("builtin", "pd") for t in TASK_SUBSET.split(",")]
    assert (out / "bench.csv").read_text().splitlines()[0].replace('"', "").startswith("controller,task,suite_version,score")
    assert (out / "bench.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = json.loads((out / "bench.json").read_text())
    assert record["suite_version"] == SUITE_VERSION and record["official"] is False and not record["interrupted"]
    assert record["overrides"] == {"sim.duration_s": 0.3, "faults.dc_sag_s": 0.1}
    assert record["versions"]["maglev_mj"] and record["versions"]["mujoco"] and record["versions"]["numpy"]
    assert [c["label"] for c in record["controllers"]] == ["builtin", "pd"]
    assert record["controllers"][1]["file_sha256"] and record["controllers"][0]["file_sha256"] is None
    for t in record["tasks"]:
        assert len(t["digest"]) == 64 and t["seeds"]["sim.seed"] == 0 and t["duration_s"] == 0.3
    for r in rows:
        case = json.loads((out / "cases" / r["controller"] / f"{r['task']}.json").read_text())
        # the row's scores are the scoring's functions of the case's own summary, nothing recomputed
        assert r["score"] == task_score(case) and r["digest"] == next(
            t["digest"] for t in record["tasks"] if t["name"] == r["task"])
        assert r["trip_completed"] is False and r["score"] <= FAILED_CEILING  # 0.3 s of a 21 s trip
        assert r["engine"] == ("compiled" if r["controller"] == "builtin" else "python")
    for label in ("builtin", "pd"):
        mine = [r["score"] for r in rows if r["controller"] == label]
        assert record["overall"][label] == pytest.approx(sum(mine) / len(mine))


def test_bench_bad_input_is_one_line_exit_2(tmp_path, capsys):
    cases = [
        (["--tasks", "nope"], "--tasks nope: unknown task nope"),
        (["--controller", "examples/none.py:X"], "no such file"),
        (["--controller", f"{ROOT / 'examples' / 'pd_gap_controller.py'}:Missing"], "has no Missing"),
    ]
    for extra, text in cases:
        code = main(["bench", "--out", str(tmp_path / "o"), *extra])
        err = capsys.readouterr().err
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, err
    (tmp_path / "file").write_text("mine")
    assert main(["bench", "--tasks", "baseline", "--out", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err and (tmp_path / "file").read_text() == "mine"
