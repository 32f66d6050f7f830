"""Offscreen pictures of the model (MuJoCo's renderer; EGL when no display is present, chosen on
importing the package, before MuJoCo is imported: maglev_mj/__init__.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .params import Params
from .atomic import atomic_file, claim_file, file_starts_with

#: the PNG text chunk that marks a snapshot as this package's (``Software``), and the PNG signature
SNAPSHOT_SOFTWARE = "maglev_mj snapshot"
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def claim_snapshot(path: str | Path, *, force: bool = False) -> Path:
    """Check that ``path`` may be written as a snapshot (:func:`maglev_mj.atomic.claim_file`): a
    ``.png`` path where nothing is, or -- with ``force`` -- a snapshot this package wrote (its
    ``Software`` text chunk); anything else raises :class:`~maglev_mj.atomic.OutputRefused`."""
    return claim_file(path, suffix=".png", what="snapshot", force=force,
                      own=lambda p: file_starts_with(p, _PNG_MAGIC, containing=SNAPSHOT_SOFTWARE.encode()))


def snapshot(params: Params, path: str | Path, *, station_m: float | None = None, width: int = 1280,
             height: int = 720, distance_m: float = 16.0, azimuth_deg: float = -60.0,
             elevation_deg: float = -25.0) -> Path:
    """Render the vehicle at rest on its guideway to a PNG file and return its path.

    ``station_m`` places the vehicle (default: the scenario's start station).
    """
    import mujoco  # its OpenGL backend: EGL when no display is present (set in maglev_mj/__init__.py)
    import matplotlib.image

    from .model import build_model

    if station_m is not None:
        params = params.replace({"profile.start_station_m": float(station_m)}, source=params.source)
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = data.body("primary").xpos
    cam.distance, cam.azimuth, cam.elevation = distance_m, azimuth_deg, elevation_deg
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, cam)
        image = renderer.render()
    path = Path(path)
    with atomic_file(path) as tmp:
        matplotlib.image.imsave(tmp, np.asarray(image), metadata={"Software": SNAPSHOT_SOFTWARE})
    return path
