"""Training-time figures of the comparison: Q curves (paper Figures 6-7) and learning curves.

Both read run folders written by :mod:`expertnav.core.train` (``RUN_DIR/metrics.jsonl``; a path to a
``metrics.jsonl`` itself works too). ``runs`` maps a method's label to its runs, one per seed::

    plot_q_curves({"Ours w/ buffer": [Path("runs/ours_s0"), Path("runs/ours_s1")],
                   "H.C. w/o obs.": [Path("runs/hc_s0")]}, "fig6_7_q_wall.png", x="wall")
    plot_learning_curves(runs, "learning_curves.png", baseline={"go-to-goal": 0.41})

:func:`plot_runs` is `expertnav figures RUN [RUN ...] --out PNG`: both figures of hand-trained runs.

Each method is one colour: the mean over its seeds as a line and the spread over seeds as a
band (``band="minmax"``, the default, or ``"sd"`` for mean +- one S.D.). Seeds are put on a
common x grid by linear interpolation, each only inside the x range it covers, so a seed that
ran shorter just stops contributing. Figures are drawn on the Agg canvas without pyplot state.

Records used: "train" records ``{step, updates, wall, q_mean, q_max}`` (``q_max`` is the max of
the logging window's batches, ``q_mean`` the mean of their means) and "eval" records ``{step,
updates, wall, success, collision, timeout}`` (fractions of the evaluation pairs).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence, Union

import numpy as np

RunsArg = Mapping[str, Union[str, Path, Sequence[Union[str, Path]]]]
X_LABELS = {"step": "environment steps", "updates": "gradient updates"}


def metrics_path(run: str | Path) -> Path:
    """``RUN_DIR/metrics.jsonl`` of a run folder, or the file itself."""
    p = Path(run)
    return p / "metrics.jsonl" if p.is_dir() else p


def read_metrics(run: str | Path, kind: Optional[str] = None) -> list[dict]:
    """The records of a run's metrics.jsonl (of ``kind`` 'train' / 'eval' if given). Lines that
    do not parse (a line being written by a live run) are skipped."""
    p = metrics_path(run)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no metrics file (expected RUN_DIR/metrics.jsonl)")
    out = []
    for line in p.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and (kind is None or rec.get("kind") == kind):
            out.append(rec)
    return out


def series(records: Iterable[Mapping], x: str, y: str, smooth: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) arrays of the records that have both (finite), sorted by x; with ``smooth`` > 1 a
    trailing moving average of ``smooth`` records."""
    pts = [(r.get(x), r.get(y)) for r in records]
    pts = [(float(a), float(b)) for a, b in pts if a is not None and b is not None
           and math.isfinite(float(a)) and math.isfinite(float(b))]
    if not pts:
        return np.zeros(0), np.zeros(0)
    pts.sort(key=lambda t: t[0])
    xs, ys = (np.array(v) for v in zip(*pts))
    if smooth > 1 and len(ys) > 1:
        c = np.cumsum(np.insert(ys, 0, 0.0))
        k = np.minimum(np.arange(1, len(ys) + 1), smooth)
        ys = (c[1:] - c[np.arange(1, len(ys) + 1) - k]) / k
    return xs, ys


def band_over_seeds(curves: Sequence[tuple[np.ndarray, np.ndarray]], band: str = "minmax", n_grid: int = 300,
                    cover: str = "all"):
    """Mean and band of several (x, y) curves on a common grid: (grid, mean, lo, hi, count).

    Each curve is interpolated only inside its own x range; ``count`` says how many curves cover
    each grid point. ``cover``: 'all' keeps the x range every curve covers (no jumps where a
    seed starts or stops; falls back to 'any' when the ranges do not overlap), 'any' the union.
    ``band``: 'minmax' or 'sd' (mean +- S.D., ddof = 0)."""
    if band not in ("minmax", "sd"):
        raise ValueError(f"band must be 'minmax' or 'sd', got {band!r}")
    if cover not in ("all", "any"):
        raise ValueError(f"cover must be 'all' or 'any', got {cover!r}")
    curves = [(x, y) for x, y in curves if len(x)]
    if not curves:
        return (np.zeros(0),) * 5
    lo_x = min(float(x[0]) for x, _ in curves)
    hi_x = max(float(x[-1]) for x, _ in curves)
    if cover == "all":
        lo_all = max(float(x[0]) for x, _ in curves)
        hi_all = min(float(x[-1]) for x, _ in curves)
        if lo_all <= hi_all:
            lo_x, hi_x = lo_all, hi_all
    grid = np.array([lo_x]) if hi_x <= lo_x else np.linspace(lo_x, hi_x, n_grid)
    ys = np.full((len(curves), len(grid)), np.nan)
    for k, (x, y) in enumerate(curves):
        inside = (grid >= x[0]) & (grid <= x[-1])
        ys[k, inside] = np.interp(grid[inside], x, y)
    count = np.isfinite(ys).sum(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(ys, axis=0)
        if band == "minmax":
            lo, hi = np.nanmin(ys, axis=0), np.nanmax(ys, axis=0)
        else:
            sd = np.nanstd(ys, axis=0)
            lo, hi = mean - sd, mean + sd
    keep = count > 0
    return grid[keep], mean[keep], lo[keep], hi[keep], count[keep]


def _runs(runs: RunsArg) -> dict[str, list[Path]]:
    out = {}
    for label, r in runs.items():
        out[str(label)] = [Path(r)] if isinstance(r, (str, Path)) else [Path(p) for p in r]
    return out


def _wall_unit(max_seconds: float) -> tuple[float, str]:
    if max_seconds > 3 * 3600:
        return 3600.0, "h"
    if max_seconds > 3 * 60:
        return 60.0, "min"
    return 1.0, "s"


def _new_figure(nrows: int, ncols: int, w: float = 5.2, h: float = 3.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w * ncols, h * nrows + 0.6))
    FigureCanvasAgg(fig)
    axes = np.array([[fig.add_subplot(nrows, ncols, i * ncols + j + 1) for j in range(ncols)]
                     for i in range(nrows)])
    return fig, axes


def _colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _seed_curves(paths: Sequence[Path], kind: str, x: str, y: str, smooth: int = 1, scale: float = 1.0):
    curves = []
    for p in paths:
        xs, ys = series(read_metrics(p, kind), x, y, smooth=smooth)
        if len(xs):
            curves.append((xs, ys * scale))
    return curves


def _draw_band(ax, curves, color, label: str, band: str, x_div: float = 1.0) -> bool:
    g, m, lo, hi, cnt = band_over_seeds(curves, band)
    if not len(g):
        return False
    n = len(curves)
    lab = f"{label} ({n} seed{'s' if n != 1 else ''})"
    if len(g) == 1:
        ax.errorbar(g / x_div, m, yerr=[m - lo, hi - m], fmt="o", color=color, label=lab, capsize=3)
        return True
    ax.plot(g / x_div, m, color=color, lw=1.8, label=lab)
    if n > 1:
        ax.fill_between(g / x_div, lo, hi, color=color, alpha=0.2, lw=0)
    return True


def _xaxis(ax, x: str, unit: Optional[str] = None) -> None:
    if x == "wall":
        ax.set_xlabel(f"wall-clock training time ({unit})")
    else:
        from matplotlib.ticker import EngFormatter

        ax.set_xlabel(X_LABELS.get(x, x))
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))


def _max_wall(runs: Mapping[str, list[Path]], kind: str) -> float:
    m = 0.0
    for paths in runs.values():
        for p in paths:
            xs, _ = series(read_metrics(p, kind), "wall", "wall")
            if len(xs):
                m = max(m, float(xs[-1]))
    return m


def _finish(fig, axes, title: str, out_png: str | Path, any_data: bool) -> Path:
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    if not any_data:
        axes.ravel()[0].text(0.5, 0.5, "no data in these runs", ha="center", va="center",
                             transform=axes.ravel()[0].transAxes)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    for ax in axes.ravel()[1:]:  # baselines may only be in some panels
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=12)
    rows = math.ceil(len(labels) / 4) if handles else 0
    fig.tight_layout(rect=(0, 0.03 + 0.045 * rows / axes.shape[0], 1, 0.95))
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    return out_png


def plot_q_curves(runs: RunsArg, out_png: str | Path, x: str = "wall", band: str = "minmax", smooth: int = 1,
                  title: Optional[str] = None) -> Path:
    """Figures 6-7: max Q (left) and mean Q (right) of the training batches against ``x``:
    'wall' (training time), 'step' (env steps), 'updates', or 'both' (wall and step, two rows).
    One curve per method (mean over seeds) with a band over seeds. ``smooth``: trailing moving
    average over that many log records per seed. Returns the PNG path."""
    if x not in ("wall", "step", "updates", "both"):
        raise ValueError(f"x must be 'wall', 'step', 'updates' or 'both', got {x!r}")
    runs = _runs(runs)
    xs = ["wall", "step"] if x == "both" else [x]
    fig, axes = _new_figure(len(xs), 2)
    colors = _colors(len(runs))
    div, unit = _wall_unit(_max_wall(runs, "train")) if "wall" in xs else (1.0, "s")
    any_data = False
    for row, xk in enumerate(xs):
        for col, (yk, name) in enumerate((("q_max", "max Q"), ("q_mean", "mean Q"))):
            ax = axes[row, col]
            for (label, paths), c in zip(runs.items(), colors):
                curves = _seed_curves(paths, "train", xk, yk, smooth=smooth)
                any_data |= _draw_band(ax, curves, c, label, band, div if xk == "wall" else 1.0)
            _xaxis(ax, xk, unit)
            ax.set_ylabel(f"{name} of the training batches")
            fig_no = "Fig. 6" if yk == "q_max" else "Fig. 7"
            ax.set_title(f"{fig_no}: {name}", fontsize=10)
    bandtxt = "min-max" if band == "minmax" else "+-1 S.D."
    return _finish(fig, axes, title or f"Q values during training (line: mean over seeds, band: {bandtxt})",
                   out_png, any_data)


def plot_learning_curves(runs: RunsArg, out_png: str | Path,
                         baseline: Union[None, float, Mapping[str, float]] = None, band: str = "minmax",
                         title: Optional[str] = None) -> Path:
    """Success / collision / timeout rates of the periodic evaluations ("eval" records) against
    gradient updates (top row) and wall-clock time (bottom row), one curve per method with a band
    over seeds. ``baseline``: a success rate (0-1) or ``{label: rate}`` drawn as horizontal lines
    in the success panels (e.g. the go-to-goal controller on the same pairs)."""
    runs = _runs(runs)
    if baseline is None:
        baselines: dict = {}
    elif isinstance(baseline, Mapping):
        baselines = {str(k): float(v) for k, v in baseline.items()}
    else:
        baselines = {"baseline controller": float(baseline)}
    fig, axes = _new_figure(2, 3, w=4.6)
    colors = _colors(len(runs))
    div, unit = _wall_unit(_max_wall(runs, "eval"))
    any_data = False
    for row, xk in enumerate(("updates", "wall")):
        for col, yk in enumerate(("success", "collision", "timeout")):
            ax = axes[row, col]
            for (label, paths), c in zip(runs.items(), colors):
                curves = _seed_curves(paths, "eval", xk, yk, scale=100.0)
                any_data |= _draw_band(ax, curves, c, label, band, div if xk == "wall" else 1.0)
            if yk == "success":
                for (bl, rate), ls in zip(baselines.items(), ("--", ":", "-.", (0, (5, 1)))):
                    ax.axhline(100.0 * rate, color="0.3", ls=ls, lw=1.3, label=f"{bl}: {rate:.0%}")
            _xaxis(ax, xk, unit)
            ax.set_ylabel(f"{yk} rate (%)")
            ax.set_ylim(-3, 103)
            ax.set_title(f"{yk} on the evaluation pairs", fontsize=10)
    bandtxt = "min-max" if band == "minmax" else "+-1 S.D."
    return _finish(fig, axes, title or f"Learning curves (line: mean over seeds, band: {bandtxt})", out_png,
                   any_data)


def runs_from_args(runs: Sequence[Union[str, Path]]) -> dict[str, list[Path]]:
    """``{label: [run, ...]}`` of command-line arguments ``RUN`` (labelled by itself) or ``LABEL=RUN``
    (the runs of one label are its seeds). A run that does not exist or has no metrics.jsonl raises
    FileNotFoundError, before anything is drawn."""
    out: dict[str, list[Path]] = {}
    for arg in runs:
        text = str(arg)
        label, sep, path = text.partition("=")
        if not sep or not label or not path or Path(text).exists():  # a path with '=' in it stays a path
            label, path = text, text
        run = Path(path)
        if not run.exists():
            raise FileNotFoundError(f"{run}: no such run folder")
        if not metrics_path(run).is_file():
            raise FileNotFoundError(f"{metrics_path(run)}: no metrics file (expected RUN_DIR/metrics.jsonl)")
        out.setdefault(label, []).append(run)
    if not out:
        raise ValueError("no run to draw")
    return out


def plot_runs(runs: Sequence[Union[str, Path]], out_png: str | Path, x: str = "wall",
              band: str = "minmax") -> tuple[Path, Path]:
    """`expertnav figures`: Figures 6-7 (:func:`plot_q_curves`, against ``x``) into ``out_png`` and
    the learning curves (:func:`plot_learning_curves`) beside it as ``NAME_learning_curves.png``,
    of the runs :func:`runs_from_args` reads. Returns both paths."""
    named = runs_from_args(runs)
    out_png = Path(out_png)
    if not out_png.suffix:
        out_png = out_png.with_suffix(".png")
    q = plot_q_curves(named, out_png, x=x, band=band)
    lc = plot_learning_curves(named, out_png.with_name(f"{out_png.stem}_learning_curves{out_png.suffix}"), band=band)
    return q, lc
