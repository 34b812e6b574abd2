"""ONNX export (issue 6): onnxruntime equals the PyTorch actor; the sidecar says how to feed it."""

import json
import math
import os
import stat

import numpy as np
import pytest
import torch

from expertnav.core.agents import make_agent
from expertnav.core.checkpoint import load_actor, save_policy_checkpoint
from expertnav.core.config import to_dict
from expertnav.method.config import Config
from expertnav.core.constants import action_to_command

ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

COEF = {"o_v": 0.7, "o_w": 0.45, "phi_v": 1.1, "phi_w": 0.66}


def random_valid_obs(n, seed=0):
    """Observations inside the ranges the simulator produces (eq 15)."""
    rng = np.random.default_rng(seed)
    obs = np.empty((n, 24), dtype=np.float32)
    obs[:, :20] = rng.uniform(0.0, 10.0, (n, 20))
    obs[:, 20] = rng.uniform(0.0, 15.0, n)
    obs[:, 21] = rng.uniform(-math.pi, math.pi, n)
    obs[:, 22] = rng.uniform(0.0, 1.0, n)
    obs[:, 23] = rng.uniform(-1.0, 1.0, n)
    return obs


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    cfg = Config()
    agent = make_agent(cfg.agent, seed=3)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():  # livelier weights than the init, so outputs span most of tanh's range
        for m in agent.actor.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.normal_(0.0, 1.2 / math.sqrt(m.in_features), generator=gen)
                m.bias.normal_(0.0, 0.3, generator=gen)
    save_policy_checkpoint(d / "checkpoints" / "latest.pt", agent.actor, cfg, {"coefficients": COEF}, step=1234,
                           agent=agent.state_dict())
    return d


@pytest.fixture(scope="module")
def exported(run_dir, tmp_path_factory):
    from expertnav.deploy.export import export_onnx

    path = export_onnx(run_dir, tmp_path_factory.mktemp("onnx") / "policy.onnx")
    return path


def test_checkpoint_roundtrip(run_dir):
    actor, meta = load_actor(run_dir)
    assert meta["method"] == {"coefficients": COEF}
    assert meta["config"] == to_dict(Config())
    assert meta["step"] == 1234 and "agent" not in meta
    assert meta["scale_inputs"] is True
    assert not any(p.requires_grad for p in actor.parameters())


def test_onnx_matches_torch(run_dir, exported):
    actor, _ = load_actor(run_dir)
    obs = random_valid_obs(4000)
    sess = ort.InferenceSession(str(exported), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs"]
    assert [o.name for o in sess.get_outputs()] == ["action", "cmd"]
    a_onnx, cmd_onnx = sess.run(None, {"obs": obs})
    with torch.no_grad():
        a_torch = actor(torch.from_numpy(obs)).numpy()
    assert a_onnx.shape == (4000, 2) and a_onnx.dtype == np.float32
    np.testing.assert_allclose(a_onnx, a_torch, rtol=0, atol=1e-5)
    np.testing.assert_allclose(cmd_onnx, action_to_command(a_torch), rtol=0, atol=1e-5)
    # the mapping of docs/paper.md, "Robot, time and actions": v = (a0 + 1) / 2 in [0, 1], w = a1 in [-1, 1]
    np.testing.assert_allclose(cmd_onnx[:, 0], (a_onnx[:, 0] + 1) / 2, atol=1e-6)
    np.testing.assert_array_equal(cmd_onnx[:, 1], a_onnx[:, 1])
    assert (cmd_onnx[:, 0] >= -1e-6).all() and (cmd_onnx[:, 0] <= 1 + 1e-6).all()  # ORT tanh: 1 ulp past 1
    assert np.abs(a_torch).max() > 0.5  # the test covers more than the linear part of tanh
    # dynamic batch: one row, odd sizes
    for n in (1, 7):
        a1, _ = sess.run(None, {"obs": obs[:n]})
        np.testing.assert_allclose(a1, a_torch[:n], atol=1e-5)


def test_onnx_contains_input_scaling(run_dir, exported):
    """Raw (unscaled) observations go in: the graph scales them itself."""
    actor, _ = load_actor(run_dir)
    assert actor.scale.enabled
    sess = ort.InferenceSession(str(exported), providers=["CPUExecutionProvider"])
    obs = random_valid_obs(64, seed=1)
    scaled = obs * actor.scale.scale.numpy()
    a_raw = sess.run(["action"], {"obs": obs})[0]
    with torch.no_grad():
        a_ref = actor.decoder(actor.encoder(torch.from_numpy(scaled))).numpy()
    np.testing.assert_allclose(a_raw, a_ref, atol=1e-5)


def test_sidecar(run_dir, exported):
    side = json.loads(exported.with_name(exported.name + ".json").read_text())
    assert side["schema"] == "expertnav-onnx-sidecar/1"
    assert side["expertnav_version"]
    assert side["coefficients"] == COEF
    assert side["source"]["run_dir"] == str(run_dir.resolve())
    assert side["source"]["step"] == 1234
    obs = side["observation"]
    assert obs["dim"] == 24
    assert [x["name"] for x in obs["layout"]] == ["lidar_bags", "delta", "theta", "v_prev", "w_prev"]
    assert side["lidar"]["beams"] == 180 and side["lidar"]["bags"] == 20 and side["lidar"]["max_range"] == 10.0
    assert side["lidar"]["fov_deg"] == [-90.0, 90.0]
    assert side["thresholds"]["goal_delta"] == 0.3 and side["thresholds"]["collision_l_min"] == 0.3
    assert "v = (a0 + 1) / 2" in side["action"]["mapping"]


def test_export_cli(run_dir, tmp_path, capsys):
    from expertnav.cli import main

    out = tmp_path / "cli.onnx"
    assert main(["export", str(run_dir), "--onnx", str(out)]) == 0
    assert out.is_file() and out.with_name("cli.onnx.json").is_file()
    assert main(["export", str(tmp_path / "nope"), "--onnx", str(out)]) == 2


def test_checkpoint_other_objects_and_errors(tmp_path):
    """Extra keys that are not plain tensors (NumPy state) still load; bad inputs say what is wrong."""
    from expertnav.core.agents.networks import Actor

    actor = Actor()
    p = save_policy_checkpoint(tmp_path / "a.pt", actor, Config(), None, np_state=np.arange(3))
    loaded, meta = load_actor(p)
    np.testing.assert_array_equal(meta["np_state"], np.arange(3))
    for a, b in zip(actor.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)
    with pytest.raises(FileNotFoundError, match="latest.pt"):
        load_actor(tmp_path)  # a folder without checkpoints/latest.pt
    torch.save({"config": {}}, tmp_path / "b.pt")
    with pytest.raises(ValueError, match="no actor weights"):
        load_actor(tmp_path / "b.pt")
    with pytest.raises(ValueError, match="reserved"):
        save_policy_checkpoint(tmp_path / "c.pt", actor, Config(), None, scale_inputs=False)


def test_plain_trainer_checkpoint_exports(tmp_path):
    """A latest.pt written with plain torch.save of the contract's keys (as expertnav.core.train does)."""
    from expertnav.core.agents.networks import Actor
    from expertnav.deploy.export import export_onnx

    cfg = Config()
    actor = Actor(scale_inputs=cfg.agent.scale_inputs)
    (tmp_path / "checkpoints").mkdir()
    torch.save({"actor": actor.state_dict(), "config": to_dict(cfg), "coefficients": COEF, "step": 10,
                "updates": 5}, tmp_path / "checkpoints" / "latest.pt")
    out = export_onnx(tmp_path, tmp_path / "p.onnx")
    side = json.loads((tmp_path / "p.onnx.json").read_text())
    assert side["source"]["step"] == 10 and side["source"]["updates"] == 5 and side["coefficients"] == COEF
    obs = random_valid_obs(100, seed=5)
    a = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(["action"], {"obs": obs})[0]
    with torch.no_grad():
        np.testing.assert_allclose(a, actor(torch.from_numpy(obs)).numpy(), atol=1e-5)


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_exported_files_get_the_umask_mode(run_dir, tmp_path, umask):
    """Not mkstemp's 0600: a ROS node running as another user must be able to read the policy."""
    from expertnav.deploy.export import export_onnx, sidecar_path

    old = os.umask(umask)
    try:
        out = export_onnx(run_dir, tmp_path / "p.onnx")
    finally:
        os.umask(old)
    for f in (out, sidecar_path(out)):
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~umask, f
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.onnx", "p.onnx.json"]  # no temp file left


def test_unwritable_destination_is_named(run_dir, tmp_path, capsys):
    """The error names the file the user asked for, not the internal temp file (which is removed)."""
    from expertnav.cli import main
    from expertnav.deploy.export import export_onnx

    dest = tmp_path / "taken.onnx"
    dest.mkdir()  # a folder in the way: the rename fails
    with pytest.raises(IsADirectoryError) as e:
        export_onnx(run_dir, dest)
    assert e.value.filename == str(dest) and ".tmp" not in str(e.value) and str(dest) in str(e.value)
    assert [p.name for p in tmp_path.iterdir()] == ["taken.onnx"]
    if os.path.isdir("/proc/self"):  # no file can be created in /proc, not even by root
        assert main(["export", str(run_dir), "--onnx", "/proc/p.onnx"]) == 2
        err = capsys.readouterr().err
        assert "'/proc/p.onnx'" in err and ".tmp" not in err and "Traceback" not in err


def test_runtime_refuses_a_sidecar_of_another_export(run_dir, tmp_path, monkeypatch):
    """An export whose sidecar write failed leaves the new .onnx beside the old sidecar; the
    runtime must not feed the new network with the old file's description."""
    from expertnav.deploy import export as ex
    from expertnav.deploy.runtime import Policy

    out = ex.export_onnx(run_dir, tmp_path / "p.onnx")
    assert Policy(out).meta["onnx_sha256"] == ex.file_sha256(out)
    old_side = ex.sidecar_path(out).read_text()

    other = tmp_path / "other"
    cfg = Config()
    agent = make_agent(cfg.agent, seed=11)  # other weights, so another ONNX file
    save_policy_checkpoint(other / "checkpoints" / "latest.pt", agent.actor, cfg, {"coefficients": COEF}, step=1)
    real_write = ex.atomic_write

    def failing_sidecar(path, *a, **kw):
        if str(path).endswith(".json"):
            raise OSError(28, "No space left on device", str(path))
        return real_write(path, *a, **kw)

    monkeypatch.setattr(ex, "atomic_write", failing_sidecar)
    with pytest.raises(OSError):
        ex.export_onnx(other, out)
    assert ex.sidecar_path(out).read_text() == old_side  # the stale sidecar is still there
    with pytest.raises(ValueError, match="another export"):
        Policy(out)

    ex.sidecar_path(out).write_text("{not json")
    with pytest.raises(ValueError, match="not a JSON sidecar"):
        Policy(out)
    ex.sidecar_path(out).unlink()
    assert Policy(out).meta == {}  # no sidecar at all: the network alone, as before


@pytest.mark.parametrize("scale_inputs", [True, False])
def test_an_mlp_actor_exports_and_matches_torch(tmp_path, scale_inputs):
    """agent.network: an MLP with LayerNorm exports like the paper's actor; onnxruntime gives the
    torch actor's actions, the input scaling inside the graph."""
    from expertnav.core.agents import MLPActor
    from expertnav.core.config import MLPNetworkConfig
    from expertnav.deploy.export import export_onnx

    cfg = Config()
    cfg.agent.network = MLPNetworkConfig(hidden=(256, 256), layer_norm=True)
    cfg.agent.scale_inputs = scale_inputs
    agent = make_agent(cfg.agent, seed=5)
    gen = torch.Generator().manual_seed(1)
    with torch.no_grad():  # livelier weights than the init, so outputs span most of tanh's range
        for m in agent.actor.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.normal_(0.0, 1.5 / math.sqrt(m.in_features), generator=gen)
            if isinstance(m, torch.nn.LayerNorm):
                m.weight.normal_(1.0, 0.3, generator=gen)
            if isinstance(m, (torch.nn.Linear, torch.nn.LayerNorm)):
                m.bias.normal_(0.0, 0.3, generator=gen)
    save_policy_checkpoint(tmp_path / "checkpoints" / "latest.pt", agent.actor, cfg, None, step=7,
                           agent=agent.state_dict())
    out = export_onnx(tmp_path, tmp_path / "mlp.onnx")
    actor, meta = load_actor(tmp_path)
    assert isinstance(actor, MLPActor) and meta["config"]["agent"]["network"]["layer_norm"] is True
    obs = random_valid_obs(2000, seed=3)
    a_onnx, cmd_onnx = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(None, {"obs": obs})
    with torch.no_grad():
        a_torch = agent.actor(torch.from_numpy(obs)).numpy()
    assert a_torch.std(axis=0).min() > 0.2 and np.abs(a_torch).max() > 0.9  # not a constant policy
    np.testing.assert_allclose(a_onnx, a_torch, rtol=0, atol=1e-5)
    np.testing.assert_allclose(cmd_onnx, action_to_command(a_torch), rtol=0, atol=1e-5)
    side = json.loads((tmp_path / "mlp.onnx.json").read_text())
    assert side["observation"]["scaling"]["inside_graph"] is scale_inputs
