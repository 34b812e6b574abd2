"""The same scene in IR-SIM (https://github.com/hanruihua/ir-sim), for `expertnav bench sim`.

:func:`irsim_config` turns an expertnav :class:`~expertnav.core.worlds.World` into IR-SIM's world
mapping (what its YAML files hold); :func:`make_irsim_env` builds a headless IR-SIM environment
from it; :func:`measure_irsim` steps that environment with a constant command and returns
env-steps/s.

How the scene maps (IR-SIM 2.x, 2-D projection):

- world: ``width``/``height`` = ``World.size``, ``offset`` [0, 0], ``step_time`` = DT (0.1 s),
  ``collision_mode: stop`` (a colliding robot halts; the benchmark then resets it).
- robot: ``kinematics: diff``, ``shape: circle`` of radius ROBOT_RADIUS (0.25 m), one
  ``lidar2d`` of N_BEAMS (180) beams, ``range_min`` 0, ``range_max`` MAX_RANGE (10 m), no noise.
  IR-SIM spreads beams from ``-angle_range/2`` to ``+angle_range/2`` inclusive, so
  ``angle_range`` is 179 deg: the beams then point exactly along our beam centres
  (-89.5 .. +89.5 deg, 1 deg apart, together covering the 180 deg field of view).
- obstacles (all static): ``box`` -> ``rectangle`` (length = size[0] along the box's x,
  width = size[1], state [cx, cy, yaw]); ``wall`` with thickness > 0 (the boundary walls too)
  and ``polygon`` -> ``polygon`` with world-frame vertices at state [0, 0, 0];
  ``segment`` (and a wall of thickness 0) -> ``linestring``; ``circle`` -> ``circle`` at
  state [cx, cy, 0].
- movers (relocated at every reset in our simulator): placed once at fixed free positions
  drawn from a seeded generator (clear of the static obstacles, of each other and of the
  robot's start poses) and added as static ``rectangle``/``circle`` obstacles.
- heights are ignored: IR-SIM's 2-D lidar sees every obstacle.
- a world over an occupancy grid (``World.grid``, not turned): the grid's blocked cells as IR-SIM's
  ``obstacle_map``, a grayscale PNG (black blocked, white free; IR-SIM takes the image's rows
  top-down and spreads it over the world's ``width`` x ``height``), ``offset`` = the map's origin.

IR-SIM prints backend probing on import and logs through loguru to ``sys.stdout``; both are
kept off stdout here (``expertnav bench sim --json`` prints its JSON there), and matplotlib is
left on the non-interactive Agg backend.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import os
import sys
import tempfile
import time
from typing import Any, Optional, Sequence

import numpy as np

from expertnav.core.constants import BEAM_ANGLES_DEG, DT, MAX_RANGE, N_BEAMS, ROBOT_RADIUS
from expertnav.core.worlds import Mover, Obstacle, OccupancyGrid, World, clearance_grid, load_world

#: The constant command of the benchmark, (v m/s, w rad/s): a circle of 2.5 m radius.
DEFAULT_COMMAND = (0.5, 0.2)
#: Lidar spread in IR-SIM's convention (first to last beam): 179 deg puts the 180 beams on our
#: beam centres.
LIDAR_ANGLE_RANGE = math.radians(BEAM_ANGLES_DEG[-1] - BEAM_ANGLES_DEG[0])
_LOG_LEVEL = "ERROR"  # collisions are logged at WARNING; keep the benchmark quiet


def import_irsim():
    """Import IR-SIM quietly and headless; return the module (ImportError if not installed)."""
    if "irsim" in sys.modules:
        return sys.modules["irsim"]
    import matplotlib

    # irsim.env.env_base probes TkAgg/Qt5Agg at import and prints each failure to stdout.
    with contextlib.redirect_stdout(io.StringIO()):
        import irsim  # noqa: F401
    matplotlib.use("Agg")  # in case the probe found an interactive backend: no display here
    return irsim


# ----------------------------------------------------------------------------- geometry helpers
def _shapely_obstacle(ob: Obstacle):
    from shapely.geometry import LineString, Point, Polygon

    if ob.type == "circle":
        return Point(ob.center).buffer(ob.radius)
    poly = ob.polygon()
    if poly is not None:
        return Polygon(poly).buffer(0)
    return LineString([ob.start, ob.end])


def _mover_obstacle(m: Mover, x: float, y: float, yaw: float) -> Obstacle:
    if m.type == "circle":
        return Obstacle(type="circle", height=m.height, center=(x, y), radius=m.radius)
    return Obstacle(type="box", height=m.height, center=(x, y), size=tuple(m.size), yaw=yaw)


def _mover_radius(m: Mover) -> float:
    return m.radius if m.type == "circle" else 0.5 * math.hypot(*m.size)


def _sample_free(world: World, geoms: list, rng: np.random.Generator, clear: float,
                 avoid: Sequence[tuple[float, float, float]] = (), tries: int = 20000,
                 grid_clear: Optional[np.ndarray] = None) -> tuple[float, float]:
    """A point in the spawn regions with ``clear`` m to every geometry (and by ``grid_clear``, the
    clearance field of ``world.grid``, to its blocked cells) and, for every ``(x, y, r)`` of
    ``avoid``, at least ``r`` m from ``(x, y)``."""
    from shapely.geometry import Point
    from shapely.strtree import STRtree

    tree = STRtree(geoms) if geoms else None
    regions = np.asarray(world.regions, dtype=float)
    area = (regions[:, 2] - regions[:, 0]) * (regions[:, 3] - regions[:, 1])
    for _ in range(tries):
        r = regions[rng.choice(len(regions), p=area / area.sum())]
        x, y = rng.uniform(r[0], r[2]), rng.uniform(r[1], r[3])
        if any(math.hypot(x - ax, y - ay) < ar for ax, ay, ar in avoid):
            continue
        if grid_clear is not None and world.grid.lookup(grid_clear, [x, y], 0.0) < clear:
            continue
        if tree is not None:
            p = Point(x, y)
            near = tree.query(p.buffer(clear))
            if any(geoms[i].distance(p) < clear for i in near):
                continue
        return float(x), float(y)
    raise RuntimeError(f"{world.source}: no free place with {clear} m clearance for the IR-SIM scene")


@dataclasses.dataclass(frozen=True)
class SceneLayout:
    """Where the robot starts (K poses [x, y, yaw], cycled through after collisions) and the movers
    as placed (static obstacles)."""

    starts: tuple[tuple[float, float, float], ...]
    movers: tuple[Obstacle, ...]


def scene_layout(world: World, seed: int = 0, n_starts: int = 8,
                 start: Optional[Sequence[float]] = None) -> SceneLayout:
    """Fixed free start poses and mover positions for ``world`` (deterministic for ``seed``).

    ``start`` (or else the world's fixed ``start``) is used as the only start pose when given.
    """
    rng = np.random.default_rng(seed)
    geoms = [_shapely_obstacle(o) for o in world.obstacles]
    grid_clear = clearance_grid(world.grid) if world.grid is not None else None
    clear = max(world.spawn.clearance, ROBOT_RADIUS + 0.05)
    if start is None and world.start is not None:
        start = world.start
    if start is not None:
        starts = [tuple(float(v) for v in start)]
    else:
        starts = []
        for _ in range(n_starts):
            x, y = _sample_free(world, geoms, rng, clear, grid_clear=grid_clear)
            starts.append((x, y, float(rng.uniform(-math.pi, math.pi))))
    movers: list[Obstacle] = []
    placed: list[tuple[float, float, float]] = []  # (x, y, radius) of the movers so far
    for m in world.movers:
        r = _mover_radius(m)
        for _ in range(m.count):
            avoid = [(x, y, r + clear + 0.1) for x, y, _ in starts]
            avoid += [(x, y, r + pr + 0.8) for x, y, pr in placed]
            x, y = _sample_free(world, geoms, rng, r + 0.3, avoid=avoid, grid_clear=grid_clear)
            ob = _mover_obstacle(m, x, y, float(rng.uniform(-math.pi, math.pi)))
            movers.append(ob)
            geoms.append(_shapely_obstacle(ob))
            placed.append((x, y, r))
    return SceneLayout(starts=tuple(starts), movers=tuple(movers))


# ----------------------------------------------------------------------------- config
def _irsim_obstacle(ob: Obstacle) -> dict[str, Any]:
    if ob.type == "circle":
        return {"shape": {"name": "circle", "radius": float(ob.radius)},
                "state": [float(ob.center[0]), float(ob.center[1]), 0.0]}
    if ob.type == "box":
        return {"shape": {"name": "rectangle", "length": float(ob.size[0]), "width": float(ob.size[1])},
                "state": [float(ob.center[0]), float(ob.center[1]), float(ob.yaw)]}
    poly = ob.polygon()
    if poly is not None:  # thick wall, polygon
        return {"shape": {"name": "polygon", "vertices": [[float(x), float(y)] for x, y in poly]},
                "state": [0.0, 0.0, 0.0]}
    # segment, or a wall of thickness 0
    return {"shape": {"name": "linestring", "vertices": [[float(v) for v in ob.start], [float(v) for v in ob.end]]},
            "state": [0.0, 0.0, 0.0]}


def write_obstacle_image(grid: OccupancyGrid, path: str | os.PathLike) -> None:
    """``grid``'s blocked cells as IR-SIM's obstacle map image: a grayscale PNG, black blocked,
    white free, the image's top row the grid's top (its last row)."""
    from PIL import Image

    if grid.origin[2] != 0.0:
        raise ValueError("IR-SIM's obstacle map cannot be turned: the grid's origin yaw must be 0")
    Image.fromarray(np.where(grid.blocked[::-1], 0, 255).astype(np.uint8)).save(path)


def irsim_config(world: World, start: Sequence[float], movers: Sequence[Obstacle] = (),
                 obstacle_map: Optional[str] = None) -> dict[str, Any]:
    """IR-SIM's world mapping (the content of its YAML file) for ``world`` with the robot at
    ``start`` [x, y, yaw], ``movers`` placed as static obstacles and ``obstacle_map`` (the path of
    :func:`write_obstacle_image` of ``world.grid``)."""
    w, h = (float(v) for v in world.size)
    robot = {
        "kinematics": {"name": "diff"},
        "shape": {"name": "circle", "radius": float(ROBOT_RADIUS)},
        "state": [float(v) for v in start],
        # never reached: the robot only stops on collisions
        "goal": [-100.0 * max(w, h), -100.0 * max(w, h), 0.0],
        "vel_min": [0.0, -1.0],
        "vel_max": [1.0, 1.0],
        "sensors": [{
            "name": "lidar2d",
            "range_min": 0.0,
            "range_max": float(MAX_RANGE),
            "angle_range": float(LIDAR_ANGLE_RANGE),
            "number": int(N_BEAMS),
            "noise": False,
        }],
    }
    obstacles = [_irsim_obstacle(o) for o in tuple(world.obstacles) + tuple(movers)]
    extra = {"obstacle_map": str(obstacle_map)} if obstacle_map is not None else {}
    return {
        "world": {"width": w, "height": h, "offset": [float(v) for v in world.origin], "step_time": float(DT),
                  "collision_mode": "stop", "control_mode": "auto", **extra},
        "robot": [robot],
        "obstacle": obstacles,
    }


# ----------------------------------------------------------------------------- environment
@dataclasses.dataclass
class IrsimScene:
    """A built IR-SIM environment with the layout it was built from."""

    env: Any  # irsim.env.EnvBase
    layout: SceneLayout
    config: dict

    @property
    def robot(self):
        return self.env.robot

    def ranges(self) -> np.ndarray:
        """The robot's current scan (N_BEAMS,) in m, beams from right (-89.5 deg) to left."""
        return np.asarray(self.env.get_lidar_scan()["ranges"], dtype=float)

    def beam_angles(self) -> np.ndarray:
        """Beam directions (N_BEAMS,) relative to the heading, rad."""
        return np.asarray(self.robot.lidar.angle_list, dtype=float)

    def set_start(self, pose: Sequence[float]) -> None:
        """Make ``pose`` the robot's start pose and reset the environment to it."""
        self.robot.set_state(np.asarray(pose, dtype=float).reshape(3, 1), init=True)
        self.env.reset()

    def close(self) -> None:
        with contextlib.redirect_stdout(sys.stderr):
            self.env.end(ending_time=0.0)


def _resolve_world(world: World | str) -> World:
    return world if isinstance(world, World) else load_world(world)


def make_irsim_env(world: World | str = "training_arena", seed: int = 0, start: Optional[Sequence[float]] = None,
                   movers: Optional[Sequence[Obstacle]] = None, n_starts: int = 8) -> IrsimScene:
    """Build a headless IR-SIM environment of ``world`` (see the module docstring for the mapping).

    ``start`` fixes the robot's start pose (default: the world's ``start``, else ``n_starts`` free
    poses drawn with ``seed``, the first one used); ``movers`` fixes the movers' placement as
    static obstacles (default: drawn with ``seed``).
    """
    import yaml

    irsim = import_irsim()
    world = _resolve_world(world)
    layout = scene_layout(world, seed=seed, n_starts=n_starts, start=start)
    if movers is not None:
        layout = dataclasses.replace(layout, movers=tuple(movers))
    with tempfile.TemporaryDirectory(prefix=f"irsim_{world.name}_") as tmp:
        image = None
        if world.grid is not None:
            image = os.path.join(tmp, "obstacles.png")
            write_obstacle_image(world.grid, image)
        cfg = irsim_config(world, layout.starts[0], layout.movers, image)
        path = os.path.join(tmp, "world.yaml")
        with open(path, "w") as f:
            yaml.safe_dump(cfg, f, sort_keys=False)
        # loguru binds its console sink to the sys.stdout of this moment: send it to stderr
        with contextlib.redirect_stdout(sys.stderr):
            env = irsim.make(path, headless=True, display=False, save_ani=False, log_level=_LOG_LEVEL, seed=seed)
    lidar = env.robot.lidar
    if lidar is None or lidar.number != N_BEAMS:
        raise RuntimeError(f"IR-SIM built no {N_BEAMS}-beam lidar for {world.source}")
    return IrsimScene(env=env, layout=layout, config=cfg)


def _outside(world: World, state: np.ndarray) -> bool:
    x, y = float(state[0, 0]), float(state[1, 0])
    x0, y0, x1, y1 = world.bounds
    return not (x0 <= x <= x1 and y0 <= y <= y1)


class IrsimRunner:
    """Steps an :class:`IrsimScene` with a constant (v, w) command and keeps running counts.

    When the robot collides (IR-SIM stops it) or leaves the map, it is put back at the next of the
    layout's start poses with ``env.reset()``; reset time is part of the measured time, as it is
    for our simulator. ``scan_changes`` counts the timed steps whose scan differs from the one
    before (IR-SIM recomputes the lidar every step; a stale scan would make the number
    meaningless).
    """

    def __init__(self, scene: IrsimScene, world: World, command: Sequence[float] = DEFAULT_COMMAND):
        self.scene, self.world = scene, world
        self.action = np.asarray(command, dtype=float).reshape(2, 1)
        self.steps = self.resets = self.scan_changes = 0
        self.seconds = 0.0
        self._start = 0
        self._prev = scene.ranges().copy()

    def _after_step(self) -> None:
        robot = self.scene.robot
        if robot.collision or robot.stop_flag or _outside(self.world, robot.state):
            self._start = (self._start + 1) % len(self.scene.layout.starts)
            self.scene.set_start(self.scene.layout.starts[self._start])
            self.resets += 1

    def warmup(self, steps: int = 20) -> None:
        """Untimed steps (not counted)."""
        with contextlib.redirect_stdout(sys.stderr):
            for _ in range(steps):
                self.scene.env.step(self.action)
                self._after_step()
        self.resets = 0
        self._prev[:] = self.scene.ranges()

    def run(self, seconds: Optional[float] = None, steps: Optional[int] = None) -> tuple[int, float]:
        """Step for ``seconds`` of wall time or exactly ``steps`` steps; return (steps, elapsed)
        of this call and add them to the running counts."""
        if seconds is None and steps is None:
            raise ValueError("give seconds or steps")
        env, lidar, prev = self.scene.env, self.scene.robot.lidar, self._prev
        n = changes = 0
        with contextlib.redirect_stdout(sys.stderr):
            t0 = time.perf_counter()
            while True:
                env.step(self.action)
                n += 1
                if not np.array_equal(lidar.range_data, prev):
                    changes += 1
                    prev[:] = lidar.range_data
                self._after_step()
                if steps is not None:
                    if n >= steps:
                        break
                elif time.perf_counter() - t0 >= seconds:
                    break
            elapsed = time.perf_counter() - t0
        self.steps += n
        self.seconds += elapsed
        self.scan_changes += changes
        return n, elapsed

    def result(self) -> dict[str, Any]:
        """``{'steps_per_s', 'steps', 'seconds', 'resets', 'beams', 'scan_changes'}`` so far."""
        return {"steps_per_s": self.steps / self.seconds if self.seconds else None, "steps": self.steps,
                "seconds": self.seconds, "resets": self.resets, "beams": int(self.scene.ranges().shape[0]),
                "scan_changes": self.scan_changes}


def measure_irsim(world: World | str = "training_arena", seconds: Optional[float] = 3.0,
                  steps: Optional[int] = None, command: Sequence[float] = DEFAULT_COMMAND, seed: int = 0,
                  warmup_steps: int = 20, scene: Optional[IrsimScene] = None) -> dict[str, Any]:
    """Step IR-SIM with a constant (v, w) command for ``seconds`` of wall time (or exactly
    ``steps`` steps) after ``warmup_steps`` untimed ones; return :meth:`IrsimRunner.result`.
    ``scene`` (default: :func:`make_irsim_env` of ``world`` with ``seed``) is closed only when
    built here."""
    world = _resolve_world(world)
    own = scene is None
    scene = scene or make_irsim_env(world, seed=seed)
    try:
        runner = IrsimRunner(scene, world, command)
        runner.warmup(warmup_steps)
        runner.run(seconds=seconds, steps=steps)
        return runner.result()
    finally:
        if own:
            scene.close()
