"""Matplotlib drawing of world maps and trajectories, shared by every figure.

``draw_world(ax, world, layout)`` draws a world's map_server map, if it has one, as an image
under everything (:func:`draw_grid`: free white, occupied dark, unknown light grey), the static
obstacles filled grey (walls, boxes, polygons, circles; thin segments as lines) and the placed
movers / layout in purple. ``save_world_png``
is `expertnav worlds show NAME`. Figures are made with :func:`new_figure` (a bare
``matplotlib.figure.Figure`` on the Agg canvas), so nothing here touches pyplot's global backend
and it works headless.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Optional

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.transforms import Affine2D

STATIC_COLOR = "0.55"  #: grey for static obstacles
LAYOUT_COLOR = "tab:purple"  #: movers as placed (a demo's layout); not a colour of the policy's paths
START_COLOR = "tab:green"
GOAL_COLOR = "tab:red"
#: grey levels (1 white) of a map's free, occupied and unknown cells
GRID_FREE, GRID_OCCUPIED, GRID_UNKNOWN = 1.0, 0.25, 0.8


def new_figure(figsize: tuple[float, float] = (6.0, 6.0)) -> tuple[Figure, object]:
    """A figure on the Agg canvas (no pyplot state) and one axes."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _draw_obstacle(ax, o, color: str, alpha: float = 1.0, zorder: int = 2) -> None:
    outline = o.polygon()
    if outline is not None:
        ax.add_patch(Polygon(outline, closed=True, facecolor=color, edgecolor=color, alpha=alpha, lw=0.5,
                             zorder=zorder))
    elif o.type == "circle":
        ax.add_patch(Circle(o.center, o.radius, facecolor=color, edgecolor=color, alpha=alpha, lw=0.5, zorder=zorder))
    else:  # a segment or a wall of zero thickness
        (x0, y0), (x1, y1) = o.start, o.end
        ax.plot([x0, x1], [y0, y1], color=color, alpha=alpha, lw=2.0, solid_capstyle="butt", zorder=zorder)


def draw_layout(ax, layout: Iterable, alpha: float = 1.0) -> None:
    """Placed movers (:class:`expertnav.core.shapes.Obstacle` objects, e.g. ``Demo.layout_obstacles()``)
    in :data:`LAYOUT_COLOR`."""
    for o in layout:
        _draw_obstacle(ax, o, LAYOUT_COLOR, alpha=alpha, zorder=3)


def draw_grid(ax, grid, zorder: int = 0) -> None:
    """An :class:`expertnav.core.worlds.grid.OccupancyGrid` as a grey image in its place (turned by
    its origin's yaw): free cells white, occupied dark, unknown light grey, the values in between
    of a 'scale' map shaded between white and dark."""
    import numpy as np

    d = grid.data.astype(np.float64)
    shade = GRID_FREE + (GRID_OCCUPIED - GRID_FREE) * np.clip(d, 0, 100) / 100.0
    shade[grid.data < 0] = GRID_UNKNOWN
    w, h = grid.extent
    x0, y0, yaw = grid.origin
    ax.imshow(shade, cmap="gray", vmin=0.0, vmax=1.0, origin="lower", extent=(0.0, w, 0.0, h),
              interpolation="nearest", zorder=zorder,
              transform=Affine2D().rotate(yaw).translate(x0, y0) + ax.transData)


def draw_world(ax, world, layout: Iterable = (), layout_alpha: float = 1.0, regions: bool = False) -> None:
    """Draw ``world`` (an :class:`expertnav.core.worlds.World`) on ``ax``.

    ``layout``: placed movers (Obstacle objects, e.g. a demo's ``layout_obstacles()``), drawn in :data:`LAYOUT_COLOR`. ``regions``: also outline the spawn regions.
    Sets equal aspect and the map limits (``world.bounds``, m; [0, W] x [0, H] for a drawn world).
    """
    if getattr(world, "grid", None) is not None:
        draw_grid(ax, world.grid)
    for o in world.obstacles:
        _draw_obstacle(ax, o, STATIC_COLOR)
    draw_layout(ax, layout, alpha=layout_alpha)
    if regions:
        for x0, y0, x1, y1 in world.regions:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", lw=0.8, ec="tab:blue",
                                   alpha=0.6, zorder=1))
    x0, y0, x1, y1 = world.bounds
    pad = 0.05 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_pose(ax, pose, color: str = START_COLOR, size: float = 0.35, label: Optional[str] = None) -> None:
    """A start marker: a dot with an arrow along yaw. pose = [x, y, yaw] (m, m, rad)."""
    x, y, yaw = pose
    ax.plot([x], [y], "o", color=color, ms=5, zorder=5, label=label)
    ax.annotate("", xy=(x + size * math.cos(yaw), y + size * math.sin(yaw)), xytext=(x, y),
                arrowprops=dict(arrowstyle="->", color=color, lw=1.2), zorder=5)


def save_world_png(name: str, out: Optional[str | Path] = None) -> Path:
    """Draw a bundled world (or a world file, or a map_server map's YAML file) to a PNG and return its path.

    Default ``out``: ``runs/worlds/<name>.png`` (a '/' in the name becomes '__'). Spawn regions
    are dashed; a fixed start / goal (scenarios) is marked; movers are listed in the title.
    """
    from expertnav.core.worlds import load_world

    world = load_world(name)
    if out is None:
        safe = str(name).replace("/", "__").replace("\\", "__")
        if safe.endswith((".yaml", ".yml")):
            safe = Path(safe).stem
        out = Path("runs") / "worlds" / f"{safe}.png"
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    W, H = world.size
    fig, ax = new_figure((min(12.0, 2.0 + 6.0 * W / max(W, H)), min(12.0, 1.5 + 6.0 * H / max(W, H))))
    draw_world(ax, world, regions=True)
    if world.start is not None:
        draw_pose(ax, world.start, label="start")
    if world.goal is not None:
        ax.plot([world.goal[0]], [world.goal[1]], "*", color=GOAL_COLOR, ms=12, zorder=5, label="goal")
    if world.start is not None or world.goal is not None:
        ax.legend(loc="upper right", fontsize=8)
    movers = ", ".join(f"{m.count} x {m.type} " + (f"{m.size[0]:g}x{m.size[1]:g}" if m.type == "box"
                                                    else f"r={m.radius:g}") for m in world.movers)
    ax.set_title(world.name + (f"  (movers: {movers})" if movers else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    return out
