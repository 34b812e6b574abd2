"""Occupancy grids: the cell map of a world, its clearance field and a reference grid ray cast.

**Cells and frames.** ``OccupancyGrid.data[row, col]`` (int8) holds ROS ``nav_msgs/OccupancyGrid``
values: :data:`FREE` (0), :data:`OCCUPIED` (100), :data:`UNKNOWN` (-1), and 1..99 in between (a
map_server 'scale' map). Row 0 is the bottom of the map (the smallest y), as nav_msgs' ``data``
reshaped to ``(height, width)``; an image's row 0 is its top, so map images are flipped when they
are read and written (:mod:`expertnav.core.worlds.mapserver`). ``origin = (x, y, yaw)`` is
map_server's: the pose, in the world frame, of the lower-left corner of cell (0, 0), yaw
counterclockwise. In the grid's own frame (the world frame moved to ``origin[:2]`` and turned by
``origin[2]``) cell ``(row, col)`` is the square ``[col, col + 1] x [row, row + 1]`` times the
resolution.

**What blocks.** A cell blocks the robot, the lidar and the planner when its value is at least
:data:`OCCUPIED`; values in between do not (Nav2's static costmap layer with its default
``lethal_threshold`` 100 and ``trinary_costmap``). Unknown cells block when ``unknown ==
'occupied'`` (the default) and are free with ``unknown='free'``. Everything outside the grid
counts as unknown.

**Drawing a world into cells** (:func:`rasterize`, scikit-image's ``skimage.draw``): a cell is
occupied when its centre lies inside a closed shape (box, thick wall, polygon: ``draw.polygon``,
even-odd rule; circle: ``draw.disk``), so a shape's cells neither grow nor shrink it on average
and its outline is off by at most half a cell's diagonal. An open segment, and the outline of a
closed shape thinner than about two cells, is drawn as well (``draw.line`` between the cells of
its end points, an end on a cell boundary taken on the shape's side: an 8-connected line), so
that a segment of zero thickness is at least one cell wide and no ray crossing a thin shape slips
between its cells.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Iterable, Optional

import numpy as np

from expertnav.core.constants import BEAM_ANGLES_DEG, MAX_RANGE
from expertnav.core.shapes import Obstacle

FREE = 0  #: a free cell (nav_msgs/OccupancyGrid)
OCCUPIED = 100  #: an occupied cell; values >= this block
UNKNOWN = -1  #: an unknown cell: blocks unless the grid's ``unknown`` is 'free'
UNKNOWN_RULES = ("occupied", "free")  #: what an unknown cell (and everything outside the grid) counts as
DEFAULT_RESOLUTION = 0.05  #: m per cell of :func:`rasterize` (a typical SLAM map's)
BEAM_ANGLES = np.deg2rad(np.asarray(BEAM_ANGLES_DEG))  #: the simulator's beam angles, rad (relative to the heading)


@dataclasses.dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid (module docstring for the frames and what blocks).

    data: (H, W) int8 cell values, row 0 at the bottom (kept read-only). resolution: m per cell.
    origin: (x, y, yaw) of the lower-left corner of cell (0, 0), m, m, rad. unknown: 'occupied'
    (unknown cells block) or 'free'. Grids compare by identity.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    unknown: str = "occupied"

    def __post_init__(self) -> None:
        a = np.asarray(self.data)
        if a.ndim != 2 or a.size == 0 or a.dtype.kind not in "iu":
            raise ValueError(f"an occupancy grid needs a non-empty 2-D array of integers, got {a.dtype} {a.shape}")
        if a.min() < UNKNOWN or a.max() > OCCUPIED:
            raise ValueError(f"occupancy values are -1 (unknown) or 0..100, got {a.min()}..{a.max()}")
        data = a.astype(np.int8)  # a copy, even of an int8 array
        data.flags.writeable = False
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"resolution: expected a positive number of m per cell, got {self.resolution!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
            raise ValueError(f"origin: expected finite (x, y, yaw), got {self.origin!r}")
        if self.unknown not in UNKNOWN_RULES:
            raise ValueError(f"unknown: expected one of {list(UNKNOWN_RULES)}, got {self.unknown!r}")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", origin)

    # ------------------------------------------------------------------ shape and frames
    @property
    def shape(self) -> tuple[int, int]:
        """(H, W): rows, columns."""
        return self.data.shape

    @property
    def extent(self) -> tuple[float, float]:
        """(width, height) of the grid, m."""
        return self.data.shape[1] * self.resolution, self.data.shape[0] * self.resolution

    @property
    def outside_blocks(self) -> bool:
        """Whether unknown cells, and so everything outside the grid, block."""
        return self.unknown == "occupied"

    @functools.cached_property
    def blocked(self) -> np.ndarray:
        """(H, W) bool: the cells that block (read-only)."""
        b = self.data >= OCCUPIED
        if self.outside_blocks:
            b |= self.data == UNKNOWN
        b.flags.writeable = False
        return b

    def with_unknown(self, unknown: str) -> "OccupancyGrid":
        """The same cells with unknown cells counting as ``unknown`` ('occupied' or 'free')."""
        return dataclasses.replace(self, unknown=unknown)

    def to_grid_frame(self, xy) -> np.ndarray:
        """World points (..., 2) -> the grid frame in cells (..., 2) as (x / res, y / res): cell
        (row, col) is ``[col, col + 1] x [row, row + 1]`` there."""
        xy = np.asarray(xy, dtype=np.float64)
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = xy[..., 0] - ox, xy[..., 1] - oy
        return np.stack([(c * dx + s * dy), (-s * dx + c * dy)], axis=-1) / self.resolution

    def from_grid_frame(self, g) -> np.ndarray:
        """Grid-frame points in cells (..., 2) -> world points (..., 2)."""
        g = np.asarray(g, dtype=np.float64) * self.resolution
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack([ox + c * g[..., 0] - s * g[..., 1], oy + s * g[..., 0] + c * g[..., 1]], axis=-1)

    def world_to_cell(self, xy) -> np.ndarray:
        """World points (..., 2) -> int cells (..., 2) as (row, col), ``data[row, col]``; cells
        outside the grid are returned as they are (see :meth:`contains`)."""
        g = np.floor(self.to_grid_frame(xy)).astype(np.int64)
        return g[..., ::-1].copy()

    def cell_to_world(self, cells) -> np.ndarray:
        """Cells (..., 2) as (row, col) -> world points (..., 2) of their centres."""
        cells = np.asarray(cells, dtype=np.float64)
        return self.from_grid_frame(cells[..., ::-1] + 0.5)

    def contains(self, cells) -> np.ndarray:
        """(...) bool: whether cells (..., 2) as (row, col) lie in the grid."""
        cells = np.asarray(cells)
        h, w = self.shape
        return (cells[..., 0] >= 0) & (cells[..., 0] < h) & (cells[..., 1] >= 0) & (cells[..., 1] < w)

    def lookup(self, values: np.ndarray, xy, outside) -> np.ndarray:
        """``values`` (H, W) (e.g. :func:`clearance_grid`) at the cells of world points (..., 2);
        ``outside`` where a point is off the grid."""
        cells = self.world_to_cell(xy)
        ok = self.contains(cells)
        h, w = self.shape
        v = values[np.clip(cells[..., 0], 0, h - 1), np.clip(cells[..., 1], 0, w - 1)]
        return np.where(ok, v, outside)

    def corners(self) -> np.ndarray:
        """(4, 2) world corners of the grid: lower-left (the origin), lower-right, upper-right, upper-left."""
        h, w = self.shape
        return self.from_grid_frame(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid in the world frame (its bounding box when turned)."""
        c = self.corners()
        if self.origin[2] == 0.0:  # exact: no rounding of cos/sin
            x0, y0 = self.origin[:2]
            w, h = self.extent
            return x0, y0, x0 + w, y0 + h
        return float(c[:, 0].min()), float(c[:, 1].min()), float(c[:, 0].max()), float(c[:, 1].max())


# ---------------------------------------------------------------------------------------------
# drawing obstacles into cells


def _pixel_coords(grid: OccupancyGrid, pts) -> tuple[np.ndarray, np.ndarray]:
    """World points -> skimage's continuous (row, col) coordinates: a cell's centre is an integer."""
    g = grid.to_grid_frame(np.asarray(pts, dtype=np.float64).reshape(-1, 2)) - 0.5
    return g[:, 1], g[:, 0]


def _draw_lines(mask: np.ndarray, r: np.ndarray, c: np.ndarray, closed: bool) -> None:
    """Mark the cells of the 8-connected lines through the points' cells (``skimage.draw.line``)."""
    from skimage.draw import line

    ri, ci = np.floor(r + 0.5).astype(np.int64), np.floor(c + 0.5).astype(np.int64)
    n = len(ri)
    h, w = mask.shape
    for k in range(n if closed else n - 1):
        k1 = (k + 1) % n
        rr, cc = line(int(ri[k]), int(ci[k]), int(ri[k1]), int(ci[k1]))
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        mask[rr[ok], cc[ok]] = True


def _inward(pts: np.ndarray, res: float) -> np.ndarray:
    """A closed outline's points moved 1e-4 cell towards its centroid: a vertex on a cell boundary
    (0.05 m cells and walls ending at 2.7 m) then falls in the cell on the shape's side, whatever
    the rounding of 2.7 / 0.05."""
    d = pts.mean(axis=0) - pts
    n = np.hypot(d[:, 0], d[:, 1])[:, None]
    return pts + np.where(n > 0, d / np.where(n > 0, n, 1.0), 0.0) * 1e-4 * res


def _thin(area: float, perimeter: float, res: float) -> bool:
    """Whether a closed shape is thinner than about two cells (area / perimeter < one cell: a
    rectangle thinner than two cells, a disc of radius under two), so that its cell centres alone
    could leave gaps a ray slips through."""
    return area < res * perimeter


def obstacle_mask(obstacles: Iterable[Obstacle], grid: OccupancyGrid, min_height: float = 0.0) -> np.ndarray:
    """(H, W) bool: the cells of ``grid`` the obstacles cover (module docstring), those lower than
    ``min_height`` m left out."""
    from skimage.draw import disk, polygon

    mask = np.zeros(grid.shape, dtype=bool)
    res = grid.resolution
    for ob in obstacles:
        if ob.height < min_height:
            continue
        if ob.type == "circle":
            r, c = _pixel_coords(grid, [ob.center])
            rr, cc = disk((r[0], c[0]), ob.radius / res, shape=mask.shape)
            mask[rr, cc] = True
            if _thin(math.pi * ob.radius ** 2, 2 * math.pi * ob.radius, res):
                # the outline as an inscribed polygon whose sagitta is under a tenth of a cell
                n = max(8, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - 0.1 * res / ob.radius))))
                a = np.arange(n) * (2 * math.pi / n)
                ring = np.stack([ob.center[0] + ob.radius * np.cos(a), ob.center[1] + ob.radius * np.sin(a)], axis=1)
                _draw_lines(mask, *_pixel_coords(grid, _inward(ring, res)), closed=True)
            continue
        outline = ob.polygon()
        if outline is None:  # an open segment (a segment, or a wall of zero thickness)
            _draw_lines(mask, *_pixel_coords(grid, [ob.start, ob.end]), closed=False)
            continue
        r, c = _pixel_coords(grid, outline)
        rr, cc = polygon(r, c, shape=mask.shape)
        mask[rr, cc] = True
        pts = np.asarray(outline, dtype=np.float64)
        nxt = np.roll(pts, -1, axis=0)
        area = 0.5 * abs(float(np.sum(pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1])))
        if _thin(area, float(np.hypot(*(nxt - pts).T).sum()), res):
            _draw_lines(mask, *_pixel_coords(grid, _inward(pts, res)), closed=True)
    return mask


def resample(grid: OccupancyGrid, resolution: float) -> OccupancyGrid:
    """The grid at another resolution over the same extent and origin: each new cell takes the
    value of the old cell under its centre (nearest neighbour; off the old grid: unknown)."""
    w, h = grid.extent
    nx, ny = max(1, math.ceil(w / resolution - 1e-9)), max(1, math.ceil(h / resolution - 1e-9))
    g = np.stack(np.meshgrid((np.arange(nx) + 0.5) * resolution, (np.arange(ny) + 0.5) * resolution), axis=-1)
    cells = np.floor(g / grid.resolution).astype(np.int64)[..., ::-1]
    ok = grid.contains(cells)
    hh, ww = grid.shape
    data = np.where(ok, grid.data[np.clip(cells[..., 0], 0, hh - 1), np.clip(cells[..., 1], 0, ww - 1)], UNKNOWN)
    return OccupancyGrid(data.astype(np.int8), resolution, grid.origin, grid.unknown)


def rasterize(world, resolution: Optional[float] = None, min_height: float = 0.0) -> OccupancyGrid:
    """The static geometry of ``world`` (an :class:`expertnav.core.worlds.World`) as a grid.

    A drawn world: a grid over its bounds at ``resolution`` m per cell (default
    :data:`DEFAULT_RESOLUTION`; the last row and column reach past the map when its size is not a
    whole number of cells), free except the cells of its static obstacles. A world over a map
    (``world.grid``): the map's cells (resampled when ``resolution`` differs from the map's) with
    the world's own static obstacles drawn over them. Movers are not drawn; obstacles lower than
    ``min_height`` m are left out (the 2-D lidar, mounted at 0.3 m, does not see them).
    """
    base: Optional[OccupancyGrid] = getattr(world, "grid", None)
    if base is not None:
        if resolution is not None and not math.isclose(resolution, base.resolution, rel_tol=1e-9):
            base = resample(base, resolution)
        data = np.array(base.data)
        grid = base
    else:
        res = DEFAULT_RESOLUTION if resolution is None else float(resolution)
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"resolution: expected a positive number of m per cell, got {resolution!r}")
        x0, y0, x1, y1 = world.bounds
        nx, ny = max(1, math.ceil((x1 - x0) / res - 1e-9)), max(1, math.ceil((y1 - y0) / res - 1e-9))
        data = np.full((ny, nx), FREE, dtype=np.int8)
        grid = OccupancyGrid(data, res, (x0, y0, 0.0))
    data[obstacle_mask(world.obstacles, grid, min_height)] = OCCUPIED
    return OccupancyGrid(data, grid.resolution, grid.origin, grid.unknown)


# ---------------------------------------------------------------------------------------------
# what the simulator and the planner read off a grid


def clearance_grid(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) float64: the clearance of each cell's centre, m: the Euclidean distance to the
    nearest blocked cell's centre (``scipy.ndimage.distance_transform_edt``; off-grid cells block
    when unknown ones do) less half a cell, so exact to a blocked cell's face along the grid axes
    and at most 0.21 cell over it on a diagonal; 0 on blocked cells, inf when nothing blocks."""
    from scipy import ndimage

    padded = np.pad(grid.blocked, 1, constant_values=grid.outside_blocks)
    if not padded.any():
        return np.full(grid.shape, np.inf)
    d = ndimage.distance_transform_edt(~padded, sampling=grid.resolution)[1:-1, 1:-1]
    return np.maximum(d - 0.5 * grid.resolution, 0.0)


def cast_grid(grid: OccupancyGrid, poses, angles=BEAM_ANGLES, max_range: float = MAX_RANGE) -> np.ndarray:
    """Reference grid ray cast (NumPy, all rays at once): (N, R) ranges, m, from poses (N, 3)
    [x, y, yaw] along ``angles`` (R,) rad relative to each heading, capped at ``max_range``.

    A ray walks the cells it crosses in order (Amanatides & Woo's DDA) and returns the distance at
    which it enters the first blocked cell (0 when it starts in one); off-grid cells count as
    unknown. The simulator's Numba kernel is to match it."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    angles = np.asarray(angles, dtype=np.float64).ravel()
    n, nr = poses.shape[0], angles.size
    h, w = grid.shape
    res = grid.resolution
    pad = np.pad(grid.blocked, 1, constant_values=grid.outside_blocks)
    outside_blocks = grid.outside_blocks

    g = grid.to_grid_frame(poses[:, :2])
    x = np.repeat(g[:, 0], nr)
    y = np.repeat(g[:, 1], nr)
    ang = ((poses[:, 2] - grid.origin[2])[:, None] + angles[None, :]).ravel()
    ux, uy = np.cos(ang), np.sin(ang)
    ix, iy = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    sx = np.where(ux > 0, 1, -1)
    sy = np.where(uy > 0, 1, -1)
    with np.errstate(divide="ignore", invalid="ignore"):  # an axis-parallel ray never steps along the other axis
        dtx, dty = 1.0 / np.abs(ux), 1.0 / np.abs(uy)
        tx = np.where(ux != 0, np.where(ux > 0, ix + 1 - x, x - ix) * dtx, np.inf)
        ty = np.where(uy != 0, np.where(uy > 0, iy + 1 - y, y - iy) * dty, np.inf)
    t_end = max_range / res

    def blocked_at(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        return pad[np.clip(cy + 1, 0, h + 1), np.clip(cx + 1, 0, w + 1)]

    out = np.full(n * nr, float(max_range))
    hit = blocked_at(ix, iy)
    out[hit] = 0.0
    idx = np.flatnonzero(~hit)
    ix, iy, sx, sy, tx, ty, dtx, dty = (a[idx] for a in (ix, iy, sx, sy, tx, ty, dtx, dty))
    while idx.size:
        step_x = tx <= ty
        t = np.where(step_x, tx, ty)
        ix = np.where(step_x, ix + sx, ix)
        iy = np.where(step_x, iy, iy + sy)
        tx = np.where(step_x, tx + dtx, tx)
        ty = np.where(step_x, ty, ty + dty)
        alive = t < t_end
        hit = alive & blocked_at(ix, iy)
        out[idx[hit]] = t[hit] * res
        keep = alive & ~hit
        if not outside_blocks:  # off the grid and heading away from it: nothing more to meet
            keep &= ~(((ix < 0) & (sx < 0)) | ((ix >= w) & (sx > 0)) | ((iy < 0) & (sy < 0)) | ((iy >= h) & (sy > 0)))
        idx, ix, iy, sx, sy, tx, ty, dtx, dty = (a[keep] for a in (idx, ix, iy, sx, sy, tx, ty, dtx, dty))
    return np.minimum(out, max_range).reshape(n, nr)
