"""Compiled (Numba, serial, one thread) kernels of the simulator's 'numba' backend and its resets.

The step kernel takes its arrays grouped in named tuples (Numba compiles a named tuple of
arrays into one argument, and ``obstacles.segments`` reads as what it is); the arrays are
``BatchSim``'s, which the kernel writes in place. ``BatchSim`` calls it through
:func:`sense_step_entry`, which takes the tuples' fields one by one (faster to call from Python):

- :class:`Obstacles`: every env's obstacles as its lidar sees them (the static map's primitives
  followed by the placed movers'), with the closed outlines their segments belong to;
- :class:`Robots`: the robots' state (pose, goal, last command, step and scan counters);
- :class:`Lidar`: the sensor model (mount height, channel slopes, beam directions, range noise);
- :class:`StepOutputs`: what a step or a sensing pass writes (scan, observation, l_min, flags).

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
from expertnav.core.sim.lidar import BEAM_ANGLES, BEAM_STEP, T_HI, T_SLACK
from expertnav.core.sim.noise import TABLE_SHIFT

try:
    import numba

    njit = numba.njit(cache=True, error_model="numpy")
except ImportError:  # pragma: no cover
    numba = None

    def njit(f):
        return f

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


# ------------------------------------------------------------------------------ step and sense
@njit
def sense_step(envs, move, commands, max_steps, robots, obstacles, lidar, out):
    """Step or only sense the envs ``envs`` (K,) int64, in place.

    A step (``move``) clips ``commands`` (N, 2) [v m/s, w rad/s] to [0, V_MAX] x [-W_MAX, W_MAX]
    and moves each robot along the exact unicycle arc over DT (as core.unicycle; :class:`Robots`
    pose, last_cmd and steps change), then senses and checks the episode ends (goal: delta <
    ETA_DELTA; collision: l_min < ETA_L or the ROBOT_RADIUS body overlapping an obstacle or its
    centre inside a closed outline; truncation: steps >= ``max_steps``). Sensing casts the beams
    of ``lidar`` against ``obstacles``, adds range noise (the env's scan_count advances) and writes
    :class:`StepOutputs` scan (N, B) m, obs (N, 24) float32 [bags, delta, theta, v, w], l_min (N,) m,
    and on a step the flags at_goal, collision, truncated (N,) bool."""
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
def point_clearance(px, py, segs, shape, n_shapes, circles, parity):
    """Distance from (px, py) to the nearest obstacle surface, 0 inside an obstacle (as
    :func:`expertnav.core.geometry.clearance`). ``parity`` is scratch of n_shapes ints."""
    d2 = np.inf
    for k in range(n_shapes):
        parity[k] = 0
    for s in range(segs.shape[0]):
        x0 = segs[s, 0]
        y0 = segs[s, 1]
        x1 = segs[s, 2]
        y1 = segs[s, 3]
        dd = _segment_distance2(px, py, x0, y0, x1, y1)
        if dd < d2:
            d2 = dd
        k = shape[s]
        if k >= 0 and (y0 > py) != (y1 > py):
            if px < x0 + (py - y0) * (x1 - x0) / (y1 - y0):
                parity[k] ^= 1
    d = math.sqrt(d2)
    for k in range(n_shapes):
        if parity[k]:
            d = 0.0
    for c in range(circles.shape[0]):
        dc = math.hypot(px - circles[c, 0], py - circles[c, 1]) - circles[c, 2]
        dc = dc if dc > 0.0 else 0.0
        if dc < d:
            d = dc
    return d


@njit
def clearance_many(points, segs, shape, n_shapes, circles):
    """(P,) :func:`point_clearance` of points (P, 2)."""
    out = np.empty(points.shape[0])
    parity = np.zeros(max(n_shapes, 1), dtype=np.int64)
    for i in range(points.shape[0]):
        out[i] = point_clearance(points[i, 0], points[i, 1], segs, shape, n_shapes, circles, parity)
    return out


def static_clearance_grid(segs, shape, n_shapes, circles, x0, y0, nx, ny, h):
    """(ny, nx) clearance at the centres of the cells [x0 + i h, x0 + (i + 1) h] x [...]."""
    xs = x0 + (np.arange(nx) + 0.5) * h
    ys = y0 + (np.arange(ny) + 0.5) * h
    pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return clearance_many(pts, segs, shape, n_shapes, circles).reshape(ny, nx)


@njit
def _static_ok(px, py, T, grid, gx0, gy0, gh, margin, segs, shape, n_shapes, circles, parity):
    """clearance(p, static) >= T, from the grid where it decides (the clearance is 1-Lipschitz and a
    point is within ``margin`` of its cell centre), exactly otherwise."""
    ix = int(math.floor((px - gx0) / gh))
    iy = int(math.floor((py - gy0) / gh))
    if ix >= 0 and iy >= 0 and ix < grid.shape[1] and iy < grid.shape[0]:
        c0 = grid[iy, ix]
        if c0 - margin >= T:
            return True
        if c0 + margin < T:
            return False
    return point_clearance(px, py, segs, shape, n_shapes, circles, parity) >= T


@njit
def _movers_ok(px, py, T, e, n_placed, mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs):
    """clearance(p, the first n_placed movers of env e) >= T (T > 0): disc bounds where they decide,
    the exact distance to the box outline otherwise."""
    for i in range(n_placed):
        dx = px - mover_pose[e, i, 0]
        dy = py - mover_pose[e, i, 1]
        if m_box[i]:
            dc = math.sqrt(dx * dx + dy * dy)
            if dc - m_R[i] >= T:
                continue
            if dc - m_rin[i] < T:  # the distance to a box is at most dc - its inradius (or 0 inside)
                return False
            o = m_off[i]
            d2 = np.inf
            par = 0
            for s in range(o, o + 4):
                x0 = segs[e, s, 0]
                y0 = segs[e, s, 1]
                x1 = segs[e, s, 2]
                y1 = segs[e, s, 3]
                dd = _segment_distance2(px, py, x0, y0, x1, y1)
                if dd < d2:
                    d2 = dd
                if (y0 > py) != (y1 > py) and px < x0 + (py - y0) * (x1 - x0) / (y1 - y0):
                    par ^= 1
            if par or math.sqrt(d2) < T:
                return False
        else:
            dc = math.hypot(px - mover_pose[e, i, 0], py - mover_pose[e, i, 1]) - m_rad[i]
            if (dc if dc > 0.0 else 0.0) < T:
                return False
    return True


@njit
def _in_regions(px, py, regions):
    for k in range(regions.shape[0]):
        if px >= regions[k, 0] and px <= regions[k, 2] and py >= regions[k, 1] and py <= regions[k, 3]:
            return True
    return False


@njit
def _region_point(u, p, n_u, regions, cdf):
    """A uniform random point of one of ``regions`` (picked by their area ``cdf`` when there are
    several) from the uniform numbers ``u[p:]``: ``(x, y, p after the numbers used)``, or
    ``p = -1`` when fewer than the numbers needed are left."""
    n_reg = regions.shape[0]
    if p + (3 if n_reg > 1 else 2) > n_u:
        return 0.0, 0.0, -1
    k = 0
    if n_reg > 1:
        k = min(int(np.searchsorted(cdf, u[p], side="right")), n_reg - 1)
        p += 1
    x = regions[k, 0] + (regions[k, 2] - regions[k, 0]) * u[p]
    y = regions[k, 1] + (regions[k, 3] - regions[k, 1]) * u[p + 1]
    return x, y, p + 2


@njit
def _near_fixed(x, y, dist, fix_s, fix_g, fixed_start, fixed_goal, j):
    """Whether (x, y) lies within ``dist`` of env j's fixed start or fixed goal (if any)."""
    if fix_s and math.hypot(x - fixed_start[j, 0], y - fixed_start[j, 1]) < dist:
        return True
    return fix_g and math.hypot(x - fixed_goal[j, 0], y - fixed_goal[j, 1]) < dist


@njit
def _free_ok(x, y, s_clear, e, n_check, grid, gx0, gy0, gh, margin, st_segs, st_shape, st_nshapes, st_circles,
             parity, mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs):
    """The clearance of a start or goal: ``s_clear`` m from the static obstacles and the movers."""
    return s_clear <= 0.0 or (
        _static_ok(x, y, s_clear, grid, gx0, gy0, gh, margin, st_segs, st_shape, st_nshapes, st_circles, parity)
        and _movers_ok(x, y, s_clear, e, n_check, mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs))


@njit
def _place_movers(j, e, u, n_u, regions, cdf, st_segs, st_shape, st_nshapes, st_circles, grid, gx0, gy0, gh,
                  margin, m_box, m_hw, m_hh, m_R, m_height, m_rad, m_off, m_clear, m_avoid, s_clear,
                  fix_s, fix_g, fixed_start, fixed_goal, mover_pose, segs, seg_h, circles, circ_h, parity):
    """Place env e's movers from ``u[0:]``: ``(status, p after the numbers used)``. A mover keeps
    ``m_R + s_clear`` m from a fixed start or goal (decided before its yaw is drawn)."""
    p = 0
    for i in range(m_box.shape[0]):
        got = False
        for _ in range(MOVER_TRIES):
            x, y, p = _region_point(u, p, n_u, regions, cdf)
            if p < 0:
                return NEED_MORE, p
            if not _static_ok(x, y, m_clear[i], grid, gx0, gy0, gh, margin,
                              st_segs, st_shape, st_nshapes, st_circles, parity):
                continue
            ok = True
            for q in range(i):
                if math.hypot(x - mover_pose[e, q, 0], y - mover_pose[e, q, 1]) < m_avoid[i]:
                    ok = False
                    break
            if ok and (fix_s or fix_g) and _near_fixed(x, y, m_R[i] + s_clear, fix_s, fix_g, fixed_start,
                                                       fixed_goal, j):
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
        mover_pose[e, i, 0] = x
        mover_pose[e, i, 1] = y
        mover_pose[e, i, 2] = yaw
        o = m_off[i]
        if m_box[i]:  # the outline of Obstacle.polygon() for a box, same arithmetic
            c = math.cos(yaw)
            s = math.sin(yaw)
            hw = m_hw[i]
            hh = m_hh[i]
            cxs = (x + c * -hw - s * -hh, x + c * hw - s * -hh, x + c * hw - s * hh, x + c * -hw - s * hh)
            cys = (y + s * -hw + c * -hh, y + s * hw + c * -hh, y + s * hw + c * hh, y + s * -hw + c * hh)
            for q in range(4):
                segs[e, o + q, 0] = cxs[q]
                segs[e, o + q, 1] = cys[q]
                segs[e, o + q, 2] = cxs[(q + 1) % 4]
                segs[e, o + q, 3] = cys[(q + 1) % 4]
                seg_h[e, o + q] = m_height[i]
        else:
            circles[e, o, 0] = x
            circles[e, o, 1] = y
            circles[e, o, 2] = m_rad[i]
            circ_h[e, o] = m_height[i]
    return OK, p


@njit
def _point_around(ax, ay, u, p, n_u, regions, dmin, dmax, s_clear, e, n_check, grid, gx0, gy0, gh, margin,
                  st_segs, st_shape, st_nshapes, st_circles, parity, mover_pose, m_box, m_R, m_rin, m_rad, m_off,
                  segs):
    """One candidate point ``dmin``-``dmax`` m from (ax, ay), at a distance and bearing uniform from
    ``u[p], u[p + 1]``: ``(accepted, x, y, p after the numbers used)``, accepted when it lies in
    the regions, at that distance and with clearance; ``p = -1`` when the uniforms ran out."""
    if p + 2 > n_u:
        return False, 0.0, 0.0, -1
    r = dmin + (dmax - dmin) * u[p]
    a = -PI + TWO_PI * u[p + 1]
    p += 2
    qx = ax + r * math.cos(a)
    qy = ay + r * math.sin(a)
    if not _in_regions(qx, qy, regions):
        return False, qx, qy, p
    dist = math.hypot(qx - ax, qy - ay)
    if dist < dmin or dist > dmax:
        return False, qx, qy, p
    ok = _free_ok(qx, qy, s_clear, e, n_check, grid, gx0, gy0, gh, margin, st_segs, st_shape, st_nshapes,
                  st_circles, parity, mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs)
    return ok, qx, qy, p


@njit
def _sample_pair(j, e, u, p, n_u, n_check, regions, cdf, st_segs, st_shape, st_nshapes, st_circles, grid, gx0,
                 gy0, gh, margin, m_box, m_R, m_rin, m_rad, m_off, s_clear, dmin, dmax, mover_pose, segs,
                 start_out, goal_out, parity):
    """A start pose and a goal ``dmin``-``dmax`` m from it, from ``u[p:]``: the status."""
    for _ in range(SG_ROUNDS):
        found = False
        for _ in range(START_TRIES):
            sx, sy, p = _region_point(u, p, n_u, regions, cdf)
            if p < 0:
                return NEED_MORE
            if _free_ok(sx, sy, s_clear, e, n_check, grid, gx0, gy0, gh, margin, st_segs, st_shape, st_nshapes,
                        st_circles, parity, mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs):
                found = True
                break
        if not found:
            return START_GOAL_FAILED
        for _ in range(GOAL_TRIES):
            ok, gx, gy, p = _point_around(sx, sy, u, p, n_u, regions, dmin, dmax, s_clear, e, n_check, grid, gx0,
                                          gy0, gh, margin, st_segs, st_shape, st_nshapes, st_circles, parity,
                                          mover_pose, m_box, m_R, m_rin, m_rad, m_off, segs)
            if p < 0:
                return NEED_MORE
            if ok:
                if p + 1 > n_u:
                    return NEED_MORE
                start_out[j, 0] = sx
                start_out[j, 1] = sy
                start_out[j, 2] = -PI + TWO_PI * u[p]
                goal_out[j, 0] = gx
                goal_out[j, 1] = gy
                return OK
    return START_GOAL_FAILED


@njit
def _sample_free_end(j, e, u, p, n_u, n_check, start_free, ax, ay, regions, st_segs, st_shape, st_nshapes,
                     st_circles, grid, gx0, gy0, gh, margin, m_box, m_R, m_rin, m_rad, m_off, s_clear, dmin, dmax,
                     mover_pose, segs, start_out, goal_out, parity):
    """The free end for the fixed one at (ax, ay), from ``u[p:]``: a point ``dmin``-``dmax`` m from
    it (uniform distance and bearing) in the regions with clearance; a start (``start_free``, into
    start_out[j], with a uniform yaw) or a goal (into goal_out[j]). Returns the status."""
    for _ in range(SG_ROUNDS * GOAL_TRIES):
        ok, qx, qy, p = _point_around(ax, ay, u, p, n_u, regions, dmin, dmax, s_clear, e, n_check, grid, gx0, gy0,
                                      gh, margin, st_segs, st_shape, st_nshapes, st_circles, parity, mover_pose,
                                      m_box, m_R, m_rin, m_rad, m_off, segs)
        if p < 0:
            return NEED_MORE
        if not ok:
            continue
        if start_free:
            if p + 1 > n_u:
                return NEED_MORE
            start_out[j, 0] = qx
            start_out[j, 1] = qy
            start_out[j, 2] = -PI + TWO_PI * u[p]
        else:
            goal_out[j, 0] = qx
            goal_out[j, 1] = qy
        return OK
    return START_GOAL_FAILED


@njit
def _env_spawn(j, e, u, n_u, place_movers, sample_sg, regions, cdf,
               st_segs, st_shape, st_nshapes, st_circles, grid, gx0, gy0, gh, margin,
               m_box, m_hw, m_hh, m_R, m_rin, m_rad, m_height, m_off, m_clear, m_avoid,
               s_clear, dmin, dmax, placed, fix_s, fix_g, fixed_start, fixed_goal,
               mover_pose, segs, seg_h, circles, circ_h, start_out, goal_out, parity):
    p = 0
    if place_movers:
        st, p = _place_movers(j, e, u, n_u, regions, cdf, st_segs, st_shape, st_nshapes, st_circles, grid, gx0,
                              gy0, gh, margin, m_box, m_hw, m_hh, m_R, m_height, m_rad, m_off, m_clear, m_avoid,
                              s_clear, fix_s, fix_g, fixed_start, fixed_goal, mover_pose, segs, seg_h, circles,
                              circ_h, parity)
        if st != OK:
            return st
    if not sample_sg:
        return OK
    n_check = m_box.shape[0] if placed else 0  # movers never placed are not there
    if fix_s or fix_g:  # one end fixed (both fixed: nothing to sample)
        ax = fixed_start[j, 0] if fix_s else fixed_goal[j, 0]
        ay = fixed_start[j, 1] if fix_s else fixed_goal[j, 1]
        return _sample_free_end(j, e, u, p, n_u, n_check, not fix_s, ax, ay, regions, st_segs, st_shape,
                                st_nshapes, st_circles, grid, gx0, gy0, gh, margin, m_box, m_R, m_rin, m_rad, m_off,
                                s_clear, dmin, dmax, mover_pose, segs, start_out, goal_out, parity)
    return _sample_pair(j, e, u, p, n_u, n_check, regions, cdf, st_segs, st_shape, st_nshapes, st_circles, grid,
                        gx0, gy0, gh, margin, m_box, m_R, m_rin, m_rad, m_off, s_clear, dmin, dmax, mover_pose, segs,
                        start_out, goal_out, parity)


@njit
def spawn(idx, U, n_u, place_movers, sample_sg, regions, cdf,
          st_segs, st_shape, st_nshapes, st_circles, grid, gx0, gy0, gh, margin,
          m_box, m_hw, m_hh, m_R, m_rin, m_rad, m_height, m_off, m_clear, m_avoid,
          s_clear, dmin, dmax, placed, fix_s, fix_g, fixed_start, fixed_goal,
          mover_pose, segs, seg_h, circles, circ_h, start_out, goal_out, status):
    """Reset env idx[j] from its uniforms U[j, :n_u[j]]: movers (when ``place_movers``) and a
    start pose / goal (when ``sample_sg``) into start_out[j], goal_out[j]; status[j] is OK,
    NEED_MORE (the uniforms ran out: retry with more), MOVER_FAILED or START_GOAL_FAILED.

    ``fix_s`` / ``fix_g``: the start / goal of every env is fixed at fixed_start[j] /
    fixed_goal[j] (x, y): movers keep clear of it, and with one end fixed only the other is
    sampled, ``dmin``-``dmax`` m from it (its row of start_out / goal_out is then not written)."""
    parity = np.zeros(max(st_nshapes, 1), dtype=np.int64)
    for j in range(idx.shape[0]):
        status[j] = _env_spawn(j, idx[j], U[j], n_u[j], place_movers, sample_sg, regions, cdf,
                               st_segs, st_shape, st_nshapes, st_circles, grid, gx0, gy0, gh, margin,
                               m_box, m_hw, m_hh, m_R, m_rin, m_rad, m_height, m_off, m_clear, m_avoid,
                               s_clear, dmin, dmax, placed[j], fix_s, fix_g, fixed_start, fixed_goal,
                               mover_pose, segs, seg_h, circles, circ_h, start_out, goal_out, parity)


# ------------------------------------------------------------------------------ entry points
# Numba types every argument of a call from Python: an array in about 0.1 us, a named tuple in
# about 0.7 us more (it reads the class and field names each time), and a tuple built in Python
# costs some 0.4 us; a single-env step takes about 17 us in all. So BatchSim calls the kernels
# through entries, which take the named tuples' fields as positional arguments (in the
# tuples' order) and build the tuples inside, where that costs nothing. sense_step is called
# from its entry, which costs about 0.4 us a step, as compiling it in would cost about 1.5 s
# more (Numba's inliner).

@njit
def sense_step_entry(envs, move, commands, max_steps,
                     pose, goal, last_cmd, steps, noise_key, scan_count,
                     segments, segment_height, outline, orientation, n_outlines, circles, circle_height,
                     mount_height, slopes, beam_cos, beam_sin, noise_std, noise_table,
                     scan, obs, l_min, at_goal, collision, truncated):
    """:func:`sense_step` (envs, move, commands, max_steps, ``*robots, *obstacles, *lidar, *out``)."""
    sense_step(envs, move, commands, max_steps,
               Robots(pose, goal, last_cmd, steps, noise_key, scan_count),
               Obstacles(segments, segment_height, outline, orientation, n_outlines, circles, circle_height),
               Lidar(mount_height, slopes, beam_cos, beam_sin, noise_std, noise_table),
               StepOutputs(scan, obs, l_min, at_goal, collision, truncated))
