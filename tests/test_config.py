import re

import pytest

from expertnav.config import Config, ConfigError, load_config, to_dict


def test_defaults_are_the_papers():
    c = Config()
    assert (c.buffer.h_batch, c.buffer.e_batch, c.buffer.capacity) == (40, 2, 1_000_000)
    assert (c.agent.discount, c.agent.tau, c.agent.policy_noise, c.agent.noise_clip, c.agent.policy_delay) == \
        (0.99, 0.005, 0.2, 0.5, 2)
    assert c.reward.r_goal == 100.0 and c.reward.r_collision == -100.0 and c.env.sim.max_steps == 500


def test_errors_name_file_and_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("train: {steps: many}\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*train.steps.*integer"):
        load_config(p)
    p.write_text("agent: {algo: ppo}\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*algo"):
        load_config(p)
    p.write_text("buffer: {e_bach: 2}\n")
    with pytest.raises(ConfigError, match=r"unknown key.*e_bach"):
        load_config(p)
    p.write_text("reward: {name: nope}\n")
    with pytest.raises(ConfigError, match=r"reward.*name must be one of"):
        load_config(p)
    p.write_text("agent: {parallel_threads: 0}\n")
    with pytest.raises(ConfigError, match="parallel_threads"):
        load_config(p)
    p.write_text("train: {warmup_policy: teleport}\n")
    with pytest.raises(ConfigError, match="warmup_policy"):
        load_config(p)
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "missing.yaml")


def test_round_trip_and_overrides(tmp_path):
    c = load_config(None, {"train": {"steps": 7}, "env": {"goal_distance": [1, 2]}})
    assert c.train.steps == 7 and c.env.goal_distance == (1.0, 2.0)
    assert load_config(None, to_dict(c)) == c


@pytest.mark.parametrize("name", ["ours_w_buffer", "ours_wo_buffer", "hc_wo_obs", "hc_w_obs", "r1", "r2",
                                  "ddpg_ours_w_buffer", "ddpg_r2", "make_run"])
def test_shipped_configs_load(name):
    from expertnav.reproduce import CONFIG_DIR

    c = load_config(CONFIG_DIR / f"{name}.yaml")
    assert c.agent.algo == ("ddpg" if name.startswith("ddpg") else "td3")
    assert (c.buffer.e_batch > 0) == ("w_buffer" in name or name == "make_run")


def test_base_file_is_merged_underneath(tmp_path):
    (tmp_path / "base.yaml").write_text("agent: {actor_lr: 0.0003, critic_lr: 0.0003}\ntrain: {steps: 10}\n")
    (tmp_path / "child.yaml").write_text("base: base.yaml\nagent: {algo: ddpg}\ntrain: {seed: 4}\n")
    c = load_config(tmp_path / "child.yaml")
    assert c.agent.algo == "ddpg" and c.agent.actor_lr == 0.0003 and c.train.steps == 10 and c.train.seed == 4
    (tmp_path / "loop.yaml").write_text("base: loop.yaml\n")
    with pytest.raises(ConfigError, match="includes itself"):
        load_config(tmp_path / "loop.yaml")


def test_error_location_is_file_then_key_path(tmp_path):
    p = tmp_path / "unk.yaml"
    p.write_text("train: {steps: many}\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == f"{p}: train.steps: expected an integer, got 'many'"  # not 'unk.yaml.train.steps'
    p.write_text("trian: {}\n")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(p))}: unknown key\(s\) \['trian'\]"):
        load_config(p)
    p.write_text("agent: {algo: ppo}\n")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(p))}: agent: algo must be"):
        load_config(p)
    with pytest.raises(ConfigError, match=r"^config\.train\.steps: expected an integer"):
        load_config(None, {"train": {"steps": "many"}})
