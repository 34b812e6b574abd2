"""Shared by the simulator tests: a tiny `expertnav train` on a given world."""

import json

import pytest


@pytest.fixture
def tiny_train(tmp_path):
    """``tiny_train(world) -> done.json``: `expertnav train` of 200 env steps (r1 reward, 2 envs, no E)
    with ``env.world: world`` (a name or a file), in a run folder under ``tmp_path``."""
    from expertnav.cli import main

    def run(world) -> dict:
        cfg = tmp_path / "tiny_cfg.yaml"
        cfg.write_text(f"reward: {{name: r1}}\nbuffer: {{h_batch: 8, e_batch: 0, capacity: 2000}}\n"
                       f"env: {{world: {world}, num_envs: 2}}\n"
                       "train: {steps: 200, warmup_steps: 100, log_every: 100, checkpoint_every: 0, eval_episodes: 2, "
                       "select_best: false}\n")
        assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "run")]) == 0
        return json.loads((tmp_path / "run" / "done.json").read_text())

    return run
