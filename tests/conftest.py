"""Shared fixtures: parameter sets and a small stepping harness for the passive plant."""

from __future__ import annotations

import os
import signal

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede importing mujoco

# The Ctrl-C tests send real SIGINTs to this process and to the runs it starts. A suite started as a
# background job of a non-interactive shell (`pytest &` in a script, as some CI runners do) inherits SIGINT
# ignored, and an ignored signal stays ignored across exec: every child would ignore its Ctrl-C. Python's own
# handler again, here and so in every child (a handled signal is reset on exec).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import mujoco
import pytest

from maglev_mj.model import build_model
from maglev_mj.params import Params
from maglev_mj.plant import Plant


class Harness:
    """The model and plant stepped with prescribed per-unit currents (no controller)."""

    def __init__(self, params: Params):
        self.params = params
        self.model = build_model(params)
        self.data = mujoco.MjData(self.model)
        self.plant = Plant(self.model, params)

    def step(self, id_pu: float = 0.0, iq_pu: float = 0.0):
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        st = self.plant.apply(d, id_pu, iq_pu)
        mujoco.mj_step2(m, d)
        return st

    def run(self, seconds: float, id_pu: float = 0.0, iq_pu=0.0):
        """Step for ``seconds``; ``iq_pu`` may be a callable of the harness (a test-side drive)."""
        n = int(round(seconds / self.model.opt.timestep))
        for _ in range(n):
            iq = iq_pu(self) if callable(iq_pu) else iq_pu
            st = self.step(id_pu, iq)
            reason = self.plant.check(self.data)
            assert reason is None, reason
        return st

    def set_speed(self, speed_m_s: float, *, yaw_rate_rad_s: float = 0.0) -> None:
        """Give the whole vehicle a forward speed along its heading (and a yaw rate)."""
        d = self.data
        mujoco.mj_forward(self.model, d)
        xmat = d.xmat[self.plant.body_id].reshape(3, 3)
        d.qvel[0:3] = speed_m_s * xmat[:, 0]
        d.qvel[3:6] = [0.0, 0.0, yaw_rate_rad_s]  # body frame; z is up for a level vehicle


@pytest.fixture
def baseline_params() -> Params:
    return Params().replace({"wheels.shim_m": 0.005})


def make_harness(overrides=None) -> Harness:
    return Harness(Params().replace(overrides or {}))
