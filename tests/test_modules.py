"""The full-size vehicle as magnet modules (issue 15 item 3): the MuJoCo tree, the plant's
wrench per body, the force laws scaled with array length, the aero drag, and a levitated
cruise at 160 km/h of ``scenarios/full_size.toml``. The one-module test vehicle is checked
unchanged by every other test file; here only that its tree stayed as it was.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from maglev_mj.magnetics import ForceLaws
from maglev_mj.metrics import family_members
from maglev_mj.model import build_model
from maglev_mj.params import STANDARD_GRAVITY_M_S2, load_scenario, params_from_mapping
from maglev_mj.plant import Plant, wheel_names
from maglev_mj.sim import Simulation
from maglev_mj.vehicle_design import DriveLayout, vehicle_force_laws

ROOT = Path(__file__).resolve().parent.parent
FULL = ROOT / "scenarios" / "full_size.toml"
CRUISE_FROM_S = 30.0  # the profile reaches 44.44 m/s at 28.9 s (1.6 m/s^2, 2.5 m/s^3, 0.5 s delay)
CRUISE_TO_S = 36.0


def _names(model, obj, n):
    return [mujoco.mj_id2name(model, obj, i) for i in range(n)]


@pytest.fixture(scope="module")
def full():
    p = load_scenario(FULL)
    return p, build_model(p)


def test_full_size_tree(full):
    p, m = full
    bodies = _names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody)
    assert bodies[:5] == ["world", "primary", "secondary", "module_1", "module_2"]
    joints = _names(m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt)
    assert joints[:6] == ["primary", "susp_vertical", "susp_lateral", "susp_roll", "susp_pitch", "susp_yaw"]
    for i, kinds in ((1, ("vertical", "roll", "pitch", "yaw", "lateral")),   # the middle one: the slide last
                     (2, ("vertical", "lateral", "roll", "pitch", "yaw"))):
        assert [j for j in joints if j.startswith(f"module_{i}_")] == [f"module_{i}_{k}" for k in kinds]
    assert m.nv == 6 + 5 + 2 * 5  # free module 0, the car body on it, two modules under the car
    ids = {b: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("primary", "secondary", "module_1",
                                                                            "module_2")}
    assert {int(m.body_rootid[i]) for i in ids.values()} == {ids["primary"]}
    assert sum(m.body_mass[ids[b]] for b in ids) == pytest.approx(p.vehicle.mass_kg, rel=1e-12)
    sites = _names(m, mujoco.mjtObj.mjOBJ_SITE, m.nsite)
    for i, b in enumerate(("primary", "module_1", "module_2")):
        own = [s for s, bid in zip(sites, m.site_bodyid) if bid == ids[b]]
        assert sorted(own) == sorted([f"m{i}_{k}_{s}_{j}" for k in ("lev", "lsm") for s in ("left", "right")
                                      for j in range(2)] + [f"m{i}_{k}_{s}_{e}" for k in ("wheel", "guide")
                                                            for s in ("left", "right") for e in ("front", "rear")])
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    x = [d.xipos[ids[b], 0] for b in ("primary", "module_1", "module_2")]
    np.testing.assert_allclose(np.diff(x), [-4.0, -4.0], atol=1e-12)  # modules 4 m apart, front first
    assert d.xipos[ids["secondary"], 0] == pytest.approx(x[1], abs=1e-12)  # the car centred on the middle one


def test_test_vehicle_tree_unchanged():
    m = build_model(load_scenario(ROOT / "scenarios" / "baseline.toml"))
    assert _names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody) == ["world", "primary", "secondary", "guideway"]
    assert _names(m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt) == ["primary", "susp_vertical", "susp_lateral",
                                                            "susp_roll", "susp_pitch", "susp_yaw"]
    assert "lev_left_0" in _names(m, mujoco.mjtObj.mjOBJ_SITE, m.nsite)


def test_laws_scale_with_array_length(full):
    p, _ = full
    assert vehicle_force_laws(load_scenario(ROOT / "scenarios" / "baseline.toml")).constants.tobytes() == \
        ForceLaws().constants.tobytes()  # the test vehicle: the paper's laws, bit for bit
    scale = 3 * 2.16 / 3.888  # three modules of 5-wavelength arrays against the test vehicle's 9
    a, b = vehicle_force_laws(p).segment(0.025, 0.0286, 0.003, 44.4, 0.2, 0.5), ForceLaws().segment(
        0.025, 0.0286, 0.003, 44.4, 0.2, 0.5)
    np.testing.assert_allclose(np.array(a), scale * np.array(b), rtol=1e-12)


def test_layout_and_channel_names(full):
    p, _ = full
    lay = DriveLayout.from_params(p)
    assert lay.n_segments == lay.n_drives == 12
    assert lay.segment_names[:5] == ("m0_left_0", "m0_left_1", "m0_right_0", "m0_right_1", "m1_left_0")
    np.testing.assert_array_equal(lay.module_of_segment, np.repeat([0, 1, 2], 4))
    np.testing.assert_allclose(lay.segment_xy_m[:, 0] - lay.segment_module_xy_m[:, 0], np.repeat([4.0, 0, -4.0], 4))
    names = wheel_names(3)
    assert len(names) == 36 and names[0] == "m0_start_off_left_front" and names[-1] == "m2_guidance_right_rear"
    ch = {f"wheel_force_n/{w}": None for w in names}
    assert len(family_members(ch, "wheel_force_n", "guidance_")) == 12


def _settle_on_wheels(p, m, seconds):
    """The vehicle at rest on its wheels, zero current, stepped ``seconds``: the plant each step."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    plant = Plant(m, p)
    for _ in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step1(m, d)
        plant.apply(d, 0.0, 0.0)
        mujoco.mj_step2(m, d)
    return plant, d


def test_wrench_per_body_carries_each_modules_share(full):
    """At rest (zero current) the plant's vertical force on each module -- passive LSM attraction
    plus its start-off wheels -- is the module's weight plus a third of the car body's: the
    suspension shares the car over the modules and each module's wrench lands on its own body."""
    p, m = full
    plant, d = _settle_on_wheels(p, m, 0.4)
    v = p.vehicle
    share = (v.module_mass_kg + v.secondary_mass_kg / 3) * STANDARD_GRAVITY_M_S2
    fz = [plant.wrench[b, 2] for b in plant.module_ids]
    # 0.4 s is 6 periods of the 15 Hz wheel bounce at damping 0.3: the residual ring is < 0.1 %
    np.testing.assert_allclose(fz, share, rtol=2e-3)
    np.testing.assert_array_equal(d.xfrc_applied[plant.module_ids], plant.wrench[plant.module_ids])
    assert sum(fz) == pytest.approx(v.weight_n, rel=2e-3)
    assert plant.state.lift_lsm_passive_n > 0.2 * v.weight_n  # the magnets carry part of it even at rest


def test_aero_drag_on_the_car_body(full):
    p, m = full
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    d.qvel[0] = 30.0  # the whole vehicle at 30 m/s along the straight (+x)
    mujoco.mj_forward(m, d)
    plant = Plant(m, p)
    plant.apply(d, 0.0, 0.0)
    expected = 0.5 * 1.225 * 0.9 * 7.8 * 30.0 ** 2
    assert plant.state.aero_drag_n == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(d.xfrc_applied[plant.secondary_id], [-expected, 0, 0, 0, 0, 0], atol=1e-6)
    base = load_scenario(ROOT / "scenarios" / "baseline.toml")
    assert Plant(build_model(base), base).aero_n_s2_m2 == 0.0  # the test vehicle has none


def test_lateral_limit_allows_a_modules_chord_in_the_tightest_curve():
    p = params_from_mapping({
        "vehicle": {"mass_kg": 18000.0, "primary_mass_kg": 6900.0, "length_m": 12.0, "modules": 3,
                    "module_length_m": 3.0},
        "wheels": {"wheelbase_m": 2.6}, "magnets": {"array_length_m": 2.16},
        "track": {"elements": [{"type": "straight", "length_m": 30.0}, {"type": "arc", "length_m": 30.0,
                                                                        "radius_m": 25.0},
                               {"type": "straight", "length_m": 30.0}], "allow_curvature_step": True},
        "profile": {"start_station_m": 8.0, "stop_margin_m": 8.0}})
    plant = Plant(build_model(p), p)
    chord = (1.3 ** 2 - 0.54 ** 2) / (2 * 25.0)  # segment centres at +-0.54 m, wheels at +-1.3 m
    assert plant.check_limits()[0] == pytest.approx(0.06 + chord, rel=1e-9)


@pytest.fixture(scope="module")
def cruise():
    p = load_scenario(FULL, {"sim.duration_s": CRUISE_TO_S})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    return p, ch


def test_full_size_cruises_levitated_at_160_km_h(cruise):
    p, ch = cruise
    t = ch["time_s"]
    on = t >= CRUISE_FROM_S
    assert np.all(ch["speed_ref_m_s"][on] == pytest.approx(44.44))
    assert np.max(np.abs(ch["speed_m_s"][on] - 44.44)) < 0.1
    assert np.all(ch["levitated"][on] == 1.0), "no start-off wheel may touch in cruise"
    for kind in ("vertical_limit_", "guidance_"):
        assert not np.any(np.concatenate([ch[k][on] for k in family_members(ch, "wheel_force_n", kind)]) > 0)
    gaps = np.array([ch[k][on] for k in family_members(ch, "lev_gap_m")])
    assert gaps.shape[0] == 12
    # every segment of every module holds the 25 mm reference within 0.5 mm (sensor noise 0.1 mm rms)
    assert np.max(np.abs(gaps - p.lev_gap_ref_m)) < 5e-4
    aero = 0.5 * 1.225 * 0.9 * 7.8 * ch["speed_m_s"][on] ** 2
    np.testing.assert_allclose(ch["aero_drag_n"][on], aero, rtol=1e-3)  # car speed = mean segment speed
    # thrust balances the drags in cruise: EDS + aero within the speed loop's ripple
    drag = np.mean(ch["drag_n"][on] + ch["aero_drag_n"][on])
    assert np.mean(ch["thrust_n"][on]) == pytest.approx(drag, rel=0.05)


def test_module_poses_are_recorded_from_mujoco():
    """The pose channels of modules 1 and 2 are MuJoCo's xpos/xquat of bodies module_1, module_2:
    at the last recorded period (every period recorded) the last row equals the data's, and the
    modules ride 4 and 8 m behind the primary (modules 4 m apart). The test vehicle has none."""
    p = load_scenario(FULL, {"sim.duration_s": 0.2, "sim.record_every": 1})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    keys = ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz")
    assert [n for n in sim.channel_names if n.startswith("module_")] == [
        f"module_{i}_{k}" for i in (1, 2) for k in keys]
    for i in (1, 2):
        b = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, f"module_{i}")
        np.testing.assert_array_equal([ch[f"module_{i}_{k}"][-1] for k in keys[:3]], sim.data.xpos[b])
        np.testing.assert_array_equal([ch[f"module_{i}_{k}"][-1] for k in keys[3:]], sim.data.xquat[b])
        # rigid fore and aft with the car (traction rods): 4 i m behind the primary to well under a mm
        np.testing.assert_allclose(ch["primary_x_m"] - ch[f"module_{i}_x_m"], 4.0 * i, atol=1e-4)
    base = load_scenario(ROOT / "scenarios" / "baseline.toml", {"sim.duration_s": 0.001})
    assert not [n for n in Simulation(base).channel_names if n.startswith("module_")]


def test_full_size_engines_agree():
    p = load_scenario(FULL, {"sim.duration_s": 0.1})
    out = []
    for engine in ("compiled", "reference"):  # the component loop: the oracle
        sim = Simulation(p, engine=engine)
        ch, completed, reason = sim.run()
        assert completed, reason
        out.append(ch)
    a, b = out
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


URBAN = ROOT / "scenarios" / "urban_line.toml"
IN_ARC_S = 21.0  # the urban line's car centre at 164 m, on the 25 m arc (140-179 m) with all three modules


def _joint(m, name):
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
    return float(m.jnt_stiffness[j]), float(m.dof_damping[m.jnt_dofadr[j]]), int(m.jnt_qposadr[j])


def test_middle_module_hangs_on_its_slide():
    """Module 1 (between the end modules) has the slide's spring and damper from the parameters;
    the end modules carry the car body's sway, a half each, so the car keeps suspension.lateral_hz;
    the middle module's other joints are the suspension's as before."""
    p = load_scenario(FULL, {"suspension.inner_module_lateral_n_m": 12345.0,
                             "suspension.inner_module_lateral_damping_n_s_m": 678.0})
    m = build_model(p)
    assert _joint(m, "module_1_lateral")[:2] == (12345.0, 678.0)
    s, half = p.suspension, p.vehicle.secondary_mass_kg / 2
    k_end = half * (2 * np.pi * s.lateral_hz) ** 2
    c_end = 2 * s.lateral_damping_ratio * np.sqrt(k_end * half)
    for name in ("susp_lateral", "module_2_lateral"):
        np.testing.assert_allclose(_joint(m, name)[:2], (k_end, c_end), rtol=1e-12)
    for kind in ("vertical", "roll", "pitch", "yaw"):
        assert _joint(m, f"module_1_{kind}")[:2] == _joint(m, f"module_2_{kind}")[:2]
    # two end springs and the scenario's slide: the car body's sway within 1.5 % of 1 Hz on stiff modules
    k_car = 2 * k_end + load_scenario(FULL).suspension.inner_module_lateral_n_m
    assert np.sqrt(k_car / p.vehicle.secondary_mass_kg) / (2 * np.pi) == pytest.approx(s.lateral_hz, rel=0.015)
    # two modules: both at the car's ends, no slide; each the half share as before (1/N)
    two = build_model(load_scenario(FULL, {"vehicle.modules": 2, "vehicle.module_spacing_m": 8.0}))
    np.testing.assert_allclose(_joint(two, "module_1_lateral")[:2], (k_end, c_end), rtol=1e-12)


def _in_the_arc(overrides):
    p = load_scenario(URBAN, {"sim.duration_s": IN_ARC_S, **overrides})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    slide_m = sim.data.qpos[_joint(sim.model, "module_1_lateral")[2]]
    # the middle module's roll hinge (its springs' seat) in the car body's frame, relative to the module's place
    car = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "secondary")
    hinge = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "module_1_roll")
    hinge_y_m = (sim.data.xmat[car].reshape(3, 3).T @ (sim.data.xanchor[hinge] - sim.data.xpos[car]))[1]
    lateral = np.array([ch[f"lateral_m/m1_{s}_{j}"][-1] for s in ("left", "right") for j in (0, 1)])
    guide_peak = np.max([ch[f"wheel_force_n/m1_guidance_{s}_{e}"] for s in ("left", "right") for e in ("front", "rear")])
    start_off = np.array([ch[f"wheel_force_n/m1_start_off_{s}_{e}"][-1] for s in ("left", "right")
                          for e in ("front", "rear")])
    return p, ch, slide_m, lateral, guide_peak, start_off, hinge_y_m


def test_middle_module_follows_the_25_m_curve_on_its_slide():
    """The urban line to 164 m (the car on the 25 m arc, all three modules on it, 7.1 m/s). The car body
    is a chord between the end modules, whose middle is (4 m)^2 / (2 x 25 m) = 0.32 m inside the middle
    module: on the slide the module travels nearly all of that outward (the end modules and the car body
    sit a few cm inward of the beam), stays within the guidance travel on its magnetic guidance and off
    its start-off wheels, its guidance wheels loaded at most lightly. On a third of the sway spring
    instead (the car body's share before the slide, 146 kN/m) it is pulled beyond the guidance travel
    (measured 47 mm), its guidance wheels take more than five times as much (measured 15.0 kN against
    2.7 kN, peaks over the run to here) and it sinks onto its outer start-off wheels (the LSM attraction fades
    with the offset)."""
    p, ch, slide_m, lateral, peak, start_off, hinge_y_m = _in_the_arc({})
    assert ch["station_m"][-1] == pytest.approx(164.0, abs=2.0)
    sagitta = p.vehicle.module_spacing_m ** 2 / (2 * 25.0)
    assert -sagitta < slide_m < -0.8 * sagitta  # outward (right, in a left curve), by most of the chord's sagitta
    # the slide is below the springs: their seat stays under the car body (the car's support does not move
    # outward with the module and roll the car)
    assert abs(hinge_y_m) < 0.05 * abs(slide_m)
    k, _, _ = _joint(build_model(p), "module_1_lateral")
    assert abs(k * slide_m) < 0.5 * 8.0e3  # under half the module's ~8 kN peak magnetic guidance
    assert np.all(np.abs(lateral) < p.wheels.guidance_travel_m)
    assert np.all(start_off == 0.0)
    third = p.vehicle.secondary_mass_kg / 3 * (2 * np.pi * p.suspension.lateral_hz) ** 2
    _, _, _, lateral_stiff, peak_stiff, start_off_stiff, _ = _in_the_arc(
        {"suspension.inner_module_lateral_n_m": third})
    assert np.all(np.abs(lateral_stiff) > 2 * p.wheels.guidance_travel_m)
    assert start_off_stiff.max() > 0.0  # on its outer start-off wheels
    assert peak < 0.2 * peak_stiff


def test_the_slide_damps_the_middle_modules_sway():
    """Closed loop at 44 m/s on the straight (maglev_mj.modes): the middle module sways on its magnetic
    guidance, which has no damping of its own, against the slide's soft spring; its damper alone damps
    it. A single mass: f = sqrt((k_guidance + k_slide) / m) / 2 pi, zeta = c / (2 sqrt((k_guidance +
    k_slide) m)), k_guidance the module's share of the LSM's passive guidance slope at the trim gaps
    (0.445 MN/m: measured 2.29 Hz, 0.27 against 2.24 Hz, 0.23 by hand; the module's roll and the car body
    take part). Without the damper the mode has none (measured 0.0003)."""
    import pandas as pd

    from maglev_mj.modes import linearise, mode_rows, trim

    tr = trim(FULL, speed_m_s=44.0)
    rows = pd.DataFrame(mode_rows(linearise(tr), tr.sim.model, speed_m_s=44.0))
    sway = rows[rows["label"] == "module 1 sway"]
    assert len(sway) == 1
    p = tr.sim.params
    laws, h = vehicle_force_laws(p), 1e-5
    g1 = float(tr.lev_gap_m.mean())
    guide = [sum(laws.segment(g1, p.magnets.gap_sum_m - g1, d, 44.0, float(tr.id_seg_pu.mean()), 0.0)[5:7])
             for d in (h, -h)]
    k_guidance = -(guide[0] - guide[1]) / (2 * h) / p.vehicle.modules
    k = k_guidance + p.suspension.inner_module_lateral_n_m
    m = p.vehicle.module_mass_kg
    assert float(sway["natural_hz"].iloc[0]) == pytest.approx(np.sqrt(k / m) / (2 * np.pi), rel=0.05)
    zeta = p.suspension.inner_module_lateral_damping_n_s_m / (2 * np.sqrt(k * m))
    assert float(sway["damping_ratio"].iloc[0]) == pytest.approx(zeta, rel=0.25)
    assert float(sway["damping_ratio"].iloc[0]) >= 0.15


ARC_R_M = 25.0


def test_modes_trim_starts_every_module_on_the_arc():
    """``maglev modes --radius`` with three modules: each module starts centred on the arc at its station
    (its lateral offset the one-module chord's inward shift, its heading the tangent's), the car body the
    chord between the end modules (8 m long, so their stations are 8.04 m apart on the 25 m arc), the middle
    module's slide outward by the chord's sagitta R_c (1 - cos asin(4 m / R_c)) (0.32 m). (Rigid along module
    0's tangent, module 2 started 1.2 m off the centreline and the trim stopped at once.)"""
    from maglev_mj.model import chord_inward_m, module_x_m
    from maglev_mj.modes.trim import _place_on_arc, module_stations_m, trim_params

    p = trim_params(FULL, speed_m_s=7.0, radius_m=ARC_R_M)
    sim = Simulation(p, engine="python")
    m, d = sim.model, sim.data
    s_c = sim.controller.profile.start_station_m
    stations = module_stations_m(p, s_c, 1.0 / ARC_R_M)
    assert _place_on_arc(sim, 1.0 / ARC_R_M) == stations[0]
    inward = chord_inward_m(p, 1.0 / ARC_R_M)
    centres = []
    for i, body in enumerate(("primary", "module_1", "module_2")):
        b = m.body(body).id
        s, lat, _ = sim.alignment.project(d.xpos[b])
        assert s == pytest.approx(stations[i], abs=1e-9) and lat == pytest.approx(inward, abs=1e-9)
        tangent = sim.alignment.frame(np.array([s]))[1][0][:, 0]
        assert np.linalg.norm(d.xmat[b].reshape(3, 3)[:, 0] - tangent) < 1e-9
        centres.append(d.xpos[b].copy())
    chord = centres[0] - centres[2]
    car_x = d.xmat[m.body("secondary").id].reshape(3, 3)[:, 0]
    assert np.linalg.norm(chord) == pytest.approx(-2 * module_x_m(p)[2], abs=1e-9)
    assert np.linalg.norm(np.cross(car_x, chord / np.linalg.norm(chord))) < 1e-9
    r_c = ARC_R_M - inward
    sagitta = r_c * (1 - np.cos(np.arcsin(module_x_m(p)[0] / r_c)))
    assert d.qpos[m.joint("module_1_lateral").qposadr[0]] == pytest.approx(-sagitta, abs=1e-9)  # outward: right
    for name in ("module_2_lateral", "susp_lateral"):
        assert abs(d.qpos[m.joint(name).qposadr[0]]) < 1e-9


def test_modes_trim_on_the_25_m_arc_levitates_with_the_middle_module_on_its_slide():
    """The trim at 7 m/s on the uncanted 25 m arc settles levitated (2 m/s^2 outward: a third of the car's
    on each module, more than its ~8 kN magnetic guidance, so the outer guidance wheels bear), every segment
    within the guidance travel of the centreline, the middle module out on its slide by most of the sagitta
    (the car body pushed outward on the end modules' sway springs takes the rest: measured 0.264 of 0.322 m)."""
    from maglev_mj.modes import trim

    tr = trim(FULL, speed_m_s=7.0, radius_m=ARC_R_M)
    p, m, d = tr.sim.params, tr.sim.model, tr.sim.data
    assert tr.levitated and tr.residual_m_s < 1e-4
    assert np.all(np.abs(tr.sim.plant.state.lateral_m) < p.wheels.guidance_travel_m)
    sagitta = p.vehicle.module_spacing_m ** 2 / (2 * ARC_R_M)
    slide = d.qpos[m.joint("module_1_lateral").qposadr[0]]
    assert -sagitta < slide < -0.7 * sagitta


def test_a_dead_gap_sensor_is_replaced_by_its_own_modules_estimate():
    """A gap reading out of range (a dead sensor reads 0) is replaced by the vertical loop's modal estimate
    h + x theta + y phi of the segment's own module (its observer's slots: with three modules the
    one-module offsets read module 1's integrators, ~0, for every segment, and in a 10 m/s cruise a
    dead sensor on module 0 lifted that module from 25.0 to 29.4 mm, one segment to 34 mm; with its own
    module's estimate the gaps stay at 25.00 mm, max 25.11)."""
    from maglev_mj.control import VectorController
    from maglev_mj.control.controller import _plausible_gaps
    from maglev_mj.control.loops import vertical_slots

    p = load_scenario(FULL)
    c = VectorController(p)
    vk = c.kernel
    n_mod = p.vehicle.modules
    obx = vertical_slots(n_mod)["obx"]
    planes = np.array([[0.024 + 0.001 * m, 1e-3 * (m + 1), -2e-3 * (m + 1)] for m in range(n_mod)])
    c.vertical.state[obx:obx + 3 * n_mod] = planes.ravel()
    xy = vk.segment_xy_m
    per = len(xy) // n_mod
    for j in range(len(xy)):
        gaps = np.full(len(xy), 0.025)
        gaps[j] = 0.0
        out = _plausible_gaps(vk, gaps, p.magnets.gap_sum_m)
        h, theta, phi = planes[j // per]
        assert out[j] == pytest.approx(h + xy[j, 0] * theta + xy[j, 1] * phi, abs=1e-12)
        assert np.all(np.delete(out, j) == 0.025)
