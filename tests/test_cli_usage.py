"""The command line as a new user meets it: the README's commands on a headless machine, and the
bad inputs a first-time user types (each one line naming what is wrong, exit code 2)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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
