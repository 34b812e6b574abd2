"""BatchSim: N differential-drive robots with lidar in one world, stepped together.

Every array is batched over environments; N = 1 is the smallest batch. Per step: exact unicycle
integration over dt, a ray cast of 180 beams against every obstacle (static and moved cubes),
counter-based range noise, bagging into 20 bags, and the episode-end checks (docs/paper.md, "Robot, time and actions"):
goal when delta < 0.3 m; collision when l_min < 0.3 m or the 0.25 m body overlaps an obstacle
(the lidar is blind behind the robot) or its centre is inside a closed obstacle; truncation at
``max_steps``. There is no auto-reset: the caller resets finished environments with
``reset(mask=...)``.

Backends (``SimConfig.backend``): 'numpy' steps with the vectorized reference code of this module
(:func:`unicycle`, :func:`~expertnav.core.sim.lidar.cast_numpy`, :func:`~expertnav.core.sim.noise.gaussian`,
:meth:`BatchSim.body_overlap`); 'numba' with the fused serial kernel
:func:`expertnav.core.sim.kernels.sense_step`, which gives the same results to rounding. Resets are the
same in both: :func:`expertnav.core.sim.kernels.spawn` places the movers and samples start and goal,
each env from uniforms of its own generator (``rng(k)``), with the constraints of
:mod:`expertnav.core.sim.spawn`.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import DT, ETA_DELTA, ETA_L, MAX_RANGE, N_BEAMS, OBS_DIM, ROBOT_RADIUS, V_MAX, W_MAX
from expertnav.core.geometry import (Primitives, inside_shapes, mover_obstacle, mover_radius,
                                    obstacles_to_primitives, point_segment_distance)
from expertnav.core.obs import wrap_angle  # numpy only, shared with the runtime (expertnav.core.obs)
from expertnav.core.sim import kernels
from expertnav.core.sim.lidar import bag_scan, cast_numpy, channel_slopes
from expertnav.core.sim.floors import Floors
from expertnav.core.sim.maps import GridStack
from expertnav.core.sim.noise import gaussian, normal_table, seed_key
from expertnav.core.sim.spawn import SpawnError, spawn_grid
from expertnav.core.worlds import Obstacle, World, load_world


def fixed_rows(x, k: int, width: int, name: str) -> Optional[np.ndarray]:
    """``x`` (a fixed start pose or goal for ``k`` envs) as finite float64 rows ``(k, width)``, or None.

    Any array holding ``k * width`` numbers is taken ((width,) for one env, (k, width), flat); a
    wrong size, a non-number or a NaN / inf raises ValueError naming ``name``.
    """
    if x is None:
        return None
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, {k} row(s) of {width}, got {x!r}") from None
    if a.size != k * width:
        raise ValueError(f"{name} must hold {k} row(s) of {width} numbers, got shape {a.shape}")
    a = a.reshape(k, width)
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def unicycle(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float = DT) -> np.ndarray:
    """Exact arc integration of the unicycle over dt: poses (N, 3), v (N,) m/s, w (N,) rad/s."""
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)  # = 2 v/w sin(w dt / 2); v dt when w -> 0
    mid = pose[:, 2] + half
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + chord * np.cos(mid)
    out[:, 1] = pose[:, 1] + chord * np.sin(mid)
    out[:, 2] = wrap_angle(pose[:, 2] + w * dt)
    return out


@dataclasses.dataclass
class StepResult:
    """What one batched step returns. obs (N, 24) float32; flags (N,) bool; l_min (N,) m;
    pose (N, 3); scan (N, 180) m; vw (N, 2) the executed (clipped) command."""

    obs: np.ndarray
    goal: np.ndarray
    collision: np.ndarray
    truncated: np.ndarray
    l_min: np.ndarray
    pose: np.ndarray
    scan: np.ndarray
    vw: np.ndarray

    @property
    def terminated(self) -> np.ndarray:
        return self.goal | self.collision

    @property
    def done(self) -> np.ndarray:
        return self.goal | self.collision | self.truncated



#: uniforms drawn from an env's generator per reset (more are drawn when a reset needs them)
RESET_UNIFORMS = 256


def _simple(s: np.ndarray) -> bool:
    """Whether the closed outline of segments s (K, 4), in order, is simple: no two non-adjacent
    edges meet."""
    k = s.shape[0]

    def orient(ax, ay, bx, by, cx, cy):
        return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)

    for i in range(k):
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:
                continue  # adjacent through the closing vertex
            a, b = s[i], s[j]
            d1 = orient(b[0], b[1], b[2], b[3], a[0], a[1])
            d2 = orient(b[0], b[1], b[2], b[3], a[2], a[3])
            d3 = orient(a[0], a[1], a[2], a[3], b[0], b[1])
            d4 = orient(a[0], a[1], a[2], a[3], b[2], b[3])
            if d1 * d2 <= 0 and d3 * d4 <= 0:
                if d1 == d2 == d3 == d4 == 0:  # collinear: do their extents overlap?
                    lo_a, hi_a = sorted((a[0], a[2])) if a[0] != a[2] else sorted((a[1], a[3]))
                    lo_b, hi_b = sorted((b[0], b[2])) if a[0] != a[2] else sorted((b[1], b[3]))
                    if hi_a < lo_b or hi_b < lo_a:
                        continue
                return False
    return True


def _outline_orientation(segs: np.ndarray, shape: np.ndarray, n_shapes: int) -> np.ndarray:
    """(S,) +1 / -1 for a segment of a counter-clockwise / clockwise simple closed outline, 0 for an
    open segment or an outline that is degenerate or crosses itself (whose back faces the kernel
    then does not skip)."""
    orient = np.zeros(segs.shape[0], dtype=np.int64)
    for k in range(n_shapes):
        sel = shape == k
        s = segs[sel]
        area = float(np.sum(s[:, 0] * s[:, 3] - s[:, 2] * s[:, 1]))
        if area != 0 and _simple(s):
            orient[sel] = 1 if area > 0 else -1
    return orient


def _xy_rows(x: Optional[np.ndarray], k: int) -> np.ndarray:
    """The (x, y) columns of fixed rows (k, >= 2) as a contiguous (k, 2) array; zeros for None."""
    return np.zeros((k, 2)) if x is None else np.ascontiguousarray(x[:, :2], dtype=np.float64)


class BatchSim:
    """N robots in one world. See docs/ARCHITECTURE.md for the API."""

    def __init__(self, world: World | str, num_envs: int = 1, config: Optional[SimConfig] = None,
                 goal_distance: Optional[tuple[float, float]] = None):
        self.world = load_world(world) if isinstance(world, str) else world
        self.cfg = config or SimConfig()
        self.cfg.validate()
        self.num_envs = n = int(num_envs)
        self.goal_distance = tuple(goal_distance or self.world.spawn.goal_distance)
        self._cast = cast_numpy  # the reference path; 'numba' runs kernels.sense_step
        self._fast = self.cfg.backend == "numba" and kernels.numba is not None
        self._slopes = channel_slopes(self.cfg.lidar_mode)
        static = obstacles_to_primitives(self.world.obstacles)
        self.static = static
        self.movers = [m for m in self.world.movers for _ in range(m.count)]
        n_box = sum(m.type == "box" for m in self.movers)
        n_circ = len(self.movers) - n_box
        s0, c0 = static.segs.shape[0], static.circles.shape[0]
        self.segs = np.zeros((n, s0 + 4 * n_box, 4))
        self.segs[:, :s0] = static.segs
        self.seg_h = np.zeros((n, s0 + 4 * n_box))
        self.seg_h[:, :s0] = static.seg_h
        self.circles = np.zeros((n, c0 + n_circ, 3))
        self.circles[:, :c0] = static.circles
        self.circ_h = np.zeros((n, c0 + n_circ))
        self.circ_h[:, :c0] = static.circ_h
        first = static.n_shapes
        self.shape = np.concatenate([static.shape, np.repeat(np.arange(first, first + n_box), 4)])
        self.mover_pose = np.zeros((n, len(self.movers), 3))
        # movers as the spawn kernel sees them: a box's outline sits at segs[:, first:first + 4]
        mv = self.movers
        box = [m.type == "box" for m in mv]
        firsts, bi, ci = [], 0, 0
        for b in box:
            firsts.append(s0 + 4 * bi if b else c0 + ci)
            bi, ci = bi + b, ci + (not b)
        half = [(m.size[0] / 2, m.size[1] / 2) if b else (0.0, 0.0) for m, b in zip(mv, box)]
        radius = [mover_radius(m) for m in mv]
        self._mover_bounds = kernels.MoverBounds(
            is_box=np.array(box, dtype=np.bool_), cover_radius=np.array(radius, dtype=np.float64),
            in_radius=np.array([min(h) if b else m.radius for m, h, b in zip(mv, half, box)], dtype=np.float64),
            first=np.array(firsts, dtype=np.int64))
        self._mover_placement = kernels.MoverPlacement(
            half_x=np.array([h[0] for h in half]), half_y=np.array([h[1] for h in half]),
            height=np.array([m.height for m in mv], dtype=np.float64),
            static_clearance=np.array([r + 0.3 for r in radius], dtype=np.float64),
            spacing=np.array([2 * r + 0.8 for r in radius], dtype=np.float64))
        self._placed = np.zeros(n, dtype=bool)  # movers placed at least once in env k
        self._spawn_world: Optional[kernels.SpawnWorld] = None  # built at the first reset that samples
        self._n_shapes = first + n_box
        # the 2-D ray cast may skip a closed outline's back faces: the kernel needs their orientation
        # (a mover box's outline is counter-clockwise, as Obstacle.polygon() lists it)
        self._orient = np.concatenate([_outline_orientation(static.segs, static.shape, static.n_shapes),
                                       np.ones(4 * n_box, dtype=np.int64)])
        self._table = normal_table()
        # the map under the world (World.grid), if any; or a new generated floor per reset (World.floors)
        self.floors = Floors(self.world.floors, n) if self.world.floors is not None else None
        self.grids = self.floors.grids if self.floors is not None else GridStack.of_world(self.world, n)
        self._all = np.arange(n, dtype=np.int64)
        # state
        self.pose = np.zeros((n, 3))
        self.goal = np.zeros((n, 2))
        self.last_cmd = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.scan = np.full((n, N_BEAMS), MAX_RANGE)
        self.obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        self._lmin = np.zeros(n)
        self._f_goal = np.zeros(n, dtype=bool)
        self._f_coll = np.zeros(n, dtype=bool)
        self._f_trunc = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator] = []
        self._keys = np.zeros(n, dtype=np.uint64)
        self._counters = np.zeros(n, dtype=np.int64)
        self.seed(range(n))

    # ------------------------------------------------------------------ seeding and layout
    def seed(self, seeds: Sequence[int], mask: Optional[np.ndarray] = None) -> None:
        """Give env k (of ``mask``, or all) its own streams from ``seeds[k]``."""
        idx = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        seeds = list(seeds)
        if len(seeds) != idx.size:
            raise ValueError(f"expected {idx.size} seeds, got {len(seeds)}")
        if not self._rngs:
            self._rngs = [None] * self.num_envs  # type: ignore[list-item]
        for k, s in zip(idx, seeds):
            self._rngs[k] = np.random.default_rng(int(s))
            self._keys[k] = seed_key(int(s))
            self._counters[k] = 0

    def rng(self, k: int) -> np.random.Generator:
        """Env k's reset stream (movers, start, goal)."""
        return self._rngs[k]

    def primitives(self, k: int) -> Primitives:
        """What env k's lidar sees now (static obstacles and placed movers)."""
        return Primitives(self.segs[k], self.seg_h[k], self.shape, self.circles[k], self.circ_h[k])

    _STATE = ("segs", "seg_h", "circles", "circ_h", "mover_pose", "_placed", "pose", "goal", "last_cmd", "steps",
              "scan", "obs", "_lmin", "_f_goal", "_f_coll", "_f_trunc", "_keys", "_counters")

    def state_dict(self) -> dict:
        """Everything that changes while stepping (arrays and each env's RNG state), for exact
        resumption; the world and config are rebuilt from the run's configuration."""
        st = {k: np.array(getattr(self, k), copy=True) for k in self._STATE}
        st["rngs"] = [r.bit_generator.state for r in self._rngs]
        st["goal_distance"] = tuple(self.goal_distance)
        if self.floors is not None:
            st["floor_seed"] = self.floors.seed.copy()
        return st

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict` into this (same world, config and size) simulator."""
        for k in self._STATE:
            cur = getattr(self, k)
            if cur.shape != np.shape(st[k]):
                raise ValueError(f"simulator state '{k}' has shape {np.shape(st[k])}, expected {cur.shape}")
            np.copyto(cur, st[k])
        for r, s in zip(self._rngs, st["rngs"]):
            r.bit_generator.state = s
        self.goal_distance = tuple(st["goal_distance"])
        if self.floors is not None:
            self.floors.restore(st["floor_seed"])

    def layout(self, k: int) -> list[Obstacle]:
        """The movers of env k as placed, as static obstacles (for demo headers and replays)."""
        return [mover_obstacle(m, *self.mover_pose[k, i]) for i, m in enumerate(self.movers)]

    def _spawn(self, idx: np.ndarray, movers: bool, start_goal: bool, start: Optional[np.ndarray] = None,
               goal: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """Place the movers of envs ``idx`` (if ``movers``) and sample their start poses and goals
        (if ``start_goal``; returned as (K, 3), (K, 2)), each env from its own generator.

        ``start`` (K, 3) / ``goal`` (K, 2): fixed ends. Movers keep clear of them; with one end
        fixed only the other is sampled, within the goal distance of the fixed one (the rows
        returned for a fixed end are not written)."""
        world = self._spawn_world
        if world is None:  # the world's spawn data: built once, read-only
            g, st = spawn_grid(self.world, self.static), self.static
            world = self._spawn_world = kernels.SpawnWorld(
                regions=g.regions, cdf=g.cdf, clearance=float(self.world.spawn.clearance),
                static=kernels.StaticMap(st.segs, st.shape, st.n_shapes, st.circles),
                grid=kernels.ClearanceGrid(g.grid, g.x0, g.y0, g.h, g.margin), movers=self._mover_bounds,
                placement=self._mover_placement)
            self._spawn_fields = kernels.flat_fields(world)  # what kernels.spawn_entry takes
        k_n = idx.size
        u = np.empty((k_n, RESET_UNIFORMS))
        rngs = self._rngs
        for j, k in enumerate(idx.tolist()):
            rngs[k].random(out=u[j])
        start_out, goal_out, status = np.empty((k_n, 3)), np.empty((k_n, 2)), np.empty(k_n, dtype=np.int64)
        placed = np.ones(k_n, dtype=np.bool_) if movers else self._placed[idx]
        fix_s, fix_g = start is not None, goal is not None
        start_xy, goal_xy = _xy_rows(start, k_n), _xy_rows(goal, k_n)
        dmin, dmax = float(self.goal_distance[0]), float(self.goal_distance[1])
        obstacles = (self.segs, self.seg_h, self.shape, self._orient, self._n_shapes, self.circles, self.circ_h)
        kernels.spawn_entry(idx, u, np.full(k_n, RESET_UNIFORMS, dtype=np.int64), movers, start_goal, placed,
                            *self._spawn_fields, fix_s, fix_g, start_xy, goal_xy, dmin, dmax,  # SpawnWorld, StartGoal
                            *obstacles, *self.grids.maps,  # Obstacles, GridMaps
                            self.mover_pose, start_out, goal_out, status)  # Spawned
        if status.any():
            for j in np.flatnonzero(status == kernels.NEED_MORE):  # rare: a reset that needs more uniforms
                buf = u[j]
                while status[j] == kernels.NEED_MORE:
                    buf = np.concatenate([buf, rngs[idx[j]].random(buf.size)])
                    kernels.spawn_entry(idx[j:j + 1], buf[None, :], np.array([buf.size], dtype=np.int64), movers,
                                        start_goal, placed[j:j + 1], *self._spawn_fields, fix_s, fix_g,
                                        start_xy[j:j + 1], goal_xy[j:j + 1], dmin, dmax, *obstacles,
                                        *self.grids.maps, self.mover_pose, start_out[j:j + 1], goal_out[j:j + 1],
                                        status[j:j + 1])
            if (status == kernels.MOVER_FAILED).any():
                raise SpawnError(f"{self.world.source}: no free place for a mover after {kernels.MOVER_TRIES} tries"
                                 + (" clear of the fixed start/goal" if fix_s or fix_g else ""))
            if (status == kernels.START_GOAL_FAILED).any():
                raise SpawnError(self._start_goal_failure(fix_s, fix_g, dmin, dmax))
        if movers:
            self._placed[idx] = True
        return start_out, goal_out

    def _start_goal_failure(self, fix_s: bool, fix_g: bool, dmin: float, dmax: float) -> str:
        clear = self.world.spawn.clearance
        if fix_s or fix_g:
            free, end = ("goal", "start") if fix_s else ("start", "goal")
            return (f"{self.world.source}: no {free} {dmin}-{dmax} m from the fixed {end} in the spawn regions "
                    f"with clearance {clear} m")
        return f"{self.world.source}: no start/goal pair {dmin}-{dmax} m apart with clearance {clear} m"

    # ------------------------------------------------------------------ reset and step
    def reset(self, mask: Optional[np.ndarray] = None, seeds: Optional[Sequence[int]] = None,
              start: Optional[np.ndarray] = None, goal: Optional[np.ndarray] = None,
              place_movers: bool = True) -> np.ndarray:
        """Reset the envs of ``mask`` (all by default) and return the whole batch's obs (N, 24).

        ``seeds`` reseeds those envs; ``start`` (K, 3) / ``goal`` (K, 2) fix their start pose and
        goal (default: the world's fixed ones, else sampled with clearance and goal distance); they
        must be finite (ValueError, with nothing changed). With one of them fixed the other is
        sampled within the goal distance of it; movers, relocated unless ``place_movers`` is False,
        keep their radius plus the spawn clearance from a fixed start or goal.
        """
        idx = self._all if mask is None else np.flatnonzero(mask)
        # checked before anything changes, so that a bad start or goal leaves the batch as it was
        start = fixed_rows(start, idx.size, 3, "start (x, y, yaw)")
        goal = fixed_rows(goal, idx.size, 2, "goal (x, y)")
        if seeds is not None:
            self.seed(seeds, None if mask is None else mask)
        if idx.size == 0:
            return self.obs
        w = self.world
        if start is None and w.start is not None:
            start = np.tile(np.asarray(w.start, dtype=np.float64), (idx.size, 1))
        if goal is None and w.goal is not None:
            goal = np.tile(np.asarray(w.goal, dtype=np.float64), (idx.size, 1))
        if self.floors is not None:  # a new floor per env, and a start and goal the planner joins on it
            start, goal = self._new_floors(idx, start, goal)
        sample = start is None or goal is None
        movers = bool(place_movers and self.movers)
        if movers or sample:
            s_s, g_s = self._spawn(idx, movers, sample, start, goal)
        self.pose[idx] = s_s if start is None else start
        self.goal[idx] = g_s if goal is None else goal
        self.steps[idx] = 0
        self.last_cmd[idx] = 0.0
        self._sense(idx)
        return self.obs

    def _new_floors(self, idx: np.ndarray, start: Optional[np.ndarray],
                    goal: Optional[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Draw a new floor for each env of ``idx`` (:mod:`expertnav.core.sim.floors`) and, where
        neither end is fixed, its task's start and goal as the fixed ends of the reset."""
        task = start is None and goal is None
        lo, hi = self.goal_distance
        clear = float(self.world.spawn.clearance)
        tasks = [self.floors.draw(k, self._rngs[k], (lo, hi), clear, task) for k in idx.tolist()]
        if not task:
            return start, goal
        return (np.array([t.start for t in tasks], dtype=np.float64).reshape(-1, 3),
                np.array([t.goal for t in tasks], dtype=np.float64).reshape(-1, 2))

    def floor(self, k: int) -> Optional[World]:
        """Env k's current generated floor (a drawn World, obstacles and plan), or None."""
        return None if self.floors is None else self.floors.worlds[k]

    def _sense(self, idx: np.ndarray) -> None:
        """Ray cast, add noise, bag and build observations for envs ``idx``."""
        if self._fast:
            self._kernel(idx, False, self.last_cmd)
            return
        clean = self._cast(self.pose[idx], self.segs[idx], self.seg_h[idx], self.circles[idx], self.circ_h[idx],
                           self.cfg.mount_height, self._slopes)
        if self.grids.any:
            clean = self.grids.cast(idx, self.pose[idx], clean, self.cfg.mount_height, self._slopes)
        if self.cfg.lidar_noise > 0:
            noise = self.cfg.lidar_noise * gaussian(self._keys[idx], self._counters[idx], N_BEAMS)
            clean = np.where(clean < MAX_RANGE, np.clip(clean + noise, 0.0, MAX_RANGE), clean)
        self._counters[idx] += 1
        self.scan[idx] = clean
        d = self.goal[idx] - self.pose[idx, :2]
        obs = self.obs
        obs[idx, :20] = bag_scan(clean)
        obs[idx, 20] = np.hypot(d[:, 0], d[:, 1])
        obs[idx, 21] = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - self.pose[idx, 2])
        obs[idx, 22:24] = self.last_cmd[idx]

    def _kernel(self, idx: np.ndarray, move: bool, vw: np.ndarray) -> None:
        """kernels.sense_step on the state, the fields of each of its named tuples in order."""
        cfg = self.cfg
        kernels.sense_step_entry(
            idx, move, vw, cfg.max_steps,
            self.pose, self.goal, self.last_cmd, self.steps, self._keys, self._counters,  # Robots
            self.segs, self.seg_h, self.shape, self._orient, self._n_shapes, self.circles, self.circ_h,  # Obstacles
            *self.grids.maps,  # GridMaps
            cfg.mount_height, self._slopes, kernels.BEAM_COS, kernels.BEAM_SIN, cfg.lidar_noise, self._table,  # Lidar
            self.scan, self.obs, self._lmin, self._f_goal, self._f_coll, self._f_trunc)  # StepOutputs

    def body_overlap(self) -> np.ndarray:
        """(N,) True where the 0.25 m body touches an obstacle (all around, not only the front) or
        its centre lies inside a closed outline (a box, thick wall or polygon wider than the body), or
        the clearance of its grid at the cell of its centre is under the radius."""
        p = self.pose[:, None, :2]
        hit = np.zeros(self.num_envs, dtype=bool)
        if self.segs.shape[1]:
            hit |= point_segment_distance(p, self.segs)[:, 0, :].min(axis=1) < ROBOT_RADIUS
            hit |= inside_shapes(p, self.segs, self.shape, self._n_shapes)[:, 0]
        if self.circles.shape[1]:
            c = self.circles
            dc = np.hypot(c[:, :, 0] - p[:, :, 0], c[:, :, 1] - p[:, :, 1]) - c[:, :, 2]
            hit |= dc.min(axis=1) < ROBOT_RADIUS
        if self.grids.any:
            hit |= self.grids.clearance_at(self._all, self.pose[:, :2]) < ROBOT_RADIUS
        return hit

    def step(self, vw: np.ndarray) -> StepResult:
        """Execute commands vw (N, 2) = (v m/s, w rad/s), clipped to [0, 1] x [-1, 1]."""
        vw = np.ascontiguousarray(vw, dtype=np.float64).reshape(self.num_envs, 2)
        if self._fast:
            self._kernel(self._all, True, vw)
            return StepResult(obs=self.obs.copy(), goal=self._f_goal.copy(), collision=self._f_coll.copy(),
                              truncated=self._f_trunc.copy(), l_min=self._lmin.copy(), pose=self.pose.copy(),
                              scan=self.scan.copy(), vw=self.last_cmd.copy())
        v = np.clip(vw[:, 0], 0.0, V_MAX)
        w = np.clip(vw[:, 1], -W_MAX, W_MAX)
        self.pose = unicycle(self.pose, v, w)
        self.last_cmd = np.stack([v, w], axis=1)
        self.steps += 1
        self._sense(self._all)
        l_min = self.scan.min(axis=1)
        goal = self.obs[:, 20] < ETA_DELTA
        collision = ((l_min < ETA_L) | self.body_overlap()) & ~goal
        truncated = (self.steps >= self.cfg.max_steps) & ~goal & ~collision
        return StepResult(obs=self.obs.copy(), goal=goal, collision=collision, truncated=truncated, l_min=l_min,
                          pose=self.pose.copy(), scan=self.scan.copy(), vw=self.last_cmd.copy())
