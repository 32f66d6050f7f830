"""Parameters, scenario files, overrides and the one-line errors for bad input."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from maglev_mj.params import SECTIONS, Params, ScenarioError, load_scenario, parse_override

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_are_the_paper_values():
    p = Params()
    assert p.vehicle.mass_kg == 9000.0 and p.vehicle.primary_mass_kg == 4137.0
    assert p.vehicle.secondary_mass_kg == pytest.approx(4863.0)
    assert p.magnets.lev_gap_rest_m == 0.0175 and p.magnets.lsm_gap_rest_m == 0.0361
    assert p.magnets.gap_sum_m == pytest.approx(0.0536)
    assert p.track.length_m == 120.0 and p.track.arc_radius_m == 50.0
    assert p.sensors.position_step_m == 0.018 and p.sensors.position_reset_m == 0.432
    assert p.profile.v_max_m_s == 10.0 and p.profile.a_max_m_s2 == 1.6
    assert p.inverter.pwm_hz == 5000.0 and p.inverter.levels == 5
    assert p.faults.missing_pulse_error_m == 0.02 and p.faults.missing_pulse_duration_s == 0.05


def test_every_field_is_documented_and_si_named():
    units = ("_kg", "_m", "_s", "_n", "_a", "_v", "_hz", "_ohm", "_h", "_pu", "_n_m", "_m_s", "_m_s2", "_m_s3",
             "_deg", "_bytes", "_m2", "_kg_m3", "_s_m", "_j_m3_k", "_n_m_rad", "_ohm_per_km", "_rad", "_w")  # degrees only for the test-stand motor angle, as the paper tables it
    unitless = {"description", "mode", "turn", "grade", "connection", "levels", "model", "segments_per_side",
                "damping_ratio", "gap_damping_ratio", "lateral_damping_ratio", "yaw_damping_ratio", "physics_substeps",
                "record_every", "seed", "drives", "current_delay_compensation", "roll_damping_ratio",
                "position_gain", "dwell_fraction",  # controller: a gain, a fraction of each planned dwell
                "elements", "vertical", "allow_curvature_step",  # track: lists of tables
                "stops", "speed_limits", "curve_limits",  # route: lists of tables with SI fields
                "irregularity", "enabled", "spectrum", "fra_class", "power_exponent", "side_correlation",
                "drive_off_index", "gap_sensor_index", "gap_sensor_mode", "dc_sag_fraction",
                "inverter_failed_level", "short_circuit_index",  # faults: which one, what mode, a fraction
                "demagnetisation_index", "demagnetisation_fraction", "demagnetisation_array",
                "safe_state", "thermal_trip", "thermal_reset_utilisation",  # inverter: a choice, a switch, a fraction
                    "eddy_on_emergency", "eddy_on_power_loss",  # brake: switches
                "passengers", "max_record_rows",  # counts
                "modules", "drag_coefficient",  # vehicle: a count, Cd
                "eds_model",  # magnets: circuit or static
                "support", "modes_per_span",  # guideway: a choice, a count
                "stator", "switching", "inverters_per_side", "receptive", "substation_trip_backfeed",  # long stator: choices, a count, switches
                "substation_overload_trip",
                "cars", "fault_car",  # train: counts
                "trains", "follower_stops", "inverter_sets", "supervision",  # line: counts, a list of tables, a choice
                "side_force_coefficient", "lift_coefficient", "turbulence_intensity"}  # wind: C_y, C_z, sigma / U
    tables = [(sec, getattr(Params(), sec)) for sec in SECTIONS]
    while tables:
        sec, obj = tables.pop()
        for f in dataclasses.fields(obj):
            assert f.metadata.get("doc"), f"{sec}.{f.name} has no doc"
            assert f.name in unitless or f.name.endswith(units), f"{sec}.{f.name} has no unit in its name"
            if f.metadata.get("table") is not None:  # a sub-table ([track.irregularity]): its keys too
                tables.append((f"{sec}.{f.name}", getattr(obj, f.name)))
    assert any(f.name == "seed" for f in dataclasses.fields(Params().track.irregularity))


def test_baseline_scenario(tmp_path):
    p = load_scenario(ROOT / "scenarios" / "baseline.toml")
    assert p.vehicle.mass_kg == 9000.0
    assert p.wheels.shim_m == 0.005
    assert (p.profile.v_max_m_s, p.profile.a_max_m_s2, p.profile.jerk_m_s3) == (10.0, 1.6, 1.6)
    assert p.name == "baseline"


@pytest.mark.parametrize("path", SCENARIOS, ids=[s.stem for s in SCENARIOS])
def test_every_shipped_scenario_validates_and_has_a_description(path):
    p = load_scenario(path)
    assert p.scenario.description


def test_overrides_apply_and_validate(tmp_path):
    base = ROOT / "scenarios" / "baseline.toml"
    p = load_scenario(base, {"vehicle.mass_kg": 6000, "wheels.shim_m": 0.01, "sim.duration_s": 2})
    assert p.vehicle.mass_kg == 6000.0 and isinstance(p.vehicle.mass_kg, float)
    assert p.wheels.shim_m == 0.01 and p.sim.duration_s == 2.0
    q = p.replace({"lsm.connection": "delta"})
    assert q.lsm.connection == "delta" and q.vehicle.mass_kg == 6000.0
    with pytest.raises(ScenarioError, match=r"vehicle\.mass_kg = 4000"):
        p.replace({"vehicle.mass_kg": 4000.0})


def test_round_trip_through_dict():
    p = load_scenario(ROOT / "scenarios" / "baseline.toml", {"lsm.connection": "delta"})
    from maglev_mj.params import params_from_mapping
    assert params_from_mapping(p.to_dict()).to_dict() == p.to_dict()


def test_irregularity_sub_table_from_toml_overrides_and_resolved_file(tmp_path):
    from maglev_mj.results import write_scenario_toml

    p = load_scenario(ROOT / "scenarios" / "irregular.toml")
    assert p.track.irregularity.enabled and p.track.irregularity.spectrum == "german_low"
    assert Params().track.irregularity.enabled is False  # off by default: the perfect guideway
    q = load_scenario(ROOT / "scenarios" / "irregular.toml", {"track.irregularity.seed": 7})
    assert q.track.irregularity.seed == 7 and q.track.irregularity.enabled  # the other keys of the table kept
    r = q.replace({"track.irregularity.spectrum": "fra", "track.grade": 0.01})
    assert (r.track.irregularity.seed, r.track.irregularity.spectrum, r.track.grade) == (7, "fra", 0.01)
    assert q.track.irregularity.spectrum == "german_low"  # replace copies
    path = write_scenario_toml(r, tmp_path / "resolved.toml")
    assert load_scenario(path).to_dict() == r.to_dict()
    with pytest.raises(ScenarioError, match="track.irregularity.nokey"):
        p.replace({"track.irregularity.nokey": 1})


@pytest.mark.parametrize("text, key, why", [
    ("[vehicle]\nmas_kg = 9000\n", "vehicle.mas_kg", "unknown key"),
    ("[vehicel]\nmass_kg = 9000\n", "[vehicel]", "unknown section"),
    ('[vehicle]\nmass_kg = "heavy"\n', "vehicle.mass_kg", "expected a number"),
    ("[vehicle]\nmass_kg = true\n", "vehicle.mass_kg", "expected a number"),
    ("[magnets]\nsegments_per_side = 2.5\n", "magnets.segments_per_side", "expected an integer"),
    ("[vehicle]\nmass_kg = 4000\n", "vehicle.mass_kg", "primary_mass_kg"),
    ("[vehicle]\nmass_kg = 4137\n", "vehicle.mass_kg", "primary_mass_kg"),
    ("[wheels]\nshim_m = -0.001\n", "wheels.shim_m", ">= 0"),
    ("[wheels]\nshim_m = 0.02\n", "wheels.shim_m", "vertical_travel_m"),
    ("[inverter]\npwm_hz = 2000\n", "inverter.pwm_hz", "current_bandwidth_hz"),
    ("[inverter]\nmodel = \"ideal\"\n", "inverter.model", "one of average, switched"),
    ("[sim]\nduration_s = 0\n", "sim.duration_s", "> 0"),
    ("[sim]\nduration_s = nan\n", "sim.duration_s", "finite"),
    ("[track]\ntransition_m = 30\n", "track.transition_m", "arc_length_m"),
    ("vehicle = 3\n", "vehicle", "table"),
    ("[track.irregularity]\nseeed = 1\n", "track.irregularity.seeed", "unknown key"),
    ("[track.irregularity]\nseed = -1\n", "track.irregularity.seed", ">= 0"),
    ('[track.irregularity]\nspectrum = "smooth"\n', "track.irregularity.spectrum", "one of german_low"),
    ("[track.irregularity]\nwavelength_min_m = 80.0\n", "track.irregularity.wavelength_min_m", "wavelength_max_m"),
    ("[track]\nirregularity = 1\n", "track.irregularity", "table"),
])
def test_bad_input_names_file_key_and_value(tmp_path, text, key, why):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(str(path))
    assert key in msg and why in msg


def test_invalid_toml_and_missing_file(tmp_path):
    path = write(tmp_path, "[vehicle\nmass_kg = 1\n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_parse_override_uses_toml_literals_never_code():
    assert parse_override("vehicle.mass_kg=6000") == ("vehicle.mass_kg", 6000)
    assert parse_override("wheels.shim_m = 5e-3") == ("wheels.shim_m", 0.005)
    assert parse_override('lsm.connection="delta"') == ("lsm.connection", "delta")
    assert parse_override("lsm.connection=delta") == ("lsm.connection", "delta")
    with pytest.raises(ScenarioError):
        parse_override("vehicle.mass_kg=__import__('os').system('true')")
    with pytest.raises(ScenarioError):
        parse_override("vehicle.mass_kg")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "maglev_mj", *args], capture_output=True, text=True, cwd=ROOT)


def test_cli_check_prints_resolved_parameters():
    out = run_cli("check", "scenarios/baseline.toml", "--set", "vehicle.mass_kg=6000")
    assert out.returncode == 0, out.stderr
    assert "mass_kg = 6000.0" in out.stdout and "shim_m = 0.005" in out.stdout
    assert "[controller]" in out.stdout
    # the --set value marked with the scenario's it replaced (its reason is the parameter's, not the value's)
    lines = out.stdout.splitlines()
    (mass,) = [x for x in lines if x.startswith("mass_kg = ")]
    assert "# [--set; the scenario's 9000.0] " in mass
    assert sum("[--set;" in x for x in lines) == 1


@pytest.mark.parametrize("args, needle", [
    (("check", "BAD", "--set", "vehicle.mass_kg=4000"), "--set vehicle.mass_kg=4000"),  # the override, not the file
    (("check", "scenarios/baseline.toml", "--set", "wheels.shim_m=-1"), "--set wheels.shim_m=-1"),
    (("check", "scenarios/baseline.toml", "--set", "nokey"), "nokey"),
    (("check", "scenarios/missing.toml"), "missing.toml"),
    (("check",), "scenario"),
    (("frobnicate",), "frobnicate"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, args, needle):
    if args[1:2] == ("BAD",):
        args = ("check", str(write(tmp_path, "[vehicle]\nmass_kg = 9000\n")), *args[2:])
    out = run_cli(*args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.startswith("usage:")]
    assert len(lines) == 1, out.stderr
    assert needle in lines[0]


def test_cli_help_and_list():
    out = run_cli("--help")
    assert out.returncode == 0 and "check" in out.stdout
    out = run_cli("list")
    assert out.returncode == 0 and "baseline" in out.stdout
