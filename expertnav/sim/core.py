"""BatchSim: N differential-drive robots with lidar in one world, stepped together.

Every array is batched over environments; N = 1 is the smallest batch. Per step: exact unicycle
integration over dt, a ray cast of 180 beams against every obstacle (static and moved cubes),
counter-based range noise, bagging into 20 bags, and the episode-end checks of SPEC:
goal when delta < 0.3 m; collision when l_min < 0.3 m or the 0.25 m body overlaps an obstacle
(the lidar is blind behind the robot); truncation at ``max_steps``. There is no auto-reset: the
caller resets finished environments with ``reset(mask=...)``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from expertnav.config import SimConfig
from expertnav.constants import DT, ETA_DELTA, ETA_L, MAX_RANGE, N_BEAMS, OBS_DIM, ROBOT_RADIUS, V_MAX, W_MAX
from expertnav.sim.geometry import (Primitives, mover_obstacle, mover_radius, obstacles_to_primitives,
                                    point_segment_distance)
from expertnav.sim.lidar import KERNELS, bag_scan, channel_slopes
from expertnav.sim.noise import gaussian, seed_key
from expertnav.sim.spawn import sample_free, sample_start_goal
from expertnav.worlds import Obstacle, World, load_world


def wrap_angle(x):
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - x, 2.0 * np.pi)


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


class BatchSim:
    """N robots in one world. See docs/ARCHITECTURE.md for the API."""

    def __init__(self, world: World | str, num_envs: int = 1, config: Optional[SimConfig] = None,
                 goal_distance: Optional[tuple[float, float]] = None):
        self.world = load_world(world) if isinstance(world, str) else world
        self.cfg = config or SimConfig()
        self.cfg.validate()
        self.num_envs = n = int(num_envs)
        self.goal_distance = tuple(goal_distance or self.world.spawn.goal_distance)
        self._cast = KERNELS[self.cfg.backend]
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
        # state
        self.pose = np.zeros((n, 3))
        self.goal = np.zeros((n, 2))
        self.last_cmd = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.scan = np.full((n, N_BEAMS), MAX_RANGE)
        self.obs = np.zeros((n, OBS_DIM), dtype=np.float32)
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

    def layout(self, k: int) -> list[Obstacle]:
        """The movers of env k as placed, as static obstacles (for demo headers and replays)."""
        return [mover_obstacle(m, *self.mover_pose[k, i]) for i, m in enumerate(self.movers)]

    def _place_movers(self, k: int) -> None:
        s0, c0 = self.static.segs.shape[0], self.static.circles.shape[0]
        rng = self._rngs[k]
        placed = np.zeros((0, 2))
        bi = ci = 0
        for i, m in enumerate(self.movers):
            r = mover_radius(m)
            p = sample_free(self.world, self.static, rng, clear=r + 0.3, avoid=placed, avoid_dist=2 * r + 0.8)
            yaw = rng.uniform(-math.pi, math.pi)
            self.mover_pose[k, i] = (p[0], p[1], yaw)
            placed = np.vstack([placed, p])
            ob = mover_obstacle(m, p[0], p[1], yaw)
            pr = obstacles_to_primitives([ob])
            if m.type == "circle":
                self.circles[k, c0 + ci] = pr.circles[0]
                self.circ_h[k, c0 + ci] = m.height
                ci += 1
            else:
                self.segs[k, s0 + 4 * bi: s0 + 4 * bi + 4] = pr.segs
                self.seg_h[k, s0 + 4 * bi: s0 + 4 * bi + 4] = m.height
                bi += 1

    # ------------------------------------------------------------------ reset and step
    def reset(self, mask: Optional[np.ndarray] = None, seeds: Optional[Sequence[int]] = None,
              start: Optional[np.ndarray] = None, goal: Optional[np.ndarray] = None,
              place_movers: bool = True) -> np.ndarray:
        """Reset the envs of ``mask`` (all by default) and return the whole batch's obs (N, 24).

        ``seeds`` reseeds those envs; ``start`` (K, 3) / ``goal`` (K, 2) fix their start pose and
        goal (default: the world's fixed ones, else sampled with clearance and goal distance).
        Movers are relocated unless ``place_movers`` is False.
        """
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        idx = np.flatnonzero(mask)
        if seeds is not None:
            self.seed(seeds, mask)
        if start is not None:
            start = np.asarray(start, dtype=np.float64).reshape(idx.size, 3)
        if goal is not None:
            goal = np.asarray(goal, dtype=np.float64).reshape(idx.size, 2)
        for j, k in enumerate(idx):
            if place_movers and self.movers:
                self._place_movers(k)
            s, g = None, None
            if start is None and goal is None and self.world.start is None and self.world.goal is None:
                s, g = sample_start_goal(self.world, self.primitives(k), self._rngs[k], self.goal_distance)
            else:
                s = start[j] if start is not None else (np.asarray(self.world.start) if self.world.start else None)
                g = goal[j] if goal is not None else (np.asarray(self.world.goal) if self.world.goal else None)
                if s is None or g is None:
                    s2, g2 = sample_start_goal(self.world, self.primitives(k), self._rngs[k], self.goal_distance)
                    s = s2 if s is None else s
                    g = g2 if g is None else g
            self.pose[k], self.goal[k] = s, g
        self.steps[idx] = 0
        self.last_cmd[idx] = 0.0
        if idx.size:
            self._sense(idx)
        return self.obs

    def _sense(self, idx: np.ndarray) -> None:
        """Ray cast, add noise, bag and build observations for envs ``idx``."""
        clean = self._cast(self.pose[idx], self.segs[idx], self.seg_h[idx], self.circles[idx], self.circ_h[idx],
                           self.cfg.mount_height, self._slopes)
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

    def body_overlap(self) -> np.ndarray:
        """(N,) True where the 0.25 m body touches an obstacle (all around, not only the front)."""
        p = self.pose[:, None, :2]
        hit = np.zeros(self.num_envs, dtype=bool)
        if self.segs.shape[1]:
            hit |= point_segment_distance(p, self.segs)[:, 0, :].min(axis=1) < ROBOT_RADIUS
        if self.circles.shape[1]:
            c = self.circles
            dc = np.hypot(c[:, :, 0] - p[:, :, 0], c[:, :, 1] - p[:, :, 1]) - c[:, :, 2]
            hit |= dc.min(axis=1) < ROBOT_RADIUS
        return hit

    def step(self, vw: np.ndarray) -> StepResult:
        """Execute commands vw (N, 2) = (v m/s, w rad/s), clipped to [0, 1] x [-1, 1]."""
        vw = np.asarray(vw, dtype=np.float64).reshape(self.num_envs, 2)
        v = np.clip(vw[:, 0], 0.0, V_MAX)
        w = np.clip(vw[:, 1], -W_MAX, W_MAX)
        self.pose = unicycle(self.pose, v, w)
        self.last_cmd = np.stack([v, w], axis=1)
        self.steps += 1
        self._sense(np.arange(self.num_envs))
        l_min = self.scan.min(axis=1)
        goal = self.obs[:, 20] < ETA_DELTA
        collision = ((l_min < ETA_L) | self.body_overlap()) & ~goal
        truncated = (self.steps >= self.cfg.max_steps) & ~goal & ~collision
        return StepResult(obs=self.obs.copy(), goal=goal, collision=collision, truncated=truncated, l_min=l_min,
                          pose=self.pose.copy(), scan=self.scan.copy(), vw=self.last_cmd.copy())
