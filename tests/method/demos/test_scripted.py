"""Scripted expert + recorder + collect: files, the final sample, exact kinematics, determinism."""

import json
import re

import numpy as np
import pytest

from expertnav.cli import main
from expertnav.core.constants import ETA_DELTA
from expertnav.method.demos import load_demo, load_demo_dir, write_demo
from expertnav.method.demos.collect import collect
from expertnav.method.demos.record import Recorder
from expertnav.method.demos.scripted import OccupancyMap, ScriptedExpert
from expertnav.core.sim import BatchSim
from expertnav.core.sim.core import unicycle
from expertnav.core.worlds import load_world

from ._synth import synthetic_demo

N = 8


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    stats = collect(n=N, seed=3, out=out, progress=False)
    return out, stats


def test_files_validate_and_end_at_goal(collected):
    out, stats = collected
    demos = load_demo_dir(out)
    assert len(demos) == N == stats["files"]
    assert sorted(p.name for p in out.glob("*.json")) == [f"demo_{i:04d}.json" for i in range(N)]
    for d in demos:
        assert d.source == "scripted" and d.world == "expert_hall" and isinstance(d.world_seed, int)
        a = d.arrays()
        # no sample is already at the goal (the sim tests delta < 0.3 on the float32 observation) ...
        assert np.all(a["delta"].astype(np.float32) >= np.float32(ETA_DELTA))
        final = d.meta["final"]  # ... the last sample's command led into it
        assert final["delta"] < ETA_DELTA
        last = unicycle(a["pose"][-1:], a["v"][-1:], a["w"][-1:])[0]
        assert np.array_equal(last, np.asarray(final["pose"]))
        assert np.allclose(d.start, a["pose"][0]) and np.allclose(a["t"], np.arange(len(d)) * 0.1)
        assert np.all((a["v"] >= 0) & (a["v"] <= 1) & (np.abs(a["w"]) <= 1))
        assert np.all(a["l_min"] >= 0.3)


def test_poses_follow_the_unicycle_exactly(collected):
    out, _ = collected
    for d in load_demo_dir(out):
        a = d.arrays()
        nxt = unicycle(a["pose"][:-1], a["v"][:-1], a["w"][:-1])
        assert np.array_equal(nxt, a["pose"][1:])


def test_header_seed_reproduces_the_episode(collected):
    out, _ = collected
    d = load_demo(out / "demo_0001.json")
    sim = BatchSim(load_world(d.world), 1)
    sim.reset(seeds=[d.world_seed])
    a = d.arrays()
    assert np.array_equal(sim.pose[0], np.asarray(d.start)) and np.array_equal(sim.goal[0], np.asarray(d.goal))
    for i in range(len(d)):  # replaying the commands gives the recorded scans
        assert np.allclose(sim.scan[0], a["scan"][i], atol=1e-12)
        sim.step(np.array([[a["v"][i], a["w"][i]]]))


def test_stats_reported_and_sane(collected, capsys):
    _, s = collected
    assert s["dropped"] == sum(s["drop_reasons"].values()) and s["attempts"] == s["files"] + s["dropped"]
    assert s["samples"] == sum(len(d) for d in load_demo_dir(collected[0]))
    assert 0.35 < s["mean_v"] < 0.85 and 0.3 < s["mean_abs_w"] < 0.75
    assert 15 < s["mean_len"] < 120


def test_deterministic_for_a_seed(collected, tmp_path):
    out, _ = collected
    collect(n=3, seed=3, out=tmp_path, progress=False, verbose=False)
    for i in range(3):
        name = f"demo_{i:04d}.json"
        assert json.loads((tmp_path / name).read_text()) == json.loads((out / name).read_text())
    other = tmp_path / "other"
    collect(n=1, seed=4, out=other, progress=False, verbose=False)
    assert (other / "demo_0000.json").read_text() != (out / "demo_0000.json").read_text()


def test_collect_prints_counts_and_refuses_stale_files(tmp_path, capsys):
    collect(n=2, seed=0, out=tmp_path, progress=False)
    text = capsys.readouterr().out
    assert "dropped" in text and "mean v" in text and "0.59" in text and "0.52" in text
    with pytest.raises(FileExistsError):
        collect(n=1, seed=0, out=tmp_path, progress=False)
    with pytest.raises(FileExistsError, match="demo_0001.json"):  # would stay and mix: refused even so
        collect(n=1, seed=0, out=tmp_path, progress=False, overwrite=True)


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("name", ["demo_0000.json", "notes.json"])
def test_collect_never_replaces_existing_files(tmp_path, capsys, name):
    """A teleop demo uses the same names (demo_0000.json): collecting into its folder is refused, untouched."""
    (tmp_path / name).write_text('{"source": "keyboard"}\n')
    (tmp_path / "coefficients.yaml").write_text("files: 1\n")
    before = _snapshot(tmp_path)
    held = rf"{re.escape(str(tmp_path))} already holds 1 demonstration file.*{name}.*new folder"
    with pytest.raises(FileExistsError, match=held):
        collect(n=1, seed=7, out=tmp_path, progress=False, verbose=False)
    assert main(["demos", "collect", "--n", "1", "--seed", "7", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and str(tmp_path) in err and "Traceback" not in err
    assert "pass --overwrite" not in err  # a teleop demo is never replaced; other files would stay and mix
    assert _snapshot(tmp_path) == before


def test_collect_overwrite_replaces_only_when_asked(tmp_path):
    write_demo(synthetic_demo(T=4), tmp_path / "demo_0000.json")  # an earlier scripted collection's file
    (tmp_path / "trajectories.png").write_bytes(b"png")  # not a demonstration: no reason to refuse
    stats = collect(n=1, seed=0, out=tmp_path, progress=False, verbose=False, overwrite=True)
    assert stats["files"] == 1 and load_demo(tmp_path / "demo_0000.json").source == "scripted"
    assert (tmp_path / "trajectories.png").read_bytes() == b"png"
    ok = tmp_path / "ok"
    (ok / "sub").mkdir(parents=True)
    (ok / "sub" / "demo_0000.json").write_text("elsewhere\n")  # subfolders are not loaded: not in the way
    collect(n=1, seed=0, out=ok, progress=False, verbose=False)
    assert (ok / "demo_0000.json").read_text() == (tmp_path / "demo_0000.json").read_text()


def test_collect_checks_its_arguments_before_creating_the_folder(tmp_path, capsys):
    out = tmp_path / "new"
    with pytest.raises(ValueError, match="no world named 'nope'"):
        collect(world="nope", n=1, out=out, progress=False)
    with pytest.raises(ValueError, match="unknown expert"):
        collect(expert="human", n=1, out=out, progress=False)
    assert main(["demos", "collect", "--world", "nope", "--n", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and "no world named 'nope'" in err and "Traceback" not in err
    assert not out.exists()


def test_collect_refuses_fewer_than_one_file(tmp_path, capsys):
    out = tmp_path / "new"
    for n in (0, -3):
        with pytest.raises(ValueError, match=rf"n must be >= 1, got {n}"):
            collect(n=n, out=out, progress=False)
    assert main(["demos", "collect", "--n", "0", "--out", str(out)]) == 2
    assert "n must be >= 1, got 0" in capsys.readouterr().err
    assert not out.exists()


def test_collision_and_timeout_are_not_kept(tmp_path):
    w = load_world("expert_hall")
    sim = BatchSim(w, 1)
    sim.reset(start=[[1.0, 2.0, np.pi]], goal=[[3.0, 2.0]])  # facing the west wall, 0.9 m away
    rec = Recorder(sim, source="scripted")
    while rec.outcome is None:
        rec.step((1.0, 0.0))
    assert rec.outcome == "collision"
    with pytest.raises(RuntimeError):
        rec.demo()
    sim.cfg.max_steps = 5
    sim.reset(start=[[1.0, 2.0, 0.0]], goal=[[3.0, 2.0]])
    rec.begin()
    while rec.outcome is None:
        rec.step((0.0, 0.3))
    assert rec.outcome == "timeout" and len(rec) == 5


def test_planner_avoids_obstacles_and_uses_doorways():
    w = load_world("expert_hall")
    m = OccupancyMap(w)
    path = m.plan((2.0, 2.0), (2.0, 6.0))  # corridor -> hall through the doorway at x in [4.0, 5.4]
    assert path is not None and np.allclose(path[0], (2.0, 2.0)) and np.allclose(path[-1], (2.0, 6.0))
    crossing = path[np.argmin(np.abs(path[:, 1] - 4.0))]
    assert 4.0 < crossing[0] < 5.4
    i, j = (path[1:-1, 1] / m.res).astype(int), (path[1:-1, 0] / m.res).astype(int)
    assert np.all(m.dist[i, j] > m.inflate)


def test_expert_only_needs_recorded_state():
    w = load_world("expert_hall")
    sim = BatchSim(w, 1)
    sim.reset(seeds=[11])
    rec = Recorder(sim, source="scripted")
    drv = ScriptedExpert(w)
    assert drv.reset(rec.start, rec.goal, sim.layout(0), seed=1)
    state = rec.state()
    assert set(state) >= {"pose", "scan", "l_min", "delta", "theta"}
    v, w_ = drv.act(state)
    assert 0.0 <= v <= 1.0 and -1.0 <= w_ <= 1.0
