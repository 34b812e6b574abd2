"""A planner-based scripted expert that drives like a careful human operator with a joystick.

Two layers:

1. :class:`OccupancyMap`, the global plan: the world's primitives (static obstacles and the
   placed movers of the episode) rasterized at ``res`` (0.1 m), a Euclidean distance transform
   (``scipy.ndimage.distance_transform_edt``) giving each cell's clearance (m), cells closer than
   ``inflate`` (lidar collision radius eta_l plus a margin) removed, and an 8-connected grid graph
   whose edge costs grow near obstacles. ``scipy.sparse.csgraph.dijkstra`` from the goal gives
   the cheapest path. The map of a layout is cached, so a world without movers is rasterized once.
2. :class:`ScriptedExpert`, the local controller: pure pursuit of a carrot ``lookahead`` m ahead
   on the path (the goal itself at the end), w proportional to the heading error, v shrinking with
   the heading error, with l_min (the closest lidar range) and near the goal, and the commands
   smoothed like a joystick (first-order low-pass and rate limits) with a little seeded
   Ornstein-Uhlenbeck "hand" noise.

The expert sees only what the recorder records (pose, scan, l_min, delta, theta) plus the map.
Units: metres, seconds, radians; commands (v m/s, w rad/s).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from expertnav.core.constants import DT, ETA_L, V_MAX, W_MAX
from expertnav.method.demos.schema import layout_obstacles, obstacle_to_mapping
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.worlds import World


def _wrap(a: float) -> float:
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def _clip(x: float, lo: float, hi: float) -> float:
    """Scalar clip (np.clip is slow on Python floats)."""
    return lo if x < lo else hi if x > hi else x


# ---------------------------------------------------------------------------------------------
# global plan


def rasterize(ob, occ: np.ndarray, res: float) -> None:
    """Mark in ``occ`` (ny, nx) the cells of obstacle ``ob`` (any surface within half a cell
    diagonal of the cell centre). Only the cells of the obstacle's bounding box are tested."""
    prims = obstacles_to_primitives([ob])
    pts = [prims.segs[:, :2], prims.segs[:, 2:]]
    if prims.circles.shape[0]:
        c = prims.circles
        pts += [c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]]
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0) - res, pts.max(axis=0) + res
    ny, nx = occ.shape
    j0, j1 = max(0, int(math.floor(lo[0] / res))), min(nx, int(math.ceil(hi[0] / res)) + 1)
    i0, i1 = max(0, int(math.floor(lo[1] / res))), min(ny, int(math.ceil(hi[1] / res)) + 1)
    if j0 >= j1 or i0 >= i1:
        return
    gx, gy = np.meshgrid((np.arange(j0, j1) + 0.5) * res, (np.arange(i0, i1) + 0.5) * res)
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
    hit = clearance(centres, prims) <= res * math.sqrt(0.5)
    occ[i0:i1, j0:j1] |= hit.reshape(i1 - i0, j1 - j0)


class OccupancyMap:
    """Occupancy grid, clearance field and cost graph of a world plus extra obstacles.

    Cell (i, j) has its centre at ``((j + 0.5) res, (i + 0.5) res)``. ``dist`` (ny, nx) is the
    clearance of each cell centre in metres (distance transform of the occupied cells, minus
    half a cell so that it never overestimates); ``free`` = dist > ``inflate``. Edge cost of a
    move of length L between cells a, b: ``L * (1 + weight * (c(a) + c(b)) / 2)`` with
    ``c = clip((reach - dist) / (reach - inflate), 0, 1) ** 2`` (0 beyond ``reach`` m).
    """

    def __init__(self, world: World, extra: Iterable = (), res: float = 0.1, inflate: float = 0.42,
                 reach: float = 1.1, weight: float = 2.0):
        self.world, self.res, self.inflate, self.reach, self.weight = world, float(res), inflate, reach, weight
        obstacles = tuple(world.obstacles) + tuple(layout_obstacles(list(extra)))
        self.nx = int(math.ceil(world.size[0] / res))
        self.ny = int(math.ceil(world.size[1] / res))
        occ = np.zeros((self.ny, self.nx), dtype=bool)
        for ob in obstacles:
            rasterize(ob, occ, res)
        self.occupied = occ
        if occ.any():
            self.dist = np.maximum(ndimage.distance_transform_edt(~occ) * res - 0.5 * res, 0.0)
        else:
            self.dist = np.full(occ.shape, np.inf)
        self.free = self.dist > inflate
        self._build_graph()

    def _build_graph(self) -> None:
        ny, nx, res = self.ny, self.nx, self.res
        free = self.free
        c = np.clip((self.reach - self.dist) / max(self.reach - self.inflate, 1e-9), 0.0, 1.0) ** 2
        cost = 1.0 + self.weight * c
        idx = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, wts = [], [], []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            i0, i1 = 0, ny - di
            j0, j1 = max(0, -dj), nx - max(0, dj)
            a = (slice(i0, i1), slice(j0, j1))
            b = (slice(i0 + di, i1 + di), slice(j0 + dj, j1 + dj))
            ok = free[a] & free[b]
            if di and dj:  # a diagonal move needs both orthogonal neighbours free (no corner cutting)
                ok &= free[i0 + di:i1 + di, j0:j1] & free[i0:i1, j0 + dj:j1 + dj]
            length = res * math.hypot(di, dj)
            rows.append(idx[a][ok])
            cols.append(idx[b][ok])
            wts.append(length * 0.5 * (cost[a][ok] + cost[b][ok]))
        r, cc, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
        n = ny * nx
        self.graph = coo_matrix((w, (r, cc)), shape=(n, n)).tocsr()

    def cell(self, xy: Sequence[float]) -> tuple[int, int]:
        """(row, col) of the cell holding point ``xy`` (m), clipped to the grid."""
        j = int(np.clip(math.floor(xy[0] / self.res), 0, self.nx - 1))
        i = int(np.clip(math.floor(xy[1] / self.res), 0, self.ny - 1))
        return i, j

    def centre(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Cell centres (..., 2), m."""
        return np.stack([(np.asarray(j) + 0.5) * self.res, (np.asarray(i) + 0.5) * self.res], axis=-1)

    def _nearest_free(self, xy: Sequence[float]) -> Optional[int]:
        i, j = self.cell(xy)
        if self.free[i, j]:
            return i * self.nx + j
        fi, fj = np.nonzero(self.free)
        if fi.size == 0:
            return None
        c = self.centre(fi, fj)
        k = int(np.argmin(np.hypot(c[:, 0] - xy[0], c[:, 1] - xy[1])))
        return int(fi[k] * self.nx + fj[k])

    def plan(self, start: Sequence[float], goal: Sequence[float]) -> Optional[np.ndarray]:
        """Cheapest path (P, 2) of cell centres from ``start`` to ``goal`` (x, y in m), with the
        exact start and goal points as its ends; None when the goal cannot be reached."""
        s, g = self._nearest_free(start), self._nearest_free(goal)
        if s is None or g is None:
            return None
        dist, pred = dijkstra(self.graph, directed=False, indices=g, return_predecessors=True)
        if not np.isfinite(dist[s]):
            return None
        nodes = [s]
        while nodes[-1] != g:
            nodes.append(int(pred[nodes[-1]]))
        nodes = np.asarray(nodes)
        pts = self.centre(nodes // self.nx, nodes % self.nx)
        return np.vstack([np.asarray(start[:2], dtype=np.float64), pts[1:-1], np.asarray(goal[:2], dtype=np.float64)])


class MapCache:
    """Occupancy maps keyed by world and layout (an LRU of ``size`` entries)."""

    def __init__(self, size: int = 8, **map_kwargs):
        self.size, self.kw = size, map_kwargs
        self._maps: collections.OrderedDict = collections.OrderedDict()

    def get(self, world: World, layout: Iterable = ()) -> OccupancyMap:
        layout = [obstacle_to_mapping(o) for o in layout]
        key = (world.source, world.name, json.dumps(layout, sort_keys=True))
        m = self._maps.get(key)
        if m is None:
            m = OccupancyMap(world, layout, **self.kw)
            self._maps[key] = m
            while len(self._maps) > self.size:
                self._maps.popitem(last=False)
        else:
            self._maps.move_to_end(key)
        return m


# ---------------------------------------------------------------------------------------------
# local controller


@dataclasses.dataclass
class ExpertParams:
    """Gains of the scripted expert (tuned to the paper's human: mean v 0.59 m/s, mean |w|
    0.52 rad/s, Table 5)."""

    lookahead: float = 0.9
    """Carrot distance along the path, m."""
    v_cruise: float = 1.0
    """Speed on a clear, straight stretch, m/s."""
    k_w: float = 1.0
    """Turn rate per heading error to the carrot, rad/s per rad."""
    align: float = 2.0
    """Heading error (rad) at which the operator stops and turns in place; v ~ 1 - |err| / align."""
    l_stop: float = ETA_L + 0.1
    """l_min at which v reaches its floor ``v_floor_obs``, m."""
    l_slow: float = 1.0
    """l_min below which v shrinks linearly, m."""
    v_floor_obs: float = 0.15
    """Speed kept near obstacles (as a fraction of ``v_cruise``)."""
    goal_slow: float = 0.8
    """Near the goal: v <= ``v_goal_min`` + ``goal_slow`` * (delta - 0.3), m/s."""
    v_goal_min: float = 0.5
    """Smallest approach speed cap near the goal, m/s."""
    smooth_v: float = 0.35
    """Low-pass factor per 0.1 s step of v toward its target (1 = no smoothing)."""
    smooth_w: float = 0.45
    """Low-pass factor per 0.1 s step of w toward its target."""
    dv_max: float = 0.08
    """Largest change of v per step, m/s (0.8 m/s^2)."""
    dw_max: float = 0.25
    """Largest change of w per step, rad/s (2.5 rad/s^2)."""
    noise_v: float = 0.03
    """Std of the operator's stationary OU noise on v, m/s."""
    noise_w: float = 0.06
    """Std of the operator's stationary OU noise on w, rad/s."""
    noise_tau: float = 0.5
    """Correlation time of the noise, s."""
    front_cone: float = 0.6
    """Half-width (rad) of the cone ahead whose closest range sets the speed (``l_min`` is the
    whole scan's; a wall beside the robot slows it less than one ahead)."""


class ScriptedExpert:
    """Follows a planned path like a careful operator. ``reset`` plans, ``act`` drives.

    ``act(state)`` takes a recorder state (``expertnav.method.demos.record.Recorder.state``: pose (3,),
    scan (180,), l_min, delta, theta) and returns the command (v m/s, w rad/s).
    """

    def __init__(self, world: World, params: Optional[ExpertParams] = None, cache: Optional[MapCache] = None):
        self.world = world
        self.p = params or ExpertParams()
        self.cache = cache or MapCache()
        self.path: Optional[np.ndarray] = None

    def reset(self, start: Sequence[float], goal: Sequence[float], layout: Iterable = (),
              seed: Optional[int] = None) -> bool:
        """Plan from ``start`` [x, y, yaw] to ``goal`` [x, y] on the map with ``layout`` (the
        placed movers); seed the operator noise. False when no path exists."""
        self.map = self.cache.get(self.world, layout)
        self.path = self.map.plan(start[:2], goal)
        self.goal = np.asarray(goal, dtype=np.float64)[:2]
        self.rng = np.random.default_rng(seed)
        self.v = self.w = 0.0
        self.nv = self.nw = 0.0
        self._i = 0
        if self.path is not None:
            seg = np.hypot(*np.diff(self.path, axis=0).T)
            self._s = np.concatenate([[0.0], np.cumsum(seg)])  # arc length at each path point, m
        return self.path is not None

    def carrot(self, xy: np.ndarray) -> np.ndarray:
        """The point ``lookahead`` m along the path past the path point closest to ``xy``
        (searched forward from the last one, so progress never goes back)."""
        path, s = self.path, self._s
        hi = min(len(path), self._i + 40)
        d = np.hypot(path[self._i:hi, 0] - xy[0], path[self._i:hi, 1] - xy[1])
        self._i += int(np.argmin(d))
        target = s[self._i] + self.p.lookahead
        if target >= s[-1]:
            return path[-1]
        k = int(np.searchsorted(s, target))
        f = (target - s[k - 1]) / max(s[k] - s[k - 1], 1e-12)
        return path[k - 1] + f * (path[k] - path[k - 1])

    def _noise(self) -> tuple[float, float]:
        a = math.exp(-DT / self.p.noise_tau)
        b = math.sqrt(1.0 - a * a)
        e = self.rng.standard_normal(2)
        self.nv = a * self.nv + b * self.p.noise_v * e[0]
        self.nw = a * self.nw + b * self.p.noise_w * e[1]
        return self.nv, self.nw

    def target(self, state: Mapping) -> tuple[float, float]:
        """The command the operator aims for before smoothing and noise (v m/s, w rad/s)."""
        p = self.p
        pose = state["pose"]
        delta, theta = float(state["delta"]), float(state["theta"])
        if self.path is None or delta < p.lookahead:
            err = theta  # the goal is in reach: aim at it
        else:
            c = self.carrot(pose[:2])
            err = _wrap(math.atan2(c[1] - pose[1], c[0] - pose[0]) - pose[2])
        w = _clip(p.k_w * err, -W_MAX, W_MAX)
        heading = max(0.0, 1.0 - abs(err) / p.align)
        scan = state["scan"]
        n = len(scan)
        half = int(round(p.front_cone / math.pi * n))
        front = float(np.min(scan[max(0, n // 2 - half): n // 2 + half]))
        near = min(front, 0.5 * (front + float(state["l_min"])))
        obs = _clip((near - p.l_stop) / (p.l_slow - p.l_stop), 0.0, 1.0)
        obs = p.v_floor_obs + (1.0 - p.v_floor_obs) * obs
        v = p.v_cruise * heading * obs
        v = min(v, p.v_goal_min + p.goal_slow * max(delta - 0.3, 0.0))
        return _clip(v, 0.0, V_MAX), w

    def act(self, state: Mapping) -> tuple[float, float]:
        """The smoothed, noisy joystick command (v m/s, w rad/s) for the current state."""
        p = self.p
        vt, wt = self.target(state)
        nv, nw = self._noise()
        dv = _clip(p.smooth_v * (vt - self.v), -p.dv_max, p.dv_max)
        dw = _clip(p.smooth_w * (wt - self.w), -p.dw_max, p.dw_max)
        self.v = _clip(self.v + dv, 0.0, V_MAX)
        self.w = _clip(self.w + dw, -W_MAX, W_MAX)
        v = _clip(self.v + nv * (self.v > 0.05), 0.0, V_MAX)
        w = _clip(self.w + nw, -W_MAX, W_MAX)
        return v, w
