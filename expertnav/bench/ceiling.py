"""`expertnav bench ceiling`: the fastest one-thread update these networks allow on this CPU.

``expertnav bench train`` reports ours / SB3 in updates per second. This benchmark measures how
high that ratio could go here, for any update that computes the same TD3 step exactly:

- a TD3 update at batch 42 (policy delay 2) runs the products of :data:`PRODUCTS_PER_UPDATE`, eleven
  of the 800 x 600 layers' size per update (:func:`products_per_update` counts them in the real
  update; ``tests/bench/test_ceiling.py`` checks the two agree), and the smaller layers' products,
  about two thirds of one more;
- ``floor_ms`` adds up what no implementation of them avoids on one thread: the big products at
  their tight-loop rate (the best of ``repeats`` runs, caches hot), the smaller ones at the big
  ones' mean rate, the Adam steps and soft updates at their tight-loop rate, and everything else
  ours does (``rest``: ours' own update with the 800 and 600 widths shrunk to 8 and 6,
  :func:`shrunk_widths`, which keeps every operation and almost no arithmetic);
- ``max_ratio_to_sb3`` = SB3's time per update / ``floor_ms``: what ``ratio_to_sb3`` would be if
  ours lost nothing to the cache inside the update (``in_situ_loss_ms`` = ours - floor).

The floor is ours' structure's: an update with less per-operation cost (no Python between the
kernels) would lower ``rest``, and nothing here lowers the products.
"""

from __future__ import annotations

import contextlib
import time
from typing import Callable, Iterator

import torch
from torch.utils._python_dispatch import TorchDispatchMode

from expertnav.core.agents import make_agent, networks
from expertnav.core.agents.td3 import OffPolicyAgent
from expertnav.bench.train import BATCH, _ours, _sampler, _sb3, _take_turns, check_counts, updates_per_env_step
from expertnav.core.config import AgentConfig

#: products of the 800 x 600 layers' size (42 x 800 x 600 multiply-adds) per TD3 update at policy
#: delay 2, by network and pass: the target critics, the critics and, every other update, critic
#: 1 in the actor step (forward); the target actor (84 rows every other update) and the actor
#: (forward); the weight and input gradients of the critics every update and of the actor every
#: other update. The actor step's dQ/da needs no big product (the action enters through W_a).
PRODUCTS_PER_UPDATE = {
    "critic_forward": 4.5, "actor_forward": 1.5,
    "critic_weight_grad": 2.0, "actor_weight_grad": 0.5,
    "critic_input_grad": 2.0, "actor_input_grad": 0.5,
}
SHRUNK = (8, 6)  #: the decoder widths of the shrunk networks (instead of 800, 600)
_MATMULS = {torch.ops.aten.mm.default, torch.ops.aten.addmm.default, torch.ops.aten.bmm.default,
            torch.ops.aten.baddbmm.default, torch.ops.aten.baddbmm_.default, torch.ops.aten.mm.out,
            torch.ops.aten.bmm.out}


@contextlib.contextmanager
def shrunk_widths(dec_1: int = SHRUNK[0], dec_2: int = SHRUNK[1]) -> Iterator[None]:
    """Networks built inside have decoder widths ``dec_1``, ``dec_2`` instead of Tables 1-2's."""
    old = networks.DEC_1, networks.DEC_2
    networks.DEC_1, networks.DEC_2 = dec_1, dec_2
    try:
        yield
    finally:
        networks.DEC_1, networks.DEC_2 = old


class _MatmulFlops(TorchDispatchMode):
    """Sums the multiply-adds of matrix products: ``big``, those whose largest matrix (a factor, or
    the result: a weight gradient) has at least ``min_weight`` elements per batch member, and
    ``other``, the rest."""

    def __init__(self, min_weight: int) -> None:
        super().__init__()
        self.min_weight, self.big, self.other = min_weight, 0, 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func in _MATMULS or func is torch.ops.aten.linear.default:
            if func is torch.ops.aten.linear.default:  # (input, weight (out, in), bias)
                a, b = args[0], args[1].t()
            else:
                a, b = [t for t in args if isinstance(t, torch.Tensor)][-2:]  # the two factors
            m, k, n = a.shape[-2], a.shape[-1], b.shape[-1]
            macs = (a.shape[0] if a.dim() == 3 else 1) * m * k * n
            if max(m * k, k * n, m * n) >= self.min_weight:
                self.big += macs
            else:
                self.other += macs
        return func(*args, **(kwargs or {}))


def products_per_update(agent: OffPolicyAgent, updates: int = 4) -> dict[str, float]:
    """The matrix products per update in ``updates`` real updates of ``agent`` (a multiple of its
    policy delay), in units of 42 x 800 x 600 multiply-adds, counted at dispatch as the trainer
    calls them (:func:`updates_per_env_step` per ``update_many``): ``big``, those of the 800 x 600
    layers' size, and ``other``, the smaller layers' (the 36 -> 800 ones, the encoders, the outputs)."""
    sampler, group = _sampler(2), updates_per_env_step()
    batches = [sampler.sample() for _ in range(updates)]
    with _MatmulFlops(min_weight=100_000) as count:
        for i in range(0, updates, group):
            agent.update_many(batches[i:i + group])
    unit = BATCH * 800 * 600 * updates
    return {"big": count.big / unit, "other": count.other / unit}


def _best_ms(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """The best over ``repeats`` of the mean time of ``calls`` calls of ``fn``, in ms."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e3


def product_ms(calls: int = 100, repeats: int = 3) -> dict[str, float]:
    """Tight-loop ms of each product of :data:`PRODUCTS_PER_UPDATE` at batch 42, as the update calls
    it: the critics' layers stored (in, out) as batched products, the actor's (out, in)."""
    gen = torch.Generator().manual_seed(0)  # its own: the caller's global RNG stays as it was

    def randn(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=gen)

    x, g = randn(1, BATCH, 800), randn(1, BATCH, 600)
    w_critic, w_actor, bias = randn(1, 800, 600) * 0.03, randn(600, 800) * 0.03, randn(600)
    wg_critic, wg_actor = torch.empty(1, 800, 600), torch.empty(600, 800)
    ops = {
        "critic_forward": lambda: torch.bmm(x, w_critic),
        "actor_forward": lambda: torch.addmm(bias, x[0], w_actor.t()),
        "critic_weight_grad": lambda: torch.bmm(x.transpose(1, 2), g, out=wg_critic),
        "actor_weight_grad": lambda: torch.mm(g[0].t(), x[0], out=wg_actor),
        "critic_input_grad": lambda: torch.bmm(g, w_critic.transpose(1, 2)),
        "actor_input_grad": lambda: torch.mm(g[0], w_actor),
    }
    with torch.inference_mode():
        return {name: _best_ms(op, calls, repeats) for name, op in ops.items()}


def adam_and_soft_update_ms(agent: OffPolicyAgent, calls: int = 50, repeats: int = 3) -> float:
    """Tight-loop ms per update of ``agent``'s Adam steps and soft updates (the critics' Adam step
    every update, the actor's and both soft updates every other update). ``agent`` must have made
    an update (so that Adam's state exists); its weights change."""
    steps = {agent.critic_opt.step: 1.0, agent.actor_opt.step: 0.5,
             agent._soft_update_critics: 0.5, agent._soft_update_actor: 0.5}
    with torch.inference_mode():
        return sum(w * _best_ms(fn, calls, repeats) for fn, w in steps.items())


def run_ceiling_bench(updates: int = 400, warmup: int = 50, chunk: int = 10, include_sb3: bool = True,
                      product_calls: int = 100, repeats: int = 3) -> dict:
    """The JSON object of ``expertnav bench ceiling`` (module docstring), all on one thread with
    flush-denormal on: ``ms_per_update`` of ours, SB3 (None without it) and ours shrunk, timed in
    turns; ``floor_ms`` and its parts; ``product_gflops`` (the big products' rates);
    ``products_per_update`` (counted, :func:`products_per_update`); ``ratio_to_sb3`` (measured),
    ``max_ratio_to_sb3`` and ``in_situ_loss_ms``. Every count but ``warmup`` must be >= 1 (ValueError)."""
    check_counts(updates=updates, warmup=warmup, chunk=chunk, product_calls=product_calls, repeats=repeats)
    threads, denormal = torch.get_num_threads(), torch.set_flush_denormal(True)
    torch.set_num_threads(1)
    try:
        agent = make_agent(AgentConfig(parallel_threads=1), seed=0)
        with shrunk_widths():
            small = make_agent(AgentConfig(parallel_threads=1), seed=0)
        runners = {"ours": _ours(agent), "ours_shrunk": _ours(small)}
        if include_sb3:
            runners["sb3"] = _sb3()
        counted = products_per_update(agent)  # its updates count towards ours' warm-up
        for run in runners.values():
            run(warmup)
        ms = {k: 1e3 / v for k, v in _take_turns(runners, updates, chunk).items()}
        prod = product_ms(product_calls, repeats)
        adam_soft = adam_and_soft_update_ms(agent, calls=max(1, product_calls // 2), repeats=repeats)
    finally:
        torch.set_num_threads(threads)
    products = sum(PRODUCTS_PER_UPDATE[k] * v for k, v in prod.items())
    other = counted["other"] * sum(prod.values()) / len(prod)  # at the big products' mean rate
    floor = products + other + adam_soft + ms["ours_shrunk"]
    sb3 = ms.get("sb3")
    return {
        "ms_per_update": {"ours": round(ms["ours"], 3), "sb3": None if sb3 is None else round(sb3, 3),
                          "ours_shrunk": round(ms["ours_shrunk"], 3)},
        "floor_ms": {"products": round(products, 3), "other_products": round(other, 3),
                     "adam_and_soft_updates": round(adam_soft, 3),
                     "rest": round(ms["ours_shrunk"], 3), "total": round(floor, 3)},
        "product_gflops": {k: round(2 * BATCH * 800 * 600 / (v * 1e-3) / 1e9, 1) for k, v in prod.items()},
        "ratio_to_sb3": None if sb3 is None else round(sb3 / ms["ours"], 3),
        "max_ratio_to_sb3": None if sb3 is None else round(sb3 / floor, 3),
        "in_situ_loss_ms": round(ms["ours"] - floor, 3),
        "products_per_update": {"big": round(counted["big"], 3), "other": round(counted["other"], 3)},
        "shrunk_widths": list(SHRUNK),
        "batch": BATCH, "updates": updates, "threads": 1, "flush_denormal": bool(denormal),
        "torch": torch.__version__,
    }
