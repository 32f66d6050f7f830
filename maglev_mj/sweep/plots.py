"""The sweep's figures (presentation): heat maps over two swept parameters, line plots over one,
scatter plots for a sample or more parameters, of each metric of :data:`PLOT_METRICS`.

A swept seed (a key ending in ``.seed``: ``track.irregularity.seed``, ``sim.seed``) is a Monte
Carlo axis: its values are draws, not a parameter. Swept alone, the figure shows each seed's value
with the mean and the 95th percentile over the seeds (:func:`maglev_mj.metrics.spread_over_seeds`);
with one other key, the mean and 95th percentile over the seeds against that key."""

from __future__ import annotations

import functools
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..atomic import atomic_file
from ..metrics import MONTE_CARLO_QUANTILE, spread_over_seeds

__all__ = ["PLOT_METRICS", "is_seed_key", "plot_metric", "plot_png", "save_plots", "sweep_figures"]

#: (summary key, label, scale to the plotted unit, plotted unit) of the sweep plots; a metric no
#: case's summary has is not plotted.
PLOT_METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("liftoff_speed_m_s", "lift-off speed", 1.0, "m/s"),
    ("peak_current_pu", "peak current", 1.0, "pu"),
    ("time_above_rated_current_s", "time above rated current", 1.0, "s"),
    ("peak_power_w", "peak power", 1e-3, "kW"),
    ("min_lev_gap_m", "minimum levitation gap", 1e3, "mm"),
    ("max_lateral_displacement_m", "max lateral displacement", 1e3, "mm"),
    ("guidance_wheel_contact_time_s", "guidance wheel contact time", 1.0, "s"),
    ("ride_comfort_av_m_s2", "ride comfort a_v", 1.0, "m/s^2"),
    ("ride_en12299_nmv", "EN 12299 mean comfort N_MV", 1.0, ""),
    ("ride_sperling_wz_z", "Sperling Wz vertical", 1.0, ""),
    ("ride_sperling_wz_y", "Sperling Wz lateral", 1.0, ""),
    ("completed", "completed", 1.0, ""),
    ("trip_completed", "trip completed", 1.0, ""),
    # a train's (maglev_mj.train.report.train_summary; the keys above are its lead car's)
    ("coupler_max_tension_n", "coupler max tension", 1e-3, "kN"),
    ("coupler_max_compression_n", "coupler max compression", 1e-3, "kN"),
    ("train.worst.min_lev_gap_m", "minimum levitation gap, worst car", 1e3, "mm"),
    ("train.worst.ride_comfort_av_m_s2", "ride comfort a_v, worst car", 1.0, "m/s^2"),
    ("train.worst.ride_sperling_wz_z", "Sperling Wz vertical, worst car", 1.0, ""),
    ("train.trip_time_s", "train trip time (last car)", 1.0, "s"),
    ("train.train_energy_kwh", "train net energy", 1.0, "kWh"),
)
#: metrics that are yes/no: drawn red/green, not on a colour scale
FLAGS = ("completed", "trip_completed")
DPI = 110


def _metric_info(metric: str) -> tuple[str, float, str]:
    for key, label, scale, unit in PLOT_METRICS:
        if key == metric:
            return label, scale, unit
    return metric, 1.0, ""


def _number(value: Any, scale: float) -> float:
    if value is None or isinstance(value, str):
        return math.nan
    try:
        return float(value) * scale
    except (TypeError, ValueError):
        return math.nan


def _levels(rows: Sequence[Mapping], key: str) -> list:
    vals = list(dict.fromkeys(r.get(key) for r in rows))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return sorted(vals)
    return vals


def _is_numeric(levels: Sequence) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in levels)


def _tick(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _new_figure(width_in: float = 8.0, height_in: float = 5.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _title(fig, metric: str, rows: Sequence[Mapping], name: str) -> None:
    label, _, unit = _metric_info(metric)
    bad = sum(1 for r in rows if r.get("status") != "completed")
    text = f"{label}{f' ({unit})' if unit else ''} -- {name}, {len(rows)} cases"
    if bad and metric not in FLAGS:
        text += f"\n{bad} did not complete (marked red)"
    fig.suptitle(text, fontsize=10)


def _colorbar(fig, mappable, ax, unit: str) -> None:
    cb = fig.colorbar(mappable, ax=ax, label=unit)
    formatter = cb.ax.yaxis.get_major_formatter()
    if hasattr(formatter, "set_useOffset"):
        formatter.set_useOffset(False)  # tick labels in the unit, not as an offset from a mean


def _heatmap(fig, rows: Sequence[Mapping], xk: str, yk: str, metric: str) -> None:
    import numpy as np
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    _, scale, unit = _metric_info(metric)
    xs, ys = _levels(rows, xk), _levels(rows, yk)
    z = np.full((len(ys), len(xs)), np.nan)
    bad = np.zeros(z.shape, bool)
    for r in rows:
        i, j = ys.index(r.get(yk)), xs.index(r.get(xk))
        z[i, j] = _number(r.get(metric), scale)
        bad[i, j] = r.get("status") != "completed"
    ax = fig.subplots()
    if metric in FLAGS:
        cmap = ListedColormap(["tab:red", "tab:green"]).with_extremes(bad="lightgrey")
        ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, vmin=0, vmax=1)
    else:
        cmap = colormaps["viridis"].with_extremes(bad="lightgrey")
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap)
        _colorbar(fig, im, ax, unit)
    ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], rotation=45 if len(xs) > 8 else 0)
    ax.set_yticks(range(len(ys)), [_tick(v) for v in ys])
    ax.set_xlabel(xk)
    ax.set_ylabel(yk)
    finite = z[np.isfinite(z)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    annotate = z.size <= 400
    for i in range(len(ys)):
        for j in range(len(xs)):
            if bad[i, j] and metric not in FLAGS:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", hatch="//",
                                       linewidth=1.0))
            if not annotate:
                continue
            v = z[i, j]
            if metric in FLAGS:
                text = "--" if not np.isfinite(v) else ("yes" if v > 0.5 else "no")
                color = "white" if np.isfinite(v) else "black"
            else:
                text = "--" if not np.isfinite(v) else f"{v:.3g}"
                frac = (v - lo) / (hi - lo) if np.isfinite(v) and hi > lo else 0.5
                color = "black" if frac > 0.6 else "white"
                if not np.isfinite(v):
                    color = "black"
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)


def _scatter_axis(ax, rows: Sequence[Mapping], key: str, metric: str, *, line: bool) -> None:
    _, scale, unit = _metric_info(metric)
    levels = _levels(rows, key)
    numeric = _is_numeric(levels)
    pts = sorted(((r.get(key) if numeric else levels.index(r.get(key)), _number(r.get(metric), scale),
                   r.get("status") == "completed") for r in rows), key=lambda p: p[0])
    x = [p[0] for p in pts]
    y = [p[1] for p in pts]
    ok = [p[2] for p in pts]
    if line:
        ax.plot(x, y, color="tab:blue", linewidth=1.2, marker="o", markersize=4)
    else:
        ax.plot([a for a, g in zip(x, ok) if g], [b for b, g in zip(y, ok) if g], "o", color="tab:blue",
                markersize=4, label="completed")
    bx = [a for a, g in zip(x, ok) if not g]
    by = [b for b, g in zip(y, ok) if not g]
    if bx:
        ax.plot(bx, [b if math.isfinite(b) else 0.0 for b in by], "x", color="red", markersize=8,
                label="did not complete")
        ax.legend(fontsize=8)
    if not numeric:
        ax.set_xticks(range(len(levels)), [_tick(v) for v in levels])
    elif all(isinstance(v, int) for v in levels):  # a count (train.cars): whole-number ticks
        ax.xaxis.get_major_locator().set_params(integer=True)
    if metric in FLAGS:
        ax.set_yticks([0, 1], ["no", "yes"])
        ax.set_ylim(-0.2, 1.2)
    ax.set_xlabel(key)
    ax.set_ylabel(unit or metric)
    ax.grid(True, alpha=0.3)


def _sample_map(fig, rows: Sequence[Mapping], xk: str, yk: str, metric: str) -> None:
    import numpy as np
    from matplotlib import colormaps

    _, scale, unit = _metric_info(metric)
    ax = fig.subplots()
    xl, yl = _levels(rows, xk), _levels(rows, yk)
    xnum, ynum = _is_numeric(xl), _is_numeric(yl)
    x = np.array([r.get(xk) if xnum else xl.index(r.get(xk)) for r in rows], float)
    y = np.array([r.get(yk) if ynum else yl.index(r.get(yk)) for r in rows], float)
    z = np.array([_number(r.get(metric), scale) for r in rows])
    ok = np.array([r.get("status") == "completed" for r in rows])
    finite = np.isfinite(z)
    cmap = colormaps["RdYlGn" if metric in FLAGS else "viridis"]
    sc = ax.scatter(x[finite], y[finite], c=z[finite], cmap=cmap, s=60, edgecolors="black", linewidths=0.5,
                    **({"vmin": 0, "vmax": 1} if metric in FLAGS else {}))
    if (~finite).any():
        ax.scatter(x[~finite], y[~finite], s=60, facecolors="lightgrey", edgecolors="black", linewidths=0.5)
    if metric not in FLAGS:
        if finite.any():
            _colorbar(fig, sc, ax, unit)
        if (~ok).any():
            ax.scatter(x[~ok], y[~ok], s=140, marker="x", color="red", linewidths=1.0)
    if not xnum:
        ax.set_xticks(range(len(xl)), [_tick(v) for v in xl])
    if not ynum:
        ax.set_yticks(range(len(yl)), [_tick(v) for v in yl])
    ax.set_xlabel(xk)
    ax.set_ylabel(yk)
    ax.grid(True, alpha=0.3)


def is_seed_key(key: str) -> bool:
    """Whether ``key`` is a Monte Carlo axis (a seed)."""
    return key == "seed" or key.endswith(".seed")


def _seed_spread(ax, rows: Sequence[Mapping], seed_key: str, other: str | None, metric: str) -> None:
    """Each seed's value (grey; red x: did not complete), the mean and the 95th percentile over seeds."""
    _, scale, unit = _metric_info(metric)
    pct = f"{MONTE_CARLO_QUANTILE * 100:g}th percentile"
    ok = [r for r in rows if r.get("status") == "completed"]
    bad = [r for r in rows if r.get("status") != "completed"]
    if other is None:
        x = [r.get(seed_key) for r in ok]
        ax.plot(x, [_number(r.get(metric), scale) for r in ok], "o", color="tab:grey", markersize=4,
                label="per seed")
        if bad:
            ax.plot([r.get(seed_key) for r in bad], [0.0 if not math.isfinite(v) else v for v in
                                                     (_number(r.get(metric), scale) for r in bad)],
                    "x", color="red", markersize=8, label="did not complete")
        spread = spread_over_seeds([_number(r.get(metric), scale) for r in ok])
        if spread is not None:
            mean, p95 = spread
            ax.axhline(mean, color="tab:blue", linewidth=1.4, label=f"mean {mean:.4g}")
            ax.axhline(p95, color="tab:orange", linewidth=1.4, linestyle="--", label=f"{pct} {p95:.4g}")
        ax.set_xlabel(seed_key)
        ax.xaxis.get_major_locator().set_params(integer=True)
    else:
        levels = _levels(rows, other)
        numeric = _is_numeric(levels)
        xs, means, p95s = [], [], []
        for i, lv in enumerate(levels):
            vals = [_number(r.get(metric), scale) for r in ok if r.get(other) == lv]
            x = lv if numeric else i
            ax.plot([x] * len(vals), vals, "o", color="tab:grey", markersize=3, alpha=0.6)
            spread = spread_over_seeds(vals)
            if spread is not None:
                xs.append(x)
                means.append(spread[0])
                p95s.append(spread[1])
        ax.plot(xs, means, "-o", color="tab:blue", linewidth=1.4, markersize=4, label="mean over seeds")
        ax.plot(xs, p95s, "--s", color="tab:orange", linewidth=1.4, markersize=4, label=f"{pct} over seeds")
        if bad:
            ax.plot([r.get(other) if numeric else levels.index(r.get(other)) for r in bad], [0.0] * len(bad),
                    "x", color="red", markersize=8, label="did not complete")
        if not numeric:
            ax.set_xticks(range(len(levels)), [_tick(v) for v in levels])
        ax.set_xlabel(other)
    ax.set_ylabel(unit or metric)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)


def plot_metric(rows: Sequence[Mapping], keys: Sequence[str], metric: str, *, sampled: bool = False,
                name: str = "sweep"):
    """A :class:`matplotlib.figure.Figure` of ``metric`` over the swept ``keys``.

    ``rows``: table rows (:attr:`SweepResult.rows`). One key: a line plot; two keys on a
    grid: a heat map with the values written in the cells; two keys of a sample: a scatter
    coloured by the metric; more keys: the metric against each key. Cases that did not
    complete are marked red; a metric that is undefined (``None``) is grey or left out. A seed
    axis alone or with one other key: the spread over seeds (module docstring).
    """
    keys = list(keys)
    seeds = [k for k in keys if is_seed_key(k)]
    if not sampled and metric not in FLAGS and len(seeds) == 1 and len(keys) <= 2:
        fig = _new_figure(8.0, 4.5)
        other = [k for k in keys if k != seeds[0]]
        _seed_spread(fig.subplots(), rows, seeds[0], other[0] if other else None, metric)
    elif len(keys) == 1:
        fig = _new_figure(8.0, 4.5)
        _scatter_axis(fig.subplots(), rows, keys[0], metric, line=not sampled)
    elif len(keys) == 2 and not sampled:
        xs, ys = len(_levels(rows, keys[0])), len(_levels(rows, keys[1]))
        fig = _new_figure(max(6.0, min(16.0, 2.0 + 0.7 * xs)), max(3.5, min(12.0, 1.6 + 0.5 * ys)))
        _heatmap(fig, rows, keys[0], keys[1], metric)
    elif len(keys) == 2:
        fig = _new_figure(8.0, 6.0)
        _sample_map(fig, rows, keys[0], keys[1], metric)
    else:
        fig = _new_figure(4.0 * len(keys), 4.0)
        axes = fig.subplots(1, len(keys), sharey=True, squeeze=False)[0]
        for ax, k in zip(axes, keys):
            _scatter_axis(ax, rows, k, metric, line=False)
    _title(fig, metric, rows, name)
    return fig



def warm_up() -> None:
    """Load matplotlib and its fonts in this process (a first figure costs half a second more than the next)."""
    fig = _new_figure(1.0, 1.0)
    fig.text(0.5, 0.5, "0.5 m/s")
    fig.savefig(io.BytesIO(), format="png", dpi=20)


def _plotted(rows: Sequence[Mapping]) -> list[str]:
    return [m for m, *_ in PLOT_METRICS if any(m in r for r in rows)]


def sweep_figures(rows: Sequence[Mapping], keys: Sequence[str], *, sampled: bool = False,
                  name: str = "sweep") -> dict[str, Any]:
    """``{metric: Figure}`` for every metric of :data:`PLOT_METRICS` the rows have (none without rows)."""
    return {m: plot_metric(rows, keys, m, sampled=sampled, name=name) for m in _plotted(rows)}


def plot_png(rows: Sequence[Mapping], keys: Sequence[str], metric: str, *, sampled: bool = False,
             name: str = "sweep") -> bytes:
    """:func:`plot_metric` as PNG bytes."""
    buf = io.BytesIO()
    fig = plot_metric(rows, keys, metric, sampled=sampled, name=name)
    fig.savefig(buf, format="png", dpi=DPI)
    fig.clear()
    return buf.getvalue()


def _save_one(rows: Sequence[Mapping], keys: Sequence[str], directory: Path, sampled: bool, name: str,
              metric: str) -> Path:
    path = Path(directory) / f"{metric}.png"
    data = plot_png(rows, keys, metric, sampled=sampled, name=name)
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)
    return path


def save_plots(rows: Sequence[Mapping], keys: Sequence[str], directory: Path, *, sampled: bool, name: str,
               pool: Any = None) -> list[Path]:
    """Write ``directory/<metric>.png`` for every plotted metric, each atomically; returns the paths.

    ``pool``: a :class:`maglev_mj.pool.Pool` whose workers share ``directory``'s filesystem: the
    figures are drawn there, in parallel (default: here, one after another).
    """
    metrics = _plotted(rows)
    draw = functools.partial(_save_one, list(rows), list(keys), Path(directory), sampled, name)
    if pool is None:
        return [draw(m) for m in metrics]
    paths = {}
    for done in pool.imap_unordered(draw, metrics):
        if done.failure is not None:
            raise RuntimeError(f"sweep plot {done.item}: {done.failure.error}")
        paths[done.item] = done.value
    return [paths[m] for m in metrics]
