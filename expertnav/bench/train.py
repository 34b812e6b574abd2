"""`expertnav bench train`: TD3 gradient updates per second at batch 42 on one CPU thread.

Three learners do the same TD3 update (twin critics, smoothing, policy delay 2) on random data:

- ``ours``: :func:`expertnav.core.agents.make_agent` (closed-form gradients, stacked twin critic, fused
  Adam, flat soft update), called as the trainer calls it: ``update_many`` on the updates of one
  vector env step (:func:`updates_per_env_step`), which shares each pair's target pass;
- ``naive``: the same networks under the plain autograd TD3 of
  :class:`expertnav.core.agents.autograd.AutogradTD3` (two :class:`Critic` modules, default Adam, a
  Python loop soft update, the critic not frozen in the actor step), one ``update`` at a time
  (each reads its six stats back, as the trainer does);
- ``sb3``: Stable-Baselines3's TD3 with its defaults and ``net_arch=[800, 600]`` (an MLP over the flat
  observation, not the paper's encoders), trained by its own ``.train()`` on a pre-filled buffer.

Supplementary, reported apart from the three (``sb3_same_networks``): SB3's TD3 again, its training
loop, optimizers and buffer unchanged, with the paper's :class:`Actor` and :class:`Critic` in place
of its MLPs (:func:`paper_network_policy`): SB3 running the very networks ours runs. It is timed
after the others, taking turns with ours alone, so the three's turns stay as they were.

Each learner draws its batches from a pre-filled replay buffer inside the timed loop. After a
warm-up, the learners take turns in chunks of updates, so that load from other processes on the
machine falls on all of them alike; each is timed over the same number of updates.

Where there are two cores, ``parallel`` also times ``ours`` as the trainer runs it by default:
one learner thread plus ``AgentConfig.parallel_threads`` = 2 for the parts of the update whose
result does not depend on the thread count (the same updates bit for bit). It is reported apart
from the one-thread ratios.

Also reported apart (``at_defaults``, where there are two cores): each library as it runs when
nobody sets a thread count, ``parallel`` against SB3 on torch's thread count at the call (torch's
default is one thread per core), timed last, in turns with each other alone.
"""

from __future__ import annotations

import time
from typing import Callable, Optional

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from expertnav.core.agents import AutogradTD3, make_agent
from expertnav.core.agents.td3 import OffPolicyAgent
from expertnav.core.agents.networks import Actor, Critic
from expertnav.core.agents.threads import ThreadCount
from expertnav.core.replay import MixedSampler, ReplayBuffer
from expertnav.core.config import AgentConfig
from expertnav.method.config import load_config
from expertnav.core.constants import ACT_DIM, MAX_RANGE, OBS_DIM

BATCH = 42  #: h_batch + e_batch of the paper (Table 3)
N_TRANSITIONS = 10_000  #: random transitions in each learner's buffer


def random_transitions(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``n`` random transitions shaped like the environment's (obs (n, 24), act (n, 2), ...)."""

    def obs() -> np.ndarray:
        o = np.empty((n, OBS_DIM), np.float32)
        o[:, :20] = rng.uniform(0.3, MAX_RANGE, (n, 20))
        o[:, 20] = rng.uniform(0.0, 10.0, n)
        o[:, 21] = rng.uniform(-np.pi, np.pi, n)
        o[:, 22] = rng.uniform(0.0, 1.0, n)
        o[:, 23] = rng.uniform(-1.0, 1.0, n)
        return o

    return {
        "obs": obs(),
        "act": rng.uniform(-1, 1, (n, ACT_DIM)).astype(np.float32),
        "rew": rng.uniform(-1, 1, n).astype(np.float32),
        "next_obs": obs(),
        "done": (rng.random(n) < 0.02).astype(np.float32),
    }


class DummyNavEnv(gym.Env):
    """A Box env with the navigation task's spaces (24-dim observation, 2-dim action); for SB3."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

    def reset(self, *, seed: Optional[int] = None, options=None):
        super().reset(seed=seed)
        return np.zeros(OBS_DIM, np.float32), {}

    def step(self, action):
        return np.zeros(OBS_DIM, np.float32), 0.0, False, False, {}


class _PaperQNetwork(nn.Module):
    """A paper :class:`Critic` behind SB3's q-network interface: one ``(B, 24 + 2)`` input, the
    observation and the action concatenated, -> Q ``(B, 1)``."""

    def __init__(self) -> None:
        super().__init__()
        self.critic = Critic()

    def forward(self, obs_act: torch.Tensor) -> torch.Tensor:
        return self.critic(obs_act[:, :OBS_DIM], obs_act[:, OBS_DIM:])


def paper_network_policy():
    """An SB3 ``TD3Policy`` whose actor and twin critics (and their targets) are the paper's
    networks of Tables 1-2 (:class:`Actor`, :class:`Critic`) instead of SB3's MLPs; everything else
    is SB3's. Its observations must be the flat ``(B, 24)`` of the task (SB3's ``FlattenExtractor``)."""
    from stable_baselines3.td3.policies import TD3Policy

    class PaperNetworkTD3Policy(TD3Policy):
        def make_actor(self, features_extractor=None):
            actor = super().make_actor(features_extractor)
            actor.mu = Actor()  # SB3's Actor.forward is mu(flattened obs)
            return actor

        def make_critic(self, features_extractor=None):
            critic = super().make_critic(features_extractor)
            for k in range(critic.n_critics):  # SB3 registers q-network k as module qf{k}
                q = _PaperQNetwork()
                setattr(critic, f"qf{k}", q)
                critic.q_networks[k] = q
            return critic

    return PaperNetworkTD3Policy


def _sampler(seed: int) -> MixedSampler:
    h = ReplayBuffer(N_TRANSITIONS)
    h.add(**random_transitions(N_TRANSITIONS, np.random.default_rng(seed)))
    return MixedSampler(h, None, h_batch=BATCH, e_batch=0, rng=seed)


def updates_per_env_step() -> int:
    """The updates the trainer runs together after each vector env step of the shipped recipe
    (``num_envs x updates_per_step``: 16 x 0.25 = 4)."""
    from expertnav.experiments.reproduce import CONFIG_DIR

    cfg = load_config(CONFIG_DIR / "recipe.yaml")
    return max(1, int(cfg.env.num_envs * cfg.train.updates_per_step))


def _ours(agent: OffPolicyAgent) -> Callable[[int], None]:
    sampler, group = _sampler(1), updates_per_env_step()

    def run(k: int) -> None:  # in the groups training runs them in
        for j in range(0, k, group):
            agent.update_many([sampler.sample() for _ in range(min(group, k - j))])

    return run


def naive_agent(seed: int = 0) -> AutogradTD3:
    """The ``naive`` learner: the plain autograd TD3 over the paper's :class:`Actor` and two
    :class:`Critic` modules, initialised from ``seed``."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        actor, critics = Actor(), [Critic(), Critic()]
    return AutogradTD3(actor, critics, AgentConfig(), seed)


def _naive() -> Callable[[int], None]:
    agent, sampler = naive_agent(0), _sampler(1)

    def run(k: int) -> None:
        for _ in range(k):
            agent.update(sampler.sample())

    return run


def sb3_model(same_networks: bool = False, transitions: int = N_TRANSITIONS):
    """SB3's TD3 with its defaults at batch 42 on :class:`DummyNavEnv`, its logger silent and its
    replay buffer holding ``transitions`` of :func:`random_transitions`: ``net_arch=[800, 600]``
    MLPs, or with ``same_networks`` the paper's networks (:func:`paper_network_policy`)."""
    from stable_baselines3 import TD3
    from stable_baselines3.common.logger import Logger

    policy = paper_network_policy() if same_networks else "MlpPolicy"
    model = TD3(policy, DummyNavEnv(), policy_kwargs={"net_arch": [800, 600]}, batch_size=BATCH,
                learning_starts=0, buffer_size=N_TRANSITIONS, device="cpu", seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    rb, tr = model.replay_buffer, random_transitions(transitions, np.random.default_rng(1))
    rb.observations[:transitions, 0] = tr["obs"]
    rb.next_observations[:transitions, 0] = tr["next_obs"]
    rb.actions[:transitions, 0] = tr["act"]
    rb.rewards[:transitions, 0] = tr["rew"]
    rb.dones[:transitions, 0] = tr["done"]
    rb.pos, rb.full = transitions % N_TRANSITIONS, transitions == N_TRANSITIONS
    return model


def _sb3(same_networks: bool = False) -> Callable[[int], None]:
    model = sb3_model(same_networks)

    def run(k: int) -> None:
        model.train(gradient_steps=k, batch_size=BATCH)

    return run


def _on_threads(run: Callable[[int], None], n: int) -> Callable[[int], None]:
    """``run`` on (at least) ``n`` torch threads."""

    def run_n(k: int) -> None:
        with ThreadCount(n):
            run(k)

    return run_n


def check_counts(**counts: int) -> None:
    """Refuse a bench's count arguments that would divide by zero or never end: ``warmup`` may be
    0, every other count (``updates``, ``chunk``, ...) must be >= 1."""
    for name, n in counts.items():
        least = 0 if name == "warmup" else 1
        if not n >= least:
            raise ValueError(f"{name} must be >= {least}, got {n!r}")


def _take_turns(runners: dict[str, Callable[[int], None]], updates: int, chunk: int) -> dict[str, float]:
    """Run every learner for ``updates`` updates, in turns of ``chunk``; their updates per second."""
    elapsed = dict.fromkeys(runners, 0.0)
    done = 0
    while done < updates:
        k = min(chunk, updates - done)
        for name, run in runners.items():
            t0 = time.perf_counter()
            run(k)
            elapsed[name] += time.perf_counter() - t0
        done += k
    return {name: updates / t for name, t in elapsed.items()}


def run_train_bench(updates: int = 400, include_sb3: bool = True, warmup: int = 50,
                    chunk: int = 10) -> dict:
    """Updates per second at batch 42 on one thread (flush-denormal on) for ours, naive and SB3.

    Every learner runs ``warmup`` untimed updates, then ``updates`` timed ones in turns of ``chunk``.
    Returns ``{"updates_per_s": {"ours", "naive", "sb3"}, "ratio_to_sb3": ours / sb3, ...}``,
    ``"parallel": {"threads", "updates_per_s", "ratio_to_ours"}`` (None on one core), and
    ``"sb3_same_networks": {"updates_per_s", "ours_updates_per_s", "ratio_of_ours"}`` (None without
    SB3): timed after the others, in turns with ours alone, so that it leaves their turns as they were;
    ``"at_defaults": {"sb3_threads", "ours_updates_per_s", "sb3_updates_per_s", "ratio_to_sb3"}`` (None
    without SB3 or on one core): ``parallel`` against SB3 on the thread count torch had at the call,
    timed last, in turns with each other alone. ``updates`` and ``chunk`` must be >= 1 (ValueError).
    """
    check_counts(updates=updates, warmup=warmup, chunk=chunk)
    threads, denormal = torch.get_num_threads(), torch.set_flush_denormal(True)
    torch.set_num_threads(1)
    try:
        ours = _ours(make_agent(AgentConfig(parallel_threads=1), seed=0))
        runners = {"ours": ours, "naive": _naive()}
        if include_sb3:
            runners["sb3"] = _sb3()
        par_agent = make_agent(AgentConfig(parallel_threads=2), seed=0)  # the trainer's default
        par = par_agent.threads
        if par > 1:
            runners["parallel"] = _ours(par_agent)
        same = {"ours": ours, "sb3_same_networks": _sb3(same_networks=True)} if include_sb3 else {}
        sb3_default = _on_threads(_sb3(), threads) if include_sb3 and par > 1 else None
        for run in {**runners, **same}.values():  # ours once
            run(warmup)
        if sb3_default is not None:  # its peer, parallel, is warm already
            sb3_default(warmup)
        rates = _take_turns(runners, updates, chunk)
        same_rates = _take_turns(same, updates, chunk) if same else None
        default_rates = None if sb3_default is None else \
            _take_turns({"ours": runners["parallel"], "sb3": sb3_default}, updates, chunk)
    finally:
        torch.set_num_threads(threads)
    par_rate = rates.pop("parallel", None)
    out: dict = {
        "updates_per_s": {k: round(v, 2) for k, v in rates.items()},
        "ratio_to_sb3": round(rates["ours"] / rates["sb3"], 3) if "sb3" in rates else None,
        "ratio_to_naive": round(rates["ours"] / rates["naive"], 3),
        "batch": BATCH, "updates": updates, "warmup": warmup, "threads": 1,
        "flush_denormal": bool(denormal), "torch": torch.__version__,
        "parallel": None if par_rate is None else {
            "threads": par, "updates_per_s": round(par_rate, 2), "ratio_to_ours": round(par_rate / rates["ours"], 3)},
        "sb3_same_networks": None if same_rates is None else {
            "updates_per_s": round(same_rates["sb3_same_networks"], 2),
            "ours_updates_per_s": round(same_rates["ours"], 2),
            "ratio_of_ours": round(same_rates["ours"] / same_rates["sb3_same_networks"], 3)},
        "at_defaults": None if default_rates is None else {
            "sb3_threads": threads, "ours_updates_per_s": round(default_rates["ours"], 2),
            "sb3_updates_per_s": round(default_rates["sb3"], 2),
            "ratio_to_sb3": round(default_rates["ours"] / default_rates["sb3"], 3)},
    }
    return out
