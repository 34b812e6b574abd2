"""``--policy pretrained``: the policy shipped in expertnav/deploy/pretrained/ (monkeypatched here
to a small exported policy in a temporary folder), its provenance, and one-line errors without it."""

from __future__ import annotations

import json

import pytest

import simrobot as sr
from expertnav.deploy import policies
from expertnav.deploy.sidecar import add_provenance, sidecar_path

ROUTE = ["--world", "expert_hall", "--start", "2,2,0", "--goal", "4.7,6.5"]


def _main(argv, capsys):
    from expertnav.cli import main

    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    pytest.importorskip("onnxruntime")
    return sr.save_policy(sr.avoiding_actor(), tmp_path_factory.mktemp("avoid"))


@pytest.fixture
def shipped(exported, tmp_path, monkeypatch):
    """``exported`` as the package's pretrained policy, with its provenance."""
    d = tmp_path / "pretrained"
    d.mkdir()
    onnx = d / "policy.onnx"
    onnx.write_bytes(exported.read_bytes())
    sidecar_path(onnx).write_bytes(sidecar_path(exported).read_bytes())
    add_provenance(onnx, "0123abc", {"success": 0.97, "episodes": 100, "world": "expert_hall"})
    monkeypatch.setattr(policies, "PRETRAINED_DIR", d)
    return onnx


def test_pretrained_loads_the_shipped_file_and_says_where_it_came_from(shipped):
    pol = policies.load_policy("pretrained")
    assert pol.path == shipped and pol.backend == "onnx"
    assert pol.meta["provenance"]["commit"] == "0123abc" and pol.meta["config"]
    assert policies.provenance_line(pol) == "trained at commit 0123abc; measured: success 0.97, episodes 100, " \
                                            "world expert_hall"
    assert policies.resolve_policy("runs/x/policy.onnx").name == "policy.onnx"  # any other name is a path


def test_route_with_the_pretrained_policy_is_the_route_with_its_file(shipped, exported, capsys):
    rc, by_name, err = _main(["route", "--policy", "pretrained", *ROUTE], capsys)
    assert rc == 0, err
    rc, by_file, err = _main(["route", "--run", str(exported), *ROUTE], capsys)
    assert rc == 0, err
    assert by_name == by_file and by_name.startswith("goal after"), (by_name, by_file)
    rc, _, err = _main(["route", "--run", str(exported), "--policy", "pretrained", *ROUTE], capsys)
    assert rc == 2 and "not allowed with argument" in err  # one or the other


@pytest.mark.parametrize("argv", [["route", "--policy", "pretrained", *ROUTE],
                                  ["clean", "--policy", "pretrained", "--world", "expert_hall", "--out", "OUT"],
                                  ["ros", "run", "--policy", "pretrained"]], ids=["route", "clean", "ros"])
def test_without_a_shipped_policy_each_command_fails_in_one_line(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(policies, "PRETRAINED_DIR", tmp_path / "nothing")
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    rc, _, err = _main(argv, capsys)
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith("expertnav: error: --policy pretrained: this expertnav install ships no pretrained policy")
    assert str(tmp_path / "nothing" / "policy.onnx") in err
    assert not (tmp_path / "out").exists()  # nothing written


def test_a_shipped_policy_must_say_where_it_came_from(shipped, capsys):
    sp = sidecar_path(shipped)
    meta = json.loads(sp.read_text())
    del meta["provenance"]
    sp.write_text(json.dumps(meta))
    rc, _, err = _main(["route", "--policy", "pretrained", *ROUTE], capsys)
    assert rc == 2 and "does not say where it came from (no provenance.commit, provenance.success" in err, err
    sp.unlink()
    with pytest.raises(FileNotFoundError, match=r"policy\.onnx\.json is absent"):
        policies.pretrained_path()
    with pytest.raises(ValueError, match="no sidecar beside"):
        add_provenance(shipped, "0123abc", {"success": 1.0})


def test_the_shipped_policy_is_the_default_config_trained_with_its_provenance():
    """The file in the package: the default config's actor, its sidecar naming the commit and the measured
    success, and the robot runtime runs it (bounded actions for a batch of observations)."""
    pytest.importorskip("onnxruntime")
    import numpy as np

    from expertnav.deploy.runtime import Policy

    path = policies.pretrained_path()
    meta = json.loads(sidecar_path(path).read_text())
    prov = meta["provenance"]
    assert prov["commit"] and 0.0 <= prov["success"]["success"] <= 1.0 and prov["success"]["episodes"] >= 100
    assert meta["config"]["train"]["steps"] == 800_000 and meta["config"]["reward"]["name"] == "expert"
    assert 1_000_000 < path.stat().st_size < 4_000_000  # the paper's 800/600 actor, about 2 MB
    pol = Policy(path)
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.uniform(0.3, 10.0, (8, 20)), rng.uniform(0.2, 6.0, (8, 1)),
                          rng.uniform(-3.1, 3.1, (8, 1)), rng.uniform(0.0, 1.0, (8, 1)), rng.uniform(-1, 1, (8, 1))],
                         axis=1).astype(np.float32)
    a = pol.action(obs)
    assert a.shape == (8, 2) and np.all(np.abs(a) <= 1.0) and np.isfinite(a).all()
