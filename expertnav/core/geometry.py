"""Obstacles as the ray caster sees them: line segments and circles, each with a height.

Boxes, thick walls and polygons (convex or concave) become their closed outline of segments;
the ``shape`` id of a segment says which closed outline it belongs to (-1: an open segment),
so that points inside a shape can be told from points outside.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable

import numpy as np

from expertnav.core.shapes import Mover, Obstacle


@dataclasses.dataclass
class Primitives:
    """segs (S, 4) [x0, y0, x1, y1] m; seg_h (S,) m; shape (S,) int; circles (C, 3) [cx, cy, r];
    circ_h (C,) m."""

    segs: np.ndarray
    seg_h: np.ndarray
    shape: np.ndarray
    circles: np.ndarray
    circ_h: np.ndarray

    @property
    def n_shapes(self) -> int:
        return int(self.shape.max()) + 1 if self.shape.size else 0


def obstacles_to_primitives(obstacles: Iterable[Obstacle]) -> Primitives:
    """Convert obstacles to segments and circles (one closed outline per box/wall/polygon)."""
    segs, seg_h, shape, circles, circ_h = [], [], [], [], []
    n_closed = 0
    for ob in obstacles:
        if ob.type == "circle":
            circles.append((*ob.center, ob.radius))
            circ_h.append(ob.height)
            continue
        outline = ob.polygon()
        if outline is None:  # open segment (segment, or wall of zero thickness)
            segs.append((*ob.start, *ob.end))
            seg_h.append(ob.height)
            shape.append(-1)
            continue
        for i in range(len(outline)):
            segs.append((*outline[i], *outline[(i + 1) % len(outline)]))
            seg_h.append(ob.height)
            shape.append(n_closed)
        n_closed += 1
    return Primitives(
        segs=np.asarray(segs, dtype=np.float64).reshape(-1, 4),
        seg_h=np.asarray(seg_h, dtype=np.float64),
        shape=np.asarray(shape, dtype=np.int64),
        circles=np.asarray(circles, dtype=np.float64).reshape(-1, 3),
        circ_h=np.asarray(circ_h, dtype=np.float64),
    )


def mover_obstacle(m: Mover, x: float, y: float, yaw: float) -> Obstacle:
    """The static obstacle a mover becomes once placed at (x, y, yaw)."""
    if m.type == "circle":
        return Obstacle(type="circle", height=m.height, center=(x, y), radius=m.radius)
    return Obstacle(type="box", height=m.height, center=(x, y), size=m.size, yaw=yaw)


def mover_radius(m: Mover) -> float:
    """Radius of the disc that covers the mover, m."""
    return m.radius if m.type == "circle" else 0.5 * math.hypot(*m.size)


def point_segment_distance(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distances (..., P, S) from points (..., P, 2) to segments (..., S, 4)."""
    px, py = points[..., :, None, 0], points[..., :, None, 1]
    x0, y0, x1, y1 = (segs[..., None, :, i] for i in range(4))
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    t = np.clip(((px - x0) * dx + (py - y0) * dy) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    ex, ey = px - (x0 + t * dx), py - (y0 + t * dy)
    return np.sqrt(ex * ex + ey * ey)


def inside_shapes(points: np.ndarray, segs: np.ndarray, shape: np.ndarray, n_shapes: int) -> np.ndarray:
    """(..., P) True where a point (..., P, 2) lies inside any closed outline of segs (..., S, 4)
    (even-odd crossing rule; leading dimensions broadcast, e.g. one segment set per env)."""
    out_shape = np.broadcast_shapes(points.shape[:-1], segs.shape[:-2] + (1,))
    if n_shapes == 0 or points.shape[-2] == 0:
        return np.zeros(out_shape, dtype=bool)
    closed = shape >= 0
    s, sid = segs[..., closed, :], shape[closed]
    px, py = points[..., :, None, 0], points[..., :, None, 1]
    x0, y0, x1, y1 = (s[..., None, :, i] for i in range(4))
    straddle = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    cross = straddle & (px < xc)  # (..., P, S)
    onehot = np.zeros((sid.size, n_shapes), dtype=np.int64)
    onehot[np.arange(sid.size), sid] = 1
    return ((cross.astype(np.int64) @ onehot) % 2 == 1).any(axis=-1)


def clearance(points: np.ndarray, prims: Primitives) -> np.ndarray:
    """(P,) distance from each point to the nearest obstacle surface; 0 inside an obstacle."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    d = np.full(points.shape[0], np.inf)
    if prims.segs.shape[0]:
        d = np.minimum(d, point_segment_distance(points, prims.segs).min(axis=1))
        d[inside_shapes(points, prims.segs, prims.shape, prims.n_shapes)] = 0.0
    if prims.circles.shape[0]:
        c = prims.circles
        dc = np.hypot(points[:, None, 0] - c[None, :, 0], points[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
        d = np.minimum(d, np.maximum(dc, 0.0).min(axis=1))
    return d
