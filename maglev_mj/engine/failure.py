"""Why a run stopped: the failure codes of the loop beyond the plant's, and their one-line reasons."""

from __future__ import annotations

from ..plant import FAIL_NONE, Plant

__all__ = ["FAIL_POWER", "FAIL_COMMAND", "failure_reason"]

FAIL_POWER = 99  #: the drives' electrical power is not finite (the plant's codes are 0-5)
FAIL_COMMAND = 98  #: a compiled controller's command is not finite (the simulation names the controller)


def failure_reason(plant: Plant, code: int, segment: int, time_s: float) -> str | None:
    """The one-line reason for a failure ``code`` of either engine at ``time_s`` (None for none)."""
    if code == FAIL_NONE:
        return None
    if code == FAIL_COMMAND:
        return f"controller: command not finite at t = {time_s:.4f} s"
    if code == FAIL_POWER:
        return f"drive: electrical power not finite at t = {time_s:.4f} s"
    return plant.failure_reason(code, segment, time_s)
