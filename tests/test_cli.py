"""Smoke tests of the entry points with tiny budgets: each asserts on what the command wrote."""

import json

import pytest
import yaml

from expertnav.cli import main


def test_worlds_and_drive(tmp_path, capsys):
    assert main(["worlds", "list"]) == 0
    assert "training_arena" in capsys.readouterr().out
    png = tmp_path / "d.png"
    assert main(["drive", "--steps", "20", "--out", str(png)]) == 0
    assert png.stat().st_size > 2000


def test_worlds_export_map_and_show_it(tmp_path, capsys):
    assert main(["worlds", "export-map", "scenarios/corner_left", "--out", str(tmp_path), "--resolution", "0.1"]) == 0
    y = capsys.readouterr().out.strip()
    assert y.endswith(".yaml") and yaml.safe_load(open(y))["resolution"] == 0.1
    png = tmp_path / "map.png"
    assert main(["worlds", "show", y, "--out", str(png)]) == 0
    assert png.stat().st_size > 2000
    with pytest.raises(SystemExit) as e:
        main(["worlds", "export-map", "training_arena", "--out", str(tmp_path), "--resolution", "0"])
    assert e.value.code == 2 and "expected a positive number" in capsys.readouterr().err


def test_worlds_generate_writes_a_floor_that_loads_back(tmp_path, capsys):
    from expertnav.core.worlds import generate_building, load_world

    y = tmp_path / "floor.yaml"
    assert main(["worlds", "generate", "--seed", "4", "--size", "14,10", "--out", str(y)]) == 0
    assert capsys.readouterr().out.strip() == str(y)
    world = load_world(y)
    assert world.obstacles == generate_building(4, size=(14.0, 10.0)).obstacles and world.building is not None
    png = tmp_path / "floor.png"
    assert main(["worlds", "show", str(y), "--out", str(png)]) == 0
    assert png.stat().st_size > 2000
    assert main(["worlds", "generate", "--seed", "4", "--size", "1", "--out", str(y)]) == 2
    assert "size: expected both sides in [min_room, 200] m" in capsys.readouterr().err


def test_collect_fit_stats(tmp_path, capsys):
    d = tmp_path / "demos"
    assert main(["demos", "collect", "--n", "3", "--seed", "2", "--out", str(d)]) == 0
    assert len(list(d.glob("*.json"))) == 3
    assert main(["fit", str(d), "--out", str(d / "c.yaml")]) == 0
    c = yaml.safe_load((d / "c.yaml").read_text())
    assert set(c["ratio_mean"]) == {"o_v", "o_w", "phi_v", "phi_w"} and c["files"] == 3
    assert main(["demos", "stats", str(d)]) == 0
    assert (d / "trajectories.png").exists()


def test_bad_input_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: {steps: -5}\n")
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and "bad.yaml" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv", [["drive", "--steps", "-5"], ["reproduce", "--out", "X", "--seeds", "0"],
                                  ["reproduce", "--out", "X", "--budget", "-5"],
                                  ["reproduce", "--out", "X", "--workers", "0"],
                                  ["evaluate", "R", "--demos", "D", "--episodes", "0"],
                                  ["train", "--out", "R", "--steps", "0"],
                                  ["bench", "learn", "--out", "X", "--seeds", "0"],
                                  ["bench", "learn", "--out", "X", "--eval-every", "0"]])
def test_counts_must_be_positive(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and "expected a positive integer" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_bench_learn_refuses_a_budget_of_no_minutes(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["bench", "learn", "--out", str(tmp_path / "b"), "--minutes", "0"])
    assert e.value.code == 2 and "expected a positive number" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_reproduce_takes_only_a_known_recipe(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["reproduce", "--out", str(tmp_path / "c"), "--recipe", "nope"])
    assert e.value.code == 2 and "--recipe" in capsys.readouterr().err and not (tmp_path / "c").exists()


def test_main_job_quick(tmp_path, monkeypatch):
    import expertnav.experiments.pipeline as pl

    real = pl.load_config

    def tiny(path, overrides):  # the quick job, smaller still
        overrides["train"].update(steps=600, warmup_steps=200, eval_every=300, eval_episodes=4,
                                  log_every=200, checkpoint_every=300)
        return real(path, overrides)

    monkeypatch.setattr(pl, "load_config", tiny)
    report = pl.main_job(out=tmp_path / "main", quick=True)
    text = report.read_text()
    assert "Does it reach the goal?" in text and "go-to-goal" in text
    assert (tmp_path / "main" / "learning_curves.png").stat().st_size > 5000
    run = tmp_path / "main" / "ours_w_buffer"
    assert json.loads((run / "done.json").read_text())["step"] >= 600
    assert (run / "eval" / "table4.json").exists() and (run / "eval" / "fig5_scenarios.png").exists()
    # the report ends with long routes and the cleaning of expert_hall, beside pure pursuit
    assert "## Long routes (expert_hall, building_1000001001, site_map) and cleaning (expert_hall)" in text
    assert "pure pursuit" in text
    for folder in ("routes", "routes_building", "routes_site_map"):  # a bundled world, a generated floor, a map
        routes = json.loads((tmp_path / "main" / folder / "routes.json").read_text())
        assert routes["routes"] == 6 and set(routes["controllers"]) == {"policy+planner", "bare policy", "pure pursuit"}
        assert f"]({folder}/routes.png)" in text
    for key in ("clean", "clean_pure_pursuit"):
        c = json.loads((tmp_path / "main" / key / "coverage.json").read_text())
        assert 0.0 < c["coverage"] <= 1.0 and c["time_s"] <= 150.0 and (tmp_path / "main" / key / "coverage.png").exists()
    with pytest.raises(ValueError, match="collected with .* use another --out"):  # not seed 0's work as seed 1's
        pl.main_job(out=tmp_path / "main", quick=True, seed=1)


def test_bench_ceiling_prints_one_json_object(capsys):
    assert main(["bench", "ceiling", "--json", "--updates", "2", "--no-sb3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["updates"] == 2 and out["products_per_update"]["big"] == 11
    assert out["ms_per_update"]["ours"] > 0 and out["max_ratio_to_sb3"] is None


@pytest.mark.parametrize("bench", ["train", "ceiling"])
@pytest.mark.parametrize("updates", ["0", "-4", "many"])
def test_bench_refuses_non_positive_updates(bench, updates, capsys):
    with pytest.raises(SystemExit) as e:  # argparse's error, before any timing (was ZeroDivisionError)
        main(["bench", bench, "--updates", updates, "--no-sb3", "--json"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --updates: expected a positive integer, got '{updates}'" in err and "Traceback" not in err


def _fresh(code: str, tmp_path):
    """Run ``code`` in a fresh interpreter with this checkout on the path."""
    import subprocess
    import sys
    from pathlib import Path

    repo = str(Path(__file__).resolve().parents[1])
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                          env={"PYTHONPATH": repo, "PATH": "/usr/bin:/bin"})


def test_help_imports_no_training_stack(tmp_path):
    """`expertnav --help` (and the CLI module) load neither torch nor the simulator: the CLI works
    on a robot that has only the runtime installed."""
    out = _fresh("import sys\nfrom expertnav.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
                 "heavy = ('torch', 'numba', 'scipy', 'gymnasium', 'matplotlib', 'yaml', 'expertnav.core.sim', "
                 "'expertnav.core.env')\n"
                 "print('LOADED', [m for m in sys.modules if any(m == h or m.startswith(h + '.') for h in heavy)])",
                 tmp_path)
    assert out.returncode == 0, out.stderr
    assert "usage: expertnav" in out.stdout and "LOADED []" in out.stdout


@pytest.mark.parametrize("argv, module, extra", [(["train", "--out", "r"], "torch", "train"),
                                                 (["export", "r", "--onnx", "p.onnx"], "torch", "train"),
                                                 (["fit", "d"], "yaml", "train"),
                                                 (["worlds", "list"], "yaml", "train"),
                                                 (["worlds", "export-map", "training_arena", "--out", "d"], "skimage",
                                                  "train")])
def test_missing_extra_is_one_line_naming_it(argv, module, extra, tmp_path):
    """A command whose packages are not installed (blocked here) says which extra to install."""
    out = _fresh(f"import sys\nsys.modules[{module!r}] = None\nfrom expertnav.cli import main\n"
                 f"sys.exit(main({argv!r}))", tmp_path)
    assert out.returncode == 2, out.stderr
    want = f"expertnav: error: `expertnav {' '.join(argv[:2] if argv[0] == 'worlds' else argv[:1])}` needs {module}"
    assert out.stderr.startswith(want), out.stderr
    assert f"pip install 'expertnav[{extra}]'" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr
