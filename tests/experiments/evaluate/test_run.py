import json
import shutil

import numpy as np
import pytest

from expertnav.core.controllers import go_to_goal
from expertnav.experiments.evaluate import evaluate_policy, evaluate_run
from expertnav.core.worlds import WorldError

from ._policies import actor_policy


def test_go_to_goal_is_sane(setup, tmp_path):
    demos = setup["demos"]
    s = evaluate_policy(go_to_goal, setup["demos_dir"], tmp_path, episodes=4, scenarios=False, figures=False,
                        verbose=False)
    t4, p, e = s["table4"], s["table5"]["policy"], s["table5"]["expert"]
    assert t4["samples"] == sum(len(d) for d in demos)
    assert t4["mae_v"] < 0.5 and t4["mae_w"] < 1.0
    assert p["episodes"] == 3 and p["success"] + p["collision"] + p["timeout"] == pytest.approx(1.0)
    assert 0.0 <= p["v_mean"] <= 1.0 and 0.0 <= p["abs_w_mean"] <= 1.0
    # short open-room pairs in expert_hall: the go-to-goal driver reaches most goals near the expert's path
    ok = [ep for ep in json.loads((tmp_path / "table5.json").read_text())["episodes"] if ep["end"] == "goal"]
    assert ok and all(ep["l2_per_step"] < 1.5 for ep in ok)
    assert e["steps_mean"] == pytest.approx(np.mean([len(d) for d in demos]))
    g = s["generalization"]
    assert g["world"] == "expert_hall" and g["episodes"] == 4
    assert g["success"] + g["collision"] + g["timeout"] == pytest.approx(1.0)


def test_evaluate_run_writes_everything(setup):
    run = setup["run"]
    s = evaluate_run(run, setup["demos_dir"], episodes=4)
    ev = run / "eval"
    for f in ("table4.json", "table5.json", "generalization.json", "scenarios.json", "summary.json",
              "trajectories.npz"):
        assert (ev / f).is_file(), f
    t5 = json.loads((ev / "table5.json").read_text())
    p = t5["policy"]
    assert p["success"] + p["collision"] + p["timeout"] == pytest.approx(1.0)
    assert len(t5["episodes"]) == 3 and t5["coefficients_source"] == "paper Table 3"
    assert s["generalization"]["world"] == "expert_hall"  # the run trained in training_arena
    assert s["table4"]["samples"] == json.loads((ev / "table4.json").read_text())["samples"]
    assert len(s["scenarios"]) >= 1 and all(sc["world"].startswith("scenarios/") for sc in s["scenarios"])
    import matplotlib.image as mpimg

    for png in ("fig4_trajectories.png", "fig5_scenarios.png"):
        path = ev / png
        assert path.is_file() and path.stat().st_size > 20_000, png
        img = mpimg.imread(path)
        assert img.shape[0] > 200 and img.shape[1] > 200 and img[..., :3].std() > 0.02, png
    # the same actor passed as a policy gives the same numbers
    s2 = evaluate_run(run, setup["demos_dir"], episodes=4, policy=actor_policy(setup["actor"]),
                      out_dir=setup["root"] / "again", scenarios=False, figures=False, verbose=False)
    assert s2["table4"] == s["table4"]
    assert s2["table5"]["policy"] == s["table5"]["policy"]
    assert s2["generalization"] == s["generalization"]


@pytest.mark.parametrize("world, episodes, error, match", [
    ("atlantis", 2, WorldError, r"no world named 'atlantis'.*expert_hall"),
    (None, 0, ValueError, "episodes .* >= 1, got 0"),
    (None, -3, ValueError, "episodes .* >= 1, got -3"),
    (None, 2.5, ValueError, "episodes .* >= 1, got 2.5"),
])
def test_bad_generalization_settings_fail_before_any_file(setup, tmp_path, world, episodes, error, match):
    """A world that does not load or fewer than 1 pair: refused at once, not after Tables 4-5 are written."""
    out = tmp_path / "eval"
    with pytest.raises(error, match=match):
        evaluate_policy(go_to_goal, setup["demos_dir"], out, world=world, episodes=episodes, figures=False,
                        verbose=False)
    assert not out.exists()


def test_evaluate_cli_bad_world_writes_nothing(setup, tmp_path, capsys):
    from expertnav.cli import main

    run = tmp_path / "run"
    shutil.copytree(setup["run"] / "checkpoints", run / "checkpoints")
    argv = ["evaluate", str(run), "--demos", str(setup["demos_dir"]), "--episodes", "2"]
    assert main(argv + ["--world", "atlantis"]) == 2
    err = capsys.readouterr().err
    assert "no world named 'atlantis'" in err and "training_arena" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as e:  # argparse refuses it
        main(argv[:-1] + ["-3"])
    assert e.value.code == 2 and "got '-3'" in capsys.readouterr().err
    assert not (run / "eval").exists()


@pytest.mark.parametrize("suite", ["buildings", "buildings_planned"])
def test_evaluate_cli_suite_buildings(setup, tmp_path, capsys, suite):
    """`evaluate RUN --suite buildings` adds the held-out floors, by category, to the eval folder and
    summary; `--suite buildings_planned` the same tasks under the global plan, in files of its name."""
    from expertnav.cli import main

    run = tmp_path / "run"
    shutil.copytree(setup["run"] / "checkpoints", run / "checkpoints")
    argv = ["evaluate", str(run), "--demos", str(setup["demos_dir"]), "--episodes", "2",
            "--suite", suite, "--suite-size", "2"]
    assert main(argv) == 0
    assert f"{suite} suite (2 held-out floors" in capsys.readouterr().out
    s = json.loads((run / "eval" / "summary.json").read_text())
    b = s[suite]
    assert b["episodes"] == 2 and sum(c["episodes"] for c in b["by_category"].values()) == 2
    assert (run / "eval" / f"{suite}.png").is_file()
    assert len(json.loads((run / "eval" / f"{suite}.json").read_text())["episodes_detail"]) == 2
