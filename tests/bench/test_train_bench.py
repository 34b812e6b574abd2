"""`expertnav bench train`: one JSON object with the three learners' update rates (no speed asserted)."""

import pytest
import torch

from expertnav.core.agents.threads import cores

pytest.importorskip("stable_baselines3")

from expertnav.core.agents.networks import Actor, Critic  # noqa: E402
from expertnav.bench.train import (  # noqa: E402
    BATCH, run_train_bench, sb3_model, updates_per_env_step)
from expertnav.method.config import load_config  # noqa: E402
from expertnav.core.constants import OBS_DIM  # noqa: E402
from expertnav.experiments.reproduce import CONFIG_DIR  # noqa: E402


def test_bench_reports_every_learner_and_the_ratios():
    threads = torch.get_num_threads()
    out = run_train_bench(updates=6, warmup=2, chunk=3)
    rates = out["updates_per_s"]
    assert set(rates) == {"ours", "naive", "sb3"} and all(r > 0 for r in rates.values())
    assert out["ratio_to_sb3"] == pytest.approx(rates["ours"] / rates["sb3"], rel=0.02)
    assert out["ratio_to_naive"] == pytest.approx(rates["ours"] / rates["naive"], rel=0.02)
    assert out["batch"] == 42 and out["updates"] == 6 and out["threads"] == 1
    par = out["parallel"]  # the trainer's default: one learner thread + parallel_threads
    if cores() > 1:
        assert par["threads"] == 2 and par["updates_per_s"] > 0
        assert par["ratio_to_ours"] == pytest.approx(par["updates_per_s"] / rates["ours"], rel=0.02)
    else:
        assert par is None
    same = out["sb3_same_networks"]  # supplementary: SB3 running the paper's networks
    assert same["updates_per_s"] > 0
    assert same["ours_updates_per_s"] > 0  # ours again, in turns with it alone
    assert same["ratio_of_ours"] == pytest.approx(same["ours_updates_per_s"] / same["updates_per_s"], rel=0.02)
    defaults = out["at_defaults"]  # supplementary: ours and SB3 as each runs untouched
    if cores() > 1:
        assert defaults["sb3_threads"] == torch.get_num_threads()  # torch's count at the call
        assert defaults["ours_updates_per_s"] > 0 and defaults["sb3_updates_per_s"] > 0
        assert defaults["ratio_to_sb3"] == pytest.approx(
            defaults["ours_updates_per_s"] / defaults["sb3_updates_per_s"], rel=0.02)
    else:
        assert defaults is None
    assert torch.get_num_threads() == threads  # the bench restores the caller's count
    bare = run_train_bench(updates=2, warmup=1, include_sb3=False)
    assert bare["ratio_to_sb3"] is None and bare["sb3_same_networks"] is None and bare["at_defaults"] is None


def _shapes(module: torch.nn.Module) -> list:
    return [(k, tuple(v.shape)) for k, v in module.state_dict().items()]


def test_sb3_same_networks_runs_the_paper_networks():
    model = sb3_model(same_networks=True, transitions=200)
    pol = model.policy
    for actor in (pol.actor, pol.actor_target):
        assert _shapes(actor.mu) == _shapes(Actor())
    for critic in (pol.critic, pol.critic_target):
        assert len(critic.q_networks) == 2
        assert all(_shapes(q.critic) == _shapes(Critic()) for q in critic.q_networks)
    # SB3 optimizes exactly the paper networks' parameters (none of its replaced MLPs)
    assert {id(p) for p in model.critic.optimizer.param_groups[0]["params"]} == \
        {id(p) for q in pol.critic.q_networks for p in q.critic.parameters()}
    assert {id(p) for p in model.actor.optimizer.param_groups[0]["params"]} == \
        {id(p) for p in pol.actor.mu.parameters()}
    # its concatenated (obs, action) input reaches each critic split as the critic expects
    obs, act = torch.rand(5, OBS_DIM) * 5, torch.rand(5, 2) * 2 - 1
    with torch.no_grad():
        for q, q_net in zip(pol.critic(obs, act), pol.critic.q_networks):
            assert torch.equal(q, q_net.critic(obs, act))
        assert not torch.equal(*pol.critic(obs, act))  # two independently initialised critics

    # SB3's own training steps (on its 200 random transitions) move the paper networks' weights
    # (the actor on its delayed step)
    assert model.replay_buffer.size() == 200
    before = {k: v.clone() for k, v in pol.state_dict().items()}
    model.train(gradient_steps=2, batch_size=BATCH)
    after = pol.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert "actor.mu.decoder.2.weight" in changed and "critic.qf1.critic.linear_state.weight" in changed


def test_ours_runs_in_the_trainers_groups():
    recipe = load_config(CONFIG_DIR / "recipe.yaml")
    assert updates_per_env_step() == recipe.env.num_envs * recipe.train.updates_per_step == 4


@pytest.mark.parametrize("kwargs, name", [({"updates": 0}, "updates"), ({"updates": -1}, "updates"),
                                          ({"chunk": 0}, "chunk"), ({"warmup": -1}, "warmup")])
def test_train_bench_refuses_counts_that_divide_by_zero(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be >= "):  # was ZeroDivisionError (or no end)
        run_train_bench(**{"updates": 2, "warmup": 1, "include_sb3": False, **kwargs})
