"""``demos collect --overwrite``: it replaces only an earlier scripted collection, and a cut run never
leaves two sets mixed in one folder."""

from __future__ import annotations

import json

import pytest

import expertnav.method.demos.collect as collect_mod
from expertnav.cli import main
from expertnav.method.demos import write_demo
from expertnav.method.demos.collect import SEED_STRIDE, collect

from ._synth import synthetic_demo


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _seeds(folder):
    """The collection seed of each demo file of ``folder`` (header world_seed // SEED_STRIDE)."""
    return {p.name: json.loads(p.read_text())["world_seed"] // SEED_STRIDE for p in sorted(folder.glob("*.json"))}


@pytest.mark.parametrize("source", ["keyboard", "joystick", "rosbag", None])
def test_overwrite_refuses_a_folder_with_a_demo_that_is_not_scripted(tmp_path, capsys, source):
    """teleop writes the same names (demo_0000.json): --overwrite must not replace a human's demo."""
    write_demo(synthetic_demo(T=4, seed=1), tmp_path / "demo_0000.json")  # an earlier scripted file
    if source is None:
        (tmp_path / "demo_0001.json").write_text('{"source": "keyb')  # unreadable: not known to be scripted
    else:
        write_demo(synthetic_demo(T=4, seed=2, source=source), tmp_path / "demo_0001.json")
    before = _snapshot(tmp_path)
    with pytest.raises(FileExistsError) as e:
        collect(n=2, seed=0, out=tmp_path, progress=False, verbose=False, overwrite=True)
    msg = str(e.value)
    assert str(tmp_path) in msg and "demo_0001.json" in msg and "not the scripted expert's" in msg
    assert (repr(source) if source else "unreadable") in msg
    assert "pass --overwrite" not in msg
    assert main(["demos", "collect", "--n", "2", "--seed", "0", "--out", str(tmp_path), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and "demo_0001.json" in err and "Traceback" not in err
    assert _snapshot(tmp_path) == before  # nothing written, nothing removed


def test_refusal_suggests_overwrite_only_for_a_scripted_collection(tmp_path):
    human, scripted = tmp_path / "human", tmp_path / "scripted"
    write_demo(synthetic_demo(T=4, source="keyboard"), human / "demo_0000.json")
    write_demo(synthetic_demo(T=4, source="scripted"), scripted / "demo_0000.json")
    with pytest.raises(FileExistsError) as e:
        collect(n=1, seed=0, out=human, progress=False, verbose=False)
    assert "pass --overwrite" not in str(e.value) and "new folder" in str(e.value)
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        collect(n=1, seed=0, out=scripted, progress=False, verbose=False)


def _cut_after(monkeypatch, k: int, exc: BaseException):
    """Make collect's k+1-th write raise ``exc`` (the first k files are written)."""
    real = collect_mod.write_demo
    calls = []

    def write(demo, path):
        if len(calls) == k:
            raise exc
        calls.append(path)
        return real(demo, path)

    monkeypatch.setattr(collect_mod, "write_demo", write)


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), OSError("disk full")])
def test_cut_overwrite_leaves_no_mix_of_two_sets(tmp_path, monkeypatch, exc):
    collect(n=4, seed=0, out=tmp_path, progress=False, verbose=False)
    _cut_after(monkeypatch, 2, exc)
    with pytest.raises(type(exc)):
        collect(n=4, seed=1, out=tmp_path, progress=False, verbose=False, overwrite=True)
    assert _seeds(tmp_path) == {"demo_0000.json": 1, "demo_0001.json": 1}  # the new set's first files only


def test_overwrite_removes_what_was_derived_from_the_old_set(tmp_path):
    """Coefficients fitted from the replaced files, and reproduce's marker of them, must not outlive them."""
    collect(n=2, seed=0, out=tmp_path, progress=False, verbose=False)
    (tmp_path / "coefficients.yaml").write_text("files: 2\n")
    (tmp_path / "collected.yaml").write_text("seed: 0\n")
    (tmp_path / "notes.txt").write_text("mine\n")
    collect(n=2, seed=1, out=tmp_path, progress=False, verbose=False, overwrite=True)
    assert not (tmp_path / "coefficients.yaml").exists() and not (tmp_path / "collected.yaml").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine\n"  # anything else stays
    assert set(_seeds(tmp_path).values()) == {1}


def test_overwrite_that_runs_out_of_attempts_leaves_no_mix(tmp_path):
    collect(n=6, seed=0, out=tmp_path, progress=False, verbose=False)
    with pytest.raises(RuntimeError, match="reached the goal"):
        collect(n=6, seed=1, out=tmp_path, progress=False, verbose=False, overwrite=True, max_attempts=3)
    seeds = _seeds(tmp_path)
    assert seeds and set(seeds.values()) == {1}
    collect(n=6, seed=1, out=tmp_path, progress=False, verbose=False, overwrite=True)  # a rerun completes the set
    assert set(_seeds(tmp_path).values()) == {1} and len(_seeds(tmp_path)) == 6


def test_collects_on_a_new_generated_floor_per_demo(tmp_path):
    """--world generated: each attempt draws a floor below the suite's seeds and the expert plans on it."""
    import numpy as np

    from expertnav.core.buildings import EVAL_FLOOR_SEED0
    from expertnav.core.sim import BatchSim

    stats = collect(world="generated", n=3, seed=0, out=tmp_path, progress=False, verbose=False)
    assert stats["files"] == 3
    # planned on the floor, the expert reaches goals far more often than it collides (planning on
    # the floorless world 'generated' itself, it collided in most attempts)
    assert stats["drop_reasons"]["collision"] < stats["files"]
    demos = [json.loads(p.read_text()) for p in sorted(tmp_path.glob("demo_*.json"))]
    floors = [d["meta"]["floor_seed"] for d in demos]
    assert len(set(floors)) == 3 and all(0 <= s < EVAL_FLOOR_SEED0 for s in floors)
    sim = BatchSim("generated", 1)
    for d, s in zip(demos, floors):  # a header's seed draws its floor and start again
        assert d["world"] == "generated"
        sim.reset(seeds=[d["world_seed"]])
        assert sim.floors.seed[0] == s
        assert np.allclose(sim.pose[0, :2], d["samples"][0]["pose"][:2])
