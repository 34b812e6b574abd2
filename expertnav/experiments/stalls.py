"""Why a policy stands still: stalls in its timeouts, what the reward pays for them and what its
critic makes of them (``expertnav diagnose stalls RUN``).

A **stall** is a stretch of at least :data:`STALL_STEPS` steps (2 s) in which the executed forward
speed stays below :data:`STALL_V` (0.05 m/s): the robot stands, or turns on the spot. For every
episode of the run's policy (the fixed pairs of a world, and each scenario world from its fixed
start) this records how it ended and which of its steps lie in a stall; at the stalled states s
and, for contrast, at the states of the same episodes where the robot moves, it evaluates

- the run's own immediate reward (eq 14 for the expert reward) of standing, r(s, (0, 0)), of the
  policy's command, r(s, pi(s)), and of driving straight on at 0.5 m/s, r(s, (0.5, 0));
- the run's critic 1 (from ``checkpoints/state.pt``): Q(s, pi(s)), Q(s, stand), Q(s, straight on)
  and Q(s, go-to-goal) (the command of :func:`expertnav.core.controllers.go_to_goal`);
- what standing forever is worth under the reward: r(s, (0, 0)) / (1 - gamma), the value a critic
  converges to for a state the policy never leaves when the 500-step limit is a truncation (it is
  bootstrapped through, never a terminal).

A critic whose Q(s, pi(s)) at stalls is close to the standing value, with Q(s, straight on) and
Q(s, go-to-goal) below it, prefers standing to the moves that lead on: the cause to fix lies in
what it expects of moving there (collision, r_c = -100) against what standing pays.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from expertnav.core.constants import action_to_command

STALL_V = 0.05  #: m/s: below this executed forward speed a step stands still (or turns on the spot)
STALL_STEPS = 20  #: consecutive slow steps (2 s at 10 Hz) that make a stall
STRAIGHT = np.array([0.0, 0.0])  #: actor-space action of (v, w) = (0.5 m/s, 0)
STAND = np.array([-1.0, 0.0])  #: actor-space action of (0, 0)


@dataclasses.dataclass(frozen=True)
class Episodes:
    """Deterministic episodes of one world, stacked over time: obs (T, N, 24), actions (T, N, 2) in
    actor space, executed vw (T, N, 2), alive (T, N) (the step was taken), end (N,) codes
    (1 goal, 2 collision, 3 timeout)."""

    world: str
    obs: np.ndarray
    actions: np.ndarray
    vw: np.ndarray
    alive: np.ndarray
    end: np.ndarray


def drive(policy: Callable[[np.ndarray], np.ndarray], world, starts=None, goals=None, episodes: int = 100,
          seed: int = 12345, sim_config=None) -> Episodes:
    """Run ``policy`` from fixed starts and goals (or the world's fixed pairs, env i seeded seed + i)
    until every episode ends, keeping every observation and action."""
    from expertnav.core.config import SimConfig
    from expertnav.core.sim import BatchSim

    n = episodes if starts is None else len(starts)
    sim = BatchSim(world, n, sim_config or SimConfig())
    obs = sim.reset(seeds=[seed + i for i in range(n)], start=starts, goal=goals).copy()
    alive = np.ones(n, dtype=bool)
    end = np.zeros(n, dtype=np.int64)
    hist: dict[str, list] = {"obs": [], "actions": [], "vw": [], "alive": []}
    while alive.any():
        a = np.clip(np.asarray(policy(obs), dtype=np.float64), -1.0, 1.0)
        res = sim.step(action_to_command(a))
        for k, v in (("obs", obs), ("actions", a), ("vw", res.vw), ("alive", alive.copy())):
            hist[k].append(v)
        code = np.select([res.goal, res.collision, res.truncated], [1, 2, 3], 0)
        done = alive & (code > 0)
        end[done] = code[done]
        alive &= ~done
        obs = res.obs.copy()
    name = getattr(world, "name", str(world))
    return Episodes(name, *(np.stack(hist[k]) for k in ("obs", "actions", "vw", "alive")), end)


def stalled_steps(vw: np.ndarray, alive: np.ndarray, v_eps: float = STALL_V, min_steps: int = STALL_STEPS) -> np.ndarray:
    """(T, N) bool: the steps that lie in a run of at least ``min_steps`` live steps with v < ``v_eps``."""
    from scipy import ndimage

    slow = (vw[..., 0] < v_eps) & alive
    # each episode's runs of slow steps: connected along time only (a vertical structuring element)
    labels, _ = ndimage.label(slow, structure=np.array([[0, 1, 0], [0, 1, 0], [0, 1, 0]]))
    length = np.bincount(labels.ravel())
    length[0] = 0
    return length[labels] >= min_steps


def critic_q(agent, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """Critic 1's Q (B,) of observations (B, 24) and actor-space actions (B, 2), for either agent kind."""
    import torch

    with torch.no_grad():
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=agent.device)
        a = torch.as_tensor(np.asarray(act, dtype=np.float32), device=agent.device)
        if hasattr(agent, "critics"):  # the plain autograd agents
            q = agent.critics[0](o, a)
        else:  # the closed-form agents: an ensemble (n, B)
            q = agent.critic(o, a)[0]
        return q.reshape(-1).cpu().numpy().astype(np.float64)


def load_run_agent(run_dir: str | Path):
    """The run's config and its agent (actor and critics) from ``checkpoints/state.pt``."""
    from expertnav.core.agents import make_agent
    from expertnav.core.checkpoint import torch_load
    from expertnav.method.config import load_config

    run = Path(run_dir)
    state = run / "checkpoints" / "state.pt"
    if not state.is_file():
        raise FileNotFoundError(f"{run}: no checkpoints/state.pt (the critic is kept only in a run's resume state)")
    cfg = load_config(run / "config.yaml")
    st = torch_load(state, weights_only=False)
    agent = make_agent(cfg.agent, seed=cfg.train.seed)
    agent.load_state_dict(st["agent"])
    return cfg, agent, int(st["step"])


def run_reward(cfg, run: Path):
    """The run's eq 18 reward; the expert reward reads the coefficients stored in the run's policy
    checkpoint when the config's coefficients file is not there (a relative path from another
    folder, a copied run)."""
    from expertnav.method.rewards import make_reward, reward_from_config

    r = cfg.reward
    if r.name != "expert" or not r.coefficients or Path(r.coefficients).is_file():
        return reward_from_config(r)
    from expertnav.core.checkpoint import load_checkpoint, method_metadata

    stored = (method_metadata(load_checkpoint(run / "checkpoints" / "latest.pt")) or {}).get("coefficients")
    if not stored:
        raise FileNotFoundError(f"{run}: reward.coefficients {r.coefficients} does not exist and the run's "
                                "checkpoints/latest.pt stores no coefficients")
    return make_reward(r.name, stored, r.r_goal, r.r_collision, shift=r.shift)


def _summary(x: np.ndarray) -> Optional[dict]:
    if x.size == 0:
        return None
    return {"mean": float(x.mean()), "p10": float(np.percentile(x, 10)), "p50": float(np.median(x)),
            "p90": float(np.percentile(x, 90))}


def state_report(agent, reward_fn, obs: np.ndarray, actions: np.ndarray, gamma: float) -> dict:
    """Rewards and critic values of the states ``obs`` (B, 24) with the policy's ``actions`` (B, 2)."""
    from expertnav.core.controllers import go_to_goal

    b = len(obs)
    no = np.zeros(b, dtype=bool)

    def r(a):
        return reward_fn(obs, action_to_command(a), obs, no, no)

    stand, straight = np.tile(STAND, (b, 1)), np.tile(STRAIGHT, (b, 1))
    gtg = np.clip(go_to_goal(obs), -1.0, 1.0)
    r_stand = r(stand)
    return {
        "states": int(b),
        "l_min": _summary(obs[:, :20].min(axis=1)), "delta": _summary(obs[:, 20]),
        "abs_theta": _summary(np.abs(obs[:, 21])),
        "r_stand": _summary(r_stand), "r_policy": _summary(r(actions)), "r_straight": _summary(r(straight)),
        "standing_forever": _summary(r_stand / (1.0 - gamma)),
        "q_policy": _summary(critic_q(agent, obs, actions)), "q_stand": _summary(critic_q(agent, obs, stand)),
        "q_straight": _summary(critic_q(agent, obs, straight)), "q_go_to_goal": _summary(critic_q(agent, obs, gtg)),
    }


def diagnose_stalls(run_dir: str | Path, world: Optional[str] = None, episodes: int = 100, scenarios: bool = True,
                    max_states: int = 4000, seed: int = 0) -> dict:
    """The report of the module docstring for a run folder: per world, the episodes' ends, the
    timeouts that hold a stall, the stalled share of steps, and :func:`state_report` of stalled and
    moving states (``max_states`` of each at most, drawn with ``seed``)."""
    from expertnav.core.worlds import load_world, scenario_names
    from expertnav.experiments.evaluate.common import END_NAMES

    cfg, agent, step = load_run_agent(run_dir)
    reward_fn = run_reward(cfg, Path(run_dir))
    sim_config = cfg.env.sim
    runs = [drive(agent.act, world or cfg.env.world, episodes=episodes, sim_config=sim_config)]
    if scenarios:
        for name in scenario_names():
            w = load_world(name)
            if w.start is not None and w.goal is not None:
                runs.append(drive(agent.act, w, [w.start], [w.goal], sim_config=sim_config))
    rng = np.random.default_rng(seed)
    worlds, pooled = [], {"stalled": ([], []), "moving": ([], [])}
    for ep in runs:
        stall = stalled_steps(ep.vw, ep.alive)
        moving = ep.alive & ~stall & (ep.vw[..., 0] >= STALL_V)
        timeouts = ep.end == 3
        worlds.append({"world": ep.world, "episodes": int(len(ep.end)),
                       "ends": {END_NAMES[c]: int((ep.end == c).sum()) for c in (1, 2, 3)},
                       "timeouts_with_stall": int((stall.any(axis=0) & timeouts).sum()),
                       "stalled_share_of_timeout_steps": float(stall[:, timeouts].sum() / max(ep.alive[:, timeouts].sum(), 1)),
                       "stalled_share_of_steps": float(stall.sum() / ep.alive.sum())})
        for key, mask in (("stalled", stall), ("moving", moving)):
            pooled[key][0].append(ep.obs[mask])
            pooled[key][1].append(ep.actions[mask])
    states = {}
    for key, (o, a) in pooled.items():
        o, a = np.concatenate(o), np.concatenate(a)
        if len(o) > max_states:
            pick = rng.choice(len(o), max_states, replace=False)
            o, a = o[pick], a[pick]
        states[key] = state_report(agent, reward_fn, o, a, cfg.agent.discount) if len(o) else None
    return {"run": str(run_dir), "step": step, "reward": cfg.reward.name, "gamma": cfg.agent.discount,
            "n_step": cfg.buffer.n_step, "stall_rule": {"v_below": STALL_V, "min_steps": STALL_STEPS},
            "worlds": worlds, "states": states}


def format_stalls(rep: dict) -> str:
    """The printed table of :func:`diagnose_stalls`."""
    lines = [f"stalls of {rep['run']} (step {rep['step']}, reward {rep['reward']}, gamma {rep['gamma']}): "
             f"a stall is >= {rep['stall_rule']['min_steps']} steps below {rep['stall_rule']['v_below']} m/s"]
    for w in rep["worlds"]:
        e = w["ends"]
        lines.append(f"  {w['world']:28s} {w['episodes']:3d} ep: goal {e['goal']}, collision {e['collision']}, "
                     f"timeout {e['timeout']} ({w['timeouts_with_stall']} with a stall; stalled "
                     f"{w['stalled_share_of_timeout_steps']:.0%} of timeout steps)")
    rows = ["l_min", "abs_theta", "delta", "r_stand", "r_policy", "r_straight", "standing_forever",
            "q_policy", "q_stand", "q_straight", "q_go_to_goal"]
    s, m = rep["states"].get("stalled"), rep["states"].get("moving")
    lines.append(f"  {'median (p10..p90)':18s}{'stalled states':>28s}{'moving states':>28s}")

    def cell(d, k):
        return "-" if not d or d[k] is None else f"{d[k]['p50']:.2f} ({d[k]['p10']:.2f}..{d[k]['p90']:.2f})"

    lines += [f"  {k:18s}{cell(s, k):>28s}{cell(m, k):>28s}" for k in rows]
    lines.append(f"  states: {s['states'] if s else 0} stalled, {m['states'] if m else 0} moving")
    return "\n".join(lines)


def write_stalls(rep: dict, path: str | Path) -> Path:
    """The report as strict JSON, written atomically."""
    from expertnav.experiments.evaluate.common import _write_json

    return _write_json(rep, Path(path))
