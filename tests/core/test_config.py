import re

import pytest

from expertnav.core.config import ConfigError, MLPNetworkConfig, to_dict
from expertnav.method.config import Config, load_config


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
                                  "ddpg_ours_w_buffer", "ddpg_r2", "make_run", "ours_nonlinear",
                                  "ddpg_ours_nonlinear", "paper"])
def test_shipped_configs_load(name):
    from expertnav.experiments.reproduce import CONFIG_DIR

    c = load_config(CONFIG_DIR / f"{name}.yaml")
    assert c.agent.algo == ("ddpg" if name.startswith("ddpg") else "td3")
    assert (c.buffer.e_batch > 0) == ("w_buffer" in name or name in ("make_run", "ours_nonlinear",
                                                                      "ddpg_ours_nonlinear", "paper"))
    assert (c.reward.name == "expert_nonlinear") == ("nonlinear" in name)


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


NAN = float("nan")
BAD = [  # (section, key, value, what the message says after 'config.SECTION: ')
    ("env", "num_envs", 0, "num_envs must be >= 1"),  # the loop added 0 steps and hung
    ("env", "num_envs", -2, "num_envs must be >= 1"),  # numpy: negative dimensions are not allowed
    ("env", "goal_distance", [3, 1], "goal_distance must be"),
    ("env", "goal_distance", [-1, 2], "goal_distance must be"),
    ("env", "goal_distance", [0, 0], "goal_distance must be"),
    ("env", "goal_distance", [1, NAN], "goal_distance must be"),
    ("env.sim", "lidar_noise", -0.1, "lidar_noise must be"),
    ("env.sim", "lidar_noise", NAN, "lidar_noise must be"),
    ("env.sim", "mount_height", 0, "mount_height must be"),
    ("env.sim", "max_steps", 0, "max_steps must be >= 1"),
    ("agent", "actor_lr", -1, "actor_lr must be finite and > 0"),  # torch: Invalid learning rate
    ("agent", "critic_lr", 0, "critic_lr must be finite and > 0"),
    ("agent", "critic_lr", NAN, "critic_lr must be finite and > 0"),
    ("agent", "discount", 5, r"discount must be in \(0, 1\]"),
    ("agent", "discount", 0, r"discount must be in \(0, 1\]"),
    ("agent", "discount", NAN, r"discount must be in \(0, 1\]"),
    ("agent", "tau", 0, r"tau must be in \(0, 1\]"),
    ("agent", "tau", 1.5, r"tau must be in \(0, 1\]"),
    ("agent", "policy_noise", -0.2, "policy_noise must be finite and >= 0"),
    ("agent", "noise_clip", -0.5, "noise_clip must be finite and >= 0"),
    ("agent", "policy_delay", 0, "policy_delay must be >= 1"),
    ("agent", "device", "tpu", "device must be 'cpu', 'cuda' or 'cuda:N', got 'tpu'"),  # was torch's message
    ("agent", "device", "cuda:x", "device must be 'cpu', 'cuda' or 'cuda:N'"),
    ("agent", "network", "mlp", "network must be 'paper' or a mapping such as {type: mlp, "),
    ("agent.network", "type", "rnn", "type must be 'mlp', got 'rnn'"),
    ("agent.network", "hidden", [], r"hidden must be a non-empty list of widths >= 1, got \[\]"),
    ("agent.network", "hidden", [256, 0], r"hidden must be a non-empty list of widths >= 1, got \[256, 0\]"),
    ("buffer", "capacity", 0, "capacity must be >= 1"),
    ("buffer", "capacity", 39, "capacity must be >= h_batch, got capacity 39 < h_batch 40"),  # 0 updates
    ("buffer", "h_batch", -1, "h_batch must be >= 0"),
    ("buffer", "e_batch", -2, "e_batch must be >= 0"),
    ("train", "steps", 0, "steps must be >= 1"),
    ("train", "updates_per_step", -1, "updates_per_step must be finite and >= 0"),
    ("train", "log_every", 0, "log_every must be >= 1"),
    ("train", "eval_episodes", 0, "eval_episodes must be >= 1"),  # printed 'success nan%'
    ("train", "checkpoint_every", -1, "checkpoint_every must be >= 0"),
    ("train", "eval_every", -5, "eval_every must be >= 0"),
    ("train", "seed", -1, "seed must be >= 0"),  # gymnasium: Seed must be greater or equal to zero
    ("train", "eval_seed", -1, "eval_seed must be >= 0"),
    ("train", "val_seed", -1, "val_seed must be >= 0"),
    ("train", "warmup_steps", -1, "warmup_steps must be >= 0"),
    ("train", "expl_noise_start", -0.5, "expl_noise_start must be finite and >= 0"),  # numpy: scale < 0
    ("train", "expl_noise_end", NAN, "expl_noise_end must be finite and >= 0"),
    ("train", "expl_noise_decay_steps", -1, "expl_noise_decay_steps must be >= 0"),
    ("train", "curriculum_steps", -1, "curriculum_steps must be >= 0"),
    ("train", "threads", 0, "threads must be >= 1"),
]


def _nested(section: str, key: str, value) -> dict:
    out: dict = {key: value}
    for part in reversed(section.split(".")):
        out = {part: out}
    return out


@pytest.mark.parametrize("section, key, value, message", BAD, ids=[f"{s}.{k}={v}" for s, k, v, _ in BAD])
def test_nonsense_values_are_refused_naming_the_key(section, key, value, message):
    with pytest.raises(ConfigError, match=rf"^config\.{re.escape(section)}: {message}"):
        load_config(None, _nested(section, key, value))


def test_refused_value_names_file_section_and_key(tmp_path):
    p = tmp_path / "au.yaml"
    p.write_text("env: {num_envs: 0}\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == f"{p}: env: num_envs must be >= 1, got 0"


def test_an_empty_batch_is_refused():
    with pytest.raises(ConfigError, match=r"^config\.buffer: h_batch \+ e_batch must be >= 1"):
        load_config(None, {"buffer": {"h_batch": 0, "e_batch": 0}})


EDGES = [  # documented or harmless edge values that must stay valid (guards against over-strictness)
    {"agent": {"discount": 1, "tau": 1, "policy_noise": 0, "noise_clip": 0, "device": "cuda:1", "algo": "ddpg"}},
    {"agent": {"device": "cuda"}},
    {"buffer": {"h_batch": 0, "e_batch": 2}}, {"buffer": {"e_batch": 0, "capacity": 42, "h_batch": 42}},
    {"train": {"checkpoint_every": 0, "eval_every": 0, "curriculum_steps": 0, "warmup_steps": 0,
               "updates_per_step": 0, "expl_noise_start": 0, "expl_noise_end": 0, "expl_noise_decay_steps": 0,
               "seed": 0, "eval_episodes": 1}},
    {"env": {"num_envs": 1, "goal_distance": [0, 2], "sim": {"lidar_noise": 0}}},
    {"env": {"goal_distance": [2, 2]}},
]


@pytest.mark.parametrize("overrides", EDGES)
def test_edge_values_stay_valid(overrides):
    c = load_config(None, overrides)
    for section, values in overrides.items():
        for k, v in values.items():
            if not isinstance(v, dict):
                got = getattr(getattr(c, section), k)
                assert (list(got) if isinstance(got, tuple) else got) == v


def test_agent_network_is_paper_or_an_mlp_mapping(tmp_path):
    assert Config().agent.network == "paper"
    default = to_dict(Config())
    assert default["agent"].pop("network") == "paper"  # the one key added to the stored config
    assert not any(k == "network" for section in default.values() for k in section)  # and nowhere else
    p = tmp_path / "mlp.yaml"
    p.write_text("agent: {network: {type: mlp, hidden: [256, 256], layer_norm: true}}\n")
    c = load_config(p)
    assert c.agent.network == MLPNetworkConfig(type="mlp", hidden=(256, 256), layer_norm=True)
    assert to_dict(c)["agent"]["network"] == {"type": "mlp", "hidden": [256, 256], "layer_norm": True}
    assert load_config(None, to_dict(c)) == c  # a stored config.yaml loads back
    assert load_config(None, {"agent": {"network": {"hidden": [64]}}}).agent.network == \
        MLPNetworkConfig(hidden=(64,), layer_norm=False)
    # a mapping's error is the mapping's own, naming its key (not the string alternative's)
    for bad, message in [({"hidden": 3}, r"agent\.network\.hidden: expected a list, got 3"),
                         ({"widths": [3]}, r"agent\.network: unknown key\(s\) \['widths'\]"),
                         ({"layer_norm": "yes"}, r"agent\.network\.layer_norm: expected true or false")]:
        with pytest.raises(ConfigError, match=rf"^config\.{message}"):
            load_config(None, {"agent": {"network": bad}})
    with pytest.raises(ConfigError, match=r"^config\.agent\.network: expected a string, got 5"):
        load_config(None, {"agent": {"network": 5}})
