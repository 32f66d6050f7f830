"""The bench's figure: the controllers compared, a score per task and overall."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..atomic import atomic_file
from .scoring import COMPLETED_FLOOR

__all__ = ["bench_figure"]


def bench_figure(rows: Sequence[Mapping], path: Path, *, title: str) -> Path:
    """Horizontal bars, a group per task (the suite's order, then ``overall``) and a bar per controller;
    a failed trip's bar is hatched, the completion floor (50) a dashed line. No rows: an empty frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    tasks = list(dict.fromkeys(r["task"] for r in rows)) + ["overall"]
    n = max(len(controllers), 1)
    fig, ax = plt.subplots(figsize=(10.0, 1.2 + 0.32 * n * len(tasks)))
    height = 0.8 / n
    y = np.arange(len(tasks))[::-1]
    for k, c in enumerate(controllers):
        mine = {r["task"]: r for r in rows if r["controller"] == c}
        overall = next((r.get("overall_score") for r in mine.values()), None)
        scores = [mine[t]["score"] if t in mine else np.nan for t in tasks[:-1]]
        scores.append(np.nan if overall is None else overall)
        failed = [t in mine and not mine[t]["trip_completed"] for t in tasks[:-1]] + [False]
        pos = y + 0.4 - height * (k + 0.5)
        bars = ax.barh(pos, scores, height * 0.92, label=c, color=f"C{k}")
        for bar, bad, s in zip(bars, failed, scores):
            if bad:
                bar.set_hatch("//")
                bar.set_edgecolor("black")
            if np.isfinite(s):
                ax.text(s + 0.8, bar.get_y() + bar.get_height() / 2, f"{s:.1f}", va="center", fontsize=7)
    ax.axvline(COMPLETED_FLOOR, color="grey", ls="--", lw=0.8)
    ax.text(COMPLETED_FLOOR, 0.005, " trip completed: 50 and above", fontsize=7, color="grey", va="bottom",
            transform=ax.get_xaxis_transform())
    ax.set_yticks(y, tasks, fontsize=8)
    ax.set_xlim(0, 105)
    ax.set_xlabel("score (0-100; hatched: trip not completed)")
    ax.set_title(title, fontsize=10)
    if controllers:  # plain patches: a hatched first bar would hatch its controller's legend entry
        from matplotlib.patches import Patch

        ax.legend(handles=[Patch(color=f"C{k}", label=c) for k, c in enumerate(controllers)], fontsize=8,
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path
