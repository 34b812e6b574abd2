"""`expertnav bench ceiling`: the products it counts are the update's, and its floor adds up (no
speed asserted)."""

import pytest
import torch

from expertnav.core.agents import make_agent, networks
from expertnav.bench.ceiling import (
    PRODUCTS_PER_UPDATE, SHRUNK, products_per_update, run_ceiling_bench, shrunk_widths)
from expertnav.core.config import AgentConfig


@pytest.mark.parametrize("parallel_threads", [1, 2])  # plain products, and the actor's blocked ones
def test_products_per_update_are_those_of_the_real_update(parallel_threads):
    agent = make_agent(AgentConfig(parallel_threads=parallel_threads), seed=0)
    counted = products_per_update(agent, updates=4)
    assert counted["big"] == pytest.approx(sum(PRODUCTS_PER_UPDATE.values())) == 11.0
    assert 0.3 < counted["other"] < 1.0  # the 36 -> 800 layers' products are 6% of a big one's each
    # DDPG (one critic, actor every update): target actor, target critic, critic forward and its
    # two gradients, the actor's forward and two gradients, and critic 1's forward in the actor step
    ddpg = make_agent(AgentConfig(algo="ddpg", parallel_threads=parallel_threads), seed=0)
    assert products_per_update(ddpg, updates=4)["big"] == pytest.approx(9.0)


def test_shrunk_widths_build_small_networks_then_restore_the_tables():
    with shrunk_widths():
        agent = make_agent(AgentConfig(parallel_threads=1), seed=0)
    assert tuple(agent.critic.linear_state.weight.shape) == (2, *SHRUNK)
    assert tuple(agent.actor.decoder[2].weight.shape) == SHRUNK[::-1]
    assert products_per_update(agent)["big"] == 0.0  # nothing of the big layers' size is left
    assert (networks.DEC_1, networks.DEC_2) == (800, 600)
    with pytest.raises(RuntimeError), shrunk_widths(4, 2):
        raise RuntimeError
    assert (networks.DEC_1, networks.DEC_2) == (800, 600)


def test_ceiling_bench_floor_and_ratios_add_up():
    pytest.importorskip("stable_baselines3")
    threads = torch.get_num_threads()
    out = run_ceiling_bench(updates=6, warmup=2, chunk=3, product_calls=2, repeats=1)
    ms, floor = out["ms_per_update"], out["floor_ms"]
    assert all(v > 0 for v in ms.values()) and all(v > 0 for v in floor.values())
    assert floor["rest"] == ms["ours_shrunk"]
    assert floor["total"] == pytest.approx(
        floor["products"] + floor["other_products"] + floor["adam_and_soft_updates"] + floor["rest"], abs=3e-3)
    assert out["products_per_update"]["big"] == pytest.approx(11.0)
    assert set(out["product_gflops"]) == set(PRODUCTS_PER_UPDATE)
    # the products' floor is the per-update count of each product at its measured rate
    unit_gflop = 2 * 42 * 800 * 600 / 1e9
    products = sum(n * unit_gflop / out["product_gflops"][k] * 1e3 for k, n in PRODUCTS_PER_UPDATE.items())
    assert floor["products"] == pytest.approx(products, rel=0.01)
    assert out["ratio_to_sb3"] == pytest.approx(ms["sb3"] / ms["ours"], rel=1e-2)
    assert out["max_ratio_to_sb3"] == pytest.approx(ms["sb3"] / floor["total"], rel=1e-2)
    assert out["in_situ_loss_ms"] == pytest.approx(ms["ours"] - floor["total"], abs=2e-3)
    assert torch.get_num_threads() == threads
    bare = run_ceiling_bench(updates=2, warmup=1, include_sb3=False, product_calls=1, repeats=1)
    assert bare["ms_per_update"]["sb3"] is None and bare["max_ratio_to_sb3"] is None


def test_product_timing_leaves_the_global_rng_alone():
    from expertnav.bench.ceiling import product_ms

    torch.manual_seed(5)
    expected = torch.rand(3)
    torch.manual_seed(5)
    product_ms(calls=1, repeats=1)
    assert torch.equal(torch.rand(3), expected)


@pytest.mark.parametrize("kwargs, name", [({"updates": 0}, "updates"), ({"updates": -3}, "updates"),
                                          ({"chunk": 0}, "chunk"), ({"warmup": -1}, "warmup"),
                                          ({"product_calls": 0}, "product_calls"), ({"repeats": 0}, "repeats")])
def test_ceiling_bench_refuses_counts_that_divide_by_zero(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be >= "):  # was ZeroDivisionError (or no end)
        run_ceiling_bench(**{"updates": 2, "warmup": 1, "include_sb3": False, "product_calls": 1, "repeats": 1,
                             **kwargs})
