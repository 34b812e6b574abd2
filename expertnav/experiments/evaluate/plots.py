"""Figures 4 (policy over the expert's paths) and 5 (the scenario worlds), drawn on the Agg canvas."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from expertnav.experiments.evaluate.common import _name, expert_positions

#: end of an episode -> (colour of the policy's path and end marker, end marker)
END_STYLE = {"goal": ("tab:blue", "o"), "collision": ("tab:red", "X"), "timeout": ("tab:orange", "s")}
END_LABELS = {"goal": "policy, reached goal", "collision": "policy, collision (X: where)",
              "timeout": "policy, timeout (square: last pose)"}


def _zoom(ax, world, pts: np.ndarray, pad: float = 1.0, min_span: float = 4.0) -> None:
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    c, span = (lo + hi) / 2, np.maximum(hi - lo, min_span)
    x0, y0, x1, y1 = world.bounds
    lo = np.maximum(c - span / 2, [x0 - 0.3, y0 - 0.3])
    hi = np.minimum(c + span / 2, [x1 + 0.3, y1 + 0.3])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def legend_handles(placed: bool = False) -> list:
    """The legend of Figures 4-5: the expert, the policy's path for each end (in its colour, with
    its end marker), start, goal and, with ``placed``, the placed obstacles (a demo's layout)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from expertnav.core.plotting import GOAL_COLOR, LAYOUT_COLOR, START_COLOR

    handles = [Line2D([], [], color="k", ls="--", lw=1.4, label="expert")]
    for end, (color, marker) in END_STYLE.items():
        mark = {} if end == "goal" else {"marker": marker, "ms": 8, "mec": "k", "mew": 0.5}
        handles.append(Line2D([], [], color=color, lw=1.8, label=END_LABELS[end], **mark))
    handles += [Line2D([], [], color=START_COLOR, marker="o", ls="", label="start"),
                Line2D([], [], color=GOAL_COLOR, marker="*", ms=11, ls="", mec="k", mew=0.4, label="goal")]
    if placed:
        handles.append(Patch(facecolor=LAYOUT_COLOR, edgecolor=LAYOUT_COLOR, label="placed obstacle"))
    return handles


def _draw_episode(ax, path: np.ndarray, end: str, expert: Optional[np.ndarray], start, goal) -> None:
    from expertnav.core.plotting import GOAL_COLOR, draw_pose

    if expert is not None and len(expert):
        ax.plot(expert[:, 0], expert[:, 1], "--", color="k", lw=1.4, zorder=6)
    ax.plot(path[:, 0], path[:, 1], "-", color=END_STYLE[end][0], lw=1.8, zorder=7)
    if end != "goal":
        ax.plot([path[-1, 0]], [path[-1, 1]], END_STYLE[end][1], color=END_STYLE[end][0], ms=9, zorder=8,
                mec="k", mew=0.5)
    draw_pose(ax, start)
    ax.plot([goal[0]], [goal[1]], "*", color=GOAL_COLOR, ms=13, zorder=8, mec="k", mew=0.4)


def _new_grid(n: int, ncols: int, cell: float = 3.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig = Figure(figsize=(cell * ncols + 0.4, cell * nrows + 1.0))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, ncols, k + 1) for k in range(nrows * ncols)]
    for ax in axes[n:]:
        ax.axis("off")
    return fig, axes


def pick_examples(eps: Sequence[Mapping], k: int = 9) -> list[int]:
    """Indices of up to ``k`` episodes to show: failures first (at least a third of the grid when
    there are any), then successes spread over the L2 ranking (best ... worst)."""
    fail = [i for i, e in enumerate(eps) if e["end"] != "goal"]
    succ = sorted((i for i, e in enumerate(eps) if e["end"] == "goal"), key=lambda i: eps[i]["l2"])
    k = min(k, len(eps))
    n_fail = min(len(fail), max(k // 3, k - len(succ)))
    chosen = fail[:n_fail]
    m = k - n_fail
    if m > 0 and succ:
        pos = np.unique(np.round(np.linspace(0, len(succ) - 1, m)).astype(int))
        chosen += [succ[p] for p in pos]
    return chosen


def plot_fig4(eps: Sequence[Mapping], runs: Sequence, demos: Sequence, out_png: str | Path,
              label: str = "policy", k: int = 9) -> Path:
    """Figure 4: policy trajectories over the expert's on the map, a grid of up to ``k`` files."""
    from expertnav.core.plotting import draw_world
    from expertnav.core.worlds import load_world

    by_file = {}
    for i, (d, r) in enumerate(zip(demos, runs)):
        if r is not None:
            by_file[_name(d, i)] = (d, r)
    chosen = pick_examples(eps, k)
    fig, axes = _new_grid(max(1, len(chosen)), 3)
    base_worlds: dict = {}
    for ax, ei in zip(axes, chosen):
        e = eps[ei]
        d, r = by_file[e["file"]]
        if d.world not in base_worlds:
            base_worlds[d.world] = load_world(d.world)
        world = base_worlds[d.world]
        draw_world(ax, world, layout=d.layout_obstacles())
        ref = expert_positions(d)
        _draw_episode(ax, r["path"], e["end"], ref, d.start, d.goal)
        _zoom(ax, world, np.vstack([ref, r["path"][:, :2]]))
        ax.set_title(f"{e['file']}: {e['end']}\nsteps {e['steps']} vs {e['expert_steps']}, L2 {e['l2']:.1f} m",
                     fontsize=8.5)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    if not chosen:
        axes[0].text(0.5, 0.5, "no episode to show", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(f"Fig. 4 - {label} (solid) vs expert (dashed) from the expert files' start and goal",
                 fontsize=11)
    placed = any(by_file[eps[ei]["file"]][0].layout for ei in chosen)
    return _save_figure(fig, out_png, margin=0.04, placed=placed)


def _save_figure(fig, out_png: str | Path, margin: float, placed: bool = False) -> Path:
    """Shared legend at the bottom, layout inside ``margin`` top and bottom, PNG at 110 dpi."""
    handles = legend_handles(placed)
    fig.legend(handles=handles, loc="lower center", ncol=len(handles) if fig.get_figwidth() > 8 else 3,
               fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, margin, 1, 1 - margin))
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    return out_png


def plot_fig5(scen: Sequence[Mapping], out_png: str | Path, label: str = "policy") -> Path:
    """Figure 5: the policy (and the scripted expert, dashed) on every scenario world."""
    from expertnav.core.plotting import draw_world

    fig, axes = _new_grid(max(1, len(scen)), 3)
    for ax, s in zip(axes, scen):
        world = s["_world"]
        draw_world(ax, world)
        _draw_episode(ax, s["_path"], s["end"], s.get("_expert_path"), world.start, world.goal)
        extra = f", expert {s['expert_steps']} ({s['expert_end']}), L2 {s['l2']:.1f} m" if "l2" in s else ""
        ax.set_title(f"{s['world']}\n{s['end']} in {s['steps']} steps{extra}", fontsize=8.5)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    if not scen:
        axes[0].text(0.5, 0.5, "no scenario worlds", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(f"Fig. 5 - {label} (solid) in unseen scenarios; scripted expert dashed", fontsize=11)
    return _save_figure(fig, out_png, margin=0.05)
