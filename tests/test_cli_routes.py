"""`expertnav route`, `routes-eval`, `clean` and `evaluate --routes` on a tiny budget: what they write."""

import json

import pytest
import torch

from expertnav.cli import main

WORLD = """name: tiny
size: [6.0, 4.0]
boundary: {thickness: 0.2}
obstacles:
  - {type: circle, center: [3.0, 2.0], radius: 0.3}
spawn: {regions: [[0.5, 0.5, 5.5, 3.5]], clearance: 0.5}
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from expertnav.core.agents.networks import Actor
    from expertnav.core.checkpoint import save_policy_checkpoint
    from expertnav.method.config import Config

    root = tmp_path_factory.mktemp("routes_cli")
    (root / "tiny.yaml").write_text(WORLD)
    torch.manual_seed(0)
    ckpt = save_policy_checkpoint(root / "run" / "checkpoints" / "latest.pt", Actor(scale_inputs=True), Config())
    return {"root": root, "world": str(root / "tiny.yaml"), "run": str(root / "run"), "ckpt": str(ckpt)}


def test_route_prints_its_result_and_draws_it(setup, capsys):
    png = setup["root"] / "route.png"
    assert main(["route", "--controller", "pure-pursuit", "--world", setup["world"], "--start", "0.8,2.0,0",
                 "--goal", "5.2,2.0", "--out", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("goal after ") and "0 replans" in out and png.stat().st_size > 5000
    # a policy (an untrained one: it may end any way), from a run folder
    assert main(["route", "--run", setup["run"], "--world", setup["world"], "--start", "0.8,2.0,0",
                 "--goal", "5.2,2.0"]) == 0
    first = capsys.readouterr().out
    assert first.split()[0] in ("goal", "collision", "timeout")
    # an ONNX export of the same policy drives the same route
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from expertnav.deploy.export import export_onnx

    onnx = export_onnx(setup["run"], setup["root"] / "policy.onnx")
    capsys.readouterr()
    assert main(["route", "--run", str(onnx), "--world", setup["world"], "--start", "0.8,2.0,0",
                 "--goal", "5.2,2.0"]) == 0
    assert capsys.readouterr().out.split()[0] == first.split()[0]
    assert main(["route", "--world", setup["world"], "--start", "0.8,2.0,0", "--goal", "5.2,2.0"]) == 2
    assert "needs a policy (--run or --policy)" in capsys.readouterr().err
    assert main(["route", "--controller", "pure-pursuit", "--world", setup["world"], "--start", "0.8,2.0,0",
                 "--goal", "3.0,2.0"]) == 2  # the goal in the pillar: one line, no traceback
    assert "is in an obstacle" in capsys.readouterr().err


def test_clean_writes_coverage_json_and_its_map(setup, capsys):
    out = setup["root"] / "clean"
    assert main(["clean", "--controller", "pure-pursuit", "--world", setup["world"], "--out", str(out),
                 "--no-progress"]) == 0
    r = json.loads((out / "coverage.json").read_text())
    assert {"coverage", "collisions", "time_s", "path_length_m", "skipped_waypoints", "stopped"} <= set(r)
    assert 0.5 < r["coverage"] <= 1.0 and isinstance(r["collisions"], int) and r["time_s"] > 0
    assert r["controller"] == "pure pursuit" and r["width"] == 0.5 and r["waypoints"] > 0
    assert r["rules"]["edge_clearance_m"] == 0.4 and r["rules"]["overlap_m"] == 0.0  # pure pursuit's defaults
    assert (out / "coverage.png").stat().st_size > 5000
    assert "coverage" in capsys.readouterr().out
    # the policy of a checkpoint, a wider footprint
    out2 = setup["root"] / "clean_policy"
    assert main(["clean", "--run", setup["ckpt"], "--world", setup["world"], "--width", "0.8", "--out", str(out2),
                 "--overlap", "0.1", "--edge-clearance", "0.45", "--no-progress"]) == 0
    r2 = json.loads((out2 / "coverage.json").read_text())
    assert r2["controller"] == "policy+planner" and r2["width"] == 0.8 and r2["policy"] == setup["ckpt"]
    assert r2["rules"]["edge_clearance_m"] == 0.45 and r2["rules"]["overlap_m"] == 0.1
    assert (r2["rules"]["lookahead_m"], r2["rules"]["rotate_above_deg"]) == (0.4, 60.0)  # the policy's waypoint rule
    assert r["rules"]["rotate_above_deg"] is None  # pure pursuit's own turn is its spin_above
    assert r2["collisions"] == len(r2["collision_points"]) and 0.0 <= r2["coverage"] <= 1.0
    capsys.readouterr()
    assert main(["clean", "--controller", "pure-pursuit", "--world", setup["world"], "--out", str(out),
                 "--overlap", "0.5", "--no-progress"]) == 2  # not less than the width: one line
    assert "overlap: expected m in [0, width = 0.5)" in capsys.readouterr().err


def test_routes_eval_compares_the_three_controllers(setup):
    out = setup["root"] / "routes"
    assert main(["routes-eval", setup["run"], "--world", setup["world"], "--routes", "2", "--distance", "3,6",
                 "--out", str(out)]) == 0
    r = json.loads((out / "routes.json").read_text())
    assert r["world"] == "tiny" and r["routes"] == 2 and (out / "routes.png").is_file() and r["distance"] == [3, 6]
    assert set(r["controllers"]) == {"policy+planner", "bare policy", "pure pursuit"}
    for c in r["controllers"].values():
        assert c["success"] + c["collision"] + c["timeout"] == pytest.approx(1.0) and len(c["per_route"]) == 2
        assert {"end", "time_s", "driven_length", "planned_length", "replans"} <= set(c["per_route"][0])


def test_evaluate_with_routes_puts_them_in_the_eval_folder(setup, tmp_path):
    from expertnav.method.demos.collect import collect

    collect(expert="scripted", world="expert_hall", n=2, seed=0, out=tmp_path / "demos", progress=False,
            verbose=False)
    assert main(["evaluate", setup["run"], "--demos", str(tmp_path / "demos"), "--episodes", "2",
                 "--routes", "2"]) == 0
    ev = setup["root"] / "run" / "eval"
    s = json.loads((ev / "summary.json").read_text())
    assert s["routes"]["world"] == "expert_hall" and s["routes"]["routes"] == 2
    assert set(s["routes"]) >= {"policy+planner", "bare policy", "pure pursuit"}
    assert (ev / "routes.json").is_file() and (ev / "routes.png").is_file()
