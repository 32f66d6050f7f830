"""Passive behaviour of the vehicle on its guideway (prescribed currents, no controller)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import Harness, make_harness
from maglev_mj.magnetics import ForceLaws
from maglev_mj.params import Params
from maglev_mj.plant import WHEEL_NAMES

LAWS = ForceLaws()


@pytest.mark.parametrize("shim_m", [0.0, 0.005, 0.010])
def test_vehicle_settles_on_start_off_wheels(shim_m):
    h = make_harness({"wheels.shim_m": shim_m})
    h.run(0.5)
    loads, gaps = [], []
    for _ in range(1000):  # average over 0.2 s: the secondary still rings a little
        st = h.step()
        loads.append(st.wheel_force_n[:4].sum())
        gaps.append(st.lev_gap_m.mean())
    load, g1 = np.mean(loads), np.mean(gaps)
    p = h.params
    weight = p.vehicle.weight_n
    lp = LAWS.lift_lsm_passive_n(p.magnets.gap_sum_m - g1)
    assert load == pytest.approx(weight - lp, rel=2e-3)
    # rest gaps (physics.md): 17.5 mm + shim, less the tyre deflection under the wheel load
    deflection = load / (4 * p.wheels.start_off_stiffness_n_m)
    assert g1 == pytest.approx(0.0175 + shim_m - deflection, abs=2e-5)
    assert 0.017 + shim_m - 1e-3 < g1 < 0.018 + shim_m
    assert p.magnets.gap_sum_m - g1 == pytest.approx(0.0361 - shim_m + deflection, abs=2e-5)
    assert np.all(st.wheel_force_n[4:] == 0.0)  # no limiting or guidance wheel touches at rest
    assert np.allclose(st.wheel_force_n[:4], load / 4, rtol=0.05)


def _reference_wrench(h: Harness, id_pu, iq_pu):
    """Independent per-site loop: scalar projection, scalar laws, explicit moments."""
    d, pl, al = h.data, h.plant, h.plant.alignment
    b = pl.body_id
    laws = LAWS.scaled(1.0 / pl.n_seg)
    com = d.xipos[b].copy()
    v0, w = d.qvel[0:3].copy(), d.xmat[b].reshape(3, 3) @ d.qvel[3:6]
    force, torque = np.zeros(3), np.zeros(3)

    def frame_at(p):
        s, lat, vert = al.project_scalar(*p)
        _, rot = al.frame(np.array([s]))
        return s, lat, vert, rot[0]

    def vel_at(p):
        return v0 + np.cross(w, p - d.xpos[b])

    def add(p, f):
        nonlocal force, torque
        force += f
        torque += np.cross(p - com, f)

    names = pl.segment_names()
    for k, name in enumerate(names):
        side = name.split("_")[0]
        p_lev = d.site(f"lev_{name}").xpos.copy()
        p_lsm = d.site(f"lsm_{name}").xpos.copy()
        s, lat, vert, rot = frame_at(p_lev)
        t, n, u = rot[:, 0], rot[:, 1], rot[:, 2]
        v = float(vel_at(p_lev) @ t)
        g1 = vert
        g3 = h.params.magnets.gap_sum_m - g1
        dd = lat - (1 if side == "left" else -1) * h.params.magnets.array_lateral_offset_m
        f = laws.segment(g1, g3, dd, v, id_pu, iq_pu)
        add(p_lev, -math.copysign(f.drag_eds_n, v) * t + f.lift_eds_n * u)
        add(p_lsm, f.thrust_n * t + (f.lift_lsm_passive_n + f.lift_lsm_active_n) * u
            + (f.guidance_passive_n + f.guidance_active_n) * n)
    return np.concatenate([force, torque])


@pytest.mark.parametrize("station_m", [20.0, 60.0])
@pytest.mark.parametrize("euler_deg", [(0, 0, 0), (0.15, -0.1, 0.2), (-0.12, 0.1, -0.15)])
def test_applied_wrench_is_the_sum_of_segment_forces(station_m, euler_deg):
    h = make_harness({"profile.start_station_m": station_m})
    d = h.data
    # lift the vehicle off its wheels (5 mm) and give it attitude offsets and a velocity
    rot = np.zeros(4)
    mujoco.mju_euler2Quat(rot, np.deg2rad(euler_deg), "xyz")
    q0 = d.qpos[3:7].copy()
    mujoco.mju_mulQuat(d.qpos[3:7], q0, rot)
    d.qpos[2] += 0.008
    d.qvel[0:3] = [6.0, 0.3, 0.05]
    d.qvel[3:6] = [0.01, -0.02, 0.03]
    mujoco.mj_forward(h.model, d)
    st = h.plant.apply(d, 0.3, 0.8)
    ref = _reference_wrench(h, 0.3, 0.8)
    wheel = np.zeros(6)
    assert np.all(st.wheel_force_n == 0.0), "the vehicle must be clear of every wheel here"
    np.testing.assert_allclose(st.wrench, ref + wheel, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(d.xfrc_applied[h.plant.body_id], st.wrench, rtol=0, atol=0)
    # totals recorded are the sums of the segment components
    up = st.lift_eds_n + st.lift_lsm_passive_n + st.lift_lsm_active_n
    assert st.wrench[2] == pytest.approx(up, rel=2e-3)  # small attitude offsets tilt little
    if euler_deg != (0, 0, 0):
        assert np.linalg.norm(st.wrench[3:]) > 100.0  # attitude offsets produce real moments


def _liftoff_speed(params: Params) -> float:
    """Speed at which EDS lift + PM attraction at the unloaded rest gap equals the weight."""
    g1 = params.magnets.lev_gap_rest_m + params.wheels.shim_m
    g3 = params.magnets.gap_sum_m - g1
    need = params.vehicle.weight_n - LAWS.lift_lsm_passive_n(g3)
    return brentq(lambda v: LAWS.eds_lift_n(g1, v) - need, 0.1, 100.0)


def _thrust_drive(accel_m_s2: float):
    """A test-side drive: iq giving drag + m a from the plant's own last forces."""
    def iq(h: Harness) -> float:
        st = h.plant.state
        if st.thrust_per_pu_n == 0.0:
            return 0.0
        return (st.drag_n + h.params.vehicle.mass_kg * accel_m_s2) / st.thrust_per_pu_n
    return iq


def _speed_hold(speed_m_s: float, gain_1_s: float = 2.0):
    """A test-side drive holding ``speed_m_s``: drag + m k (v* - v) from the plant's last forces."""
    def iq(h: Harness) -> float:
        st = h.plant.state
        if st.thrust_per_pu_n == 0.0:
            return 0.0
        force = st.drag_n + h.params.vehicle.mass_kg * gain_1_s * (speed_m_s - st.centre_speed_m_s)
        return force / st.thrust_per_pu_n
    return iq


@pytest.mark.parametrize("shim_m", [0.0, 0.005])
def test_lifts_off_where_lift_exceeds_weight(shim_m):
    h = make_harness({"wheels.shim_m": shim_m, "profile.start_station_m": 4.0})
    v_pred = _liftoff_speed(h.params)
    h.set_speed(v_pred - 0.6)
    h.run(0.8, 0.0, _speed_hold(v_pred - 0.6))  # settle the suspension at a steady speed
    # accelerate gently: the secondary's inertia moves load to the rear wheels in proportion
    # to the acceleration (~0.6% of the weight at 0.3 m/s^2), and the front then lifts first
    drive = _thrust_drive(0.3)
    v_lift = None
    for _ in range(int(3.0 / h.model.opt.timestep)):
        st = h.step(0.0, drive(h))
        assert h.plant.check(h.data) is None
        if st.wheel_force_n[:4].max() == 0.0:  # every start-off wheel has left its running face
            v_lift = st.centre_speed_m_s
            break
        if st.centre_speed_m_s < v_pred - 0.3:
            assert st.wheel_force_n[:4].sum() > 0.0, "lifted off too early"
    assert v_lift is not None, "never lifted off"
    assert v_lift == pytest.approx(v_pred, abs=0.1)
    # heave is statically unstable once flying: with id = 0 the vehicle rises on
    h.run(0.3, 0.0, drive)
    assert h.plant.state.lev_gap_m.mean() > 0.0175 + shim_m + 0.002


@pytest.mark.parametrize("radius_m, speed_m_s, wheels_expected", [(50.0, 2.5, False), (25.0, 5.5, True)])
def test_curve_lateral_demand_met_by_guidance(radius_m, speed_m_s, wheels_expected):
    """On the curve m v^2/R is carried by magnetic guidance and, beyond its limit, by the wheels."""
    h = make_harness({"track.arc_radius_m": radius_m, "profile.start_station_m": 60.0})
    mass = h.params.vehicle.mass_kg
    # start near the lateral equilibrium, so the undamped lateral/yaw ringing stays small
    k_lat = -LAWS.lateral_gradients_n_m(h.params.magnets.lsm_gap_rest_m, 0.0)[3]
    _, rot = h.plant.alignment.frame(np.array([60.0]))
    h.run(0.2)
    h.data.qpos[0:3] -= min(mass * speed_m_s ** 2 / radius_m / k_lat, 0.008) * rot[0][:, 1]
    h.set_speed(speed_m_s, yaw_rate_rad_s=speed_m_s / radius_m)

    hold = _speed_hold(speed_m_s)

    h.run(0.4, 0.0, hold)
    mag, wheel, speed = [], [], []
    # the lateral (~1.2 Hz) and yaw (~0.85 Hz) modes are lightly damped: average over ~3 s,
    # several periods of each, so that the ringing biases the mean by < 2%
    n_avg = int(3.4 / h.model.opt.timestep)
    for _ in range(n_avg):
        st = h.step(0.0, hold(h))
        mag.append(st.guidance_n)
        wheel.append(st.wheel_force_n[8:10].sum() - st.wheel_force_n[10:12].sum())  # left wheels push +n
        speed.append(st.centre_speed_m_s)
        assert abs(st.centre_station_m - 60.0) < 30.0
    v = np.mean(speed)
    demand = mass * v * v / radius_m
    total = np.mean(mag) + np.mean(wheel)
    assert total == pytest.approx(demand, rel=0.05)
    wheel_share = np.mean(wheel) / demand
    print(f"R={radius_m} m, v={v:.2f} m/s: demand {demand:.0f} N, magnetic {np.mean(mag):.0f} N, "
          f"guidance wheels {np.mean(wheel):.0f} N ({100 * wheel_share:.0f}%)")
    # on the 50 m curve the vehicle's ends sit 13 mm off centre (wheelbase chord), so the
    # ringing after entry brushes a guidance wheel: magnetic guidance must still carry ~all
    if wheels_expected:
        assert wheel_share > 0.10
    else:
        assert wheel_share < 0.05


def test_wheel_rolling_at_constant_offset_sees_no_spikes():
    """Sweep one corner's wheels along the whole track at a constant offset from the surfaces."""
    h = make_harness({"track.transition_m": 0.0})
    m, d, pl = h.model, h.data, h.plant
    al = pl.alignment
    site_guide = m.site("guide_left_front").pos.copy()
    site_wheel = m.site("wheel_left_front").pos.copy()
    assert site_guide[0] == site_wheel[0]
    # guidance wheel 1 mm into the beam face; start-off wheel 0.5 mm into its running face
    lat_shift = -(h.params.wheels.guidance_travel_m + 0.001)
    z_shift = -0.0005
    forces = []
    stations = np.arange(3.0, al.length_m - 3.0, 0.05)
    stations = np.unique(np.concatenate([stations, al.joints_m - 1e-6, al.joints_m + 1e-6]))
    for s in stations:
        origin, rot = al.frame(np.array([s]))
        origin, rot = origin[0], rot[0]
        corner = origin + (site_wheel[1] + lat_shift) * rot[:, 1] + (
            pl.running_face_m + z_shift) * rot[:, 2]
        body_pos = corner - rot @ site_wheel
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        d.qpos[0:3], d.qpos[3:7] = body_pos, quat
        d.qvel[:] = 0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        st = pl.apply(d, 0.0, 0.0)
        forces.append((st.wheel_force_n[WHEEL_NAMES.index("start_off_left_front")],
                       st.wheel_force_n[WHEEL_NAMES.index("guidance_left_front")]))
    forces = np.array(forces)
    k_start, k_guide = h.params.wheels.start_off_stiffness_n_m, h.params.wheels.guidance_stiffness_n_m
    np.testing.assert_allclose(forces[:, 0], k_start * 0.0005, rtol=1e-6)
    np.testing.assert_allclose(forces[:, 1], k_guide * 0.001, rtol=1e-6)


VARIANTS = {
    "default": {},
    "shim_10mm": {"wheels.shim_m": 0.01},
    "one_segment": {"magnets.segments_per_side": 1},
    "four_segments": {"magnets.segments_per_side": 4},
    "light": {"vehicle.mass_kg": 6000.0},
    "heavy": {"vehicle.mass_kg": 11500.0},
    "transitions": {"track.transition_m": 8.0, "profile.start_station_m": 45.0},
    "right_turn": {"track.turn": "right", "profile.start_station_m": 60.0},
    "grade": {"track.grade": 0.02},
}


@pytest.mark.parametrize("name", VARIANTS)
def test_every_variant_compiles_runs_finite_and_deterministic(name):
    runs = []
    for _ in range(2):
        h = make_harness(VARIANTS[name])
        h.run(1.0, 0.0, 0.2)
        assert np.all(np.isfinite(h.data.qpos)) and np.all(np.isfinite(h.data.qvel))
        runs.append(h.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
