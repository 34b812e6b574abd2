"""`expertnav demos stats DIR`: counts of a demonstration folder and a PNG of all trajectories."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Optional

import numpy as np

from expertnav.method.demos.io import load_demo_dir
from expertnav.method.demos.schema import Demo


def summarize(demos: list[Demo]) -> dict:
    """files, samples, mean/min/max length (samples per file), mean v (m/s), mean |w| (rad/s)."""
    lengths = np.array([len(d) for d in demos])
    v = np.concatenate([np.array([s.v for s in d.samples]) for d in demos])
    w = np.concatenate([np.array([s.w for s in d.samples]) for d in demos])
    return {
        "files": len(demos),
        "samples": int(lengths.sum()),
        "mean_length": float(lengths.mean()),
        "min_length": int(lengths.min()),
        "max_length": int(lengths.max()),
        "mean_v": float(v.mean()),
        "mean_abs_w": float(np.abs(w).mean()),
        "sources": dict(Counter(d.source for d in demos)),
        "worlds": dict(Counter(d.world for d in demos)),
    }


def plot_trajectories(demos: list[Demo], png: str | Path, title: str = "") -> Path:
    """All trajectories (start: green arrow, goal: red star) over the map of the most common world.

    The layouts (moved cubes) of the demos in that world are overlaid faintly. A world that cannot
    be loaded (e.g. 'real' from a ROS bag) gives the trajectories without a map.
    """
    from expertnav.core.plotting import GOAL_COLOR, START_COLOR, draw_layout, draw_pose, draw_world, new_figure
    from expertnav.core.worlds import WorldError, load_world

    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    name, _ = Counter(d.world for d in demos).most_common(1)[0]
    try:
        world = load_world(name)
    except (WorldError, OSError):
        world = None
    fig, ax = new_figure((7.0, 7.0))
    if world is not None:
        same = [d for d in demos if d.world == name]
        draw_world(ax, world)
        alpha = max(0.06, min(1.0, 1.5 / len(same)))
        for d in same:
            if d.layout:
                draw_layout(ax, d.layout_obstacles(), alpha=alpha)
    else:
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, lw=0.3)
    colors = [f"C{i % 10}" for i in range(len(demos))]
    for d, c in zip(demos, colors):
        p = np.array([s.pose for s in d.samples]).reshape(-1, 3)
        ax.plot(p[:, 0], p[:, 1], "-", color=c, lw=1.0, alpha=0.8, zorder=4)
        draw_pose(ax, d.start, color=START_COLOR, size=0.3)
        ax.plot([d.goal[0]], [d.goal[1]], "*", color=GOAL_COLOR, ms=8, zorder=6)
    if world is None:
        ax.margins(0.1)
        ax.autoscale_view()
    n = len(demos)
    where = f" in {world.name}" if world is not None else f" ({name}: no map)"
    ax.set_title(title or f"{n} trajector{'y' if n == 1 else 'ies'}{where}", fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    return png


def demo_stats(folder: str | Path, png: Optional[str | Path] = None) -> dict:
    """Load every demo of ``folder``, print its counts, draw ``png`` (default FOLDER/trajectories.png).

    Returns :func:`summarize`'s dict plus ``png`` (the path written, str).
    """
    folder = Path(folder)
    demos = load_demo_dir(folder)
    res = summarize(demos)
    png = Path(png) if png is not None else folder / "trajectories.png"
    res["png"] = str(plot_trajectories(demos, png))
    print(f"demonstrations in {folder}")
    print(f"  files        {res['files']}")
    print(f"  samples      {res['samples']}")
    print(f"  length       mean {res['mean_length']:.1f}  min {res['min_length']}  max {res['max_length']} samples")
    print(f"  mean v       {res['mean_v']:.4f} m/s")
    print(f"  mean |w|     {res['mean_abs_w']:.4f} rad/s")
    print(f"  sources      {', '.join(f'{k}: {v}' for k, v in sorted(res['sources'].items()))}")
    print(f"  worlds       {', '.join(f'{k}: {v}' for k, v in sorted(res['worlds'].items()))}")
    print(f"  png          {res['png']}")
    return res
