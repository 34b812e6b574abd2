"""End-to-end checks of `expertnav reproduce` with a tiny budget, locally and on a local Ray."""

import json
from pathlib import Path

import pytest

from expertnav.core.config import ConfigError
from expertnav.experiments.reproduce import method_config, reproduce


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    from expertnav.experiments.reproduce import ensure_demos

    return ensure_demos(tmp_path_factory.mktemp("shared") / "demos", n=4)


def _tiny(monkeypatch):
    import expertnav.experiments.reproduce as rp

    monkeypatch.setitem(rp.QUICK, "budget", 300)
    monkeypatch.setitem(rp.QUICK, "eval_episodes", 3)
    monkeypatch.setitem(rp.QUICK, "demos", 4)


def test_method_configs_point_at_the_comparison(demos):
    c = method_config("ours_w_buffer", demos, 1000, 2, 10)
    assert c.reward.name == "expert" and c.reward.coefficients.endswith("coefficients.yaml")
    assert c.buffer.e_batch == 2 and c.buffer.demos == str(demos) and c.train.seed == 2
    c = method_config("hc_w_obs", demos, None, 0, 10)
    assert c.reward.name == "hc_obs" and c.buffer.e_batch == 0 and c.buffer.h_batch == 42
    c = method_config("ours_nonlinear", demos, None, 0, 10)
    assert c.reward.name == "expert_nonlinear" and c.reward.model == str(demos / "nonlinear.yaml")
    assert c.reward.coefficients is None and c.buffer.e_batch == 2 and c.buffer.demos == str(demos)
    c = method_config("ddpg_r2", demos, None, 0, 10)
    assert c.agent.algo == "ddpg" and c.reward.name == "r2"
    with pytest.raises(ValueError, match="unknown method"):
        method_config("nope", demos, None, 0, 10)


@pytest.mark.parametrize("method", ["ours_w_buffer", "hc_w_obs", "ddpg_r1"])
def test_the_recipe_is_swapped_under_each_method(demos, method):
    from expertnav.method.config import load_config
    from expertnav.experiments.reproduce import CONFIG_DIR, RECIPES

    default = method_config(method, demos, None, 0, 10)
    shipped = load_config(CONFIG_DIR / RECIPES["default"])  # the method's own keys over its base
    assert default.env == shipped.env and default.train.warmup_policy == shipped.train.warmup_policy
    paper = method_config(method, demos, None, 0, 10, recipe="paper")
    recipe = load_config(CONFIG_DIR / RECIPES["paper"])
    assert paper.env.num_envs == recipe.env.num_envs and paper.train.updates_per_step == recipe.train.updates_per_step
    assert paper.buffer.n_step == 1 and paper.train.curriculum_steps == 0 and paper.agent.network == "paper"
    # what the method file sets (reward, algorithm, batch split) stays the method's
    assert (paper.reward, paper.agent.algo, paper.buffer.h_batch, paper.buffer.e_batch) == \
        (default.reward, default.agent.algo, default.buffer.h_batch, default.buffer.e_batch)
    with pytest.raises(ValueError, match="unknown recipe"):
        method_config(method, demos, None, 0, 10, recipe="nope")


def test_local_reproduce_resumes_and_reports(tmp_path, demos, monkeypatch):
    _tiny(monkeypatch)
    out = tmp_path / "cmp"
    (out / "demos").mkdir(parents=True)
    for f in demos.iterdir():
        (out / "demos" / f.name).write_bytes(f.read_bytes())
    report = reproduce(out, seeds=1, quick=True, methods=["ours_w_buffer", "hc_w_obs"], workers=1)
    text = report.read_text()
    assert "Table 4" in text and "Table 5" in text and "Ours w/ buffer" in text and "H.C. w/ obs." in text
    assert "(paper 0.20)" in text  # the paper's Table 4 number beside ours
    assert "3 fixed start/goal pairs" in text  # the runs' train.eval_episodes, not a fixed 100
    assert "1 seed(s) per method, 300 env steps each" in text  # the budget the numbers are of
    for m in ("ours_w_buffer", "hc_w_obs"):
        run = out / "runs" / m / "seed_0"
        step = json.loads((run / "done.json").read_text())["step"]
        assert 300 <= step < 300 + 16  # the budget, rounded up to whole steps of the 16 envs
        t5 = json.loads((run / "eval" / "table5.json").read_text())
        # both methods' r_ep with the comparison's own fit (a baseline's checkpoint has none), named
        assert t5["coefficients_source"] == f"file {out / 'demos' / 'coefficients.yaml'}"
    assert (out / "learning_curves.png").stat().st_size > 5000
    # a finished run is not trained again; an evaluation cut short is done again
    run = out / "runs" / "hc_w_obs" / "seed_0"
    before = (run / "done.json").stat().st_mtime_ns
    (run / "eval" / "summary.json").unlink()  # as if killed after table5.json
    reproduce(out, seeds=1, quick=True, methods=["hc_w_obs"], workers=1)
    assert (run / "done.json").stat().st_mtime_ns == before and (run / "eval" / "summary.json").exists()
    # nor is it passed off as a run of another budget, before any work
    with pytest.raises(ConfigError, match="differs from this job's in train.steps;"):
        reproduce(out, seeds=1, budget=600, quick=True, methods=["ours_w_buffer", "hc_w_obs"], workers=1)
    assert (run / "done.json").stat().st_mtime_ns == before


def test_reproduce_fits_and_trains_the_nonlinear_method(tmp_path, demos, monkeypatch):
    """The seventh method: its model is fitted beside the coefficients, it trains and is reported
    with the paper's columns blank."""
    import yaml

    from expertnav.core.checkpoint import torch_load

    _tiny(monkeypatch)
    out = tmp_path / "cmp"
    (out / "demos").mkdir(parents=True)
    for f in demos.iterdir():
        (out / "demos" / f.name).write_bytes(f.read_bytes())
    assert not (out / "demos" / "nonlinear.yaml").exists()
    text = reproduce(out, seeds=1, quick=True, methods=["ours_nonlinear"], workers=1).read_text()
    model = yaml.safe_load((out / "demos" / "nonlinear.yaml").read_text())
    assert model["files"]["train"] + model["files"]["heldout"] == 4
    run = out / "runs" / "ours_nonlinear" / "seed_0"
    assert yaml.safe_load((run / "config.yaml").read_text())["reward"]["model"] == str(out / "demos" / "nonlinear.yaml")
    assert torch_load(run / "checkpoints" / "latest.pt")["method"]["nonlinear_model"].endswith("nonlinear.yaml")
    assert (run / "eval" / "summary.json").exists()
    t4 = text[text.index("## Table 4"):text.index("## Table 5")]
    row = next(line for line in t4.splitlines() if line.startswith("| Mean v_delta |"))
    assert "Ours non-linear w/ buffer" in t4 and "(paper" not in row
    assert "## Non-linear expert features" in text and "held-out" in text


def test_ensure_demos_completes_a_cut_collection_and_refuses_another_set(tmp_path, demos):
    from expertnav.experiments.reproduce import ensure_demos

    files = sorted(demos.glob("demo_*.json"))
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "collecting.yaml").write_text((demos / "collected.yaml").read_text())
    for f in files[:2]:  # a collection killed after two files
        (cut / f.name).write_bytes(f.read_bytes())
    ensure_demos(cut, n=4)
    assert [f.read_bytes() for f in sorted(cut.glob("demo_*.json"))] == [f.read_bytes() for f in files]
    assert (cut / "coefficients.yaml").read_text() == (demos / "coefficients.yaml").read_text()
    assert not (cut / "collecting.yaml").exists() and (cut / "collected.yaml").exists()
    with pytest.raises(ValueError, match="holds demonstrations collected with"):
        ensure_demos(cut, n=5)
    mine = tmp_path / "mine"  # the user's own demonstrations: no markers, used as they are
    mine.mkdir()
    (mine / files[0].name).write_bytes(files[0].read_bytes())
    ensure_demos(mine, n=4)
    assert [f.name for f in mine.glob("*.json")] == [files[0].name] and (mine / "coefficients.yaml").exists()


def test_ray_two_run_sweep_on_local_instance(tmp_path, demos, monkeypatch):
    pytest.importorskip("ray")
    _tiny(monkeypatch)
    monkeypatch.setenv("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
    out = tmp_path / "ray"
    (out / "demos").mkdir(parents=True)
    for f in demos.iterdir():
        (out / "demos" / f.name).write_bytes(f.read_bytes())
    reproduce(out, seeds=1, quick=True, backend="ray", methods=["hc_wo_obs", "r1"])
    for m in ("hc_wo_obs", "r1"):
        run = out / "runs" / m / "seed_0"
        assert (run / "done.json").exists() and (run / "eval" / "table4.json").exists()
        assert (run / "checkpoints" / "latest.pt").exists()
    assert "r1 (candidate)" in (out / "report.md").read_text()


def test_ray_task_gathers_results_from_a_node_without_the_folders(tmp_path, demos, monkeypatch):
    """On a node that cannot see DIR, the task unpacks the demos, trains in scratch space and
    returns the run folder, which the driver unpacks into DIR."""
    from expertnav.core.config import to_dict
    from expertnav.experiments.reproduce import _pack, _ray_task, _unpack

    _tiny(monkeypatch)
    cfg = method_config("ours_w_buffer", demos, 300, 0, 3, quick=True)
    remote_demos = tmp_path / "not_on_this_node" / "demos"
    cfg.reward.coefficients = str(remote_demos / "coefficients.yaml")
    cfg.buffer.demos = str(remote_demos)
    summary, data = _ray_task(to_dict(cfg), str(tmp_path / "not_on_this_node" / "run"), str(remote_demos),
                              _pack(demos))
    assert 300 <= summary["step"] < 316 and not remote_demos.exists()
    _unpack(data, tmp_path / "gathered")
    assert (tmp_path / "gathered" / "done.json").exists() and (tmp_path / "gathered" / "eval" / "table5.json").exists()
    assert not (tmp_path / "gathered" / "checkpoints" / "state.pt").exists()


def test_a_task_without_the_folders_reads_the_model_it_unpacked(tmp_path, demos, monkeypatch):
    """A Ray task on another node points reward.model at its own unpacked copy of the model."""
    import shutil

    import expertnav.experiments.reproduce as rp
    from expertnav.core.config import to_dict

    mine = tmp_path / "demos"
    shutil.copytree(demos, mine)
    rp.ensure_demos(mine, n=4, nonlinear=True)
    cfg = method_config("ours_nonlinear", tmp_path / "not_on_this_node" / "demos", 300, 0, 3, quick=True)
    seen = {}

    def fake_run_one(cfg_dict, run_dir, demos_dir, max_threads=None):
        seen["model"] = cfg_dict["reward"]["model"]
        seen["exists"] = Path(cfg_dict["reward"]["model"]).is_file()
        return {}

    monkeypatch.setattr(rp, "run_one", fake_run_one)
    rp._ray_task(to_dict(cfg), str(tmp_path / "not_on_this_node" / "run"), str(tmp_path / "not_on_this_node" / "demos"),
                 rp._pack(mine))
    assert seen["exists"] and seen["model"].endswith("demos/nonlinear.yaml") and "not_on_this_node" not in seen["model"]


def test_the_command_line_is_recorded_and_kept_when_the_job_is_continued(tmp_path, demos, monkeypatch):
    import expertnav.experiments.reproduce as rp
    from expertnav.cli import main

    _tiny(monkeypatch)
    trained = []
    monkeypatch.setattr(rp, "run_one", lambda cfg, run, *a, **k: trained.append(run))  # no training here
    monkeypatch.setattr(rp, "_baselines", lambda *a, **k: None)
    monkeypatch.setattr("expertnav.experiments.report.write_report", lambda out, *a: Path(out) / "report.md")
    out = tmp_path / "cmp"
    (out / "demos").mkdir(parents=True)
    for f in demos.iterdir():
        (out / "demos" / f.name).write_bytes(f.read_bytes())
    py = "expertnav reproduce --out " + str(out) + " --seeds 1 --workers 1 --quick  # methods=['hc_w_obs'] " \
         "(reproduce() from Python)"
    reproduce(out, seeds=1, quick=True, methods=["hc_w_obs"], workers=1)
    reproduce(out, seeds=1, quick=True, methods=["hc_w_obs"], workers=1)  # continued by the same call
    assert (out / "command.txt").read_text().splitlines() == [py] and len(trained) == 2
    # from the shell: the arguments as given, after the first line
    monkeypatch.setattr(rp, "needs_model", lambda names: False)  # every method: no non-linear fit here
    argv = ["reproduce", "--out", str(out), "--seeds", "1", "--quick", "--workers", "1", "--recipe", "default"]
    assert main(argv) == 0
    assert (out / "command.txt").read_text().splitlines() == \
        [py, f"expertnav reproduce --out {out} --seeds 1 --quick --workers 1 --recipe default"]
