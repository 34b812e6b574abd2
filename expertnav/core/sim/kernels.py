"""Compiled (Numba, serial, one thread) kernels of the simulator's 'numba' backend and its resets.

The kernels take their arrays grouped in named tuples (Numba compiles a named tuple of arrays
into one argument, and ``obstacles.segments`` reads as what it is); the arrays are ``BatchSim``'s,
which the kernels write in place. ``BatchSim`` calls them through :func:`sense_step_entry` and
:func:`spawn_entry`, which take the tuples' fields one by one (faster to call from Python):

- :class:`Obstacles`: every env's obstacles as its lidar sees them (the static map's primitives
  followed by the placed movers'), with the closed outlines their segments belong to;
- :class:`GridMaps`: the occupancy grids under the envs (a map world's map), each env's own or
  none, with their clearance fields (:mod:`expertnav.core.sim.maps`);
- :class:`Robots`: the robots' state (pose, goal, last command, step and scan counters);
- :class:`Lidar`: the sensor model (mount height, channel slopes, beam directions, range noise);
- :class:`StepOutputs`: what a step or a sensing pass writes (scan, observation, l_min, flags);
- :class:`SpawnWorld`: what a reset samples in, built once per world: the spawn regions and
  clearance, the :class:`StaticMap` with its :class:`ClearanceGrid`, the :class:`MoverBounds` and
  :class:`MoverPlacement`;
- :class:`StartGoal`: the ends a reset asks for (fixed start and/or goal, goal distance);
- :class:`Spawned`: what a reset writes (sampled start poses and goals, a status per env).

:func:`sense_step` is one fused pass per environment: exact unicycle integration, a ray cast of the
180 beams, range noise, bagging, the observation and the episode-end checks. It computes what the
vectorized NumPy reference (``BatchSim`` with ``backend='numpy'``: :func:`~expertnav.core.sim.core.unicycle`,
:func:`~expertnav.core.sim.lidar.cast_numpy`, :func:`~expertnav.core.sim.noise.gaussian`,
:meth:`~expertnav.core.sim.core.BatchSim.body_overlap`) computes, to rounding (tests hold ranges to
1e-9 m), and visits far fewer (beam, primitive) pairs:

- beam directions are the precomputed heading-frame unit vectors rotated by the yaw (one cos/sin
  per env, not 180);
- a segment whose two end points lie strictly behind the robot is skipped (every beam points
  forward), and otherwise only the beams inside its angular span are tested; the span comes from
  a polynomial arctan (error < 2e-5 rad) widened by 0.01 beam (1.7e-4 rad), so it never drops a
  beam the exact test would accept;
- in 2-D mode (one flat channel, so visibility does not depend on distance) obstacles lower than
  the mount are skipped and so are the back faces of simple closed outlines (the first crossing of
  a ray from outside a closed outline enters it), except for an outline the robot is inside of.

An env over a grid also walks each beam through the grid's cells (:func:`_grid_cast`, Amanatides &
Woo's DDA as :func:`expertnav.core.worlds.grid.cast_grid`, stopping at the beam's range so far) and
reads the body's overlap off the grid's clearance field at the centre's cell.

Libm is called once per env for cos/sin of the yaw and of the arc; the observation's theta uses
libm's atan2 where NumPy may use its SIMD arctan2 (equal to an ulp; the float32 observations
agree).

:func:`spawn` places the movers and samples start and goal (or the free one of them, around a
fixed one) for a set of environments, each from its own buffer of uniforms (drawn from the env's
own ``np.random.Generator``), by rejection in the spawn regions exactly as
:mod:`expertnav.core.sim.spawn` describes the constraints; clearance is
decided from a precomputed grid of static clearance (:func:`static_clearance_grid`) where the grid
is conclusive and exactly elsewhere.

Without Numba the functions run as plain Python (same results, slow).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from expertnav.core.constants import DT, ETA_DELTA, ETA_L, MAX_RANGE, N_BAGS, ROBOT_RADIUS, V_MAX, W_MAX
from expertnav.core.shapes import DEFAULT_HEIGHT
from expertnav.core.sim.lidar import BEAM_ANGLES, BEAM_STEP, T_HI, T_SLACK
from expertnav.core.sim.noise import TABLE_SHIFT

try:
    import numba

    njit = numba.njit(cache=True, error_model="numpy")
    #: a kernel Numba compiles into its entry (see "entry points" below)
    njit_inline = numba.njit(cache=True, error_model="numpy", inline="always")
except ImportError:  # pragma: no cover
    numba = None

    def njit(f):
        return f

    njit_inline = njit

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
BEAM0 = float(BEAM_ANGLES[0])
STEP = float(BEAM_STEP)
EPS_IDX = 0.01  # beams of slack around an angular span (covers the arctan error and rounding)
BEAM_COS = np.cos(BEAM_ANGLES)
BEAM_SIN = np.sin(BEAM_ANGLES)
ETA_DELTA32 = np.float32(ETA_DELTA)
BODY2 = ROBOT_RADIUS * ROBOT_RADIUS  # sqrt(x) < 0.25 <=> x < 0.0625 (exact: 0.25 ** 2 is exact)
BAG = 9  # beams per bag
SKIP_SLACK = 1.0  # cells: how much less than a cell's clearance a beam may jump from it (>= 0.92)
SKIP_MIN = 1.0  # cells: the least jump worth taking
GRID_HEIGHT = DEFAULT_HEIGHT  # m, the height of a grid cell's wall, as the 3-D lidar sees it

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_SHIFT = np.uint64(TABLE_SHIFT)

# status codes of spawn()
OK, NEED_MORE, MOVER_FAILED, START_GOAL_FAILED = 0, 1, 2, 3
MOVER_TRIES = 25600  # candidates per mover before giving up (as spawn.sample_free)
START_TRIES = 25600  # candidates per start
GOAL_TRIES = 128  # goal candidates per start
SG_ROUNDS = 200  # starts before giving up


# ------------------------------------------------------------------------------ named tuples
# N envs, S segments, C circles (static ones first, then the movers'), B beams, M movers, K the
# envs of one call. Lengths in m, angles in rad; floats are float64 unless said otherwise.

class Obstacles(NamedTuple):
    """Every env's obstacles as its lidar sees them: the static map's primitives, then the placed
    movers' (a box mover: 4 segments of a counter-clockwise outline; a circle mover: 1 circle)."""

    segments: np.ndarray  #: (N, S, 4) [x0, y0, x1, y1]
    segment_height: np.ndarray  #: (N, S)
    outline: np.ndarray  #: (S,) int64: the closed outline a segment belongs to, -1 for an open one
    orientation: np.ndarray  #: (S,) int64: +1 / -1 counter-clockwise / clockwise simple closed outline, 0 else
    n_outlines: int  #: closed outlines (ids 0 .. n_outlines - 1)
    circles: np.ndarray  #: (N, C, 3) [cx, cy, r]
    circle_height: np.ndarray  #: (N, C)


class GridMaps(NamedTuple):
    """Occupancy grids the envs' lidar and bodies meet besides the primitives (G grids, each padded
    to the largest; an env reads one grid or none). A grid cell is a wall of :data:`GRID_HEIGHT`."""

    env_grid: np.ndarray  #: (N,) int64: the grid env k is in, -1 for none
    #: (G, H + 2, W + 2) bool: grid g's blocked cells at [1:h + 1, 1:w + 1], a ring of outside_blocks round them
    blocked: np.ndarray
    clearance: np.ndarray  #: (G, H, W) float32 clearance of each cell centre (worlds.clearance_grid), m
    size: np.ndarray  #: (G, 2) int64 (h, w): grid g's rows and columns
    #: (G, 5) [x0, y0, cos yaw, sin yaw, resolution]: grid g's origin (map_server's) and cell size, m
    frame: np.ndarray
    outside_blocks: np.ndarray  #: (G,) bool: whether off-grid (unknown) space blocks


class Robots(NamedTuple):
    """The robots' state, one row per env (a step updates pose, last_cmd and steps; every sensing
    pass advances scan_count)."""

    pose: np.ndarray  #: (N, 3) [x, y, yaw], yaw in (-pi, pi]
    goal: np.ndarray  #: (N, 2) [x, y]
    last_cmd: np.ndarray  #: (N, 2) the executed (clipped) command [v m/s, w rad/s]
    steps: np.ndarray  #: (N,) int64 steps into the episode
    noise_key: np.ndarray  #: (N,) uint64 the env's range-noise stream (noise.seed_key)
    scan_count: np.ndarray  #: (N,) int64 scans drawn from that stream so far


class Lidar(NamedTuple):
    """The sensor model (lidar.py): channels, beams and range noise."""

    mount_height: float  #: z0, height of the lidar above the floor
    slopes: np.ndarray  #: (channels,) tan(elevation); [0.0] is the flat 2-D mode
    beam_cos: np.ndarray  #: (B,) cos of the beam angles in the heading frame (BEAM_COS)
    beam_sin: np.ndarray  #: (B,) sin of them (BEAM_SIN)
    noise_std: float  #: std of the Gaussian range noise (0: none)
    noise_table: np.ndarray  #: (noise.TABLE_SIZE,) the standard-normal values a hash picks from


class StepOutputs(NamedTuple):
    """What :func:`sense_step` writes per env (the flags only on a step)."""

    scan: np.ndarray  #: (N, B) ranges (horizontal distance, MAX_RANGE for no return)
    obs: np.ndarray  #: (N, 24) float32 [20 bags, delta, theta, v, w]
    l_min: np.ndarray  #: (N,) the nearest reading (min over the scan)
    at_goal: np.ndarray  #: (N,) bool delta < ETA_DELTA
    collision: np.ndarray  #: (N,) bool l_min < ETA_L or the body overlaps an obstacle, not at the goal
    truncated: np.ndarray  #: (N,) bool steps >= max_steps, neither at the goal nor collided


class StaticMap(NamedTuple):
    """The world's static obstacles alone (as geometry.Primitives), for clearance."""

    segments: np.ndarray  #: (S0, 4) [x0, y0, x1, y1]
    outline: np.ndarray  #: (S0,) int64: closed outline id, -1 for an open segment
    n_outlines: int
    circles: np.ndarray  #: (C0, 3) [cx, cy, r]


class ClearanceGrid(NamedTuple):
    """spawn.SpawnGrid: the static clearance at cell centres (read-only)."""

    values: np.ndarray  #: (ny, nx) clearance of the centre of cell [x0 + ix cell, x0 + (ix + 1) cell] x [...]
    x0: float
    y0: float
    cell: float  #: side of a cell
    margin: float  #: the most a point of a cell differs from its centre in clearance


class MoverBounds(NamedTuple):
    """Where each mover (M,) is and what it blocks, as clearance from it needs: the discs about its
    centre that bound it and the place of its outline or circle in :class:`Obstacles`."""

    is_box: np.ndarray  #: (M,) bool: a box (its outline: 4 segments), else a circle
    cover_radius: np.ndarray  #: (M,) R: radius of the disc that covers it (a circle's radius)
    in_radius: np.ndarray  #: (M,) radius of the disc it covers (a box's smaller half size)
    first: np.ndarray  #: (M,) int64: index of its first segment (a box) or its circle in Obstacles


class MoverPlacement(NamedTuple):
    """What placing each mover (M,) needs besides its :class:`MoverBounds`."""

    half_x: np.ndarray  #: (M,) a box's half size along its own x axis (0 for a circle)
    half_y: np.ndarray  #: (M,) and along its y axis
    height: np.ndarray  #: (M,)
    static_clearance: np.ndarray  #: (M,) clearance its centre needs from the static obstacles (R + 0.3)
    spacing: np.ndarray  #: (M,) distance its centre keeps from the movers placed before it (2 R + 0.8)


class SpawnWorld(NamedTuple):
    """What resets sample in; built once per world, read-only."""

    regions: np.ndarray  #: (R, 4) spawn regions [xmin, ymin, xmax, ymax]
    cdf: np.ndarray  #: (R,) cumulative area share of the regions
    clearance: float  #: a start or goal's clearance from every obstacle (spawn.clearance)
    static: StaticMap
    grid: ClearanceGrid
    movers: MoverBounds
    placement: MoverPlacement


class StartGoal(NamedTuple):
    """The ends a reset asks for: fixed ones (the same flags for every env of the call) and the
    distance range of a sampled goal (or sampled free end) from the start (or fixed end)."""

    fixed_start: bool
    fixed_goal: bool
    start: np.ndarray  #: (K, 2) [x, y] of the fixed start (read when fixed_start)
    goal: np.ndarray  #: (K, 2) [x, y] of the fixed goal (read when fixed_goal)
    d_min: float
    d_max: float


class Spawned(NamedTuple):
    """What :func:`spawn` writes per env of the call."""

    start: np.ndarray  #: (K, 3) sampled start pose [x, y, yaw] (not written for a fixed start)
    goal: np.ndarray  #: (K, 2) sampled goal [x, y] (not written for a fixed goal)
    status: np.ndarray  #: (K,) int64 OK, NEED_MORE, MOVER_FAILED or START_GOAL_FAILED


# ------------------------------------------------------------------------------ small helpers
@njit
def _splitmix(z):
    """The SplitMix64 finalizer of a uint64 (wrapping), as noise.splitmix64."""
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit
def _wrap(x):
    """pi - mod(pi - x, 2 pi), -pi made pi, as expertnav.core.sim.core.wrap_angle (Python float % is np.mod)."""
    r = PI - ((PI - x) % TWO_PI)
    return PI if r == -PI else r


@njit
def _fatan(x):
    """arctan(x) to within 2e-5 rad (Abramowitz & Stegun 4.4.49), any finite or infinite x."""
    if x >= -1.0 and x <= 1.0:
        z = x * x
        return x * (0.9998660 + z * (-0.3302995 + z * (0.1801410 + z * (-0.0851330 + z * 0.0208351))))
    y = 1.0 / x
    z = y * y
    r = y * (0.9998660 + z * (-0.3302995 + z * (0.1801410 + z * (-0.0851330 + z * 0.0208351))))
    return (HALF_PI if x > 0.0 else -HALF_PI) - r


@njit
def _visible(d, height, mount_height, slopes):
    """Whether some channel's beam at horizontal distance d is between the floor and ``height``."""
    for k in range(slopes.shape[0]):
        z = mount_height + d * slopes[k]
        if z >= 0.0 and z <= height:
            return True
    return False


@njit
def _beam_range(lo, hi, n_beams):
    """First and last beam whose angle may lie in [lo, hi] (rad, heading frame), clipped."""
    i0 = int(math.ceil((lo - BEAM0) / STEP - EPS_IDX))
    i1 = int(math.floor((hi - BEAM0) / STEP + EPS_IDX))
    if i0 < 0:
        i0 = 0
    if i1 > n_beams - 1:
        i1 = n_beams - 1
    return i0, i1


@njit
def _segment_distance2(px, py, x0, y0, x1, y1):
    """Squared distance from (px, py) to the segment (x0, y0)-(x1, y1), as
    geometry.point_segment_distance computes it (t = the clipped projection; its division is
    skipped where the clip decides)."""
    dx = x1 - x0
    dy = y1 - y0
    length2 = dx * dx + dy * dy
    tn = (px - x0) * dx + (py - y0) * dy
    if tn <= 0.0 or length2 <= 0.0:
        t = 0.0
    elif tn >= length2:
        t = 1.0
    else:
        t = tn / length2
    ex = px - (x0 + t * dx)
    ey = py - (y0 + t * dy)
    return ex * ex + ey * ey


# ------------------------------------------------------------------------------ occupancy grids
@njit
def _grid_point(x, y, g, maps):
    """World point (x, y) m -> grid g's frame in cells (gx, gy), as OccupancyGrid.to_grid_frame."""
    x0 = maps.frame[g, 0]
    y0 = maps.frame[g, 1]
    c = maps.frame[g, 2]
    s = maps.frame[g, 3]
    res = maps.frame[g, 4]
    dx = x - x0
    dy = y - y0
    return (c * dx + s * dy) / res, (-s * dx + c * dy) / res


@njit
def grid_clearance_at(x, y, g, maps):
    """Grid g's clearance (m) at the cell of world point (x, y) (as OccupancyGrid.lookup of
    worlds.clearance_grid): off the grid 0 where off-grid space blocks, else inf."""
    gx, gy = _grid_point(x, y, g, maps)
    ix = math.floor(gx)
    iy = math.floor(gy)
    if ix < 0 or iy < 0 or ix >= maps.size[g, 1] or iy >= maps.size[g, 0]:
        return 0.0 if maps.outside_blocks[g] else np.inf
    return maps.clearance[g, int(iy), int(ix)]


@njit
def _grid_cast(x, y, beam_x, beam_y, ranges, g, maps, z0, slopes, flat):
    """Lower ``ranges`` (B,) to the hits of a DDA walk (Amanatides & Woo) of each beam through grid
    g's cells from (x, y), as worlds.cast_grid computes them: the distance at which a beam enters
    its first blocked cell (0 from inside one); a beam stops walking at its current range.

    Free space is skipped by the clearance field: no blocked cell is nearer to a point of a cell
    than its clearance less :data:`SKIP_SLACK` cells (the field is a cell centre's distance to the
    nearest blocked cell centre less half a cell: off by at most half a diagonal at either end),
    so a beam jumps that far and walks on from the cell it lands in, meeting the same first
    blocked cell (its entry found from the landing point: equal to rounding)."""
    h = maps.size[g, 0]
    w = maps.size[g, 1]
    c = maps.frame[g, 2]
    s = maps.frame[g, 3]
    res = maps.frame[g, 4]
    inv_res = 1.0 / res
    blocked = maps.blocked[g]
    clear = maps.clearance[g]
    outside_blocks = maps.outside_blocks[g]
    gx, gy = _grid_point(x, y, g, maps)
    ix0 = int(math.floor(gx))
    iy0 = int(math.floor(gy))
    if blocked[min(max(iy0 + 1, 0), h + 1), min(max(ix0 + 1, 0), w + 1)]:
        if flat or _visible(0.0, GRID_HEIGHT, z0, slopes):
            for r in range(ranges.shape[0]):
                ranges[r] = 0.0
        return
    t_end = MAX_RANGE * inv_res
    for r in range(ranges.shape[0]):
        ux = c * beam_x[r] + s * beam_y[r]  # the beam in the grid's frame
        uy = -s * beam_x[r] + c * beam_y[r]
        ix = ix0
        iy = iy0
        sx = 1 if ux > 0.0 else -1
        sy = 1 if uy > 0.0 else -1
        dtx = 1.0 / abs(ux) if ux != 0.0 else np.inf
        dty = 1.0 / abs(uy) if uy != 0.0 else np.inf
        tx = ((ix + 1 - gx) if ux > 0.0 else (gx - ix)) * dtx if ux != 0.0 else np.inf
        ty = ((iy + 1 - gy) if uy > 0.0 else (gy - iy)) * dty if uy != 0.0 else np.inf
        t_cut = ranges[r] * inv_res  # nothing farther than the current range can lower it
        t = 0.0
        while True:
            if ix >= 0 and iy >= 0 and ix < w and iy < h:
                skip = clear[iy, ix] * inv_res - SKIP_SLACK
                if skip > SKIP_MIN:  # jump through free space, then walk on from the landing cell
                    t += skip
                    if not t < t_end or t > t_cut:
                        break
                    qx = gx + t * ux
                    qy = gy + t * uy
                    ix = int(math.floor(qx))
                    iy = int(math.floor(qy))
                    tx = t + ((ix + 1 - qx) if ux > 0.0 else (qx - ix)) * dtx if ux != 0.0 else np.inf
                    ty = t + ((iy + 1 - qy) if uy > 0.0 else (qy - iy)) * dty if uy != 0.0 else np.inf
                    continue
            if tx <= ty:
                t = tx
                ix += sx
                tx += dtx
            else:
                t = ty
                iy += sy
                ty += dty
            if not t < t_end or t > t_cut:
                break
            if blocked[min(max(iy + 1, 0), h + 1), min(max(ix + 1, 0), w + 1)]:
                d = t * res
                if d < ranges[r] and (flat or _visible(d, GRID_HEIGHT, z0, slopes)):
                    ranges[r] = d
                break
            if not outside_blocks and ((ix < 0 and sx < 0) or (ix >= w and sx > 0) or (iy < 0 and sy < 0)
                                       or (iy >= h and sy > 0)):
                break  # off the grid and heading away from it


# ------------------------------------------------------------------------------ step and sense
@njit
def sense_step(envs, move, commands, max_steps, robots, obstacles, maps, lidar, out):
    """Step or only sense the envs ``envs`` (K,) int64, in place.

    A step (``move``) clips ``commands`` (N, 2) [v m/s, w rad/s] to [0, V_MAX] x [-W_MAX, W_MAX]
    and moves each robot along the exact unicycle arc over DT (as core.unicycle; :class:`Robots`
    pose, last_cmd and steps change), then senses and checks the episode ends (goal: delta <
    ETA_DELTA; collision: l_min < ETA_L or the ROBOT_RADIUS body overlapping an obstacle or its
    centre inside a closed outline; truncation: steps >= ``max_steps``). Sensing casts the beams
    of ``lidar`` against ``obstacles`` and the env's grid of ``maps`` (:class:`GridMaps`; the body
    overlaps a grid where its clearance at the centre is under ROBOT_RADIUS), adds range noise (the
    env's scan_count advances) and writes :class:`StepOutputs` scan (N, B) m, obs (N, 24) float32
    [bags, delta, theta, v, w], l_min (N,) m, and on a step the flags at_goal, collision, truncated
    (N,) bool."""
    # the fields read in the loops, once (a field read in a loop may cost a reference count)
    pose, last_cmd, steps = robots.pose, robots.last_cmd, robots.steps
    segments, segment_height = obstacles.segments, obstacles.segment_height
    outline, orientation, n_outlines = obstacles.outline, obstacles.orientation, obstacles.n_outlines
    circles, circle_height = obstacles.circles, obstacles.circle_height
    z0, slopes, beam_cos, beam_sin = lidar.mount_height, lidar.slopes, lidar.beam_cos, lidar.beam_sin
    noise_std, noise_table = lidar.noise_std, lidar.noise_table
    scan, obs = out.scan, out.obs
    n_beams = beam_cos.shape[0]
    n_segments = segments.shape[1]
    n_circles = circles.shape[1]
    flat = slopes.shape[0] == 1 and slopes[0] == 0.0  # 2-D: visibility does not depend on d
    seen_flat = z0 >= 0.0  # z = z0 in 2-D mode; visible when 0 <= z0 <= height
    grid_seen = not flat or (seen_flat and z0 <= GRID_HEIGHT)
    beam_x = np.empty(n_beams)  # beam directions in the world frame
    beam_y = np.empty(n_beams)
    inside = np.zeros(max(n_outlines, 1), dtype=np.int64)
    for j in range(envs.shape[0]):
        env = envs[j]
        x = pose[env, 0]
        y = pose[env, 1]
        yaw = pose[env, 2]
        if move:  # clip the command, drive along the arc
            v = commands[env, 0]
            v = 0.0 if v < 0.0 else (V_MAX if v > V_MAX else v)
            w = commands[env, 1]
            w = -W_MAX if w < -W_MAX else (W_MAX if w > W_MAX else w)
            half_turn = 0.5 * w * DT
            sinc_arg = PI * (half_turn / PI)  # np.sinc(half_turn / pi) = sin(sinc_arg) / sinc_arg
            if sinc_arg == 0.0:
                sinc_arg = 2.220446049250313e-16
            chord = v * DT * (math.sin(sinc_arg) / sinc_arg)
            mid = yaw + half_turn
            x = x + chord * math.cos(mid)
            y = y + chord * math.sin(mid)
            yaw = _wrap(yaw + w * DT)
            pose[env, 0] = x
            pose[env, 1] = y
            pose[env, 2] = yaw
            last_cmd[env, 0] = v
            last_cmd[env, 1] = w
            steps[env] += 1
        cos_yaw = math.cos(yaw)
        sin_yaw = math.sin(yaw)
        ranges = scan[env]
        for r in range(n_beams):
            beam_x[r] = cos_yaw * beam_cos[r] - sin_yaw * beam_sin[r]
            beam_y[r] = sin_yaw * beam_cos[r] + cos_yaw * beam_sin[r]
            ranges[r] = MAX_RANGE
        if flat or move:  # which closed outlines contain the robot (even-odd rule, as geometry.inside_shapes)
            for k in range(n_outlines):
                inside[k] = 0
            for s in range(n_segments):
                k = outline[s]
                if k >= 0:
                    y0 = segments[env, s, 1]
                    y1 = segments[env, s, 3]
                    if (y0 > y) != (y1 > y):
                        x0 = segments[env, s, 0]
                        x_cross = x0 + (y - y0) * (segments[env, s, 2] - x0) / (y1 - y0)
                        if x < x_cross:
                            inside[k] ^= 1
        # segments
        nearest2 = np.inf  # squared distance to the nearest segment (on a step)
        for s in range(n_segments):
            x0 = segments[env, s, 0]
            y0 = segments[env, s, 1]
            x1 = segments[env, s, 2]
            y1 = segments[env, s, 3]
            sx = x1 - x0
            sy = y1 - y0
            if move:  # body overlap: point-segment distance, as geometry.point_segment_distance
                dist2 = _segment_distance2(x, y, x0, y0, x1, y1)
                if dist2 < nearest2:
                    nearest2 = dist2
            height = segment_height[env, s]
            if flat and not (seen_flat and z0 <= height):
                continue
            qx = x0 - x
            qy = y0 - y
            cross = qx * sy - qy * sx  # a beam's distance is cross / den
            if flat:
                o = orientation[s]
                if o != 0 and inside[outline[s]] == 0 and o * cross > 0.0:
                    continue  # back face of a closed outline the robot is outside of
            ax = qx * cos_yaw + qy * sin_yaw  # end points in the heading frame (forward, left)
            ay = qy * cos_yaw - qx * sin_yaw
            bx = (x1 - x) * cos_yaw + (y1 - y) * sin_yaw
            by = (y1 - y) * cos_yaw - (x1 - x) * sin_yaw
            if ax < 0.0 and bx < 0.0:
                continue  # wholly behind: no beam (all point forward) reaches it
            if ax > 0.0 and bx > 0.0:
                pa = _fatan(ay / ax)
                pb = _fatan(by / bx)
                lo = pa if pa < pb else pb
                hi = pb if pa < pb else pa
            else:
                cab = ax * by - ay * bx
                if cab * cab <= 1e-18 * (ax * ax + ay * ay) * (bx * bx + by * by):
                    lo = -HALF_PI  # nearly in line with the robot: test every beam
                    hi = HALF_PI
                elif ax > 0.0:  # a in front, b behind: the span runs from a to the side it turns to
                    pa = _fatan(ay / ax)
                    lo, hi = (pa, HALF_PI) if cab > 0.0 else (-HALF_PI, pa)
                elif bx > 0.0:
                    pb = _fatan(by / bx)
                    lo, hi = (-HALF_PI, pb) if cab > 0.0 else (pb, HALF_PI)
                else:
                    lo = -HALF_PI
                    hi = HALF_PI
            i0, i1 = _beam_range(lo, hi, n_beams)
            for r in range(i0, i1 + 1):
                den = beam_x[r] * sy - beam_y[r] * sx
                if abs(den) <= 1e-12:
                    continue
                # the reference's d = cross / den >= 0 and t = tn / den in [-T_SLACK, T_HI], deciding
                # by signs where that is exact and dividing only where t may lie outside [0, 1]
                tn = qx * beam_y[r] - qy * beam_x[r]
                if den > 0.0:
                    if cross < 0.0 or (tn < 0.0 and tn / den < -T_SLACK) or (tn > den and tn / den > T_HI):
                        continue
                elif cross > 0.0 or (tn > 0.0 and tn / den < -T_SLACK) or (tn < den and tn / den > T_HI):
                    continue
                d = cross / den
                if d < ranges[r] and (flat or _visible(d, height, z0, slopes)):
                    ranges[r] = d
        overlap = nearest2 < BODY2
        if move:  # a centre inside a closed outline overlaps it, however far the outline is
            for k in range(n_outlines):
                if inside[k]:
                    overlap = True
        # circles
        for c in range(n_circles):
            fx = circles[env, c, 0] - x
            fy = circles[env, c, 1] - y
            rad = circles[env, c, 2]
            if move and math.hypot(fx, fy) - rad < ROBOT_RADIUS:
                overlap = True
            height = circle_height[env, c]
            if flat and not (seen_flat and z0 <= height):
                continue
            cc = fx * fx + fy * fy - rad * rad  # > 0: the robot is outside the circle
            if cc <= 0.0:
                lo = -HALF_PI
                hi = HALF_PI
            else:
                fwd = fx * cos_yaw + fy * sin_yaw
                if fwd < -rad:
                    continue
                lat = fy * cos_yaw - fx * sin_yaw
                half_span = math.asin(min(1.0, rad / math.sqrt(fx * fx + fy * fy)))
                phi = math.atan2(lat, fwd)
                lo = phi - half_span
                hi = phi + half_span
            for shift in (-TWO_PI, 0.0, TWO_PI):
                if hi + shift < -HALF_PI - STEP or lo + shift > HALF_PI + STEP:
                    continue
                i0, i1 = _beam_range(lo + shift, hi + shift, n_beams)
                for r in range(i0, i1 + 1):
                    if cc <= 0.0:
                        d = 0.0
                    else:
                        b = beam_x[r] * fx + beam_y[r] * fy
                        disc = b * b - cc
                        if disc < 0.0:
                            continue
                        d = b - math.sqrt(disc)
                        if d < 0.0:
                            continue
                    if d < ranges[r] and (flat or _visible(d, height, z0, slopes)):
                        ranges[r] = d
        # the env's occupancy grid (if any): a DDA walk per beam, and the body against its clearance
        g = maps.env_grid[env]
        if g >= 0:
            if grid_seen:
                _grid_cast(x, y, beam_x, beam_y, ranges, g, maps, z0, slopes, flat)
            if move and grid_clearance_at(x, y, g, maps) < ROBOT_RADIUS:
                overlap = True
        # range noise: the standard normals of scan scan_count of the env's stream (as noise.gaussian)
        if noise_std > 0.0:
            key = robots.noise_key[env] + np.uint64(robots.scan_count[env]) * np.uint64(n_beams) * _GOLDEN
            for r in range(n_beams):
                if ranges[r] < MAX_RANGE:
                    h = _splitmix(key + np.uint64(r) * _GOLDEN)
                    val = ranges[r] + noise_std * noise_table[h >> _SHIFT]
                    ranges[r] = 0.0 if val < 0.0 else (MAX_RANGE if val > MAX_RANGE else val)
        robots.scan_count[env] += 1
        # observation: N_BAGS bags of BAG beams (the min of each), delta, theta, v, w
        l_min = np.inf
        for bag in range(N_BAGS):
            m = ranges[BAG * bag]
            for i in range(1, BAG):
                if ranges[BAG * bag + i] < m:
                    m = ranges[BAG * bag + i]
            obs[env, bag] = m
            if m < l_min:
                l_min = m
        dx = robots.goal[env, 0] - x
        dy = robots.goal[env, 1] - y
        obs[env, N_BAGS] = math.hypot(dx, dy)
        obs[env, N_BAGS + 1] = _wrap(math.atan2(dy, dx) - yaw)
        obs[env, N_BAGS + 2] = last_cmd[env, 0]
        obs[env, N_BAGS + 3] = last_cmd[env, 1]
        out.l_min[env] = l_min
        if move:
            at_goal = obs[env, N_BAGS] < ETA_DELTA32
            collision = (l_min < ETA_L or overlap) and not at_goal
            out.at_goal[env] = at_goal
            out.collision[env] = collision
            out.truncated[env] = steps[env] >= max_steps and not at_goal and not collision


# ------------------------------------------------------------------------------ clearance
@njit
def point_clearance(x, y, static, parity):
    """Distance from (x, y) m to the nearest surface of the :class:`StaticMap` ``static``, 0 inside
    an obstacle (as :func:`expertnav.core.geometry.clearance`). ``parity``: scratch of
    n_outlines int64."""
    segments, outline, n_outlines, circles = static.segments, static.outline, static.n_outlines, static.circles
    d2 = np.inf
    for k in range(n_outlines):
        parity[k] = 0
    for s in range(segments.shape[0]):
        x0 = segments[s, 0]
        y0 = segments[s, 1]
        x1 = segments[s, 2]
        y1 = segments[s, 3]
        dist2 = _segment_distance2(x, y, x0, y0, x1, y1)
        if dist2 < d2:
            d2 = dist2
        k = outline[s]
        if k >= 0 and (y0 > y) != (y1 > y):
            if x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                parity[k] ^= 1
    d = math.sqrt(d2)
    for k in range(n_outlines):
        if parity[k]:
            d = 0.0
    for c in range(circles.shape[0]):
        dc = math.hypot(x - circles[c, 0], y - circles[c, 1]) - circles[c, 2]
        dc = dc if dc > 0.0 else 0.0
        if dc < d:
            d = dc
    return d


@njit
def clearance_many(points, static):
    """(P,) :func:`point_clearance` of points (P, 2) m."""
    out = np.empty(points.shape[0])
    parity = np.zeros(max(static.n_outlines, 1), dtype=np.int64)
    for i in range(points.shape[0]):
        out[i] = point_clearance(points[i, 0], points[i, 1], static, parity)
    return out


def static_clearance_grid(static, x0, y0, nx, ny, cell):
    """(ny, nx) clearance from the :class:`StaticMap` ``static`` at the centres of the cells
    [x0 + i cell, x0 + (i + 1) cell] x [y0 + j cell, ...]."""
    xs = x0 + (np.arange(nx) + 0.5) * cell
    ys = y0 + (np.arange(ny) + 0.5) * cell
    pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return clearance_many(pts, static).reshape(ny, nx)


@njit
def _static_ok(x, y, clear, env, static, grid, maps, parity):
    """clearance((x, y), static) >= clear, from the :class:`ClearanceGrid` where it decides (the
    clearance is 1-Lipschitz and a point is within ``margin`` of its cell centre), exactly otherwise;
    and, in an env with an occupancy grid of ``maps``, the grid's clearance at the point's cell >= clear."""
    g = maps.env_grid[env]
    if g >= 0 and grid_clearance_at(x, y, g, maps) < clear:
        return False
    ix = int(math.floor((x - grid.x0) / grid.cell))
    iy = int(math.floor((y - grid.y0) / grid.cell))
    values = grid.values
    if ix >= 0 and iy >= 0 and ix < values.shape[1] and iy < values.shape[0]:
        centre = values[iy, ix]
        if centre - grid.margin >= clear:
            return True
        if centre + grid.margin < clear:
            return False
    return point_clearance(x, y, static, parity) >= clear


@njit
def _movers_ok(x, y, clear, env, n_placed, movers, mover_pose, segments):
    """clearance((x, y), the first n_placed movers of env) >= clear (> 0): the :class:`MoverBounds`
    discs where they decide, the exact distance to a box's outline (segments[env, first:first + 4])
    otherwise."""
    for i in range(n_placed):
        dx = x - mover_pose[env, i, 0]
        dy = y - mover_pose[env, i, 1]
        if movers.is_box[i]:
            dc = math.sqrt(dx * dx + dy * dy)
            if dc - movers.cover_radius[i] >= clear:
                continue
            if dc - movers.in_radius[i] < clear:  # the distance to a box is at most dc - its inradius (or 0 inside)
                return False
            first = movers.first[i]
            d2 = np.inf
            parity = 0
            for s in range(first, first + 4):
                x0 = segments[env, s, 0]
                y0 = segments[env, s, 1]
                x1 = segments[env, s, 2]
                y1 = segments[env, s, 3]
                dist2 = _segment_distance2(x, y, x0, y0, x1, y1)
                if dist2 < d2:
                    d2 = dist2
                if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                    parity ^= 1
            if parity or math.sqrt(d2) < clear:
                return False
        else:
            dc = math.hypot(x - mover_pose[env, i, 0], y - mover_pose[env, i, 1]) - movers.cover_radius[i]
            if (dc if dc > 0.0 else 0.0) < clear:
                return False
    return True


@njit
def _free_ok(x, y, clear, env, n_check, static, grid, maps, movers, mover_pose, segments, parity):
    """Whether (x, y) has ``clear`` m of clearance (a start or goal's) from the static obstacles and
    the first n_check movers of env."""
    return clear <= 0.0 or (
        _static_ok(x, y, clear, env, static, grid, maps, parity)
        and _movers_ok(x, y, clear, env, n_check, movers, mover_pose, segments))


# ------------------------------------------------------------------------------ spawn
# A reset draws from one buffer of uniforms u (n_u of them usable) through a cursor p: a helper
# takes p and returns it past the numbers it used, or -1 when the buffer ran out (NEED_MORE).
# The helpers a candidate point calls take only the arrays they read (Numba counts references to
# every array an argument holds, on each call).

@njit
def _in_regions(x, y, regions):
    """Whether (x, y) lies in one of ``regions`` (R, 4) [xmin, ymin, xmax, ymax] (edges included)."""
    for k in range(regions.shape[0]):
        if x >= regions[k, 0] and x <= regions[k, 2] and y >= regions[k, 1] and y <= regions[k, 3]:
            return True
    return False


@njit
def _region_point(u, p, n_u, regions, cdf):
    """A uniform random point of one of ``regions`` (picked by their area ``cdf`` when there are
    several) from ``u[p:]``: ``(x, y, p after the numbers used)``, or ``p = -1`` when fewer than
    the numbers needed are left."""
    n_regions = regions.shape[0]
    if p + (3 if n_regions > 1 else 2) > n_u:
        return 0.0, 0.0, -1
    k = 0
    if n_regions > 1:
        k = min(int(np.searchsorted(cdf, u[p], side="right")), n_regions - 1)
        p += 1
    x = regions[k, 0] + (regions[k, 2] - regions[k, 0]) * u[p]
    y = regions[k, 1] + (regions[k, 3] - regions[k, 1]) * u[p + 1]
    return x, y, p + 2


@njit
def _point_around(ax, ay, u, p, n_u, regions, d_min, d_max):
    """A candidate point d_min-d_max m from (ax, ay), at a distance and bearing uniform from
    ``u[p], u[p + 1]``: ``(in_range, x, y, p)``, in_range when it lies in the regions and at that
    distance (its clearance is the caller's to check)."""
    if p + 2 > n_u:
        return False, 0.0, 0.0, -1
    r = d_min + (d_max - d_min) * u[p]
    bearing = -PI + TWO_PI * u[p + 1]
    p += 2
    qx = ax + r * math.cos(bearing)
    qy = ay + r * math.sin(bearing)
    if not _in_regions(qx, qy, regions):
        return False, qx, qy, p
    dist = math.hypot(qx - ax, qy - ay)
    if dist < d_min or dist > d_max:
        return False, qx, qy, p
    return True, qx, qy, p


@njit
def _near_fixed(x, y, dist, ends, j):
    """Whether (x, y) lies within ``dist`` of env j's fixed start or fixed goal (if any)."""
    if ends.fixed_start and math.hypot(x - ends.start[j, 0], y - ends.start[j, 1]) < dist:
        return True
    return ends.fixed_goal and math.hypot(x - ends.goal[j, 0], y - ends.goal[j, 1]) < dist


@njit
def _place_movers(j, env, u, n_u, world, ends, obstacles, maps, mover_pose, parity):
    """Place env's movers (env = envs[j]) from ``u[0:]`` into mover_pose[env] and its
    ``obstacles`` (a box's outline as Obstacle.polygon() gives it): ``(status, p)``. A mover keeps
    cover_radius + world.clearance from a fixed start or goal (decided before its yaw is drawn)."""
    regions = world.regions
    cdf = world.cdf
    static = world.static
    grid = world.grid
    is_box = world.movers.is_box
    cover_radius = world.movers.cover_radius
    first = world.movers.first
    placement = world.placement
    static_clearance = placement.static_clearance
    spacing = placement.spacing
    any_fixed = ends.fixed_start or ends.fixed_goal
    segments = obstacles.segments
    p = 0
    for i in range(is_box.shape[0]):
        got = False
        for _ in range(MOVER_TRIES):
            x, y, p = _region_point(u, p, n_u, regions, cdf)
            if p < 0:
                return NEED_MORE, p
            if not _static_ok(x, y, static_clearance[i], env, static, grid, maps, parity):
                continue
            ok = True
            for q in range(i):
                if math.hypot(x - mover_pose[env, q, 0], y - mover_pose[env, q, 1]) < spacing[i]:
                    ok = False
                    break
            if ok and any_fixed and _near_fixed(x, y, cover_radius[i] + world.clearance, ends, j):
                ok = False
            if ok:
                got = True
                break
        if not got:
            return MOVER_FAILED, p
        if p + 1 > n_u:
            return NEED_MORE, p
        yaw = -PI + TWO_PI * u[p]
        p += 1
        mover_pose[env, i, 0] = x
        mover_pose[env, i, 1] = y
        mover_pose[env, i, 2] = yaw
        k = first[i]
        if is_box[i]:  # the outline of Obstacle.polygon() for a box, same arithmetic
            c = math.cos(yaw)
            s = math.sin(yaw)
            hx = placement.half_x[i]
            hy = placement.half_y[i]
            xs = (x + c * -hx - s * -hy, x + c * hx - s * -hy, x + c * hx - s * hy, x + c * -hx - s * hy)
            ys = (y + s * -hx + c * -hy, y + s * hx + c * -hy, y + s * hx + c * hy, y + s * -hx + c * hy)
            for q in range(4):
                segments[env, k + q, 0] = xs[q]
                segments[env, k + q, 1] = ys[q]
                segments[env, k + q, 2] = xs[(q + 1) % 4]
                segments[env, k + q, 3] = ys[(q + 1) % 4]
                obstacles.segment_height[env, k + q] = placement.height[i]
        else:
            obstacles.circles[env, k, 0] = x
            obstacles.circles[env, k, 1] = y
            obstacles.circles[env, k, 2] = cover_radius[i]
            obstacles.circle_height[env, k] = placement.height[i]
    return OK, p


@njit
def _world_free(x, y, env, n_check, world, maps, mover_pose, segments, parity):
    """:func:`_free_ok` of (x, y) in env ``env`` against the world's regions' clearance, its static
    obstacles, its grid and its first ``n_check`` movers."""
    return _free_ok(x, y, world.clearance, env, n_check, world.static, world.grid, maps, world.movers, mover_pose,
                    segments, parity)


@njit
def _put_start(j, x, y, u, p, n_u, out):
    """out.start[j] = (x, y, a uniform yaw from u[p]): the status (NEED_MORE when u has run out)."""
    if p + 1 > n_u:
        return NEED_MORE
    out.start[j, 0] = x
    out.start[j, 1] = y
    out.start[j, 2] = -PI + TWO_PI * u[p]
    return OK


@njit
def _sample_pair(j, env, u, p, n_u, n_check, world, ends, maps, mover_pose, segments, out, parity):
    """A start pose and a goal d_min-d_max m from it, from ``u[p:]``, into out.start[j],
    out.goal[j]: the status."""
    for _ in range(SG_ROUNDS):
        found = False
        for _ in range(START_TRIES):
            sx, sy, p = _region_point(u, p, n_u, world.regions, world.cdf)
            if p < 0:
                return NEED_MORE
            if _world_free(sx, sy, env, n_check, world, maps, mover_pose, segments, parity):
                found = True
                break
        if not found:
            return START_GOAL_FAILED
        for _ in range(GOAL_TRIES):
            ok, gx, gy, p = _point_around(sx, sy, u, p, n_u, world.regions, ends.d_min, ends.d_max)
            if p < 0:
                return NEED_MORE
            if ok and _world_free(gx, gy, env, n_check, world, maps, mover_pose, segments, parity):
                status = _put_start(j, sx, sy, u, p, n_u, out)
                if status == OK:
                    out.goal[j, 0] = gx
                    out.goal[j, 1] = gy
                return status
    return START_GOAL_FAILED


@njit
def _sample_free_end(j, env, u, p, n_u, n_check, start_free, ax, ay, world, ends, maps, mover_pose, segments,
                     out, parity):
    """The free end for the fixed one at (ax, ay), from ``u[p:]``: a point d_min-d_max m from it
    (uniform distance and bearing) in the regions with clearance; a start (``start_free``, into
    out.start[j], with a uniform yaw) or a goal (into out.goal[j]). Returns the status."""
    for _ in range(SG_ROUNDS * GOAL_TRIES):
        ok, qx, qy, p = _point_around(ax, ay, u, p, n_u, world.regions, ends.d_min, ends.d_max)
        if p < 0:
            return NEED_MORE
        if not (ok and _world_free(qx, qy, env, n_check, world, maps, mover_pose, segments, parity)):
            continue
        if start_free:
            return _put_start(j, qx, qy, u, p, n_u, out)
        out.goal[j, 0] = qx
        out.goal[j, 1] = qy
        return OK
    return START_GOAL_FAILED


@njit
def _env_spawn(j, env, u, n_u, place_movers, sample_ends, placed, world, ends, obstacles, maps, mover_pose, out,
               parity):
    """:func:`spawn` of one env (env = envs[j]) from its uniforms ``u[:n_u]``: the status."""
    p = 0
    if place_movers:
        status, p = _place_movers(j, env, u, n_u, world, ends, obstacles, maps, mover_pose, parity)
        if status != OK:
            return status
    if not sample_ends:
        return OK
    n_check = world.movers.is_box.shape[0] if placed else 0  # movers never placed are not there
    segments = obstacles.segments
    if ends.fixed_start or ends.fixed_goal:  # one end fixed (both fixed: nothing to sample)
        ax = ends.start[j, 0] if ends.fixed_start else ends.goal[j, 0]
        ay = ends.start[j, 1] if ends.fixed_start else ends.goal[j, 1]
        return _sample_free_end(j, env, u, p, n_u, n_check, not ends.fixed_start, ax, ay, world, ends, maps,
                                mover_pose, segments, out, parity)
    return _sample_pair(j, env, u, p, n_u, n_check, world, ends, maps, mover_pose, segments, out, parity)


@njit_inline
def spawn(envs, uniforms, n_uniforms, place_movers, sample_ends, placed, world, ends, obstacles, maps, mover_pose,
          out):
    """Reset env envs[j] (K,) from its uniforms uniforms[j, :n_uniforms[j]] (K, U) in [0, 1).

    With ``place_movers`` its movers are placed (:class:`SpawnWorld` movers and placement):
    mover_pose[env] (N, M, 3) [x, y, yaw] and their outlines and circles in ``obstacles``
    (:class:`Obstacles`), clear of the env's occupancy grid in ``maps`` (:class:`GridMaps`) as of the
    static obstacles. With ``sample_ends`` a start pose and goal (:class:`StartGoal`: one end
    fixed, only the other) are drawn into :class:`Spawned` out.start[j], out.goal[j]. ``placed``
    (K,) bool: whether the env's movers are there (placed now or before) for the start/goal
    clearance. out.status[j] is OK, NEED_MORE (the uniforms ran out: retry with more),
    MOVER_FAILED or START_GOAL_FAILED."""
    parity = np.zeros(max(world.static.n_outlines, 1), dtype=np.int64)
    for j in range(envs.shape[0]):
        out.status[j] = _env_spawn(j, envs[j], uniforms[j], n_uniforms[j], place_movers, sample_ends, placed[j],
                                   world, ends, obstacles, maps, mover_pose, out, parity)


# ------------------------------------------------------------------------------ entry points
# Numba types every argument of a call from Python: an array in about 0.1 us, a named tuple in
# about 0.7 us more (it reads the class and field names each time), and a tuple built in Python
# costs some 0.4 us; a single-env step takes about 17 us in all. So BatchSim calls the kernels
# through entries, which take the named tuples' fields as positional arguments (in the
# tuples' order: tests check the names) and build the tuples inside, where that costs nothing.
# spawn is compiled into its entry (njit_inline); sense_step is called from its entry, which
# costs about 0.4 us a step, as compiling it in would cost about 1.5 s more (Numba's inliner).

def flat_fields(t) -> tuple:
    """The fields of a named tuple in order, those of a nested one spliced in (``*flat_fields(world)``)."""
    return tuple(x for f in t for x in (flat_fields(f) if isinstance(f, tuple) else (f,)))


@njit
def sense_step_entry(envs, move, commands, max_steps,
                     pose, goal, last_cmd, steps, noise_key, scan_count,
                     segments, segment_height, outline, orientation, n_outlines, circles, circle_height,
                     map_env_grid, map_blocked, map_clearance, map_size, map_frame, map_outside_blocks,
                     mount_height, slopes, beam_cos, beam_sin, noise_std, noise_table,
                     scan, obs, l_min, at_goal, collision, truncated):
    """:func:`sense_step` (envs, move, commands, max_steps, ``*robots, *obstacles, *maps, *lidar, *out``)."""
    sense_step(envs, move, commands, max_steps,
               Robots(pose, goal, last_cmd, steps, noise_key, scan_count),
               Obstacles(segments, segment_height, outline, orientation, n_outlines, circles, circle_height),
               GridMaps(map_env_grid, map_blocked, map_clearance, map_size, map_frame, map_outside_blocks),
               Lidar(mount_height, slopes, beam_cos, beam_sin, noise_std, noise_table),
               StepOutputs(scan, obs, l_min, at_goal, collision, truncated))


@njit
def spawn_entry(envs, uniforms, n_uniforms, place_movers, sample_ends, placed,
                regions, cdf, clearance,
                static_segments, static_outline, static_n_outlines, static_circles,
                grid_values, grid_x0, grid_y0, grid_cell, grid_margin,
                is_box, cover_radius, in_radius, first,
                half_x, half_y, height, static_clearance, spacing,
                fixed_start, fixed_goal, start, goal, d_min, d_max,
                segments, segment_height, outline, orientation, n_outlines, circles, circle_height,
                map_env_grid, map_blocked, map_clearance, map_size, map_frame, map_outside_blocks,
                mover_pose, spawned_start, spawned_goal, status):
    """:func:`spawn` (envs, uniforms, n_uniforms, place_movers, sample_ends, placed,
    ``*flat_fields(world), *ends, *obstacles, *maps, mover_pose, *out``)."""
    world = SpawnWorld(regions, cdf, clearance,
                       StaticMap(static_segments, static_outline, static_n_outlines, static_circles),
                       ClearanceGrid(grid_values, grid_x0, grid_y0, grid_cell, grid_margin),
                       MoverBounds(is_box, cover_radius, in_radius, first),
                       MoverPlacement(half_x, half_y, height, static_clearance, spacing))
    spawn(envs, uniforms, n_uniforms, place_movers, sample_ends, placed, world,
          StartGoal(fixed_start, fixed_goal, start, goal, d_min, d_max),
          Obstacles(segments, segment_height, outline, orientation, n_outlines, circles, circle_height),
          GridMaps(map_env_grid, map_blocked, map_clearance, map_size, map_frame, map_outside_blocks),
          mover_pose, Spawned(spawned_start, spawned_goal, status))
