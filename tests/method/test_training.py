import json

import numpy as np
import pytest
import torch
import yaml

from expertnav.core.config import ConfigError, to_dict
from expertnav.core.train import Trainer as CoreTrainer
from expertnav.method.config import load_config
from expertnav.method.training import method_plugins, train


def _trainer(cfg, out, **kw):
    """The core loop with the method plugged in, as `expertnav train` runs it."""
    return CoreTrainer(cfg, out, method_plugins, **kw)


def _cfg(tmp_path, **train_kw):
    from expertnav.method.demos.collect import collect

    demos = tmp_path / "demos"
    if not demos.exists():
        collect(expert="scripted", world="expert_hall", n=3, seed=0, out=demos)
    t = {"steps": 400, "warmup_steps": 100, "log_every": 100, "checkpoint_every": 200, "eval_episodes": 4}
    t.update(train_kw)
    return load_config(None, {"env": {"num_envs": 2},
                              "buffer": {"capacity": 5000, "h_batch": 8, "e_batch": 2, "demos": str(demos)},
                              "train": t})


def _params(actor):
    return torch.cat([p.detach().flatten() for p in actor.parameters()])


def test_run_folder_contents(tmp_path):
    out = tmp_path / "run"
    summary = train(_cfg(tmp_path), out, progress=False)
    assert summary["step"] == 400 and summary["updates"] == 300 * 1
    for f in ("config.yaml", "metrics.jsonl", "done.json", "checkpoints/latest.pt", "checkpoints/state.pt"):
        assert (out / f).exists(), f
    assert list((out / "tb").glob("events.out.tfevents.*"))
    recs = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    train_recs = [r for r in recs if r["kind"] == "train"]
    assert [r["step"] for r in train_recs][:4] == [100, 200, 300, 400]
    assert all(r["q_mean"] is not None and r["q_max"] >= r["q_mean"] for r in train_recs[1:])
    assert any(r["kind"] == "eval" for r in recs)
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["buffer"]["e_batch"] == 2 and cfg["reward"]["name"] == "expert"
    pol = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    assert set(pol) >= {"actor", "config", "method"}
    assert set(pol["method"]["coefficients"]) == {"o_v", "o_w", "phi_v", "phi_w"}  # the method's metadata
    with pytest.raises(ConfigError, match="already holds a run"):
        train(_cfg(tmp_path), out, progress=False)


_CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")


@pytest.mark.parametrize("n_step, device", [(1, "cpu"), (3, "cpu"), pytest.param(3, "cuda", marks=_CUDA)])
def test_resume_equals_uninterrupted(tmp_path, n_step, device):
    cfg = _cfg(tmp_path)
    cfg.buffer.n_step = n_step
    cfg.agent.device = device
    full = _trainer(cfg, tmp_path / "full", progress=False)
    full.run()
    part = _trainer(cfg, tmp_path / "part", progress=False)
    part.run(total_steps=200)  # stands in for a run killed after its checkpoint at step 200
    resumed = _trainer(cfg, tmp_path / "part", progress=False)
    assert resumed.load() and resumed.step == 200
    resumed.run()
    assert resumed.step == full.step == 400
    assert torch.equal(_params(resumed.agent.actor), _params(full.agent.actor))
    assert torch.equal(_params(resumed.agent.critic), _params(full.agent.critic))
    assert np.array_equal(resumed.obs, full.obs)
    assert len(resumed.H) == len(full.H)


def test_resume_refuses_other_config(tmp_path):
    part = _trainer(_cfg(tmp_path), tmp_path / "r", progress=False)
    part.run(total_steps=200)
    other = _trainer(_cfg(tmp_path, expl_noise_start=0.9), tmp_path / "r", progress=False)
    with pytest.raises(ConfigError, match="differs .* in train.expl_noise_start;"):
        other.load()
    longer = _trainer(_cfg(tmp_path, steps=600), tmp_path / "r", progress=False)
    assert longer.load() and longer.step == 200  # a larger budget continues the run


class _Killed(Exception):
    pass


def _run_until_killed(t, step=None):
    """Run Trainer ``t`` and stop it right after its log record at env step ``step`` (None: the
    first), as a kill would: nothing more written, no final checkpoint, no done.json."""
    log_window = t._log_window

    def log_then_die():
        log_window()
        if step is None or t.step == step:
            raise _Killed

    t._log_window = log_then_die
    with pytest.raises(_Killed):
        t.run()
    t.tb.close()
    t.metrics.close()


def _metrics(out, drop=("wall", "train_wall")):  # the timings
    recs = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in drop} for r in recs]


def _tb_steps(out):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(out / "tb"))
    ea.Reload()
    return {tag: [(e.step, e.value) for e in ea.Scalars(tag)] for tag in ea.Tags()["scalars"]}


def test_resume_after_a_kill_logs_each_step_once(tmp_path):
    cfg = _cfg(tmp_path, steps=800, checkpoint_every=400, eval_every=200)
    full = tmp_path / "full"
    train(cfg, full, progress=False)
    # two log records and an evaluation after the checkpoint at 400
    _run_until_killed(_trainer(cfg, tmp_path / "r", progress=False), step=600)
    with open(tmp_path / "r" / "metrics.jsonl", "a") as f:
        f.write('{"kind": "train", "ste')  # a half-written record
    train(cfg, tmp_path / "r", resume=True, progress=False)
    assert _metrics(tmp_path / "r") == _metrics(full)
    assert _tb_steps(tmp_path / "r") == _tb_steps(full)  # every tag, env steps and update counts alike


def test_resume_of_a_finished_run(tmp_path, capsys):
    out = tmp_path / "run"
    first = train(_cfg(tmp_path), out, progress=False)
    before = (out / "metrics.jsonl").read_text()
    again = train(_cfg(tmp_path), out, resume=True, progress=True)
    assert again == json.loads(json.dumps(first)) and (out / "metrics.jsonl").read_text() == before
    assert "already finished 400 env steps" in capsys.readouterr().out
    more = train(_cfg(tmp_path, steps=600), out, resume=True, progress=False)
    assert more["step"] == 600 and (out / "metrics.jsonl").read_text().startswith(before)
    steps = [r["step"] for r in _metrics(out) if r["kind"] == "train"]
    assert steps == sorted(set(steps)) and steps[-1] == 600


def test_a_run_is_never_overwritten(tmp_path):
    out = tmp_path / "run"
    train(_cfg(tmp_path), out, progress=False)
    (out / "checkpoints" / "state.pt").unlink()  # e.g. a run brought back from a cluster, or cleaned up
    snapshot = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(ConfigError, match=r"already holds a run \(checkpoints/latest.pt, done.json, metrics.jsonl\)"):
        train(_cfg(tmp_path), out, progress=False)
    with pytest.raises(ConfigError, match="lacks"):
        train(_cfg(tmp_path), out, resume=True, progress=False)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == snapshot


def test_resume_before_the_first_checkpoint_starts_over(tmp_path):
    cfg = _cfg(tmp_path)
    ref = tmp_path / "ref"
    train(cfg, ref, progress=False)
    out = tmp_path / "r"
    _run_until_killed(_trainer(cfg, out, progress=False))
    assert not (out / "checkpoints").exists() and (out / "metrics.jsonl").stat().st_size > 0
    with pytest.raises(ConfigError, match="differs in train.seed"):
        train(_cfg(tmp_path, seed=5), out, resume=True, progress=False)
    train(cfg, out, resume=True, progress=False)
    assert _metrics(out) == _metrics(ref)


def test_expert_buffer_requires_demos(tmp_path):
    cfg = load_config(None, {"buffer": {"e_batch": 2, "demos": None}})
    with pytest.raises(ConfigError, match="buffer.demos"):
        _trainer(cfg, tmp_path / "x", progress=False)


def test_select_best_uses_validation_pairs(tmp_path):
    out = tmp_path / "sel"
    summary = train(_cfg(tmp_path, eval_every=100, eval_episodes=6), out, progress=False)
    evals = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    evals = [r for r in evals if r["kind"] == "eval"]
    assert len(evals) == 4 and all("val_success" in r for r in evals)
    best = max(evals, key=lambda r: r["val_success"])  # first of the maxima
    assert summary["final_eval"]["step"] == best["step"]
    assert summary["final_eval"]["success"] == best["success"]  # reported on the evaluation pairs
    assert summary["last_eval"]["step"] == 400
    pol = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    last = torch.load(out / "checkpoints" / "last.pt", weights_only=False)
    assert pol["step"] == best["step"] and last["step"] == 400


def test_nstep_fills_h_and_e_with_multi_step_transitions(tmp_path):
    cfg = _cfg(tmp_path, steps=200)
    cfg.buffer.n_step = 4
    t = _trainer(cfg, tmp_path / "run", progress=False)
    t.run()
    h = t.H.arrays()["horizon"]
    assert set(np.unique(h)) <= {1.0, 2.0, 3.0, 4.0} and (h == 4).mean() > 0.5
    e = t.plugins.extra.arrays()
    # E (3 files): 4 steps inside each file, 3, 2 and 1 in its last three transitions
    assert e["horizon"].max() == 4 and (e["horizon"] < 4).sum() == 3 * 3 and (e["horizon"] == 1).sum() == 3
    assert e["done"][-1] == 1.0


def test_tensorboard_has_the_losses_sigma_and_validation(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "tb_run"
    train(_cfg(tmp_path, eval_every=200), out, progress=False)
    acc = EventAccumulator(str(out / "tb"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/critic_loss", "train/actor_loss", "train/sigma", "eval/val_success"} <= tags
    recs = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    want = {r["step"]: r["critic_loss"] for r in recs if r["kind"] == "train" and r["critic_loss"] is not None}
    got = {e.step: e.value for e in acc.Scalars("train/critic_loss")}
    assert got.keys() == want.keys() and all(abs(got[k] - want[k]) <= 1e-6 * max(1.0, abs(want[k])) for k in want)


def test_summary_line_names_an_earlier_selected_actor():
    from expertnav.core.train import format_summary

    ev = {"step": 1600, "success": 0.0, "collision": 1.0, "timeout": 0.0, "val_success": 0.0, "selected": True}
    last = {"step": 3008, "success": 0.0, "collision": 0.0, "timeout": 1.0}
    line = format_summary({"step": 3008, "updates": 504, "wall": 44.0, "final_eval": ev, "last_eval": last}, 10)
    assert "best-validated actor, from step 1600" in line and "last actor (checkpoints/last.pt, step 3008)" in line
    assert "timeout 100%" in line  # the last actor's result is shown too
    plain = format_summary({"step": 3008, "updates": 504, "wall": 44.0, "final_eval": last, "last_eval": last}, 10)
    assert plain.endswith("evaluation on 10 pairs: success 0%, collision 0%, timeout 100%")


def test_out_that_is_a_file_and_a_refused_start_leave_nothing(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    with pytest.raises(NotADirectoryError, match="is a file, not a run folder"):
        train(_cfg(tmp_path), f, progress=False)
    cfg = load_config(None, {"buffer": {"e_batch": 2, "demos": None}})
    with pytest.raises(ConfigError, match="buffer.demos is not set"):
        train(cfg, tmp_path / "never", progress=False)
    assert not (tmp_path / "never").exists()  # not an empty folder holding only .lock


def test_progress_in_a_log_file_is_one_line_per_record(tmp_path, monkeypatch, capsys):
    cfg = _cfg(tmp_path)
    capsys.readouterr()  # the demo collection's own output
    monkeypatch.setattr("sys.stderr.isatty", lambda: False, raising=False)
    train(cfg, tmp_path / "log_run", progress=True)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("step ")]
    assert "\r" not in err and len(lines) == 4  # log_every 100 over 400 steps
    assert lines[-1].startswith("step 400/400: ") and "updates/s" in lines[-1]


MLP_NETWORK = {"type": "mlp", "hidden": [64, 64], "layer_norm": True}


def _mlp_cfg(tmp_path, **train_kw):
    cfg = _cfg(tmp_path, **train_kw)
    return load_config(None, {**to_dict(cfg), "agent": {**to_dict(cfg)["agent"], "network": MLP_NETWORK}})


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda", marks=_CUDA)])
def test_an_mlp_run_resumes_after_a_kill_as_if_uninterrupted(tmp_path, device):
    """agent.network: an MLP (the plain autograd agent) trains, checkpoints, and a kill + --resume
    logs the same metrics and TensorBoard events as the uninterrupted run; the run's policy (the
    best-validated actor, rebuilt by the trainer) loads as that MLP."""
    from expertnav.core.agents import AutogradTD3, MLPActor
    from expertnav.core.checkpoint import load_actor

    cfg = _mlp_cfg(tmp_path, steps=800, checkpoint_every=400, eval_every=200)
    cfg.agent.device = device
    full = tmp_path / "full"
    summary = train(cfg, full, progress=False)
    assert summary["updates"] == 700
    _run_until_killed(_trainer(cfg, tmp_path / "r", progress=False), step=600)
    train(cfg, tmp_path / "r", resume=True, progress=False)
    assert _metrics(tmp_path / "r") == _metrics(full)
    assert _tb_steps(tmp_path / "r") == _tb_steps(full)
    assert yaml.safe_load((full / "config.yaml").read_text())["agent"]["network"] == MLP_NETWORK
    for ck in ("latest.pt", "last.pt"):
        actor, meta = load_actor(full / "checkpoints" / ck)
        assert isinstance(actor, MLPActor) and meta["config"]["agent"]["network"] == MLP_NETWORK
    t = _trainer(cfg, tmp_path / "r", progress=False)
    assert isinstance(t.agent, AutogradTD3) and t.load()
    last = torch.load(full / "checkpoints" / "last.pt", weights_only=False)["actor"]
    assert all(torch.equal(v.cpu(), last[k]) for k, v in t.agent.actor.state_dict().items())
    with pytest.raises(ConfigError, match="differs .* in agent.network"):
        _trainer(_cfg(tmp_path, steps=800, checkpoint_every=400, eval_every=200), tmp_path / "r",
                progress=False).load()


def test_a_run_stored_before_agent_network_resumes(tmp_path):
    """A run whose stored configs lack agent.network ran the paper networks: --resume continues it
    (from its own config.yaml too) with the same results as the uninterrupted run."""
    from expertnav.core.checkpoint import atomic_torch_save, torch_load
    from expertnav.method.training import train_command

    cfg = _cfg(tmp_path)
    train(cfg, tmp_path / "full", progress=False)
    out = tmp_path / "old"
    _run_until_killed(_trainer(cfg, out, progress=False), step=300)  # after the checkpoint at 200
    stored = yaml.safe_load((out / "config.yaml").read_text())
    del stored["agent"]["network"]
    (out / "config.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    st = torch_load(out / "checkpoints" / "state.pt", weights_only=False)
    del st["config"]["agent"]["network"]
    atomic_torch_save(st, out / "checkpoints" / "state.pt")
    assert train_command(out=str(out), resume=True)["step"] == 400  # the run's own config.yaml
    assert _metrics(out) == _metrics(tmp_path / "full")


def test_the_buildings_config_trains(tmp_path):
    """expertnav/configs/buildings.yaml as shipped, its demos and budget made tiny: both worlds step,
    E comes from demonstrations on generated floors."""
    from expertnav.experiments.reproduce import CONFIG_DIR
    from expertnav.method.demos.collect import collect

    demos = tmp_path / "demos_buildings"
    collect(world="generated", n=2, seed=0, out=demos, progress=False, verbose=False)
    cfg = load_config(CONFIG_DIR / "buildings.yaml", {
        "reward": {"coefficients": None}, "buffer": {"demos": str(demos)},
        "train": {"steps": 160, "warmup_steps": 48, "log_every": 80, "checkpoint_every": 0,
                  "eval_episodes": 2, "select_best": False}})
    assert cfg.env.worlds == {"training_arena": 8, "generated": 8} and cfg.buffer.e_batch == 2
    t = _trainer(cfg, tmp_path / "run", progress=False)
    summary = t.run()
    assert summary["step"] == 160 and summary["updates"] > 0
    assert len(t.plugins.extra) > 0
    arena, floors = t.env.parts
    assert arena.num_envs == floors.num_envs == 8 and (floors.sim.floors.seed >= 0).all()
