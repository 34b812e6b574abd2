"""Cleaning a world: the coverage path driven waypoint by waypoint, and what the footprint covered.

:func:`clean` plans the coverage path (:func:`expertnav.core.coverage.plan_coverage`: edge passes
and boustrophedon lanes over the reachable floor, joined by planned paths) from a start and
drives its legs in order with a controller of :mod:`expertnav.experiments.routes` (the policy, or
pure pursuit; :func:`cleaning_controller` gives each its cleaning lookahead) in a one-env
:class:`~expertnav.core.sim.BatchSim`, each leg through a
:class:`~expertnav.core.routing.RouteFollower` (the waypoint ``lookahead`` m along the path, in
sight; replanning by the follower's rules, back to the leg ahead). The footprint's sweep is
accounted at every step (:class:`~expertnav.core.coverage.CoverageMap`).

**Legs and waypoints.** Each leg's follower follows the leg and, beyond its end, the next legs
for a lookahead and a metre, so that the waypoint runs on into the next leg rather than stopping
the robot at every lane's end. A leg is done when the progress along it comes within 0.3 m
(eta_delta) of its end, its waypoint (an edge pass is a loop that ends where it starts: progress,
not position, tells its end). A leg not done within ``route_steps(its length)`` steps (three
times its length at 0.5 m/s, at least 10 s) is skipped: ``skipped_waypoints`` counts it and the
robot goes on to the next leg. A robot more than 0.5 m from the start of its next leg (after a
skip or a recovery) is first led back to it by a plan.

**Collisions** are counted, never silent. The robot backs off: the env is reset at the last
*safe* pose at least 0.5 m of driving before the collision (safe: the lidar's minimum >= 0.4 m and
>= ``edge_clearance`` m from the map's obstacles), heading as it was there, and the leg goes on
from there with a new plan back to it. The second collision on one leg skips it. Without a safe
pose to go back to, the run stops, and ``stopped`` says where and why.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import DT, ETA_DELTA
from expertnav.core.coverage import (DEFAULT_EDGE_CLEARANCE, DEFAULT_LANE_CLEARANCE, DEFAULT_WIDTH, CoverageMap,
                                     CoveragePlan, plan_coverage)
from expertnav.core.planning import GlobalPlanner, PlanningError, arc_lengths, point_at
from expertnav.core.routing import FollowRules, RouteFollower
from expertnav.core.worlds import World, load_world
from expertnav.experiments.routes import (Controller, load_route_policy, policy_controller, pure_pursuit_controller,
                                          route_steps, sim_settings, target_observation, world_planner)

REJOIN = 0.5  #: m from a leg's start beyond which the robot is first led back to it
REJOIN_AHEAD = 1.0  #: m ahead of the progress made along a leg where a replan rejoins it
SAFE_LMIN = 0.4  #: m, the lidar's minimum at a pose the robot may back off to
BACK_OFF = 0.5  #: m of driving between the collision and the pose backed off to
LEG_COLLISIONS = 2  #: collisions on one leg that skip it
#: m, the policy's waypoint along the cleaning path: at 1.0 and 1.5 m (the routes' 1.0 m) the trained
#: policy stood still at the lanes' ends, where the waypoint turns back behind it, and skipped 135 and
#: 72 of expert_hall's 202 waypoints; at 2.5 m, 14 (docs/results.md)
CLEAN_POLICY_LOOKAHEAD = 2.5
#: m, pure pursuit's lookahead on the cleaning path, whose edge passes are 5 cm beyond the collision
#: distance and whose lanes are 0.5 m apart: at the routes' 0.6 m it cut them (53 collisions in
#: expert_hall, 7 at 0.3 m)
CLEAN_PP_LOOKAHEAD = 0.3


def cleaning_controller(kind: str, policy=None) -> Controller:
    """The controller that cleans: 'policy' (needs ``policy``) or 'pure-pursuit', each with its
    cleaning lookahead."""
    if kind == "pure-pursuit":
        return pure_pursuit_controller(lookahead=CLEAN_PP_LOOKAHEAD)
    if kind == "policy":
        if policy is None:
            raise ValueError("cleaning with the policy needs --run or --policy (or --controller pure-pursuit)")
        return policy_controller(policy, lookahead=CLEAN_POLICY_LOOKAHEAD)
    raise ValueError(f"controller: expected policy or pure-pursuit, got {kind!r}")


def default_start(world: World, planner: GlobalPlanner) -> np.ndarray:
    """The world's fixed start, else the free cell with the spawn clearance nearest to 1 m inside
    the first spawn region's lower-left corner, heading +x."""
    if world.start is not None:
        return np.asarray(world.start, dtype=np.float64)
    x0, y0 = world.regions[0][:2]
    want = np.array([x0 + 1.0, y0 + 1.0])
    ok = np.argwhere(planner.clearance >= max(world.spawn.clearance, planner.radius))
    if not len(ok):
        raise PlanningError(f"{world.source}: no free place with {world.spawn.clearance:g} m of clearance to start")
    pts = planner.grid.cell_to_world(ok)
    p = pts[int(np.argmin(np.hypot(*(pts - want).T)))]
    return np.array([p[0], p[1], 0.0])


def clean(controller: Controller, world: World | str, width: float = DEFAULT_WIDTH, start=None,
          sim_config: Optional[SimConfig] = None, lane_clearance: float = DEFAULT_LANE_CLEARANCE,
          edge_clearance: float = DEFAULT_EDGE_CLEARANCE, planner: Optional[GlobalPlanner] = None,
          plan: Optional[CoveragePlan] = None, seed: int = 0, progress: bool = True,
          max_steps: Optional[int] = None) -> dict:
    """Clean ``world`` with ``controller`` (module docstring). Returns the result: ``coverage``,
    ``collisions``, ``time_s``, ``path_length_m``, ``skipped_waypoints``, ``waypoints``,
    ``stopped`` (None, or where and why), and more; ``_poses`` (T, 3), ``_coverage`` (the
    CoverageMap) and ``_plan`` for drawing. ``max_steps``: stop after this many steps in all."""
    from expertnav.core.sim import BatchSim

    t0 = time.time()
    if planner is None:
        world, planner = world_planner(world)
    elif not isinstance(world, World):
        world = load_world(world)
    start = default_start(world, planner) if start is None else np.asarray(start, dtype=np.float64).reshape(-1)
    if start.size == 2:
        start = np.append(start, 0.0)
    if plan is None:
        plan = plan_coverage(planner, start, width=width, lane_clearance=lane_clearance,
                             edge_clearance=edge_clearance)
    legs = plan.legs
    t_plan = time.time() - t0
    cover = CoverageMap(planner.grid, plan.width, plan.floor)
    cfg = dataclasses.replace(sim_config or SimConfig(), max_steps=2 ** 62)
    sim = BatchSim(world, 1, cfg)
    final = legs[-1].path[-1] if legs else start[:2]
    sim.reset(seeds=[seed], start=start[None], goal=np.asarray(final)[None])
    rules = dataclasses.replace(FollowRules(), lookahead=controller.lookahead)
    poses = [sim.pose[0].copy()]
    driven = [0.0]  # m driven up to each pose
    safe_at: list[int] = []  # indices into poses of safe poses
    collisions: list[dict] = []
    skipped, replans, steps = 0, 0, 0
    stopped: Optional[dict] = None
    bar = _bar(len(legs), progress)
    for li, leg in enumerate(legs):
        if stopped is not None:
            break
        pose = sim.pose[0]
        path = leg.path
        if math.hypot(*(pose[:2] - path[0])) > REJOIN:
            try:
                path = np.concatenate([planner.plan(pose, path[0]), path[1:]])
            except PlanningError:
                pass  # the follower plans to the leg's end when it finds the robot strayed
        limit = route_steps(float(arc_lengths(path)[-1]))
        # the legs after this one, up to a lookahead and a metre beyond its end: the waypoint runs on
        # into the next leg instead of stopping at this one's end
        after = _ahead(legs[li + 1:], rules.lookahead + 1.0)
        full = path if after is None else np.concatenate([path, after[1:]])
        tail = 0.0 if after is None else float(arc_lengths(after)[-1])
        follower = RouteFollower(planner, full[-1], rules, path=full, rejoin=REJOIN_AHEAD)
        t_leg, hits = 0, 0
        while True:
            pose = sim.pose[0].copy()
            if _passed(follower, pose, tail):
                break
            if t_leg >= limit:
                skipped += 1
                break
            if max_steps is not None and steps >= max_steps:
                stopped = _where(pose, "the step limit", li)
                break
            target = follower.update(pose, sim.scan[0])
            obs = target_observation(sim.obs, pose[None], target[None])
            vw = np.asarray(controller.command(obs, pose[None], target[None]), dtype=np.float64).reshape(1, 2)
            res = sim.step(vw)
            new = res.pose[0].copy()
            cover.sweep(pose, new)
            poses.append(new)
            driven.append(driven[-1] + math.hypot(*(new[:2] - pose[:2])))
            steps += 1
            t_leg += 1
            if not res.collision[0]:
                c = float(planner.grid.lookup(planner.clearance, new[None, :2], outside=0.0)[0])
                if res.l_min[0] >= SAFE_LMIN and c >= edge_clearance:
                    safe_at.append(len(poses) - 1)
                continue
            hits += 1
            back = _back_off(safe_at, driven)
            collisions.append({"x": float(new[0]), "y": float(new[1]), "leg": li, "kind": leg.kind,
                               "backed_off_to": None if back is None else poses[back][:2].tolist()})
            if back is None:
                stopped = _where(new, "a collision with no safe pose to back off to", li)
                break
            sim.reset(mask=np.array([True]), start=poses[back][None], goal=np.asarray(final)[None],
                      place_movers=False)
            poses.append(poses[back].copy())  # a jump, not driven: the sweep restarts there
            driven.append(driven[-1])
            safe_at = [i for i in safe_at if i <= back]
            if hits >= LEG_COLLISIONS:
                skipped += 1
                break
            follower.replan(poses[back])
        replans += follower.replans
        bar.update(1)
        bar.set_postfix(coverage=f"{cover.fraction():.0%}", collisions=len(collisions), skipped=skipped)
    bar.close()
    covered, floor = cover.area()
    out: dict[str, Any] = {
        "world": world.name, "controller": controller.name, "width": plan.width,
        "coverage": cover.fraction(), "collisions": len(collisions), "time_s": round(steps * DT, 2),
        "path_length_m": float(driven[-1]), "skipped_waypoints": skipped, "waypoints": len(legs),
        "stopped": stopped, "planned_length_m": plan.length, "floor_m2": floor, "covered_m2": covered,
        "start": start.tolist(), "replans": replans, "collision_points": collisions,
        "legs": {k: sum(1 for leg in legs if leg.kind == k) for k in ("edge", "lane", "link", "transit")},
        "rules": {"lane_clearance_m": lane_clearance, "edge_clearance_m": edge_clearance,
                  "lookahead_m": controller.lookahead, "arrival_m": ETA_DELTA,
                  "leg_steps_limit": "route_steps(leg length)", "safe_lmin_m": SAFE_LMIN, "back_off_m": BACK_OFF,
                  "leg_collisions_to_skip": LEG_COLLISIONS},
        "plan_s": round(t_plan, 2), "wall_s": round(time.time() - t0, 2),
        "_poses": np.asarray(poses), "_coverage": cover, "_plan": plan,
    }
    return out


def _ahead(legs, length: float) -> Optional[np.ndarray]:
    """The path of ``legs`` joined, cut ``length`` m along (None without legs)."""
    if not legs:
        return None
    parts, got = [legs[0].path], float(legs[0].length)
    for leg in legs[1:]:
        if got >= length:
            break
        parts.append(leg.path[1:])
        got += leg.length
    p = np.concatenate(parts)
    cum = arc_lengths(p)
    if cum[-1] <= length:
        return p
    return np.concatenate([p[cum < length], point_at(p, length)[None]])


def _passed(follower: RouteFollower, pose, tail: float) -> bool:
    """Whether the robot has reached its leg's end: ``tail`` m before the end of the follower's
    path (the next legs' part, which a replan that rejoins the path keeps); done when the progress
    along the path is within eta_delta of it, or the robot within eta_delta of it with the progress
    within a metre."""
    follower.progress(pose)
    end_s = follower.length - tail
    if follower.s >= end_s - ETA_DELTA:
        return True
    end = point_at(follower.path, end_s)
    return math.hypot(pose[0] - end[0], pose[1] - end[1]) < ETA_DELTA and follower.s >= end_s - 1.0


def _bar(total: int, progress: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="waypoint", disable=not progress, desc="cleaning", leave=False)


def _where(pose, reason: str, leg: int) -> dict:
    return {"x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[2]), "reason": reason, "leg": int(leg)}


def _back_off(safe_at: list[int], driven: list[float]) -> Optional[int]:
    """The last safe pose at least BACK_OFF m of driving before the latest pose (else the
    earliest safe pose there is), or None."""
    if not safe_at:
        return None
    now = driven[-1]
    for i in reversed(safe_at):
        if now - driven[i] >= BACK_OFF:
            return i
    return safe_at[0]


def public(result: dict) -> dict:
    """The result without its drawing data (the keys starting with '_')."""
    return {k: v for k, v in result.items() if not k.startswith("_")}


def plot_coverage(world: World, result: dict, out: str | Path, title: Optional[str] = None) -> Path:
    """The coverage map: covered floor blue, floor left uncovered red, the drive, collisions (x),
    the start and where the run stopped."""
    from expertnav.core.plotting import GOAL_COLOR, draw_pose, draw_world, new_figure
    from matplotlib.transforms import Affine2D

    cover: CoverageMap = result["_coverage"]
    grid = cover.grid
    W, H = world.size
    fig, ax = new_figure((2.0 + 9.0 * W / max(W, H), 1.5 + 9.0 * H / max(W, H)))
    draw_world(ax, world)
    img = np.zeros(grid.shape + (4,))
    img[cover.floor & ~cover.covered] = (0.9, 0.1, 0.1, 0.7)
    img[cover.floor & cover.covered] = (0.2, 0.5, 0.95, 0.35)
    w, h = grid.extent
    x0, y0, yaw = grid.origin
    ax.imshow(img, origin="lower", extent=(0.0, w, 0.0, h), interpolation="nearest", zorder=1,
              transform=Affine2D().rotate(yaw).translate(x0, y0) + ax.transData)
    p = result["_poses"]
    ax.plot(p[:, 0], p[:, 1], "-", color="0.15", lw=0.4, zorder=4)
    for c in result["collision_points"]:
        ax.plot([c["x"]], [c["y"]], "x", color="red", ms=8, mew=2, zorder=6)
    draw_pose(ax, result["start"])
    if result["stopped"]:
        s = result["stopped"]
        ax.plot([s["x"]], [s["y"]], "s", color=GOAL_COLOR, ms=8, zorder=6)
    ax.set_title(title or (f"{world.name}, {result['controller']}: coverage {result['coverage']:.1%}, "
                           f"{result['collisions']} collisions, {result['time_s']:.0f} s, "
                           f"{result['path_length_m']:.0f} m, {result['skipped_waypoints']} skipped"), fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def clean_command(run: Optional[str | Path], world: World | str, width: float = DEFAULT_WIDTH,
                  out: str | Path = "runs/clean", controller: str = "policy", start=None, progress: bool = True,
                  verbose: bool = True) -> dict:
    """`expertnav clean`: clean ``world`` with the policy of ``run`` (a run folder, a ``.pt`` or
    an ``.onnx`` file; ``controller`` 'pure-pursuit' needs none), writing ``OUT/coverage.json``
    and ``OUT/coverage.png``. Returns the public result (with ``files``)."""
    from expertnav.experiments.evaluate.common import _write_json

    w, planner = world_planner(world)
    policy, sim = load_route_policy(run) if (run is not None and controller == "policy") else (None, None)
    ctrl = cleaning_controller(controller, policy)
    res = clean(ctrl, w, width=width, start=start, planner=planner, sim_config=sim_settings(sim), progress=progress)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png = plot_coverage(w, res, out / "coverage.png")
    pub = {**public(res), "policy": None if run is None else str(run),
           "files": {"coverage": str(out / "coverage.json"), "map": str(png)}}
    _write_json(pub, out / "coverage.json")
    if verbose:
        print(format_clean(pub))
    return pub


def format_clean(r: dict) -> str:
    """One line of a cleaning result."""
    stop = r.get("stopped")
    return (f"cleaned {r['world']} with {r['controller']}: coverage {r['coverage']:.1%} of {r['floor_m2']:.0f} m2, "
            f"{r['collisions']} collisions, {r['time_s']:.0f} s, {r['path_length_m']:.0f} m driven "
            f"({r['planned_length_m']:.0f} m planned), {r['skipped_waypoints']}/{r['waypoints']} waypoints skipped"
            + (f"; stopped at ({stop['x']:.2f}, {stop['y']:.2f}): {stop['reason']}" if stop else "")
            + (f"; {r['files']['coverage']}" if r.get("files") else ""))
