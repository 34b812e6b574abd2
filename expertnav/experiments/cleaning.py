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
*safe* pose at least 0.5 m of driving before the collision (safe: the lidar's minimum >= 0.32 m
and >= ``edge_clearance`` m, less a cell, from the map's obstacles: an edge pass is safe), heading
as it was there, and the leg goes on from there with a new plan that rejoins it 1 m ahead of the
collision. A collision within 0.5 m of driving after a back-off backs off 0.5 m further than that
one did. A second collision at the same place (within 1.5 m of progress along the leg beyond the
last) passes that stretch by: the new plan rejoins the leg 2 m ahead of it. ``skipped_m`` adds up
the metres of the legs so passed by (1 m or 2 m a collision) and the rest of every leg skipped:
where a rejoin point would lie beyond the leg's end, the leg's fifth collision, or the leg running
out of time (``skipped_waypoints``). So one doorway's jamb costs a few metres of a 100 m edge pass,
not all of it. Without a safe pose to go back to, the run stops, and ``stopped`` says where and
why.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import DT, ETA_DELTA, ETA_L
from expertnav.core.controllers import ROTATE_ABOVE
from expertnav.core.coverage import (DEFAULT_EDGE_CLEARANCE, DEFAULT_LANE_CLEARANCE, DEFAULT_WIDTH, CoverageMap,
                                     CoveragePlan, plan_coverage)
from expertnav.core.paths import progress_in_window
from expertnav.core.planning import GlobalPlanner, PlanningError, arc_lengths, point_at
from expertnav.core.routing import FollowRules, RouteFollower
from expertnav.core.worlds import World, load_world
from expertnav.experiments.routes import (Controller, load_route_policy, policy_controller, pure_pursuit_controller,
                                          route_steps, sim_settings, target_observation, world_planner)

REJOIN = 0.5  #: m from a leg's start beyond which the robot is first led back to it
REJOIN_AHEAD = 1.0  #: m ahead of the progress made along a leg where a replan rejoins it
#: m, the lidar's minimum at a pose the robot may back off to: the collision distance and two of the
#: lidar noise's standard deviations (the map's clearance there, which the lidar's front half does
#: not see whole, is checked too)
SAFE_LMIN = ETA_L + 0.02
BACK_OFF = 0.5  #: m of driving between the collision and the pose backed off to
LEG_COLLISIONS = 2  #: collisions at one place of a leg that pass that stretch of it by
LEG_MAX_COLLISIONS = 5  #: collisions on one leg that skip the rest of it
SAME_PLACE = 1.5  #: m of progress along a leg beyond a collision within which the next is at the same place
PASS_BY = 2.0  #: m ahead of the collision where the plan rejoins a leg whose stretch is passed by
#: m, the policy's waypoint along the cleaning path, and (rad) how far off its heading a waypoint is
#: turned to on the spot first (pure pursuit's angle too). Without the turn the trained policy stood still at the lanes' ends,
#: where a near waypoint turns back behind it (135 of expert_hall's 202 legs skipped at 1.0 m, 15 at
#: 2.5 m, 50% covered); with it a near waypoint holds the lanes: 0.4 m and 60 degrees covered 72% with
#: no collision (docs/results.md)
CLEAN_POLICY_LOOKAHEAD = 0.4
CLEAN_POLICY_ROTATE = ROTATE_ABOVE
#: m, pure pursuit's lookahead on the cleaning path, whose edge passes are 5 cm beyond the collision
#: distance and whose lanes are 0.5 m apart: at the routes' 0.6 m it cut them (53 collisions in
#: expert_hall, 7 at 0.3 m)
CLEAN_PP_LOOKAHEAD = 0.3
#: m from obstacles to the edge passes each controller is handed. Pure pursuit: at the coverage plan's
#: 0.35 (5 cm beyond the collision distance; 96% of expert_hall's floor driven exactly) the lidar's 1 cm
#: noise had it collide 8 times (83% covered), at 0.4 twice (88%; 89% driven exactly), at 0.45 never
#: (84%). The policy keeps off the walls either way: at 0.35 no collision (50%), at 0.4 three (52%).
CLEAN_EDGE_CLEARANCE = {"policy": DEFAULT_EDGE_CLEARANCE, "pure-pursuit": 0.4}


def cleaning_controller(kind: str, policy=None) -> Controller:
    """The controller that cleans: 'policy' (needs ``policy``; a waypoint far off its heading is
    turned to on the spot first) or 'pure-pursuit', each with its cleaning lookahead."""
    if kind == "pure-pursuit":
        return pure_pursuit_controller(lookahead=CLEAN_PP_LOOKAHEAD)
    if kind == "policy":
        if policy is None:
            raise ValueError("cleaning with the policy needs --run or --policy (or --controller pure-pursuit)")
        return policy_controller(policy, lookahead=CLEAN_POLICY_LOOKAHEAD, rotate_above=CLEAN_POLICY_ROTATE)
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
          max_steps: Optional[int] = None, overlap: float = 0.0) -> dict:
    """Clean ``world`` with ``controller`` (module docstring). Returns the result: ``coverage``,
    ``collisions``, ``time_s``, ``path_length_m``, ``skipped_waypoints``, ``waypoints``,
    ``stopped`` (None, or where and why), and more; ``_poses`` (T, 3), ``_coverage`` (the
    CoverageMap) and ``_plan`` for drawing. ``max_steps``: stop after this many steps in all;
    ``overlap``: m by which neighbouring lanes overlap (:func:`~expertnav.core.coverage.plan_coverage`)."""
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
                             edge_clearance=edge_clearance, overlap=overlap)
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
    last_back: Optional[tuple[float, float]] = None  # the latest back-off: m driven to the pose backed off to, and then
    collisions: list[dict] = []
    skipped, replans, steps = 0, 0, 0
    skipped_m = 0.0  # m of the legs' paths passed by after collisions, and the rest of the legs skipped
    stopped: Optional[dict] = None
    bar = _bar(len(legs), progress)
    safe_clearance = edge_clearance - planner.grid.resolution  # the edge passes are safe, to a cell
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
        cum = arc_lengths(full)
        place = _Place(full, cum, end=float(cum[-1]) - tail)
        t_leg, leg_hits = 0, 0
        while True:
            pose = sim.pose[0].copy()
            if _passed(follower, pose, tail):
                break
            if t_leg >= limit:
                skipped_m += place.rest()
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
            place.update(new)
            steps += 1
            t_leg += 1
            if not res.collision[0]:
                c = float(planner.grid.lookup(planner.clearance, new[None, :2], outside=0.0)[0])
                if res.l_min[0] >= SAFE_LMIN and c >= safe_clearance:
                    safe_at.append(len(poses) - 1)
                continue
            hits = place.collided()
            # within BACK_OFF of driving after the last back-off: that pose led straight here, go further back
            again = last_back is not None and driven[-1] - last_back[1] < BACK_OFF
            back = _back_off(safe_at, driven, last_back[0] - BACK_OFF if again else math.inf)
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
            last_back = (driven[back], driven[-1])
            ahead = REJOIN_AHEAD if hits < LEG_COLLISIONS else PASS_BY
            leg_hits += 1
            if leg_hits >= LEG_MAX_COLLISIONS or place.s + ahead >= place.end - ETA_DELTA:
                skipped_m += place.rest()
                skipped += 1
                break
            if follower.replan(poses[back], rejoin=ahead):
                skipped_m += place.pass_by(ahead)
        replans += follower.replans
        bar.update(1)
        bar.set_postfix(coverage=f"{cover.fraction():.0%}", collisions=len(collisions), skipped=skipped)
    bar.close()
    covered, floor = cover.area()
    out: dict[str, Any] = {
        "world": world.name, "controller": controller.name, "width": plan.width,
        "coverage": cover.fraction(), "collisions": len(collisions), "time_s": round(steps * DT, 2),
        "path_length_m": float(driven[-1]), "skipped_waypoints": skipped, "skipped_m": round(skipped_m, 2),
        "waypoints": len(legs),
        "stopped": stopped, "planned_length_m": plan.length, "floor_m2": floor, "covered_m2": covered,
        "start": start.tolist(), "replans": replans, "collision_points": collisions,
        "legs": {k: sum(1 for leg in legs if leg.kind == k) for k in ("edge", "lane", "link", "transit")},
        "rules": {"lane_clearance_m": lane_clearance, "edge_clearance_m": edge_clearance, "overlap_m": overlap,
                  "lookahead_m": controller.lookahead, "arrival_m": ETA_DELTA,
                  "rotate_above_deg": (None if controller.rotate_above is None
                                       else round(math.degrees(controller.rotate_above), 1)),
                  "leg_steps_limit": "route_steps(leg length)", "safe_lmin_m": SAFE_LMIN, "back_off_m": BACK_OFF,
                  "collisions_to_pass_by": LEG_COLLISIONS, "collisions_to_skip": LEG_MAX_COLLISIONS,
                  "same_place_m": SAME_PLACE, "pass_by_m": PASS_BY},
        "plan_s": round(t_plan, 2), "wall_s": round(time.time() - t0, 2),
        "_poses": np.asarray(poses), "_coverage": cover, "_plan": plan,
    }
    return out


@dataclasses.dataclass
class _Place:
    """Where the robot is along one leg's path ``path`` (K, 2) (its arc lengths ``cum``; m along
    it, which the follower's replans do not change, up to the leg's end ``end``), and the
    collisions at the latest place."""

    path: np.ndarray
    cum: np.ndarray
    end: float
    s: float = 0.0
    hits: int = 0
    hit_s: float = -math.inf

    def update(self, pose) -> None:
        self.s = progress_in_window(self.path, self.cum, self.s, pose).s

    def collided(self) -> int:
        """Count a collision at the progress made; the collisions at this place so far."""
        self.hits = self.hits + 1 if self.s - self.hit_s <= SAME_PLACE else 1
        self.hit_s = self.s
        return self.hits

    def pass_by(self, ahead: float) -> float:
        """The plan now rejoins the leg ``ahead`` m beyond the progress: the m passed by. After a
        stretch is passed by, the next collision is at a new place."""
        self.s += ahead
        if ahead >= PASS_BY:
            self.hits, self.hit_s = 0, -math.inf
        return ahead

    def rest(self) -> float:
        """m of the leg left."""
        return max(0.0, self.end - self.s)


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


def _back_off(safe_at: list[int], driven: list[float], before: float = math.inf) -> Optional[int]:
    """The last safe pose at least BACK_OFF m of driving before the latest pose and driven to by
    ``before`` m (else the earliest safe pose there is), or None."""
    if not safe_at:
        return None
    limit = min(driven[-1] - BACK_OFF, before)
    for i in reversed(safe_at):
        if driven[i] <= limit:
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
                  verbose: bool = True, overlap: float = 0.0,
                  edge_clearance: Optional[float] = None) -> dict:
    """`expertnav clean`: clean ``world`` with the policy of ``run`` (a run folder, a ``.pt`` or
    an ``.onnx`` file; ``controller`` 'pure-pursuit' needs none), writing ``OUT/coverage.json``
    and ``OUT/coverage.png``; ``overlap`` and ``edge_clearance`` as for :func:`clean` (None: the
    controller's, :data:`CLEAN_EDGE_CLEARANCE`). Returns the public result (with ``files``)."""
    from expertnav.experiments.evaluate.common import _write_json

    w, planner = world_planner(world)
    policy, sim = load_route_policy(run) if (run is not None and controller == "policy") else (None, None)
    ctrl = cleaning_controller(controller, policy)
    edge = CLEAN_EDGE_CLEARANCE[controller] if edge_clearance is None else edge_clearance
    res = clean(ctrl, w, width=width, start=start, planner=planner, sim_config=sim_settings(sim), progress=progress,
                overlap=overlap, edge_clearance=edge)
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
            f"({r['planned_length_m']:.0f} m planned), {r['skipped_waypoints']}/{r['waypoints']} waypoints skipped, "
            f"{r.get('skipped_m', 0.0):.0f} m passed by"
            + (f"; stopped at ({stop['x']:.2f}, {stop['y']:.2f}): {stop['reason']}" if stop else "")
            + (f"; {r['files']['coverage']}" if r.get("files") else ""))
