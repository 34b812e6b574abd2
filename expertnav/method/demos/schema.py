"""Expert demonstration files, schema version 1: the :class:`Demo` dataclass and its validator.

One JSON file per trajectory (paper section 5.2, eq 1; docs/paper.md, "Expert demonstration files"). The
full description is ``docs/demos.md``. In short::

    {"schema": 1, "world": "expert_hall", "world_seed": 7, "source": "scripted",
     "start": [x, y, yaw], "goal": [x, y], "layout": [{"type": "box", ...}, ...], "dt": 0.1,
     "meta": {...},                       # optional, free-form
     "samples": [{"t": 0.0, "pose": [x, y, yaw], "scan": [180 ranges], "lidar": [20 bags],
                  "l_min": .., "delta": .., "theta": .., "v": .., "w": ..}, ...]}

Sample i is the state s_i in which the command (v_i, w_i) was chosen and then executed for dt.
Units: metres, seconds, radians, m/s, rad/s.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np

from expertnav.core.constants import DT, MAX_RANGE, N_BAGS, N_BEAMS, OBS_DIM, V_MAX, V_MIN, W_MAX, W_MIN
from expertnav.core.obs import bag_scan

SCHEMA_VERSION = 1
SOURCES = ("keyboard", "joystick", "scripted", "rosbag")
HEADER_KEYS = ("schema", "world", "world_seed", "source", "start", "goal", "layout", "dt", "samples")
OPTIONAL_HEADER_KEYS = ("meta",)
SAMPLE_SCALARS = ("t", "l_min", "delta", "theta", "v", "w")
SAMPLE_VECTORS = {"pose": 3, "scan": N_BEAMS, "lidar": N_BAGS}
SAMPLE_KEYS = ("t", "pose", "scan", "lidar", "l_min", "delta", "theta", "v", "w")
#: Tolerance of the consistency checks (lidar = bags of scan, l_min = min lidar, delta and theta
#: from pose and goal), m or rad. Loose enough for values that went through float32.
CONSISTENCY_TOL = 1e-3


class DemoError(ValueError):
    """A demonstration file (or folder) that does not match the schema.

    ``path``, ``index`` (sample index or None for the header) and ``field`` locate the problem;
    a folder error carries every file's error in ``errors``.
    """

    def __init__(self, message: str, path: Optional[str | Path] = None, index: Optional[int] = None,
                 field: Optional[str] = None, errors: Sequence["DemoError"] = ()):
        super().__init__(message)
        self.path, self.index, self.field, self.errors = path, index, field, list(errors)


def wrap_angle(a):
    """Wrap angles (rad, any shape) to (-pi, pi]."""
    r = math.pi - np.mod(math.pi - np.asarray(a, dtype=np.float64), 2.0 * math.pi)
    return np.where(r == -math.pi, math.pi, r)[()]  # np.mod may round up to 2 pi: -pi is pi


# ---------------------------------------------------------------------------------------------
# dataclasses


@dataclasses.dataclass(frozen=True)
class Sample:
    """One 0.1 s step: the state the expert saw and the command it executed from it.

    t: time since the first sample, s. pose: [x, y, yaw] (m, m, rad). scan: 180 ranges (m, noise
    included, beams centred at -89.5..+89.5 deg). lidar: 20 bags, each the min of 9 beams (m).
    l_min = min(lidar) (m). delta: distance to goal (m). theta: goal bearing minus yaw, wrapped
    to (-pi, pi] (rad). v, w: executed command (m/s, rad/s).
    """

    t: float
    pose: tuple[float, float, float]
    scan: tuple[float, ...]
    lidar: tuple[float, ...]
    l_min: float
    delta: float
    theta: float
    v: float
    w: float

    def to_dict(self) -> dict:
        return {"t": float(self.t), "pose": [float(x) for x in self.pose], "scan": [float(x) for x in self.scan],
                "lidar": [float(x) for x in self.lidar], "l_min": float(self.l_min), "delta": float(self.delta),
                "theta": float(self.theta), "v": float(self.v), "w": float(self.w)}


@dataclasses.dataclass
class Demo:
    """One expert trajectory: header fields and its samples (the last one's command reached the goal).

    world: world name or path (``expertnav.core.worlds.load_world``), 'real' for a real robot.
    world_seed: seed of the episode (None if there is none). source: one of :data:`SOURCES`.
    start: [x, y, yaw]; goal: [x, y]. layout: obstacles as placed in this episode (e.g. the moved
    cubes), mappings in the world-file format. dt: time step, s. meta: free-form extra info.
    path: the file it was loaded from (not stored, not compared).
    """

    world: str
    world_seed: Optional[int]
    source: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    layout: list[dict]
    samples: list[Sample]
    dt: float = DT
    meta: dict = dataclasses.field(default_factory=dict)
    schema: int = SCHEMA_VERSION
    path: Optional[Path] = dataclasses.field(default=None, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.samples)

    def arrays(self) -> dict[str, np.ndarray]:
        """Vectorized view, float64: t (T,), pose (T,3), scan (T,180), lidar (T,20), l_min, delta,
        theta, v, w (T,)."""
        out: dict[str, np.ndarray] = {}
        for k in SAMPLE_KEYS:
            n = SAMPLE_VECTORS.get(k)
            a = np.array([getattr(s, k) for s in self.samples], dtype=np.float64)
            out[k] = a.reshape(len(self.samples), n) if n else a.reshape(len(self.samples))
        return out

    def observations(self) -> np.ndarray:
        """(T, 24) float32 in the project's observation layout (eq 15): 20 bags, delta, theta,
        v_{t-1}, w_{t-1}; the previous command of the first sample is (0, 0)."""
        return observations_from_arrays(self.arrays())

    def layout_obstacles(self) -> tuple:
        """The layout as :class:`expertnav.core.worlds.Obstacle` objects."""
        return layout_obstacles(self.layout)

    def to_dict(self) -> dict:
        """The JSON mapping written by :func:`expertnav.method.demos.write_demo` (plain Python types)."""
        d = {"schema": int(self.schema), "world": self.world,
             "world_seed": None if self.world_seed is None else int(self.world_seed), "source": self.source,
             "start": [float(x) for x in self.start], "goal": [float(x) for x in self.goal],
             "layout": [obstacle_to_mapping(o) for o in self.layout], "dt": float(self.dt)}
        if self.meta:
            d["meta"] = _plain(self.meta)
        d["samples"] = [s.to_dict() for s in self.samples]
        return d

    @classmethod
    def from_arrays(cls, *, world: str, source: str, goal: Sequence[float], pose: np.ndarray, scan: np.ndarray,
                    v: np.ndarray, w: np.ndarray, world_seed: Optional[int] = None,
                    start: Optional[Sequence[float]] = None, layout: Iterable = (), t: Optional[np.ndarray] = None,
                    dt: float = DT, lidar: Optional[np.ndarray] = None, l_min: Optional[np.ndarray] = None,
                    delta: Optional[np.ndarray] = None, theta: Optional[np.ndarray] = None,
                    meta: Optional[dict] = None) -> "Demo":
        """Build a demo from per-step arrays (T = number of samples).

        pose (T,3), scan (T,180), v, w (T,). Missing derived fields are computed: t = i * dt,
        lidar = bags of scan, l_min = min(lidar), delta and theta from pose and goal; start
        defaults to pose[0]. layout may hold Obstacle objects or world-file mappings.
        """
        pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
        T = len(pose)
        scan = np.asarray(scan, dtype=np.float64).reshape(T, N_BEAMS)
        goal_a = np.asarray(goal, dtype=np.float64).reshape(2)
        t = np.arange(T) * dt if t is None else np.asarray(t, dtype=np.float64).reshape(T)
        lidar = bag_scan(scan) if lidar is None else np.asarray(lidar, dtype=np.float64).reshape(T, N_BAGS)
        l_min = lidar.min(axis=1) if l_min is None else np.asarray(l_min, dtype=np.float64).reshape(T)
        d = goal_a[None, :] - pose[:, :2]
        delta = np.hypot(d[:, 0], d[:, 1]) if delta is None else np.asarray(delta, dtype=np.float64).reshape(T)
        if theta is None:
            theta = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
        theta = np.asarray(theta, dtype=np.float64).reshape(T)
        v = np.asarray(v, dtype=np.float64).reshape(T)
        w = np.asarray(w, dtype=np.float64).reshape(T)
        samples = samples_from_arrays({"t": t, "pose": pose, "scan": scan, "lidar": lidar, "l_min": l_min,
                                       "delta": delta, "theta": theta, "v": v, "w": w})
        start = tuple(pose[0].tolist()) if start is None else tuple(float(x) for x in start)
        return cls(world=world, world_seed=world_seed, source=source, start=start,
                   goal=tuple(goal_a.tolist()), layout=[obstacle_to_mapping(o) for o in layout], samples=samples,
                   dt=float(dt), meta=dict(meta or {}))


def samples_from_arrays(a: Mapping[str, np.ndarray]) -> list[Sample]:
    """Arrays as in :meth:`Demo.arrays` (T rows each) -> list of T :class:`Sample` (plain floats)."""
    cols = [np.asarray(a[k], dtype=np.float64).tolist() for k in SAMPLE_KEYS]
    return [Sample(t, tuple(pose), tuple(scan), tuple(lidar), l_min, delta, theta, v, w)
            for t, pose, scan, lidar, l_min, delta, theta, v, w in zip(*cols)]


def observations_from_arrays(a: Mapping[str, np.ndarray]) -> np.ndarray:
    """(T, 24) float32 observations from :meth:`Demo.arrays` output (v_{-1} = w_{-1} = 0)."""
    T = len(a["v"])
    obs = np.zeros((T, OBS_DIM), dtype=np.float32)
    obs[:, :N_BAGS] = a["lidar"]
    obs[:, N_BAGS] = a["delta"]
    obs[:, N_BAGS + 1] = a["theta"]
    obs[1:, N_BAGS + 2] = a["v"][:-1]
    obs[1:, N_BAGS + 3] = a["w"][:-1]
    return obs


# ---------------------------------------------------------------------------------------------
# layouts (world-file obstacle mappings <-> Obstacle)


def obstacle_to_mapping(o: Any) -> dict:
    """An :class:`expertnav.core.worlds.Obstacle` (or a mapping, returned as a plain copy) as a
    world-file obstacle mapping, e.g. ``{"type": "box", "center": [x, y], "size": [w, h], ...}``."""
    if isinstance(o, Mapping):
        return _plain(dict(o))
    d: dict[str, Any] = {"type": o.type, "height": float(o.height)}
    if o.type in ("wall", "segment"):
        d["from"], d["to"] = [float(x) for x in o.start], [float(x) for x in o.end]
        if o.type == "wall":
            d["thickness"] = float(o.thickness)
    elif o.type == "box":
        d.update(center=[float(x) for x in o.center], size=[float(x) for x in o.size], yaw=float(o.yaw))
    elif o.type == "circle":
        d.update(center=[float(x) for x in o.center], radius=float(o.radius))
    elif o.type == "polygon":
        d["points"] = [[float(x), float(y)] for x, y in o.points]
    else:
        raise DemoError(f"layout: unknown obstacle type {o.type!r}")
    return d


def layout_obstacles(layout: Iterable, where: str = "layout") -> tuple:
    """World-file obstacle mappings (or Obstacle objects) -> tuple of Obstacle; raises DemoError."""
    from expertnav.core.worlds import Obstacle, WorldError, parse_world

    items = list(layout)
    if all(isinstance(o, Obstacle) for o in items):
        return tuple(items)
    mappings = [obstacle_to_mapping(o) for o in items]
    try:
        return parse_world({"name": "layout", "size": [1.0, 1.0], "obstacles": mappings}, source=where).obstacles
    except WorldError as e:
        msg = str(e).replace(f"{where}: obstacles", where, 1)
        raise DemoError(msg, field="layout") from None


def _plain(x: Any) -> Any:
    """Numpy scalars/arrays and tuples -> plain JSON types."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


# ---------------------------------------------------------------------------------------------
# validation


_NUM_TYPES = {int, float}


def _is_num(x: Any) -> bool:
    return type(x) in _NUM_TYPES


def _finite(x: int | float) -> bool:
    """``math.isfinite`` for a JSON number: an integer too large for a float (JSON allows any number
    of digits; ``float()`` raises OverflowError) is not finite."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _num_text(x: Any) -> str:
    """``x`` for an error message; an integer beyond the float range by its length, not its digits."""
    if type(x) is int and not _finite(x):
        try:
            n = len(str(abs(x)))
        except ValueError:  # more digits than int -> str allows (sys.get_int_max_str_digits)
            n = round(abs(x).bit_length() * math.log10(2))
        return f"an integer of {n} digits (too large for a float)"
    return _short(x)


def _first_overflow(values: list) -> tuple[int, Optional[int], Any]:
    """(sample index, element index or None, value) of the first number in a column of samples'
    values (numbers or lists of numbers) that does not fit in a float."""
    for i, v in enumerate(values):
        if isinstance(v, list):
            for j, x in enumerate(v):
                if not _finite(x):
                    return i, j, x
        elif not _finite(v):
            return i, None, v
    raise AssertionError("no value overflows")  # only called after an OverflowError


def _err(where: str, field: str, what: str, index: Optional[int] = None) -> DemoError:
    loc = f"samples[{index}].{field}" if index is not None else field
    return DemoError(f"{where}: {loc}: {what}", path=where, index=index, field=field)


def _header_vec(d: dict, key: str, n: int, where: str) -> tuple[float, ...]:
    v = d[key]
    if not isinstance(v, list) or len(v) != n:
        raise _err(where, key, f"expected a list of {n} numbers, got {_short(v)}")
    for j, x in enumerate(v):
        if not _is_num(x):
            raise _err(where, f"{key}[{j}]", f"expected a number, got {_short(x)}")
        if not _finite(x):
            raise _err(where, f"{key}[{j}]", f"expected a finite number, got {_num_text(x)}")
    return tuple(float(x) for x in v)


def _short(x: Any) -> str:
    try:
        r = repr(x)
    except ValueError:  # an int of more digits than int -> str allows
        return f"an integer of about {round(abs(x).bit_length() * math.log10(2))} digits"
    return r if len(r) <= 60 else r[:57] + "..."


def validate_demo_dict(d: Any, where: str = "<memory>") -> Demo:
    """Validate a parsed JSON mapping and build a :class:`Demo`; raise :class:`DemoError` naming
    ``where`` (the file), the sample index and the field."""
    if not isinstance(d, dict):
        raise DemoError(f"{where}: expected a JSON object at the top level, got {type(d).__name__}", path=where)
    # schema version first: a newer file is refused as such, not by its other fields
    if "schema" not in d:
        raise _err(where, "schema", "missing (expected schema version 1)")
    sv = d["schema"]
    if type(sv) is not int or sv != SCHEMA_VERSION:
        raise _err(where, "schema", f"unsupported schema version {_short(sv)} (this reader knows version "
                                    f"{SCHEMA_VERSION})")
    for k in HEADER_KEYS:
        if k not in d:
            raise _err(where, k, "missing")
    unknown = sorted(set(d) - set(HEADER_KEYS) - set(OPTIONAL_HEADER_KEYS))
    if unknown:
        raise _err(where, unknown[0], f"unknown header field(s) {unknown}; expected {list(HEADER_KEYS)} and "
                                      f"optional {list(OPTIONAL_HEADER_KEYS)}")
    if not isinstance(d["world"], str) or not d["world"]:
        raise _err(where, "world", f"expected a non-empty string, got {_short(d['world'])}")
    seed = d["world_seed"]
    if seed is not None and type(seed) is not int:
        raise _err(where, "world_seed", f"expected an integer or null, got {_short(seed)}")
    if d["source"] not in SOURCES:
        raise _err(where, "source", f"unknown source {_short(d['source'])}; expected one of {list(SOURCES)}")
    start = _header_vec(d, "start", 3, where)
    goal = _header_vec(d, "goal", 2, where)
    dt = d["dt"]
    if not _is_num(dt) or not _finite(dt) or dt <= 0:
        raise _err(where, "dt", f"expected a finite number > 0, got {_num_text(dt)}")
    layout = d["layout"]
    if not isinstance(layout, list) or not all(isinstance(o, dict) for o in layout):
        raise _err(where, "layout", f"expected a list of obstacle mappings, got {_short(layout)}")
    try:
        layout_obstacles(layout, where="layout")
    except DemoError as e:
        raise DemoError(f"{where}: {e}", path=where, field="layout") from None
    meta = d.get("meta", {})
    if not isinstance(meta, dict):
        raise _err(where, "meta", f"expected a mapping, got {_short(meta)}")
    raw = d["samples"]
    if not isinstance(raw, list) or not raw:
        raise _err(where, "samples", f"expected a non-empty list of sample objects, got {_short(raw)}")
    arrays = _validate_samples(raw, where)
    _check_consistency(arrays, np.asarray(goal), where)
    samples = samples_from_arrays(arrays)
    return Demo(world=d["world"], world_seed=seed, source=d["source"], start=start, goal=goal,
                layout=[dict(o) for o in layout], samples=samples, dt=float(dt), meta=dict(meta),
                schema=SCHEMA_VERSION)


def _validate_samples(raw: list, where: str) -> dict[str, np.ndarray]:
    """Types and lengths per sample (a light loop), then finiteness vectorized. Returns arrays."""
    keyset = set(SAMPLE_KEYS)
    for i, s in enumerate(raw):
        if not isinstance(s, dict):
            raise DemoError(f"{where}: samples[{i}]: expected an object, got {_short(s)}", path=where, index=i)
        if s.keys() != keyset:
            missing = [k for k in SAMPLE_KEYS if k not in s]
            if missing:
                raise _err(where, missing[0], "missing", i)
            extra = sorted(set(s) - keyset)
            raise _err(where, extra[0], f"unknown field; expected {list(SAMPLE_KEYS)}", i)
        for k in SAMPLE_SCALARS:
            if not _is_num(s[k]):
                raise _err(where, k, f"expected a number, got {_short(s[k])}", i)
        for k, n in SAMPLE_VECTORS.items():
            v = s[k]
            if not isinstance(v, list):
                raise _err(where, k, f"expected a list of {n} numbers, got {_short(v)}", i)
            if len(v) != n:
                raise _err(where, k, f"wrong length: expected {n} numbers, got {len(v)}", i)
            if not set(map(type, v)) <= _NUM_TYPES:
                j = next(j for j, x in enumerate(v) if not _is_num(x))
                raise _err(where, f"{k}[{j}]", f"expected a number, got {_short(v[j])}", i)
    arrays: dict[str, np.ndarray] = {}
    for k in SAMPLE_KEYS:
        col = [s[k] for s in raw]
        try:
            a = np.array(col, dtype=np.float64)
        except OverflowError:  # an integer too large for a float
            i, j, x = _first_overflow(col)
            raise _err(where, k if j is None else f"{k}[{j}]", f"expected a finite number, got {_num_text(x)}",
                       i) from None
        bad = ~np.isfinite(a)
        if bad.any():
            idx = np.argwhere(bad)[0]
            field = k if a.ndim == 1 else f"{k}[{idx[1]}]"
            raise _err(where, field, f"expected a finite number, got {float(a[tuple(idx)])!r}", int(idx[0]))
        arrays[k] = a
    t = arrays["t"]
    if len(t) > 1:
        step = np.diff(t)
        if (step <= 0).any():
            i = int(np.argmax(step <= 0)) + 1
            raise _err(where, "t", f"time is not increasing ({float(t[i])!r} after {float(t[i - 1])!r})", i)
    return arrays


def _first(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(x) for x in np.argwhere(mask)[0])


def _check_consistency(a: dict[str, np.ndarray], goal: np.ndarray, where: str) -> None:
    """Commands within the simulator's limits, ranges in [0, 10], lidar = bags of scan, l_min =
    min(lidar), delta/theta from pose, goal."""
    tol = CONSISTENCY_TOL
    for k, lo, hi, unit in (("v", V_MIN, V_MAX, "m/s"), ("w", W_MIN, W_MAX, "rad/s")):
        bad = (a[k] < lo) | (a[k] > hi)  # exact: every writer clips (the expert buffer maps v, w to actions)
        if bad.any():
            i = _first(bad)[0]
            raise _err(where, k, f"command {float(a[k][i])!r} outside [{lo}, {hi}] {unit}", i)
    for k in ("scan", "lidar"):
        bad = (a[k] < 0) | (a[k] > MAX_RANGE + tol)
        if bad.any():
            i, j = _first(bad)
            raise _err(where, f"{k}[{j}]", f"range {float(a[k][i, j])!r} outside [0, {MAX_RANGE}] m", i)
    bags = bag_scan(a["scan"])
    bad = np.abs(bags - a["lidar"]) > tol
    if bad.any():
        i, j = _first(bad)
        g = N_BEAMS // N_BAGS
        raise _err(where, f"lidar[{j}]", f"{float(a['lidar'][i, j])!r} is not the min of scan[{j * g}:{(j + 1) * g}] "
                                         f"({float(bags[i, j])!r})", i)
    lmin = a["lidar"].min(axis=1)
    bad = np.abs(lmin - a["l_min"]) > tol
    if bad.any():
        i = _first(bad)[0]
        raise _err(where, "l_min", f"{float(a['l_min'][i])!r} is not min(lidar) ({float(lmin[i])!r})", i)
    d = goal[None, :] - a["pose"][:, :2]
    delta = np.hypot(d[:, 0], d[:, 1])
    bad = (np.abs(delta - a["delta"]) > tol) | (a["delta"] < 0)
    if bad.any():
        i = _first(bad)[0]
        raise _err(where, "delta", f"{float(a['delta'][i])!r} is not the distance from pose to goal "
                                   f"({float(delta[i])!r})", i)
    theta = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - a["pose"][:, 2])
    out = np.abs(a["theta"]) > math.pi + 1e-9
    off = (np.abs(wrap_angle(theta - a["theta"])) > tol) & (delta > tol)
    bad = out | off
    if bad.any():
        i = _first(bad)[0]
        raise _err(where, "theta", f"{float(a['theta'][i])!r} is not the goal bearing minus yaw wrapped to (-pi, pi] "
                                   f"({float(theta[i])!r})", i)
