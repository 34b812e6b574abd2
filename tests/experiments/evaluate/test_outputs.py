"""What an evaluation leaves in its folder: one whole evaluation or none, and what it says it skipped."""

import dataclasses
import json
import shutil

import pytest

from expertnav.core.constants import PAPER_COEFFICIENTS
from expertnav.core.controllers import go_to_goal
from expertnav.method.demos.io import write_demo
from expertnav.experiments.evaluate import evaluate_policy, evaluate_run, format_summary
from expertnav.experiments.reproduce import evaluated

from ._policies import actor_policy

QUICK = dict(episodes=2, scenarios=False, figures=False, verbose=False)


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _die(*a, **k):
    raise RuntimeError("killed midway")


def test_a_run_that_dies_midway_keeps_the_previous_evaluation(setup, tmp_path, monkeypatch):
    out = tmp_path / "eval"
    evaluate_policy(go_to_goal, setup["demos_dir"], out, **QUICK)
    before = _snapshot(out)
    assert "table4.json" in before and "summary.json" in before
    import expertnav.experiments.evaluate.run as run_mod

    monkeypatch.setattr(run_mod, "generalization", _die)  # after Tables 4-5 are computed
    with pytest.raises(RuntimeError, match="killed midway"):
        evaluate_policy(actor_policy(setup["actor"]), setup["demos_dir"], out, **QUICK)
    assert _snapshot(out) == before  # not the new table4.json beside the old summary.json
    assert [p.name for p in tmp_path.iterdir()] == ["eval"]  # no temp folder left


def test_a_first_evaluation_that_dies_leaves_none(setup, tmp_path, monkeypatch):
    run = tmp_path / "run"
    shutil.copytree(setup["run"] / "checkpoints", run / "checkpoints")
    import expertnav.experiments.evaluate.run as run_mod

    with monkeypatch.context() as m:
        m.setattr(run_mod, "generalization", _die)
        with pytest.raises(RuntimeError):
            evaluate_run(run, setup["demos_dir"], **QUICK)
    assert sorted(p.name for p in run.iterdir()) == ["checkpoints"] and not evaluated(run)
    s = evaluate_run(run, setup["demos_dir"], **QUICK)
    assert evaluated(run)  # reproduce's mark of a whole evaluation
    assert all((run / "eval" / f).is_file() for f in ("table4.json", "table5.json", "trajectories.npz"))
    assert s["out_dir"] == str(run / "eval") and all(str(run / "eval") in f for f in s["files"].values())
    assert json.loads((run / "eval" / "summary.json").read_text())["checkpoint"] == s["checkpoint"]


def test_temp_folders_of_killed_runs_are_removed(setup, tmp_path):
    stale = tmp_path / "eval.tmp-k1ll3d"  # what a run killed before its swap leaves
    stale.mkdir()
    (stale / "table4.json").write_text("{}")
    evaluate_policy(go_to_goal, setup["demos_dir"], tmp_path / "eval", **QUICK)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval"]


def test_a_folder_with_other_files_is_refused(setup, tmp_path):
    """An evaluation replaces its whole folder: never one that holds a run or notes."""
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="notes.txt"):
        evaluate_policy(go_to_goal, setup["demos_dir"], tmp_path, **QUICK)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def _typo(demo):
    return dataclasses.replace(demo, world="expert_hal")


def test_table5_expert_row_counts_only_the_files_rolled_out(setup, tmp_path):
    demos = setup["demos"]
    d = tmp_path / "demos"
    for i, demo in enumerate(demos):
        write_demo(demo, d / f"demo_{i:04d}.json")
    write_demo(_typo(demos[0]), d / "demo_0003.json")
    s = evaluate_policy(go_to_goal, d, tmp_path / "eval", **QUICK)
    p, e = s["table5"]["policy"], s["table5"]["expert"]
    assert p["episodes"] == e["episodes"] == len(demos)
    assert e["steps_mean"] == pytest.approx(sum(len(x) for x in demos) / len(demos))
    assert s["table4"]["files"] == len(demos) + 1  # Table 4 needs no world: every file
    text = format_summary(s)
    assert "skipped 1 file (first reason: demo_0003.json: world 'expert_hal': no world named" in text


def test_no_file_left_for_table5_is_an_error_before_any_file(setup, tmp_path, capsys):
    from expertnav.cli import main

    d = tmp_path / "typo_demos"
    for i, demo in enumerate(setup["demos"]):
        write_demo(_typo(demo), d / f"demo_{i:04d}.json")
    with pytest.raises(ValueError, match="no demo file can be replayed for Table 5: skipped 3 files"):
        evaluate_policy(go_to_goal, d, tmp_path / "eval", **QUICK)
    assert not (tmp_path / "eval").exists()
    run = tmp_path / "run"
    shutil.copytree(setup["run"] / "checkpoints", run / "checkpoints")
    assert main(["evaluate", str(run), "--demos", str(d), "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error: no demo file can be replayed") and err.count("\n") == 1
    assert sorted(p.name for p in run.iterdir()) == ["checkpoints"]


def test_cli_coefficients_file_is_used_and_named(setup, tmp_path, capsys):
    from expertnav.cli import main
    from expertnav.method.features import fit_dir, load_coefficients, write_coefficients

    coeff = write_coefficients(fit_dir(setup["demos_dir"]), tmp_path / "c.yaml")
    run = tmp_path / "run"
    shutil.copytree(setup["run"] / "checkpoints", run / "checkpoints")
    argv = ["evaluate", str(run), "--demos", str(setup["demos_dir"]), "--episodes", "2"]
    assert main(argv + ["--coefficients", str(coeff)]) == 0
    t5 = json.loads((run / "eval" / "table5.json").read_text())
    assert t5["coefficients"] == load_coefficients(coeff) != PAPER_COEFFICIENTS
    assert t5["coefficients_source"] == f"file {coeff}"
    assert f"r_ep coefficients: file {coeff}" in capsys.readouterr().out
    # a file that is not there: one line, and the evaluation already there stays
    before = _snapshot(run / "eval")
    assert main(argv + ["--coefficients", str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err
    assert "nope.yaml does not exist" in err and err.count("\n") == 1 and _snapshot(run / "eval") == before


def test_summary_shows_successes_only_rows(setup, tmp_path):
    s = evaluate_policy(go_to_goal, setup["demos_dir"], tmp_path / "eval", **QUICK)
    p = s["table5"]["policy"]
    eps = json.loads((tmp_path / "eval" / "table5.json").read_text())["episodes"]
    ok = [ep for ep in eps if ep["end"] == "goal"]
    assert ok and p["l2_success_mean"] == pytest.approx(sum(ep["l2"] for ep in ok) / len(ok))
    lines = format_summary(s).splitlines()
    step_i = next(i for i, line in enumerate(lines) if line.strip().startswith("step_delta"))
    l2_i = next(i for i, line in enumerate(lines) if line.strip().startswith("L2 (m)"))
    assert "successes only" in lines[step_i + 1] and f"{p['step_delta_success_mean']:.2f}" in lines[step_i + 1]
    assert "successes only" in lines[l2_i + 1] and f"{p['l2_success_mean']:.2f}" in lines[l2_i + 1]


def test_summary_says_which_mae_of_w(setup, tmp_path):
    s = evaluate_policy(go_to_goal, setup["demos_dir"], tmp_path / "eval", **QUICK)
    t4 = s["table4"]
    t4_line = next(line for line in format_summary(s).splitlines() if line.startswith("Table 4"))
    assert f"MAE signed w {t4['mae_w']:.2f}" in t4_line and f"MAE |w| {t4['mae_abs_w']:.2f}" in t4_line
