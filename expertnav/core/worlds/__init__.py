"""Worlds described in YAML, one file per scenario (IR-SIM style).

A world file (every key and default: docs/worlds.md)::

    name: training_arena
    description: free text        # optional, ignored
    size: [12.0, 12.0]            # metres; the map spans [0, W] x [0, H]
    # map: site.yaml              # instead of size: a map_server map under the world (its frame, its extent)
    boundary: {thickness: 0.2, height: 2.0}   # optional walls around the edge
    obstacles:                    # static, each with a height (m, default 2.0) and an optional unique name
      - {type: wall, from: [x, y], to: [x, y], thickness: 0.15}
      - {type: segment, from: [x, y], to: [x, y]}
      - {type: box, center: [x, y], size: [w, h], yaw: 0.0}
      - {type: circle, center: [x, y], radius: 0.3}
      - {type: polygon, points: [[x, y], ...]}      # convex or concave, not collinear
    movers:                       # relocated to random free places at every episode reset
      - {type: box, size: [0.5, 0.5], height: 0.5, count: 4}
      - {type: circle, radius: 0.25, height: 0.5, count: 1}
    spawn:
      regions: [[xmin, ymin, xmax, ymax], ...]      # inside the map; default: the whole map
      clearance: 0.6              # min distance of start and goal to any obstacle, m
      goal_distance: [1.5, 6.0]   # start-goal distance range, m
    start: [x, y, yaw]            # optional fixed start (scenarios), >= 0.25 m from obstacles
    goal: [x, y]                  # optional fixed goal (scenarios), >= 0.25 m from obstacles
    building:                     # optional floor plan (task categories): [xmin, ymin, xmax, ymax] each
      rooms: [...]
      corridors: [...]
      doors: [...]

or, instead of size, obstacles, spawn and building, a generated floor (:func:`generate_building`)::

    name: floor_7                 # optional (default building_SEED)
    generated: {seed: 7, size: [30, 30]}   # and any other BuildingParams field
    movers: [...]                 # optional, as above

or a new generated floor at every env reset (:func:`floors_world`; the name ``generated`` is this
with the default parameters), drawn by the simulator from each env's seed::

    generated: {per_reset: true, size: [20, 20]}   # no seed; any other BuildingParams field

``load_world`` also takes a map_server map's own YAML file (a world whose static geometry is the
map). ``load_world(name_or_path)`` validates the file and raises :class:`WorldError`, one line naming
the file, the key and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.shapes import DEFAULT_HEIGHT, Mover, Obstacle  # noqa: F401  (re-exported: worlds are made of them)
from expertnav.core.worlds._schema import WorldError, _keys, _num, _vec, read_yaml
from expertnav.core.worlds.generated import (CHECK_MARGIN, MIN_HEIGHT, Building, BuildingParams,  # noqa: F401
                                             draw_floor, free_components)
from expertnav.core.worlds.grid import (DEFAULT_RESOLUTION, UNKNOWN_RULES, OccupancyGrid, cast_grid,  # noqa: F401
                                        clearance_grid, rasterize)
from expertnav.core.worlds.mapserver import is_map_yaml, load_map_server, save_map_server  # noqa: F401

WORLDS_DIR = Path(__file__).parent
SHAPES = ("wall", "segment", "box", "circle", "polygon")


@dataclasses.dataclass(frozen=True)
class Spawn:
    regions: Optional[tuple[tuple[float, float, float, float], ...]] = None
    clearance: float = 0.6
    goal_distance: tuple[float, float] = (1.5, 6.0)


@dataclasses.dataclass(frozen=True)
class World:
    """A world: the map's extent, its static geometry, movers, spawn rules and a fixed start / goal.

    The map spans ``bounds`` = [x0, x0 + W] x [y0, y0 + H] with ``(x0, y0) = origin`` and
    ``(W, H) = size``: [0, W] x [0, H] for a drawn world. A world over a map_server map (``grid``)
    is in the map's own frame (the ROS ``map`` frame): ``origin`` and ``size`` are the box the
    map's image covers, so the map's origin may be negative. Its static geometry is the grid's
    blocked cells plus ``obstacles`` (drawn over the map, in the same frame).
    """

    name: str
    size: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    movers: tuple[Mover, ...] = ()
    spawn: Spawn = Spawn()
    start: Optional[tuple[float, float, float]] = None
    goal: Optional[tuple[float, float]] = None
    source: str = "<memory>"
    origin: tuple[float, float] = (0.0, 0.0)  #: lower-left corner of the map, m
    grid: Optional[OccupancyGrid] = None  #: a map_server map under the world (its static cells)
    building: Optional[Building] = None  #: the floor plan (rooms, corridors, doors), if the world has one
    #: a new generated floor per env reset, drawn with these parameters by the simulator (the world
    #: itself, :func:`floors_world`, has no obstacles: only the floors' extent and spawn rules)
    floors: Optional[BuildingParams] = None

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the map, m."""
        x0, y0 = self.origin
        return float(x0), float(y0), float(x0 + self.size[0]), float(y0 + self.size[1])

    @property
    def regions(self) -> tuple[tuple[float, float, float, float], ...]:
        return self.spawn.regions or (self.bounds,)

    def with_obstacles(self, extra: tuple[Obstacle, ...]) -> "World":
        """A copy with ``extra`` static obstacles and no movers (e.g. a recorded cube layout)."""
        return dataclasses.replace(self, obstacles=self.obstacles + tuple(extra), movers=())


# ---------------------------------------------------------------------------------------------
# loading and validation


_OBSTACLE_KEYS = {
    "wall": ({"from", "to"}, {"thickness"}),
    "segment": ({"from", "to"}, set()),
    "box": ({"center", "size"}, {"yaw"}),
    "circle": ({"center", "radius"}, set()),
    "polygon": ({"points"}, set()),
}


def _obstacle(d: Any, where: str) -> Obstacle:
    if not isinstance(d, dict) or "type" not in d:
        raise WorldError(f"{where}: expected a mapping with a 'type' (one of {list(SHAPES)})")
    t = d["type"]
    if not isinstance(t, str) or t not in _OBSTACLE_KEYS:
        raise WorldError(f"{where}.type: expected one of {list(SHAPES)}, got {t!r}")
    req, opt = _OBSTACLE_KEYS[t]
    _keys(d, req | opt | {"type", "height", "name"}, req, where)
    h = _num(d.get("height", DEFAULT_HEIGHT), f"{where}.height", positive=True)
    if t in ("wall", "segment"):
        a, b = _vec(d["from"], 2, f"{where}.from"), _vec(d["to"], 2, f"{where}.to")
        if a == b:
            raise WorldError(f"{where}: 'from' and 'to' are the same point")
        th = _num(d.get("thickness", 0.15 if t == "wall" else 0.0), f"{where}.thickness", nonneg=True)
        return Obstacle(type=t, height=h, start=a, end=b, thickness=th)
    if t == "box":
        return Obstacle(type=t, height=h, center=_vec(d["center"], 2, f"{where}.center"),
                        size=_vec(d["size"], 2, f"{where}.size", positive=True),
                        yaw=_num(d.get("yaw", 0.0), f"{where}.yaw"))
    if t == "circle":
        return Obstacle(type=t, height=h, center=_vec(d["center"], 2, f"{where}.center"),
                        radius=_num(d["radius"], f"{where}.radius", positive=True))
    pts = d["points"]
    if not isinstance(pts, list) or len(pts) < 3:
        raise WorldError(f"{where}.points: expected a list of at least 3 [x, y] points")
    points = tuple(_vec(p, 2, f"{where}.points[{i}]") for i, p in enumerate(pts))
    _check_polygon(points, f"{where}.points")
    return Obstacle(type=t, height=h, points=points)


def _check_polygon(points: tuple[tuple[float, ...], ...], where: str) -> None:
    """Refuse an outline of fewer than 3 distinct points or of zero area: every point on one line.
    (A self-crossing outline encloses area, even where its signed areas cancel.)"""
    if len(set(points)) < 3:
        raise WorldError(f"{where}: expected at least 3 distinct points, got {len(set(points))}")
    x0, y0 = points[0]
    far = max(points, key=lambda p: math.hypot(p[0] - x0, p[1] - y0))
    dx, dy = far[0] - x0, far[1] - y0
    if all(abs(dx * (p[1] - y0) - dy * (p[0] - x0)) <= 1e-9 * (dx * dx + dy * dy) for p in points):
        raise WorldError(f"{where}: the polygon encloses zero area (its points are collinear)")


def _mover(d: Any, where: str) -> Mover:
    _keys(d, {"type", "size", "radius", "height", "count"}, {"type"}, where)
    t = d["type"]
    if not isinstance(t, str) or t not in ("box", "circle"):
        raise WorldError(f"{where}.type: expected 'box' or 'circle', got {t!r}")
    wrong = "radius" if t == "box" else "size"
    if wrong in d:
        right = "size" if t == "box" else "radius"
        raise WorldError(f"{where}.{wrong}: a {t} mover has no {wrong}; give its {right}")
    count = d.get("count", 1)
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise WorldError(f"{where}.count: expected an integer >= 0, got {count!r}")
    return Mover(type=t, size=_vec(d.get("size", [0.5, 0.5]), 2, f"{where}.size", positive=True),
                 radius=_num(d.get("radius", 0.25), f"{where}.radius", positive=True),
                 height=_num(d.get("height", 0.5), f"{where}.height", positive=True), count=count)


_WORLD_KEYS = {"name", "size", "map", "boundary", "obstacles", "movers", "spawn", "start", "goal", "description",
               "building", "generated"}
_GENERATED_KEYS = {"name", "generated", "movers", "description"}  #: what may stand beside ``generated``


def _map_key(spec: Any, w: str, base: Path) -> OccupancyGrid:
    """``map: site.yaml`` or ``map: {file: site.yaml, unknown: free}``: the grid of a map_server
    map, its path relative to ``base`` (the world file's folder)."""
    if isinstance(spec, dict):
        _keys(spec, {"file", "unknown"}, {"file"}, f"{w}: map")
        file, unknown = spec["file"], spec.get("unknown", "occupied")
        if unknown not in UNKNOWN_RULES:
            raise WorldError(f"{w}: map.unknown: expected one of {list(UNKNOWN_RULES)}, got {unknown!r}")
    else:
        file, unknown = spec, "occupied"
    if not isinstance(file, str) or not file:
        raise WorldError(f"{w}: map: expected the path of a map_server YAML file (or {{file: PATH, unknown: free}}), "
                         f"got {file!r}")
    path = Path(file) if Path(file).is_absolute() else base / file
    if not path.is_file():
        raise WorldError(f"{w}: map: no map file {path}")
    return load_map_server(path, unknown=unknown)


def parse_world(data: Any, source: str = "<memory>", base: Optional[str | Path] = None) -> World:
    """Validate a world mapping (as read from YAML) and build a :class:`World`. ``base``: the
    folder a ``map:`` path is relative to (default: the folder of ``source``)."""
    w = source
    if isinstance(data, dict) and "generated" in data:
        return _generated(data, w)
    _keys(data, _WORLD_KEYS, {"name"}, w)
    if not isinstance(data["name"], str):
        raise WorldError(f"{w}: name: expected a string")
    grid = None
    if data.get("map") is not None:
        if "size" in data:
            raise WorldError(f"{w}: size: a world over a map takes its size from the map; leave size out")
        if base is None:
            base = Path(source).parent if source != "<memory>" else Path(".")
        grid = _map_key(data["map"], w, Path(base))
        x0, y0, x1, y1 = grid.bounds()
        origin, size = (x0, y0), (x1 - x0, y1 - y0)
    elif "size" not in data:
        raise WorldError(f"{w}: missing key(s) ['size'] (or a 'map')")
    else:
        origin, size = (0.0, 0.0), _vec(data["size"], 2, f"{w}: size", positive=True)
    bx0, by0 = origin
    bx1, by1 = bx0 + size[0], by0 + size[1]
    obstacles = []
    if data.get("boundary") is not None:
        b = data["boundary"]
        _keys(b, {"thickness", "height"}, set(), f"{w}: boundary")
        th = _num(b.get("thickness", 0.2), f"{w}: boundary.thickness", positive=True)
        h = _num(b.get("height", DEFAULT_HEIGHT), f"{w}: boundary.height", positive=True)
        for a, c in (((bx0, by0), (bx1, by0)), ((bx1, by0), (bx1, by1)), ((bx1, by1), (bx0, by1)),
                     ((bx0, by1), (bx0, by0))):
            obstacles.append(Obstacle(type="wall", height=h, start=a, end=c, thickness=th))
    obs_list = data.get("obstacles", []) or []
    if not isinstance(obs_list, list):
        raise WorldError(f"{w}: obstacles: expected a list")
    obstacles += [_obstacle(o, f"{w}: obstacles[{i}]") for i, o in enumerate(obs_list)]
    _check_names(obs_list, w)
    mv = data.get("movers", []) or []
    if not isinstance(mv, list):
        raise WorldError(f"{w}: movers: expected a list")
    movers = tuple(_mover(m, f"{w}: movers[{i}]") for i, m in enumerate(mv))
    sp = data.get("spawn", {}) or {}
    _keys(sp, {"regions", "clearance", "goal_distance"}, set(), f"{w}: spawn")
    regions = None
    if sp.get("regions") is not None:
        if not isinstance(sp["regions"], list) or not sp["regions"]:
            raise WorldError(f"{w}: spawn.regions: expected a non-empty list of [xmin, ymin, xmax, ymax]")
        regions = tuple(_vec(r, 4, f"{w}: spawn.regions[{i}]") for i, r in enumerate(sp["regions"]))
        for i, r in enumerate(regions):
            if r[2] <= r[0] or r[3] <= r[1]:
                raise WorldError(f"{w}: spawn.regions[{i}]: expected xmin < xmax and ymin < ymax")
            if r[0] < bx0 or r[1] < by0 or r[2] > bx1 or r[3] > by1:
                raise WorldError(f"{w}: spawn.regions[{i}]: {list(r)} is not inside the map "
                                 f"[{bx0:g}, {bx1:g}] x [{by0:g}, {by1:g}]")
    gd = _vec(sp.get("goal_distance", [1.5, 6.0]), 2, f"{w}: spawn.goal_distance", nonneg=True)
    if gd[1] < gd[0]:
        raise WorldError(f"{w}: spawn.goal_distance: expected [min, max] with min <= max")
    spawn = Spawn(regions=regions, clearance=_num(sp.get("clearance", 0.6), f"{w}: spawn.clearance", nonneg=True),
                  goal_distance=gd)
    start = _vec(data["start"], 3, f"{w}: start") if data.get("start") is not None else None
    goal = _vec(data["goal"], 2, f"{w}: goal") if data.get("goal") is not None else None
    grid_clear = clearance_grid(grid) if grid is not None and (start or goal) else None
    for key, point in (("start", start), ("goal", goal)):
        if point is not None:
            _check_free(point[:2], (bx0, by0, bx1, by1), obstacles, grid, grid_clear, f"{w}: {key}")
    building = _building_key(data["building"], (bx0, by0, bx1, by1), w) if data.get("building") is not None else None
    return World(name=data["name"], size=size, obstacles=tuple(obstacles), movers=movers, spawn=spawn,
                 start=start, goal=goal, source=source, origin=origin, grid=grid, building=building)


def _building_key(b: Any, bounds: tuple[float, ...], w: str) -> Building:
    """``building: {rooms: [...], corridors: [...], doors: [...]}``: rectangles inside the map."""
    _keys(b, {"rooms", "corridors", "doors"}, set(), f"{w}: building")
    out = {}
    for key in ("rooms", "corridors", "doors"):
        rects = b.get(key, []) or []
        if not isinstance(rects, list):
            raise WorldError(f"{w}: building.{key}: expected a list of [xmin, ymin, xmax, ymax]")
        out[key] = tuple(_vec(r, 4, f"{w}: building.{key}[{i}]") for i, r in enumerate(rects))
        for i, r in enumerate(out[key]):
            if r[2] <= r[0] or r[3] <= r[1]:
                raise WorldError(f"{w}: building.{key}[{i}]: expected xmin < xmax and ymin < ymax")
            if r[0] < bounds[0] or r[1] < bounds[1] or r[2] > bounds[2] or r[3] > bounds[3]:
                raise WorldError(f"{w}: building.{key}[{i}]: {list(r)} is not inside the map")
    return Building(**out)


def building_params(spec: Any, where: str = "generated") -> tuple[int, BuildingParams]:
    """``{seed: S, FIELD: VALUE, ...}`` (a world file's ``generated``) -> (seed, BuildingParams);
    WorldError naming ``where`` and the key."""
    fields = {f.name: f.default for f in dataclasses.fields(BuildingParams)}
    _keys(spec, set(fields) | {"seed"}, {"seed"}, where)
    seed = spec["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise WorldError(f"{where}.seed: expected an integer >= 0, got {seed!r}")
    kw = {k: _vec(v, 2, f"{where}.{k}") if isinstance(fields[k], tuple) else _num(v, f"{where}.{k}")
          for k, v in spec.items() if k != "seed"}
    try:
        return seed, BuildingParams(**kw)
    except ValueError as e:
        raise WorldError(f"{where}.{e}") from None


def _generated(data: dict, w: str) -> World:
    """A world file whose floor is generated: ``generated: {seed: S, ...}`` (and name, movers), or
    ``generated: {per_reset: true, ...}`` (a floor per env reset: :func:`floors_world`)."""
    others = set(data) - _GENERATED_KEYS
    if others:
        raise WorldError(f"{w}: {sorted(others)}: a generated world draws its own floor; beside 'generated' give "
                         f"only some of {sorted(_GENERATED_KEYS - {'generated'})}")
    spec = data["generated"]
    per_reset = False
    if isinstance(spec, dict) and "per_reset" in spec:
        per_reset = spec["per_reset"]
        if not isinstance(per_reset, bool):
            raise WorldError(f"{w}: generated.per_reset: expected true or false, got {per_reset!r}")
        spec = {k: v for k, v in spec.items() if k != "per_reset"}
        if per_reset and "seed" in spec:
            raise WorldError(f"{w}: generated.seed: a floor per reset is drawn from each env's seed; leave seed out")
    seed, params = building_params({**spec, "seed": 0} if per_reset else spec, f"{w}: generated")
    name = data.get("name", GENERATED if per_reset else f"building_{seed}")
    if not isinstance(name, str):
        raise WorldError(f"{w}: name: expected a string")
    mv = data.get("movers", []) or []
    if not isinstance(mv, list):
        raise WorldError(f"{w}: movers: expected a list")
    movers = tuple(_mover(m, f"{w}: movers[{i}]") for i, m in enumerate(mv))
    if per_reset:
        return floors_world(params, name=name, movers=movers, source=w)
    world = generate_building(seed, params)
    return dataclasses.replace(world, name=name, source=w, movers=movers)


GENERATED = "generated"  #: the world name of a new default generated floor per reset


def floors_world(params: Optional[BuildingParams] = None, name: str = GENERATED, movers: tuple[Mover, ...] = (),
                 source: str = GENERATED) -> World:
    """A world whose floor the simulator draws anew at every env reset (``World.floors``):
    :func:`generate_building` with ``params`` (default :class:`BuildingParams`) and a seed from the
    env's generator. The world holds the floors' extent ([0, W] x [0, H]), its spawn rules
    (``spawn_clearance``, ``goal_distance``) and ``movers``; no obstacles of its own."""
    p = params or BuildingParams()
    return World(name=name, size=p.size, obstacles=(), movers=movers,
                 spawn=Spawn(clearance=p.spawn_clearance, goal_distance=p.goal_distance), source=source, floors=p)


def generate_building(seed: int, params: Optional[BuildingParams] = None, **overrides) -> World:
    """A generated building floor (:mod:`expertnav.core.worlds.generated`), a pure function of
    ``seed`` and the parameters: ``params`` and/or :class:`BuildingParams` fields as keywords,
    e.g. ``generate_building(7, size=(20.0, 15.0))``. Named ``building_SEED``; no movers; spawn
    regions over each room's and corridor's floor, the floor plan in ``building``."""
    if overrides:
        params = dataclasses.replace(params or BuildingParams(), **overrides)
    p = params or BuildingParams()
    floor = draw_floor(seed, p)
    return World(name=f"building_{seed}", size=floor.size, obstacles=floor.obstacles,
                 spawn=Spawn(regions=floor.regions, clearance=p.spawn_clearance, goal_distance=p.goal_distance),
                 building=floor.building)


def world_from_map(path: str | Path, unknown: str = "occupied") -> World:
    """The world of a map_server map on its own: named after the file, its static geometry the
    map's blocked cells, its extent the image's, no movers, starts and goals drawn anywhere on it."""
    path = Path(path)
    grid = load_map_server(path, unknown=unknown)
    x0, y0, x1, y1 = grid.bounds()
    return World(name=path.stem, size=(x1 - x0, y1 - y0), obstacles=(), source=str(path), origin=(x0, y0),
                 grid=grid)


def _check_names(obs_list: list, w: str) -> None:
    """Obstacle names are optional strings, each used once."""
    seen: dict[str, int] = {}
    for i, o in enumerate(obs_list):
        if "name" not in o:
            continue
        name = o["name"]
        if not isinstance(name, str):
            raise WorldError(f"{w}: obstacles[{i}].name: expected a string, got {name!r}")
        if name in seen:
            raise WorldError(f"{w}: obstacles[{i}].name: {name!r} is already the name of obstacles[{seen[name]}]")
        seen[name] = i


def _check_free(p: tuple[float, ...], bounds: tuple[float, ...], obstacles: list, grid: Optional[OccupancyGrid],
                grid_clear: Optional[np.ndarray], where: str) -> None:
    """A fixed start or goal lies in the map, at least the robot radius from every static obstacle
    (and from the map's blocked cells, by the clearance of the cell it is in)."""
    x, y = p
    x0, y0, x1, y1 = bounds
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise WorldError(f"{where}: ({x:g}, {y:g}) is outside the map [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]")
    c = float(clearance([x, y], obstacles_to_primitives(obstacles))[0])
    if grid is not None:
        c = min(c, float(grid.lookup(grid_clear, [x, y], 0.0 if grid.outside_blocks else np.inf)))
    if c < ROBOT_RADIUS:
        what = "inside an obstacle" if c == 0 else f"{c:.3f} m from an obstacle"
        raise WorldError(f"{where}: ({x:g}, {y:g}) is {what}; the robot (radius {ROBOT_RADIUS} m) needs "
                         f"at least {ROBOT_RADIUS} m")


def world_path(name_or_path: str | Path) -> Path:
    """Resolve a bundled world name ('training_arena', 'scenarios/corner_left') or a file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    cand = WORLDS_DIR / f"{name_or_path}.yaml"
    if cand.exists():
        return cand
    raise WorldError(f"no world named {str(name_or_path)!r}: not a file, and not one of {list_worlds()}")


def read_world_yaml(path: Path) -> Any:
    """The mapping of a world file; WorldError (one line, naming the file) when it cannot be read,
    is not UTF-8, is not YAML or repeats a key."""
    return read_yaml(path, "world file")


def load_world(name_or_path: str | Path) -> World:
    """Load and validate a world by bundled name or path: a world file, or a map_server map's YAML
    file (:func:`world_from_map`); ``'generated'``: a new generated floor per reset (:func:`floors_world`)."""
    if str(name_or_path) == GENERATED:
        return floors_world()
    path = world_path(name_or_path)
    data = read_world_yaml(path)
    if is_map_yaml(data):
        return world_from_map(path)
    return parse_world(data, source=str(path))


def export_map(name_or_path: str | Path, out_dir: str | Path, resolution: float = DEFAULT_RESOLUTION) -> Path:
    """Write a world's static geometry as a map_server map, ``OUT_DIR/NAME.pgm`` and ``NAME.yaml``
    (a '/' in the name becomes '__'); returns the YAML's path. Movers are left out."""
    world = load_world(name_or_path)
    safe = world.name.replace("/", "__").replace("\\", "__")
    return save_map_server(rasterize(world, resolution), Path(out_dir) / f"{safe}.yaml")


def world_to_data(world: World, description: Optional[str] = None) -> dict:
    """A drawn world as the mapping of a world file that :func:`parse_world` reads back to an equal
    world (its ``source`` aside): every obstacle written out (the outer walls of ``boundary`` as
    walls), the spawn rules, a fixed start / goal and the floor plan. A world over a map_server
    map is refused (ValueError): its map is a file of its own."""
    if world.grid is not None:
        raise ValueError(f"{world.name}: a world over a map_server map is not written as a world file")
    if world.floors is not None:
        raise ValueError(f"{world.name}: a floor per reset has no one floor to write")
    if world.origin != (0.0, 0.0):
        raise ValueError(f"{world.name}: a drawn world starts at (0, 0), got origin {world.origin}")
    data: dict[str, Any] = {"name": world.name}
    if description is not None:
        data["description"] = description
    data["size"] = list(world.size)
    data["obstacles"] = [_obstacle_data(o) for o in world.obstacles]
    if world.movers:
        data["movers"] = [{"type": m.type, **({"size": list(m.size)} if m.type == "box" else {"radius": m.radius}),
                           "height": m.height, "count": m.count} for m in world.movers]
    sp = world.spawn
    data["spawn"] = {**({"regions": [list(r) for r in sp.regions]} if sp.regions else {}),
                     "clearance": sp.clearance, "goal_distance": list(sp.goal_distance)}
    if world.start is not None:
        data["start"] = list(world.start)
    if world.goal is not None:
        data["goal"] = list(world.goal)
    if world.building is not None:
        data["building"] = {k: [list(r) for r in getattr(world.building, k)] for k in ("rooms", "corridors", "doors")}
    return data


def _obstacle_data(o: Obstacle) -> dict:
    d: dict[str, Any] = {"type": o.type}
    if o.type in ("wall", "segment"):
        d["from"], d["to"] = list(o.start), list(o.end)
        if o.type == "wall":
            d["thickness"] = o.thickness
    elif o.type == "box":
        d["center"], d["size"] = list(o.center), list(o.size)
        if o.yaw:
            d["yaw"] = o.yaw
    elif o.type == "circle":
        d["center"], d["radius"] = list(o.center), o.radius
    else:
        d["points"] = [list(p) for p in o.points]
    d["height"] = o.height
    return d


def save_world(world: World, path: str | Path, description: Optional[str] = None) -> Path:
    """Write :func:`world_to_data` as a YAML world file (atomically: the old file or the new one);
    returns the path. Obstacles are written one a line."""
    from expertnav.core.fileio import atomic_write

    data = world_to_data(world, description)

    def flow(v: Any) -> str:  # one value on one line: YAML's flow style
        return yaml.safe_dump([v], default_flow_style=True, sort_keys=False, width=10 ** 6).strip()[1:-1]

    def write(f) -> None:
        for key, value in data.items():
            if isinstance(value, dict):  # spawn, building: a list of lists one item a line
                f.write(f"{key}:\n")
                for k, v in value.items():
                    if isinstance(v, list) and v and isinstance(v[0], list):
                        f.write(f"  {k}:\n" + "".join(f"    - {flow(x)}\n" for x in v))
                    else:
                        f.write(f"  {k}: {flow(v)}\n")
            elif key in ("obstacles", "movers"):
                f.write(f"{key}:\n" + "".join(f"  - {flow(x)}\n" for x in value))
            else:
                f.write(f"{key}: {flow(value)}\n")

    return atomic_write(path, write)


def list_worlds() -> list[str]:
    """Names of the bundled worlds, scenarios included ('scenarios/...')."""
    return sorted(str(p.relative_to(WORLDS_DIR).with_suffix("")) for p in WORLDS_DIR.rglob("*.yaml"))


def scenario_names() -> list[str]:
    return [n for n in list_worlds() if n.startswith("scenarios/")]
