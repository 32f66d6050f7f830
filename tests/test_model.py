"""The MJCF model built through MjSpec: names, masses, suspension, start pose, picture."""

import math

import mujoco
import numpy as np
import pytest

import maglev_mj
from maglev_mj.model import Layout, suspension_constants
from maglev_mj.params import Params
from maglev_mj.track import Alignment


@pytest.mark.parametrize("segments", [1, 2, 4])
def test_model_has_named_components_and_masses(segments):
    p = Params().replace({"magnets.segments_per_side": segments, "vehicle.mass_kg": 11500.0})
    m = maglev_mj.build_model(p)
    assert m.body("primary").mass[0] == pytest.approx(4137.0)
    assert m.body("secondary").mass[0] == pytest.approx(11500.0 - 4137.0)
    for side in ("left", "right"):
        for i in range(segments):
            assert m.site(f"lev_{side}_{i}").id >= 0 and m.site(f"lsm_{side}_{i}").id >= 0
        for end in ("front", "rear"):
            assert m.site(f"wheel_{side}_{end}").id >= 0 and m.site(f"guide_{side}_{end}").id >= 0
    assert m.opt.timestep == pytest.approx(1 / 5000)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # segments tile the array: their centres are symmetric about the CoM
    xs = [m.site(f"lev_left_{i}").pos[0] for i in range(segments)]
    assert sum(xs) == pytest.approx(0.0, abs=1e-12)


def test_suspension_frequencies():
    p = Params()
    m = maglev_mj.build_model(p)
    ms = p.vehicle.secondary_mass_kg
    k, c = suspension_constants(p)["susp_vertical"]
    assert math.sqrt(k / ms) / (2 * math.pi) == pytest.approx(p.suspension.vertical_hz)
    assert c / (2 * math.sqrt(k * ms)) == pytest.approx(p.suspension.damping_ratio)
    j = m.joint("susp_vertical")
    assert m.jnt_stiffness[j.id] == pytest.approx(k)
    # the spring preload carries the secondary: at zero deflection the net joint force is zero
    assert m.qpos_spring[j.qposadr[0]] * k == pytest.approx(ms * 9.80665)


@pytest.mark.parametrize("shim_m", [0.0, 0.01])
def test_start_pose_on_shimmed_wheels(shim_m):
    p = Params().replace({"wheels.shim_m": shim_m})
    m = maglev_mj.build_model(p)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    al = Alignment.from_params(p.track)
    s, lat, vert = al.project(d.site("lev_left_0").xpos)
    assert vert == pytest.approx(p.magnets.lev_gap_rest_m + shim_m, abs=1e-12)
    assert s == pytest.approx(p.profile.start_station_m + Layout.from_params(p).segment_x_m[0], abs=1e-9)
    assert lat == pytest.approx(p.magnets.array_lateral_offset_m, abs=1e-12)


def test_guideway_follows_the_alignment():
    p = Params()
    m = maglev_mj.build_model(p)
    al = Alignment.from_params(p.track)
    mesh = m.mesh("mesh_ladder_left").id
    start, n = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
    geom = m.geom("ladder_left")
    verts = m.mesh_vert[start:start + n]
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rot = d.geom_xmat[geom.id].reshape(3, 3)
    pts = d.geom_xpos[geom.id] + verts @ rot.T
    s, lat, vert = al.project(pts)
    half_width = 0.075
    # MuJoCo stores mesh vertices in float32: ~1e-5 m at 100 m coordinates
    assert np.all(np.abs(np.abs(lat - p.magnets.array_lateral_offset_m) - half_width) < 2e-5)
    assert s.min() == pytest.approx(0.0, abs=2e-5) and s.max() == pytest.approx(al.length_m, abs=2e-5)


def test_snapshot_shows_the_vehicle_on_the_curve(tmp_path):
    from maglev_mj.render import snapshot

    try:
        out = snapshot(Params(), tmp_path / "snap.png", station_m=60.0, width=320, height=180)
    except Exception as exc:  # pragma: no cover - machines without any OpenGL
        pytest.skip(f"no offscreen OpenGL here: {exc}")
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (180, 320)
    assert img[..., :3].std() > 0.05  # a scene, not a blank frame


def test_edited_model_equals_the_rebuilt_one():
    """edit_model (masses, inertias, suspension, then mj_setConst) gives build_model's arrays."""
    from maglev_mj.model import build_model, edit_model, structure_key

    a = Params().replace({"vehicle.mass_kg": 6000.0, "wheels.shim_m": 0.005})
    b = Params().replace({"vehicle.mass_kg": 11500.0, "vehicle.primary_mass_kg": 4500.0,
                          "suspension.vertical_hz": 1.5, "suspension.damping_ratio": 0.3, "wheels.shim_m": 0.005})
    assert structure_key(a) == structure_key(b)
    assert structure_key(a) != structure_key(a.replace({"wheels.shim_m": 0.01}))
    edited, ref = edit_model(build_model(a), b), build_model(b)
    compared = 0
    for name in dir(ref):
        x = getattr(ref, name) if not name.startswith("_") else None
        if isinstance(x, np.ndarray) and x.dtype.kind in "fiu":
            assert np.array_equal(x, getattr(edited, name)) or np.allclose(x, getattr(edited, name), rtol=1e-12), name
            compared += 1
    assert compared > 50
