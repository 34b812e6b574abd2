import os
import stat

import numpy as np
import pytest
import torch

from expertnav.core.agents.networks import Actor
from expertnav.core.checkpoint import atomic_torch_save, load_actor, load_checkpoint, save_policy_checkpoint, torch_load


@pytest.fixture
def good(tmp_path):
    torch.manual_seed(0)
    return save_policy_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt", Actor(), config=None)


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.mark.parametrize("content", [b"", b"hello world\n", b'{"format": "expertnav-demo/1", "samples": []}\n',
                                     b"o_v: 1.0\no_w: 2.0\n"])
def test_foreign_files_give_one_clear_error(tmp_path, content):
    p = tmp_path / "latest.pt"
    p.write_bytes(content)
    for load in (load_checkpoint, load_actor):
        with pytest.raises(ValueError, match="latest.pt: not a checkpoint"):
            load(p)


def test_foreign_files_are_never_unpickled(tmp_path, monkeypatch):
    p = tmp_path / "demo.json"
    p.write_text('{"samples": []}')
    calls = []
    monkeypatch.setattr(torch, "load", lambda *a, **k: calls.append(k) or {})
    with pytest.raises(ValueError):
        torch_load(p)
    assert calls == []


def test_a_truncated_checkpoint_names_the_file(good, tmp_path):
    data = good.read_bytes()
    for cut in (len(data) // 2, len(data) - 30):
        p = tmp_path / f"cut{cut}.pt"
        p.write_bytes(data[:cut])
        with pytest.raises(ValueError, match=f"cut{cut}.pt: not a"):
            load_actor(p)


def test_good_checkpoints_still_load(good, tmp_path):
    actor, meta = load_actor(good.parent.parent)  # the run folder
    assert meta["path"] == str(good) and isinstance(actor, Actor)
    # a file with other Python objects (NumPy RNG state, as the trainer's state.pt) needs the full unpickle
    rng = np.random.default_rng(3)
    p = atomic_torch_save({"rng": rng, "x": torch.ones(2)}, tmp_path / "state.pt")
    st = torch_load(p)
    assert st["rng"].random() == np.random.default_rng(3).random() and torch.equal(st["x"], torch.ones(2))


def test_saved_files_are_readable_by_others(tmp_path):
    old = os.umask(0o022)
    try:
        p = atomic_torch_save({"x": torch.zeros(1)}, tmp_path / "a.pt")
        assert _mode(p) == 0o644  # mkstemp alone gives 0600
        os.chmod(p, 0o640)
        atomic_torch_save({"x": torch.ones(1)}, p)
        assert _mode(p) == 0o640  # a replaced file keeps its mode
        assert torch.equal(torch_load(p)["x"], torch.ones(1))
    finally:
        os.umask(old)
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_the_actor_is_the_network_the_config_names(tmp_path):
    """load_actor rebuilds the checkpoint's own network from its config's agent.network: the MLP
    it names, the paper's Actor where the key (or the whole config) is missing."""
    from expertnav.core.agents import MLPActor, make_actor
    from expertnav.core.config import Config, MLPNetworkConfig, to_dict

    cfg = Config()
    cfg.agent.network = MLPNetworkConfig(hidden=(32, 16), layer_norm=True)
    cfg.agent.scale_inputs = False
    torch.manual_seed(1)
    mlp = make_actor(cfg.agent)
    p = save_policy_checkpoint(tmp_path / "mlp.pt", mlp, cfg)
    actor, meta = load_actor(p)
    assert isinstance(actor, MLPActor) and meta["scale_inputs"] is False
    assert actor.state_dict().keys() == mlp.state_dict().keys()
    assert all(torch.equal(v, mlp.state_dict()[k]) for k, v in actor.state_dict().items())
    obs = torch.rand(3, 24) * 5
    assert torch.equal(actor(obs), mlp(obs).detach())
    old = to_dict(Config())
    del old["agent"]["network"]  # a config stored before the key existed
    for config in (old, None):
        loaded, _ = load_actor(save_policy_checkpoint(tmp_path / "old.pt", Actor(), config))
        assert type(loaded) is Actor
    # weights of another network than the config names: an error that says which was expected
    with pytest.raises(ValueError, match=r"do not fit expertnav's MLPActor \(agent.network \{'type': 'mlp'"):
        load_actor(save_policy_checkpoint(tmp_path / "bad.pt", Actor(), cfg))
    bad = to_dict(cfg)
    bad["agent"]["network"] = {"type": "rnn"}
    with pytest.raises(ValueError, match=r"bad2.pt: config.agent.network: type must be 'mlp'"):
        load_actor(save_policy_checkpoint(tmp_path / "bad2.pt", Actor(), bad))
