"""The rerun recording of a synthetic run, read back with rerun's own loader."""

import numpy as np
import pytest
from rerun.chunk import RrdReader
from synthetic import synthetic_result

from maglev_mj.output import save_run
from maglev_mj.results import RECORDING_FILE
from maglev_mj.viewer import (APPLICATION_ID, FOLLOW_FRAME, MARKER, OVERVIEW, OVERVIEW_LABEL_SEPARATION, OVERVIEW_PATH,
                              TIMELINE, blueprint, decimate_sweep, entity_path, followed_body, overview_label_stations,
                              overview_tolerance_m, pose_stride, record, station_spacing_m, vehicle_bodies)


@pytest.fixture(scope="module")
def result():
    return synthetic_result()


@pytest.fixture(scope="module")
def rrd(result, tmp_path_factory):
    return record(result, rrd_path=tmp_path_factory.mktemp("rrd") / "run.rrd")


def chunks_of(path, entity):
    return [c for c in RrdReader(path).store().stream().to_chunks() if c.entity_path == entity]


def test_rrd_opens_with_rerun_loader(rrd):
    reader = RrdReader(rrd)
    (rec,) = reader.recordings()
    assert rec.application_id == APPLICATION_ID
    assert len(reader.blueprints()) == 1  # the default layout travels with the file
    schema = reader.store().schema()
    assert [c.name for c in schema.index_columns()] == [TIMELINE]


def test_every_channel_and_the_scene_are_entities(result, rrd):
    paths = set(RrdReader(rrd).store().schema().entity_paths())
    expected = {entity_path(name) for name in result.channels if name != "time_s"}
    assert expected <= paths, sorted(expected - paths)[:5]
    assert {"/mechanics/speed_m_s", "/mechanics/lev_gap_m/left_0", "/magnetics/thrust_n", "/drive/current_pu",
            "/sensors/pos_est_m", "/control/speed_ref_m_s", "/mechanics/wheel_force_n/guidance_left_front"} <= paths
    assert {"/world/primary", "/world/secondary", "/world/primary/boxes", "/world/primary/wheels",
            "/world/secondary/shell", "/world/guideway/beam", "/world/guideway/lsm_left", FOLLOW_FRAME,
            f"{OVERVIEW}/guideway/beam", f"{OVERVIEW}/stations", OVERVIEW_PATH, f"/world/primary/{MARKER}",
            "/world/stations"} <= paths
    assert {"/sensors/vs_truth/pos_est_error_m", "/sensors/vs_truth/speed_est_error_m_s",
            "/sensors/vs_truth/lev_gap_sensor_error_m/right_1", "/summary", "/reference/weight_n"} <= paths
    assert not [p for p in paths if p.startswith("/world/module_")]  # the test vehicle: one module


def test_channels_are_on_sim_time_at_every_sample(result, rrd):
    (chunk,) = [c for c in chunks_of(rrd, "/mechanics/speed_m_s") if not c.is_static]
    assert chunk.timeline_names == [TIMELINE]
    batch = chunk.to_record_batch()
    values = np.concatenate(batch.column("Scalars:scalars").to_pylist())
    times_s = batch.column(TIMELINE).cast("int64").to_numpy() * 1e-9
    np.testing.assert_allclose(values, result.channels["speed_m_s"])
    np.testing.assert_allclose(times_s, result.channels["time_s"], atol=1e-9)


def test_poses_are_decimated_to_100_hz(result, rrd):
    (chunk,) = [c for c in chunks_of(rrd, "/world/primary") if not c.is_static]
    # 1 kHz recording: every 10th sample, plus the last one
    assert chunk.num_rows == len(range(0, len(result.channels["time_s"]), 10)) + 1
    batch = chunk.to_record_batch()
    xyz = np.array([row[0] for row in batch.column("Transform3D:translation").to_pylist()])
    np.testing.assert_allclose(xyz[-1], [result.channels[f"primary_{a}_m"][-1] for a in "xyz"], rtol=1e-6)
    quat = np.array([row[0] for row in batch.column("Transform3D:quaternion").to_pylist()])
    np.testing.assert_allclose(quat[0], [0, 0, 0, 1])  # rerun's x y z w order


def test_recording_twice_in_one_process(result, rrd, tmp_path):
    again = record(result, rrd_path=tmp_path / "sub" / RECORDING_FILE)
    assert again.is_file() and again.parent.name == "sub"
    first, second = RrdReader(rrd).recordings()[0], RrdReader(again).recordings()[0]
    assert first.recording_id != second.recording_id
    assert set(RrdReader(again).store().schema().entity_paths()) == set(RrdReader(rrd).store().schema().entity_paths())
    assert [p.name for p in (tmp_path / "sub").iterdir()] == [RECORDING_FILE]  # no temporary file left


def test_result_save_with_recording(result, tmp_path):
    out = save_run(result, tmp_path / "run", plots=False, recording=True)
    assert "/world/primary" in RrdReader(out / RECORDING_FILE).store().schema().entity_paths()


def test_needs_a_destination(result):
    with pytest.raises(ValueError, match="rrd_path or spawn"):
        record(result)


def test_entity_paths_and_pose_stride():
    assert entity_path("lev_gap_m/left_0") == "/mechanics/lev_gap_m/left_0"
    assert entity_path("iq_cmd_a") == "/control/iq_cmd_a"
    assert entity_path("pos_est_m") == "/sensors/pos_est_m"
    assert entity_path("not_a_channel") == "/other/not_a_channel"
    assert pose_stride(np.arange(1, 101) / 5000.0) == 50
    assert pose_stride(np.arange(1, 101) / 1000.0) == 10
    assert pose_stride(np.arange(1, 101) / 150.0) == 2
    assert pose_stride(np.arange(1, 101) / 60.0) == 1
    assert pose_stride(np.array([0.1])) == 1


def _views(node):
    if hasattr(node, "class_identifier"):
        yield node
    for child in getattr(node, "contents", None) or []:
        if not isinstance(child, str):
            yield from _views(child)


def test_blueprint_panels_show_recorded_entities(result, rrd):
    """Every query of the default layout matches something in the recording (no typos)."""
    paths = set(RrdReader(rrd).store().schema().entity_paths())
    found = list(_views(blueprint(result).root_container))
    assert {v.class_identifier for v in found} >= {"3D", "TimeSeries", "TextDocument"}
    for view in found:
        queries = view.contents if isinstance(view.contents, list) else []
        for query in queries:
            stem = query.removeprefix("+ ").removeprefix("- ").removesuffix("/**")
            assert any(p == stem or p.startswith(stem + "/") for p in paths), (view.name, query)


# --------------------------------------------------------------------------- follow view and overview


def _eye(view):
    eye = view.properties["EyeControls3D"]
    return (np.array(eye.position.as_arrow_array().to_pylist()[0]),
            np.array(eye.look_target.as_arrow_array().to_pylist()[0]))


def test_blueprint_has_the_follow_view_and_the_overview(result):
    views = {v.name: v for v in _views(blueprint(result, guideway_points_m=np.zeros((2, 3))).root_container)}
    follow, overview = views["Following the vehicle"], views["Whole line"]
    assert follow.class_identifier == overview.class_identifier == "3D"
    # the follow view sees the world from the follow frame, without the overview's copies
    assert follow.origin == FOLLOW_FRAME
    assert follow.contents == ["+ /world/**", f"- {OVERVIEW}/**", f"- /world/primary/{MARKER}"]
    position, target = _eye(follow)
    # a few vehicle lengths from the vehicle (4 m here), not the whole track's distance
    assert 2.0 < np.linalg.norm(position - target) / result.params.vehicle.length_m < 5.0
    assert position[0] < 0 and position[2] > 0  # behind and above
    assert overview.origin == "/world"
    assert overview.contents == [f"+ {OVERVIEW}/**", f"+ /world/primary/{MARKER}"]
    assert "EyeControls3D" in overview.properties


def _rotating_result(result):
    """The synthetic run with the primary turning through 90 degrees of heading while it
    pitches and rolls (MuJoCo w x y z quaternions of yaw-pitch-roll, z-y-x order)."""
    import dataclasses

    t = result.channels["time_s"]
    yaw = 0.5 * np.pi * t / t[-1]
    pitch, roll = 0.02 * np.sin(2 * np.pi * 3 * t), 0.03 * np.cos(2 * np.pi * 2 * t)
    c, s = [np.cos(a / 2) for a in (yaw, pitch, roll)], [np.sin(a / 2) for a in (yaw, pitch, roll)]
    w = c[0] * c[1] * c[2] + s[0] * s[1] * s[2]
    x = c[0] * c[1] * s[2] - s[0] * s[1] * c[2]
    y = c[0] * s[1] * c[2] + s[0] * c[1] * s[2]
    z = s[0] * c[1] * c[2] - c[0] * s[1] * s[2]
    ch = dict(result.channels, primary_qw=w, primary_qx=x, primary_qy=y, primary_qz=z)
    return dataclasses.replace(result, channels=ch)


def test_follow_frame_tracks_the_primary_pose(result, tmp_path):
    import mujoco

    turning = _rotating_result(result)
    path = record(turning, rrd_path=tmp_path / "turning.rrd")
    (chunk,) = [c for c in chunks_of(path, FOLLOW_FRAME) if not c.is_static]
    batch = chunk.to_record_batch()
    times_s = batch.column(TIMELINE).cast("int64").to_numpy() * 1e-9
    xyz = np.array([row[0] for row in batch.column("Transform3D:translation").to_pylist()])
    xyzw = np.array([row[0] for row in batch.column("Transform3D:quaternion").to_pylist()])
    ch = turning.channels
    k = np.searchsorted(ch["time_s"], times_s - 1e-9)  # the recorded sample of each transform
    np.testing.assert_allclose(ch["time_s"][k], times_s, atol=1e-9)
    assert len(k) > 100 and k[-1] == len(ch["time_s"]) - 1
    np.testing.assert_allclose(xyz, np.stack([ch[f"primary_{a}_m"][k] for a in "xyz"], axis=1), rtol=1e-6, atol=1e-6)
    for row, i in zip(xyzw, k):
        body = np.array([ch[f"primary_q{a}"][i] for a in "wxyz"])
        forward, frame_fwd, frame_up = np.zeros(3), np.zeros(3), np.zeros(3)
        mujoco.mju_rotVecQuat(forward, np.array([1.0, 0.0, 0.0]), body)
        frame = np.array([row[3], row[0], row[1], row[2]], dtype=float)
        mujoco.mju_rotVecQuat(frame_fwd, np.array([1.0, 0.0, 0.0]), frame)
        mujoco.mju_rotVecQuat(frame_up, np.array([0.0, 0.0, 1.0]), frame)
        # the frame's x is the body's forward axis in plan; its z stays vertical
        np.testing.assert_allclose(frame_fwd, [*forward[:2] / np.linalg.norm(forward[:2]), 0.0], atol=1e-6)
        np.testing.assert_allclose(frame_up, [0.0, 0.0, 1.0], atol=1e-6)


# --------------------------------------------------------------------------- decimated overview mesh


def _point_triangle_distance(p, tri):
    """Distance (m) of points p (n, 3) from triangles tri (m, 3, 3): (n, m). Ericson's closest point."""
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    n = np.cross(ab, ac)
    nn = np.maximum(np.einsum("...k,...k", n, n), 1e-300)
    # barycentric of the projection; inside -> plane distance, else the nearest edge
    v = np.einsum("...k,...k", np.cross(ap, ac), n) / nn
    w = np.einsum("...k,...k", np.cross(ab, ap), n) / nn
    inside = (v >= 0) & (w >= 0) & (v + w <= 1)
    plane = np.abs(np.einsum("...k,...k", ap, n)) / np.sqrt(nn)

    def seg(x, y):
        d = y - x
        t = np.clip(np.einsum("...k,...k", p - x, d) / np.maximum(np.einsum("...k,...k", d, d), 1e-300), 0, 1)
        return np.linalg.norm(p - x - t[..., None] * d, axis=-1)

    edges = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return np.where(inside, plane, edges)


@pytest.fixture(scope="module")
def guideway(result):
    from maglev_mj.model import build_model
    from maglev_mj.viewer import _guideway_meshes

    return _guideway_meshes(build_model(result.params))


def test_overview_mesh_is_smaller_and_close_to_the_full_one(guideway):
    bounds = np.stack([np.concatenate([v for _, v, _, _ in guideway]).min(0),
                       np.concatenate([v for _, v, _, _ in guideway]).max(0)])
    tol = overview_tolerance_m(bounds)
    assert 0.05 < tol < 0.07  # 1/2000 of the test track's ~114 m plan diagonal
    for name, verts, faces, _ in guideway:
        small_v, small_f = decimate_sweep(verts, faces, tolerance_m=tol)
        assert len(small_v) < len(verts) / 4, name  # the 0.5 m pieces of the 50 m curve
        # a subset of the original vertices, a closed surface (every edge in two triangles)
        assert {tuple(v) for v in small_v} <= {tuple(v) for v in verts}
        edges = np.sort(np.concatenate([small_f[:, [0, 1]], small_f[:, [1, 2]], small_f[:, [2, 0]]]), axis=1)
        assert (np.unique(edges, axis=0, return_counts=True)[1] == 2).all(), name
        # the full surface (vertices, face centroids) is within the tolerance of the overview's
        probes = np.concatenate([verts, verts[faces].mean(axis=1)])
        gap = _point_triangle_distance(probes, small_v[small_f]).min(axis=1)
        assert gap.max() <= tol * (1 + 1e-9), (name, gap.max())
        # and the overview's surface (its face centroids) close to the full one
        back = _point_triangle_distance(small_v[small_f].mean(axis=1), verts[faces]).min(axis=1)
        assert back.max() <= tol, (name, back.max())
        # the reduction comes from the tolerance: a tight one keeps every curved section
        assert len(decimate_sweep(verts, faces, tolerance_m=1e-7)[0]) == len(verts)


def test_overview_mesh_in_the_recording(rrd):
    def vertices(entity):
        (chunk,) = chunks_of(rrd, entity)
        return len(chunk.to_record_batch().column("Mesh3D:vertex_positions").to_pylist()[0])

    assert vertices(f"{OVERVIEW}/guideway/beam") < vertices("/world/guideway/beam") / 4


def test_decimate_leaves_other_meshes_alone(guideway):
    _, verts, faces, _ = guideway[0]
    shuffled = faces[:, [0, 2, 1]]  # flipped triangles: not the sweep's faces
    v, f = decimate_sweep(verts, shuffled, tolerance_m=1.0)
    assert len(v) == len(verts) and (f == shuffled).all()
    v, f = decimate_sweep(verts[:-1], faces[:-2], tolerance_m=1.0)
    assert len(v) == len(verts) - 1


def test_overview_eye_frames_the_whole_line(guideway):
    """Every guideway point inside rerun's 55 degree vertical field of view on a 2.5:1 panel,
    and the line not lost in the middle of it."""
    from maglev_mj.viewer import OVERVIEW_ASPECT, OVERVIEW_TILT_DEG, overview_eye

    points = np.concatenate([v for _, v, _, _ in guideway])
    eye = overview_eye(points)
    position = np.array(eye.position.as_arrow_array().to_pylist()[0])
    target = np.array(eye.look_target.as_arrow_array().to_pylist()[0])
    fwd = (target - position) / np.linalg.norm(target - position)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    q = points - position
    depth = q @ fwd
    assert (depth > 0).all()
    tan_half = np.tan(np.radians(55.0) / 2)
    fill = np.maximum(np.abs(q @ right) / (OVERVIEW_ASPECT * tan_half), np.abs(q @ up) / tan_half) / depth
    assert fill.max() <= 1.0
    assert fill.max() > 0.8
    assert np.degrees(np.arccos(-fwd[2])) == pytest.approx(OVERVIEW_TILT_DEG, abs=0.5)  # nearly straight down
    assert OVERVIEW_TILT_DEG <= 15.0


def test_overview_path_and_labels_that_do_not_collide(rrd):
    # the path: one strip along the whole line, drawn at a fixed on-screen width
    (chunk,) = chunks_of(rrd, OVERVIEW_PATH)
    assert chunk.num_rows == 1
    # a straight 120 m line: every 20 m and the end, all far apart
    s = np.linspace(0.0, 120.0, 241)
    xy = np.column_stack([s, np.zeros_like(s)])
    assert overview_label_stations(120.0, xy, s).tolist() == [0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0]
    # a line that comes back to its start (a circle of 4 km): the end's label would sit on 0 m's
    s = np.linspace(0.0, 4000.0, 4001)
    r = 4000.0 / (2 * np.pi)
    xy = np.column_stack([r * np.sin(s / r), r - r * np.cos(s / r)])
    kept = overview_label_stations(4000.0, xy, s)
    assert kept[0] == 0.0 and 4000.0 not in kept and len(kept) >= 3
    pts = np.column_stack([np.interp(kept, s, xy[:, i]) for i in range(2)])
    gaps = [np.hypot(*(a - b)) for i, a in enumerate(pts) for b in pts[:i]]
    assert min(gaps) >= OVERVIEW_LABEL_SEPARATION * 2 * r - 1e-6


def test_station_spacing():
    assert station_spacing_m(120.0) == 10.0
    assert station_spacing_m(120.0, at_most=8) == 20.0
    assert station_spacing_m(4000.0) == 200.0
    assert station_spacing_m(4000.0, at_most=8) == 1000.0


def test_decimate_any_swept_section():
    """A hexagonal tube on a 20 m radius arc, 0.1 m pieces: the section count is read from the faces."""
    from maglev_mj.viewer import _sweep_faces

    k, sides, radius_m, tol = 300, 6, 20.0, 0.01
    theta = np.linspace(0.0, 1.5, k)[:, None]
    phi = 2 * np.pi * np.arange(sides)[None, :] / sides
    r = radius_m + 0.3 * np.cos(phi)
    verts = np.stack([r * np.cos(theta), r * np.sin(theta), 0.3 * np.sin(phi) + 0 * theta], axis=-1).reshape(-1, 3)
    faces = _sweep_faces(k, sides)
    small_v, small_f = decimate_sweep(verts, faces, tolerance_m=tol)
    # chords of a 20.3 m radius with a sagitta of 1 cm are ~1.3 m long: about 24 of them over 30 m
    assert 15 <= len(small_v) // sides <= 40
    gap = _point_triangle_distance(verts, small_v[small_f]).min(axis=1)
    assert tol / 2 < gap.max() <= tol


# --------------------------------------------------------------------------- several magnet modules


def _pose_rows(path, entity):
    """(times s, translations (n, 3), quaternions x y z w (n, 4)) of an entity's transforms."""
    (chunk,) = [c for c in chunks_of(path, entity) if not c.is_static]
    batch = chunk.to_record_batch()
    return (batch.column(TIMELINE).cast("int64").to_numpy() * 1e-9,
            np.array([row[0] for row in batch.column("Transform3D:translation").to_pylist()]),
            np.array([row[0] for row in batch.column("Transform3D:quaternion").to_pylist()]))


@pytest.fixture(scope="module")
def modules_rrd(result, tmp_path_factory):
    """The synthetic channels on the three-module full-size vehicle (a 60 m straight), with
    module poses: module i 4 i m behind the primary, yawing i x 0.1 rad over the run."""
    import dataclasses
    from pathlib import Path

    from maglev_mj.params import load_scenario

    full = Path(__file__).resolve().parent.parent / "scenarios" / "full_size.toml"
    params = load_scenario(full, {"track.elements": [{"type": "straight", "length_m": 60.0}]})
    ch = dict(result.channels)
    t = ch["time_s"]
    for i in (1, 2):
        yaw = 0.1 * i * t / t[-1]
        pose = dict(x_m=ch["primary_x_m"] - 4.0 * i, y_m=ch["primary_y_m"], z_m=ch["primary_z_m"],
                    qw=np.cos(yaw / 2), qx=np.zeros_like(t), qy=np.zeros_like(t), qz=np.sin(yaw / 2))
        ch.update({f"module_{i}_{k}": v for k, v in pose.items()})
    multi = dataclasses.replace(result, params=params, channels=ch)
    return multi, record(multi, rrd_path=tmp_path_factory.mktemp("modules") / "modules.rrd")


def test_every_module_is_drawn_at_its_own_pose(modules_rrd):
    multi, path = modules_rrd
    assert vehicle_bodies(3) == ("primary", "secondary", "module_1", "module_2") and vehicle_bodies(1) == (
        "primary", "secondary")
    paths = set(RrdReader(path).store().schema().entity_paths())
    for body in ("primary", "module_1", "module_2"):  # each module's chassis, arrays and wheels
        assert {f"/world/{body}", f"/world/{body}/boxes", f"/world/{body}/wheels"} <= paths, body
    assert {"/pose/module_1_x_m", "/pose/module_2_qz"} <= paths
    ch = multi.channels
    for i in (1, 2):
        times_s, xyz, xyzw = _pose_rows(path, f"/world/module_{i}")
        k = np.searchsorted(ch["time_s"], times_s - 1e-9)
        assert len(k) > 100 and k[-1] == len(ch["time_s"]) - 1
        np.testing.assert_allclose(xyz, np.stack([ch[f"module_{i}_{a}_m"][k] for a in "xyz"], axis=1), rtol=1e-6)
        np.testing.assert_allclose(xyzw, np.stack([ch[f"module_{i}_q{a}"][k] for a in "xyzw"], axis=1), atol=1e-6)
    # module 1's chassis is sized for its module: module_length_m long
    (boxes,) = [c for c in chunks_of(path, "/world/module_1/boxes")]
    half = np.array(boxes.to_record_batch().column("Boxes3D:half_sizes").to_pylist()[0])
    assert np.max(half[:, 0]) == pytest.approx(multi.params.vehicle.module_length_m / 2, rel=1e-6)


def test_the_follow_view_follows_the_car_body_of_several_modules(modules_rrd):
    multi, path = modules_rrd
    assert followed_body(1) == "primary" and followed_body(3) == "secondary"
    ch = multi.channels
    times_s, xyz, _ = _pose_rows(path, FOLLOW_FRAME)
    k = np.searchsorted(ch["time_s"], times_s - 1e-9)
    np.testing.assert_allclose(xyz, np.stack([ch[f"secondary_{a}_m"][k] for a in "xyz"], axis=1), rtol=1e-6)
    paths = set(RrdReader(path).store().schema().entity_paths())
    assert f"/world/secondary/{MARKER}" in paths and f"/world/primary/{MARKER}" not in paths
    views = {v.name: v for v in _views(blueprint(multi).root_container)}
    assert f"+ /world/secondary/{MARKER}" in views["Whole line"].contents
    for view in views.values():  # every query of the layout matches something recorded
        for query in view.contents if isinstance(view.contents, list) else []:
            stem = query.removeprefix("+ ").removeprefix("- ").removesuffix("/**")
            assert any(p == stem or p.startswith(stem + "/") for p in paths), (view.name, query)


def test_a_module_without_pose_channels_is_not_drawn(modules_rrd, tmp_path):
    """A recording made before module poses were recorded: module 2 is left out, not put at the origin."""
    import dataclasses

    multi, _ = modules_rrd
    ch = {k: v for k, v in multi.channels.items() if not k.startswith("module_2_")}
    path = record(dataclasses.replace(multi, channels=ch), rrd_path=tmp_path / "old.rrd")
    paths = set(RrdReader(path).store().schema().entity_paths())
    assert "/world/module_1/boxes" in paths and not [p for p in paths if p.startswith("/world/module_2")]


def test_every_car_of_a_train_is_drawn_and_the_view_follows_the_train(result, tmp_path):
    """A 3-car train of test vehicles (the synthetic channels for each car, car i 4.6 i m behind): each car's
    bodies at its own ``car<i>/`` poses under ``/world/car<i>``, the lead's as a single vehicle's, the coupler
    bars drawn with each car body, and the follow view and the marker on the middle car."""
    import dataclasses

    from maglev_mj.channels import car_channel
    from maglev_mj.viewer import car_entity, followed_car

    params = result.params.replace({"train.cars": 3, "profile.start_station_m": 14.0})
    ch = dict(result.channels)
    for car in (1, 2):
        for body in ("primary", "secondary"):
            for key in ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"):
                x = result.channels[f"{body}_{key}"]
                ch[car_channel(car, f"{body}_{key}")] = x - 4.6 * car if key == "x_m" else x
    train = dataclasses.replace(result, params=params, channels=ch)
    path = record(train, rrd_path=tmp_path / "train.rrd")
    paths = set(RrdReader(path).store().schema().entity_paths())
    assert followed_car(3) == 1 and followed_car(1) == 0 and car_entity(0) == "/world"
    for root in ("/world", "/world/car1", "/world/car2"):
        assert {f"{root}/primary", f"{root}/primary/boxes", f"{root}/secondary"} <= paths, root
    for car in (1, 2):
        times_s, xyz, _ = _pose_rows(path, f"/world/car{car}/primary")
        k = np.searchsorted(ch["time_s"], times_s - 1e-9)
        np.testing.assert_allclose(xyz[:, 0], ch[f"car{car}/primary_x_m"][k], rtol=1e-6)
    times_s, xyz, _ = _pose_rows(path, FOLLOW_FRAME)
    k = np.searchsorted(ch["time_s"], times_s - 1e-9)
    np.testing.assert_allclose(xyz[:, 0], ch["car1/primary_x_m"][k], rtol=1e-6)
    assert f"/world/car1/primary/{MARKER}" in paths and f"/world/primary/{MARKER}" not in paths
    (boxes,) = [c for c in chunks_of(path, "/world/car2/secondary/boxes")]
    labels = boxes.to_record_batch().column("Boxes3D:labels").to_pylist()[0]
    assert {"coupler_front_bar", "coupler_rear_bar"} <= set(labels)
