"""The environment's Python controller: :class:`~maglev_mj.control.current.CurrentController` itself.

Kept under its earlier name; the class lives in :mod:`maglev_mj.control.current` (core install, no
gymnasium), whose default :meth:`~maglev_mj.control.current.CurrentController.currents` returns
``current_command_a``, the array the environment writes its action into.
"""

from __future__ import annotations

from ..control.current import CurrentController

__all__ = ["CurrentCommandController"]

CurrentCommandController = CurrentController
