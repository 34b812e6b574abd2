"""Long routes: a global plan followed by the learned local planner, against two baselines.

A **route** is a start pose and a goal with a plan between them
(:class:`~expertnav.core.planning.GlobalPlanner` on the world's inflated grid,
:func:`~expertnav.core.worlds.grid.rasterize`). K routes drive together in one
:class:`~expertnav.core.sim.BatchSim` of K envs (:func:`drive_routes`), each env's own goal set to
the route's final goal, so that the simulator's goal flag means arrival. Three controllers
(:func:`controllers`):

- ``policy+planner``: the policy's observation has the delta and theta of the waypoint of a
  :class:`~expertnav.core.routing.RouteFollower` (1.0 m ahead along the plan, in sight, replanning when the
  robot strays, the lidar sees the way blocked, or it makes no progress) instead of the final goal;
- ``bare policy``: the same policy given the final goal only (the simulator's own observation);
- ``pure pursuit``: the same plan and follower (0.6 m lookahead) tracked by
  :func:`~expertnav.core.controllers.pure_pursuit` (Coulter 1992) at 0.5 m/s, blind to obstacles
  off the plan.

**The plan** (:func:`world_planner`, :data:`PLANNER`): cells nearer an obstacle than the
simulator's collision distance (0.3 m) are impassable, 0.5 m of clearance is kept where there is
room and up to 1.5 m preferred, so that a plan does not graze corners.

**Episode length**: ``route_steps(L) = max(100, ceil(3 L / 0.5 m/s / 0.1 s))`` steps for a plan
of L m (three times the time at 0.5 m/s); the same for every controller. A route ends at the goal
(success), at the first collision, or at that limit (timeout). Results: the end, time (s), the
length driven and planned (m), replans (and why).

**Routes for evaluation** (:func:`sample_routes`): start and goal drawn uniformly in the world's
spawn regions with its spawn clearance (m from the map's blocked cells), ``distance`` (6-30 m)
apart in a straight line, kept when the planner connects them; the start's yaw uniform.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import DT, ETA_L, W_MAX, action_to_command
from expertnav.core.controllers import pure_pursuit, rotate_to_heading
from expertnav.core.obs import wrap_angle
from expertnav.core.planning import GlobalPlanner, PlanningError, arc_lengths
from expertnav.core.routing import FollowRules, RouteFollower
from expertnav.core.worlds import World, load_world, rasterize

BUDGET_SPEED = 0.5  #: m/s at which the episode limit allows the route three times over
BUDGET_FACTOR = 3.0
MIN_STEPS = 100  #: the shortest episode limit, steps
ROUTE_DISTANCE = (6.0, 30.0)  #: m, straight-line start-goal distance of evaluation routes
ROUTES_SEED = 20221011  #: seed of the evaluation routes
#: m, the policy's waypoint along the plan: of 1.0, 1.5, 2.0 and 2.5 m, 1.0 m reached the most goals
#: on 100 validation routes (seeds 1 and 2, not the evaluation's) in expert_hall (100%; 98% at 2.5 m)
#: and training_arena (97%; 88% at 2.5 m), and the soonest (docs/results.md)
POLICY_LOOKAHEAD = 1.0
PP_LOOKAHEAD = 0.6  #: m, pure pursuit's lookahead
PP_SPEED = 0.5  #: m/s, pure pursuit's cruise speed
ENDS = ("goal", "collision", "timeout")
#: the planner of routes and cleaning: the simulator's collision distance (eta_l = 0.3 m, the
#: lidar's minimum range) is impassable, 0.5 m of clearance is kept where there is room, and
#: clearance up to 1.5 m is preferred (``clearance_weight``), so that paths keep off corners
PLANNER = dict(radius=ETA_L, margin=0.2, clearance_weight=1.0, clearance_reach=1.0)


def route_steps(length: float) -> int:
    """The episode limit (steps) of a route whose plan is ``length`` m (module docstring)."""
    return max(MIN_STEPS, math.ceil(BUDGET_FACTOR * float(length) / BUDGET_SPEED / DT - 1e-9))


@dataclasses.dataclass(frozen=True)
class Route:
    """start (3,) [x, y, yaw], goal (2,), path (K, 2): the plan between them."""

    start: np.ndarray
    goal: np.ndarray
    path: np.ndarray

    @property
    def length(self) -> float:
        return float(arc_lengths(self.path)[-1])


def plan_route(planner: GlobalPlanner, start, goal) -> Route:
    """A :class:`Route` from ``start`` ([x, y, yaw]) to ``goal`` ([x, y]); PlanningError if none."""
    s = np.asarray(start, dtype=np.float64).reshape(-1)
    if s.size == 2:
        s = np.append(s, 0.0)
    g = np.asarray(goal, dtype=np.float64).reshape(-1)[:2]
    return Route(s[:3].copy(), g.copy(), planner.plan(s, g))


def world_planner(world: World | str) -> tuple[World, GlobalPlanner]:
    """The world (loaded) and a planner on its grid with the rules of :data:`PLANNER`."""
    w = load_world(world) if not isinstance(world, World) else world
    return w, GlobalPlanner(rasterize(w), **PLANNER)


def sample_routes(world: World | str, n: int, seed: int = ROUTES_SEED,
                  distance: tuple[float, float] = ROUTE_DISTANCE, clearance: Optional[float] = None,
                  planner: Optional[GlobalPlanner] = None, max_tries: int = 200) -> list[Route]:
    """``n`` reachable routes drawn as the module docstring says; ValueError when ``max_tries``
    draws per route find none (the world is smaller than ``distance``)."""
    if planner is None:
        world, planner = world_planner(world)
    elif not isinstance(world, World):
        world = load_world(world)
    lo, hi = float(distance[0]), float(distance[1])
    clear = world.spawn.clearance if clearance is None else float(clearance)
    regions = np.asarray(world.regions, dtype=np.float64)
    area = (regions[:, 2] - regions[:, 0]) * (regions[:, 3] - regions[:, 1])
    rng = np.random.default_rng(seed)
    grid = planner.grid

    def point() -> np.ndarray:
        for _ in range(1000):
            x0, y0, x1, y1 = regions[rng.choice(len(regions), p=area / area.sum())]
            p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if float(grid.lookup(planner.clearance, p[None], outside=0.0)[0]) >= clear:
                return p
        raise ValueError(f"{world.source}: no point with clearance {clear} m in the spawn regions")

    routes: list[Route] = []
    for _ in range(int(n)):
        for _ in range(max_tries):
            a, b = point(), point()
            if not lo <= math.hypot(*(b - a)) <= hi:
                continue
            try:
                routes.append(plan_route(planner, [a[0], a[1], rng.uniform(-math.pi, math.pi)], b))
                break
            except PlanningError:
                continue
        else:
            raise ValueError(f"{world.source}: no reachable start/goal pair {lo:g}-{hi:g} m apart in "
                             f"{max_tries} draws")
    return routes


# ---------------------------------------------------------------------------------------------
# controllers

PolicyFn = Callable[[np.ndarray], np.ndarray]  #: obs (N, 24) -> actor-space actions (N, 2)


@dataclasses.dataclass
class Controller:
    """``command(obs, pose, target) -> (v, w)`` (N, 2), m/s and rad/s; ``planned``: it is handed the
    follower's waypoint (else the final goal), at ``lookahead`` m along the plan."""

    name: str
    command: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    planned: bool = True
    lookahead: float = POLICY_LOOKAHEAD
    rotate_above: Optional[float] = None
    """rad: a target further off the heading is turned to on the spot (None: never), for the record."""


def policy_controller(policy: PolicyFn, planned: bool = True, lookahead: float = POLICY_LOOKAHEAD,
                      name: Optional[str] = None, rotate_above: Optional[float] = None) -> Controller:
    """A policy (obs -> actor-space actions) as a controller: its observation's delta and theta
    are the target's. ``rotate_above`` (rad): a target further off the heading is turned to on the
    spot at full rate first (:func:`~expertnav.core.controllers.rotate_to_heading`), not handed to
    the policy."""

    def command(obs, pose, target):
        a = np.asarray(policy(obs), dtype=np.float64).reshape(len(obs), 2)
        if not np.isfinite(a).all():
            raise ValueError("the policy returned non-finite actions")
        vw = action_to_command(np.clip(a, -1.0, 1.0))
        if rotate_above is None:
            return vw
        return rotate_to_heading(vw, obs[:, 21].astype(np.float64), rotate_above, W_MAX)

    return Controller(name or ("policy+planner" if planned else "bare policy"), command, planned, lookahead,
                      rotate_above)


def pure_pursuit_controller(speed: float = PP_SPEED, lookahead: float = PP_LOOKAHEAD) -> Controller:
    """The planner's path tracked by pure pursuit (Coulter 1992) at ``speed`` m/s."""
    return Controller("pure pursuit", lambda obs, pose, target: pure_pursuit(pose, target, v=speed),
                      True, lookahead)


def controllers(policy: Optional[PolicyFn]) -> list[Controller]:
    """The three controllers of the comparison (only pure pursuit without a policy)."""
    out = [policy_controller(policy), policy_controller(policy, planned=False)] if policy is not None else []
    return out + [pure_pursuit_controller()]


def target_observation(obs: np.ndarray, pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``obs`` (N, 24) with delta and theta (obs[:, 20:22]) of ``target`` (N, 2) from ``pose`` (N, 3),
    as the simulator computes them for its goal."""
    out = np.array(obs, dtype=np.float32, copy=True)
    d = target - pose[:, :2]
    out[:, 20] = np.hypot(d[:, 0], d[:, 1])
    out[:, 21] = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
    return out


# ---------------------------------------------------------------------------------------------
# driving


def drive_routes(controller: Controller, world: World | str, routes: Sequence[Route], *,
                 planner: Optional[GlobalPlanner] = None, sim_config: Optional[SimConfig] = None,
                 rules: Optional[FollowRules] = None, seed: int = 0, record: bool = False,
                 max_steps: Optional[int] = None) -> list[dict]:
    """Drive ``routes`` with ``controller``, all in one BatchSim (env i seeded ``seed + i``: its
    movers and lidar noise), each for :func:`route_steps` of its plan (``max_steps``: that many for
    every route instead). One result per route: ``end`` ('goal', 'collision', 'timeout'),
    ``time_s``, ``driven_length``, ``planned_length``, ``steps_limit``, ``replans``,
    ``replan_reasons``, ``replan_failures``; with ``record`` also ``poses`` (T, 3), ``paths`` (the
    plans followed, first to last) and ``layout`` (the movers as placed)."""
    if planner is None:
        world, planner = world_planner(world)
    elif not isinstance(world, World):
        world = load_world(world)
    k = len(routes)
    if k == 0:
        return []
    limits = np.array([route_steps(r.length) if max_steps is None else int(max_steps) for r in routes])
    cfg = dataclasses.replace(sim_config or SimConfig(), max_steps=int(limits.max()))
    from expertnav.core.sim import BatchSim

    sim = BatchSim(world, k, cfg)
    sim.reset(seeds=[seed + i for i in range(k)], start=np.stack([r.start for r in routes]),
              goal=np.stack([r.goal for r in routes]))
    rules = dataclasses.replace(rules or FollowRules(), lookahead=controller.lookahead)
    followers = [RouteFollower(planner, r.goal, rules, path=r.path) for r in routes] if controller.planned else None
    active = np.ones(k, dtype=bool)
    end = np.zeros(k, dtype=np.int64)
    steps = np.zeros(k, dtype=np.int64)
    driven = np.zeros(k)
    targets = np.stack([r.goal for r in routes]).astype(np.float64)
    poses = [[sim.pose[i].copy()] for i in range(k)] if record else None
    paths = [[r.path] for r in routes] if record else None
    while active.any():
        pose = sim.pose.copy()
        if followers is not None:
            for i in np.flatnonzero(active):
                f = followers[i]
                before = f.path
                targets[i] = f.update(pose[i], sim.scan[i])
                if record and f.path is not before:
                    paths[i].append(f.path)
        obs = target_observation(sim.obs, pose, targets)
        vw = np.asarray(controller.command(obs, pose, targets), dtype=np.float64).reshape(k, 2)
        vw[~active] = 0.0
        res = sim.step(vw)
        driven[active] += np.hypot(*(res.pose[active, :2] - pose[active, :2]).T)
        steps[active] += 1
        code = np.select([res.goal, res.collision, steps >= limits], [1, 2, 3], 0)
        done = active & (code > 0)
        end[done] = code[done]
        if record:
            for i in np.flatnonzero(active):
                poses[i].append(res.pose[i].copy())
        active &= ~done
    out = []
    for i, r in enumerate(routes):
        row = {"end": ENDS[end[i] - 1], "time_s": round(float(steps[i] * DT), 3),
               "driven_length": float(driven[i]), "planned_length": r.length, "steps_limit": int(limits[i])}
        if followers is not None:
            row.update({k_: v for k_, v in followers[i].summary().items() if k_ != "planned_length"})
        else:
            row.update(replans=0, replan_reasons={}, replan_failures=0)
        if record:
            row.update(poses=np.asarray(poses[i]), paths=paths[i], layout=sim.layout(i))
        out.append(row)
    return out


def summarize(results: Sequence[dict]) -> dict:
    """Rates of the ends, and means: time (s) and driven length (m) of the successes, planned
    length (m), replans."""
    n = len(results)
    ends = [r["end"] for r in results]
    ok = [r for r in results if r["end"] == "goal"]

    def mean(xs):
        xs = list(xs)
        return float(np.mean(xs)) if xs else None

    return {"routes": n, **{("success" if e == "goal" else e): (ends.count(e) / n if n else None) for e in ENDS},
            "mean_time_s": mean(r["time_s"] for r in ok), "mean_driven_length": mean(r["driven_length"] for r in ok),
            "mean_planned_length": mean(r["planned_length"] for r in results),
            "mean_replans": mean(r["replans"] for r in results)}


def _public(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("poses", "paths", "layout")}


def evaluate_routes(policy: Optional[PolicyFn], world: World | str = "expert_hall", n: int = 50,
                    seed: int = ROUTES_SEED, distance: tuple[float, float] = ROUTE_DISTANCE,
                    sim_config: Optional[SimConfig] = None, out_dir: Optional[str | Path] = None,
                    figure: bool = True, verbose: bool = True) -> dict:
    """The three controllers (:func:`controllers`) on the same ``n`` routes of ``world``; with
    ``out_dir``, writes ``routes.json`` (summary and per-route rows of each) and ``routes.png``."""
    from expertnav.experiments.evaluate.common import _write_json

    w, planner = world_planner(world)
    t0 = time.time()
    routes = sample_routes(w, n, seed=seed, distance=distance, planner=planner)
    result: dict[str, Any] = {"world": w.name, "routes": len(routes), "seed": int(seed),
                              "distance": list(distance), "rules": _rules_text(), "controllers": {}}
    recorded = {}
    for c in controllers(policy):
        rows = drive_routes(c, w, routes, planner=planner, sim_config=sim_config, record=figure)
        recorded[c.name] = rows
        result["controllers"][c.name] = {**summarize(rows), "per_route": [_public(r) for r in rows]}
        if verbose:
            s = result["controllers"][c.name]
            print(f"routes in {w.name}: {c.name:15s} success {s['success']:.0%}, collision {s['collision']:.0%}, "
                  f"timeout {s['timeout']:.0%}, mean replans {s['mean_replans']:.2f}")
    result["starts"] = [r.start.tolist() for r in routes]
    result["goals"] = [r.goal.tolist() for r in routes]
    result["wall_s"] = round(time.time() - t0, 2)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if figure:
            result["figure"] = str(plot_routes(w, routes, recorded, out / "routes.png"))
        _write_json(result, out / "routes.json")
    return result


def _rules_text() -> dict:
    r = FollowRules()
    return {"policy_lookahead_m": POLICY_LOOKAHEAD, "pure_pursuit_lookahead_m": PP_LOOKAHEAD,
            "pure_pursuit_speed": PP_SPEED, "stray_m": r.stray, "block_horizon_m": r.block_horizon,
            "no_progress": f"{r.progress} m in {r.patience} steps",
            "steps_limit": f"max({MIN_STEPS}, ceil({BUDGET_FACTOR:g} L / {BUDGET_SPEED} m/s / {DT} s))"}


# ---------------------------------------------------------------------------------------------
# one route, and figures

COLORS = {"policy+planner": "tab:blue", "bare policy": "tab:orange", "pure pursuit": "tab:green"}


def _draw_route(ax, route: Route, rows: dict[str, dict], plans: bool = True) -> None:
    from expertnav.core.plotting import GOAL_COLOR, draw_pose

    ax.plot(route.path[:, 0], route.path[:, 1], "--", color="0.3", lw=1.0, zorder=3, label="plan")
    for name, row in rows.items():
        col = COLORS.get(name, "tab:blue")
        if plans:
            for p in row.get("paths", [])[1:]:
                ax.plot(p[:, 0], p[:, 1], ":", color=col, lw=0.8, alpha=0.7, zorder=3)
        xy = row["poses"]
        ax.plot(xy[:, 0], xy[:, 1], "-", color=col, lw=1.4, zorder=4,
                label=f"{name}: {row['end']}, {row['time_s']:.0f} s" + (f", {row['replans']} replans"
                                                                      if row.get("replans") else ""))
        if row["end"] == "collision":
            ax.plot([xy[-1, 0]], [xy[-1, 1]], "x", color="red", ms=8, mew=2, zorder=6)
    draw_pose(ax, route.start)
    ax.plot([route.goal[0]], [route.goal[1]], "*", color=GOAL_COLOR, ms=12, zorder=5)


def plot_routes(world: World, routes: Sequence[Route], recorded: dict[str, list[dict]], out: Path,
                count: int = 6) -> Path:
    """The first ``count`` routes, each controller's drive over the plan, in a grid of panels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from expertnav.core.plotting import draw_world

    m = min(count, len(routes))
    cols = min(3, m)
    rows = math.ceil(m / cols)
    W, H = world.size
    fig = Figure(figsize=(cols * (1.0 + 5.0 * W / max(W, H)), rows * (1.0 + 5.0 * H / max(W, H))))
    FigureCanvasAgg(fig)
    for j in range(m):
        ax = fig.add_subplot(rows, cols, j + 1)
        first = next(iter(recorded.values()))[j]
        draw_world(ax, world, layout=first.get("layout", ()))
        _draw_route(ax, routes[j], {name: rs[j] for name, rs in recorded.items()}, plans=False)
        ax.set_title(f"route {j}: {routes[j].length:.1f} m planned", fontsize=9)
        ax.legend(loc="upper right", fontsize=6)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out


def load_route_policy(run: str | Path) -> tuple[PolicyFn, Optional[dict]]:
    """The policy of a run folder, a ``.pt`` checkpoint or an ``.onnx`` file
    (:func:`expertnav.deploy.policies.load_policy`) as obs -> actor-space actions, and the run's
    simulator settings (``env.sim``) where the file names them."""
    from expertnav.deploy.policies import load_policy

    pol = load_policy(run)
    sim = ((pol.meta or {}).get("config") or {}).get("env", {}).get("sim")
    return pol.action, sim


def sim_settings(sim: Optional[dict]) -> SimConfig:
    """A SimConfig from a run's ``env.sim`` mapping (None: the defaults)."""
    if sim is None:
        return SimConfig()
    from expertnav.core.config import from_dict

    return from_dict(SimConfig, dict(sim), where="config.env.sim")


def run_route(run: Optional[str | Path], world: World | str, start, goal, controller: str = "policy",
              out: Optional[str | Path] = None, seed: int = 0) -> dict:
    """One route by the policy of ``run`` (``controller`` 'policy': with the planner, 'bare': the
    final goal only, 'pure-pursuit': no policy, ``run`` may be None); with ``out``, a PNG of the
    plan, the replans and the drive over the map. Returns the route's result (:func:`drive_routes`)."""
    w, planner = world_planner(world)
    route = plan_route(planner, start, goal)
    if controller == "pure-pursuit":
        ctrl, sim = pure_pursuit_controller(), None
    elif controller in ("policy", "bare"):
        if run is None:
            raise ValueError(f"controller {controller!r} needs a policy (--run or --policy)")
        policy, sim = load_route_policy(run)
        ctrl = policy_controller(policy, planned=controller == "policy")
    else:
        raise ValueError(f"controller: expected policy, bare or pure-pursuit, got {controller!r}")
    row = drive_routes(ctrl, w, [route], planner=planner, sim_config=sim_settings(sim), seed=seed, record=True)[0]
    if out is not None:
        from expertnav.core.plotting import draw_world, new_figure

        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        W, H = w.size
        fig, ax = new_figure((2.0 + 8.0 * W / max(W, H), 1.5 + 8.0 * H / max(W, H)))
        draw_world(ax, w, layout=row["layout"])
        _draw_route(ax, route, {ctrl.name: row})
        ax.set_title(f"{w.name}: {route.length:.1f} m planned, {row['driven_length']:.1f} m driven", fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        fig.tight_layout()
        fig.savefig(out, dpi=120)
        row["figure"] = str(out)
    return row


def format_route(row: dict) -> str:
    """One line: the end, time, lengths and replans of a route."""
    why = ", ".join(f"{k} {v}" for k, v in row.get("replan_reasons", {}).items())
    return (f"{row['end']} after {row['time_s']:.1f} s (limit {row['steps_limit'] * DT:.0f} s): driven "
            f"{row['driven_length']:.2f} m, planned {row['planned_length']:.2f} m, {row['replans']} replans"
            + (f" ({why})" if why else "") + (f"; figure {row['figure']}" if row.get("figure") else ""))
