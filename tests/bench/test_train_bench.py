"""`expertnav bench train`: one JSON object with the three learners' update rates (no speed asserted)."""

import pytest

from expertnav.agents.threads import cores

pytest.importorskip("stable_baselines3")

from expertnav.bench.train import run_train_bench, updates_per_env_step  # noqa: E402
from expertnav.config import load_config  # noqa: E402
from expertnav.reproduce import CONFIG_DIR  # noqa: E402


def test_bench_reports_every_learner_and_the_ratios():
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
    assert run_train_bench(updates=2, warmup=1, include_sb3=False)["ratio_to_sb3"] is None


def test_ours_runs_in_the_trainers_groups():
    recipe = load_config(CONFIG_DIR / "recipe.yaml")
    assert updates_per_env_step() == recipe.env.num_envs * recipe.train.updates_per_step == 4
