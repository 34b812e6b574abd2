import dataclasses
import json

import numpy as np
import pytest
import torch

from expertnav.agents.networks import Actor
from expertnav.config import Config, to_dict
from expertnav.constants import PAPER_COEFFICIENTS, command_to_action
from expertnav.controllers import go_to_goal
from expertnav.demos.io import load_demo_dir
from expertnav.evaluate import (default_generalization_world, evaluate_policy, evaluate_run, expert_positions,
                                l2_to_path, pick_examples, rollout_demos, table4, table5)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from expertnav.demos.collect import collect

    root = tmp_path_factory.mktemp("eval")
    collect(expert="scripted", world="expert_hall", n=3, seed=0, out=root / "demos", progress=False, verbose=False)
    torch.manual_seed(0)
    actor = Actor(scale_inputs=True).eval()
    run = root / "run"
    (run / "checkpoints").mkdir(parents=True)
    cfg = to_dict(Config())  # trains in training_arena by default
    torch.save({"actor": actor.state_dict(), "config": cfg, "coefficients": None}, run / "checkpoints" / "latest.pt")
    return {"root": root, "demos_dir": root / "demos", "demos": load_demo_dir(root / "demos"), "run": run,
            "actor": actor}


def _actor_policy(actor):
    def fn(obs):
        with torch.no_grad():
            return actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)

    return fn


def _replay_policy(demos):
    """Open-loop replay of every demo's own commands (env i = demo i), then stop."""
    acts = [command_to_action(np.stack([d.arrays()["v"], d.arrays()["w"]], axis=1)) for d in demos]
    t = [0]

    def fn(obs):
        out = np.tile([-1.0, 0.0], (len(obs), 1))
        for i, a in enumerate(acts):
            if t[0] < len(a):
                out[i] = a[t[0]]
        t[0] += 1
        return out

    return fn


def test_table4_matches_direct_computation(setup):
    demos, actor = setup["demos"], setup["actor"]
    t4 = table4(_actor_policy(actor), demos)
    obs = np.concatenate([d.observations() for d in demos])
    with torch.no_grad():
        a = np.clip(actor(torch.as_tensor(obs)).numpy().astype(np.float64), -1, 1)
    v_p, w_p = (a[:, 0] + 1) / 2, a[:, 1]
    v_e = np.concatenate([d.arrays()["v"] for d in demos])
    w_e = np.concatenate([d.arrays()["w"] for d in demos])
    assert t4["samples"] == len(obs) == sum(len(d) for d in demos)
    assert t4["v_delta_mean"] == pytest.approx(np.mean(v_p - v_e), abs=1e-9)
    assert t4["v_delta_sd"] == pytest.approx(np.std(v_p - v_e), abs=1e-9)
    assert t4["w_delta_mean"] == pytest.approx(np.mean(np.abs(w_p) - np.abs(w_e)), abs=1e-9)
    assert t4["w_delta_sd"] == pytest.approx(np.std(np.abs(w_p) - np.abs(w_e)), abs=1e-9)
    assert t4["mae_v"] == pytest.approx(np.mean(np.abs(v_p - v_e)), abs=1e-9)
    assert t4["mae_w"] == pytest.approx(np.mean(np.abs(w_p - w_e)), abs=1e-9)


def test_expert_actions_give_zero_deltas(setup):
    demos = setup["demos"]
    vw = np.concatenate([np.stack([d.arrays()["v"], d.arrays()["w"]], axis=1) for d in demos])
    t4 = table4(lambda obs: command_to_action(vw), demos)
    assert abs(t4["v_delta_mean"]) < 1e-9 and t4["mae_v"] < 1e-9 and t4["mae_w"] < 1e-9

    t5, runs = table5(_replay_policy(demos), demos)
    p, e = t5["policy"], t5["expert"]
    assert p["success"] == 1.0 and p["collision"] == p["timeout"] == 0.0
    for ep, d in zip(t5["episodes"], demos):
        assert ep["step_delta"] == 0 and ep["steps"] == len(d)
        assert ep["l2"] == pytest.approx(0.0, abs=1e-6)  # the replay retraces the expert exactly
        assert ep["r_ep"] == pytest.approx(ep["expert_r_ep"], rel=1e-3, abs=1e-2)
    assert p["v_mean"] == pytest.approx(e["v_mean"], abs=1e-9)
    assert p["abs_w_mean"] == pytest.approx(e["abs_w_mean"], abs=1e-9)
    assert p["l2_total"] == pytest.approx(0.0, abs=1e-5)
    assert p["r_ep_mean"] == pytest.approx(e["r_ep_mean"], rel=1e-3)
    assert t5["coefficients"] == PAPER_COEFFICIENTS
    # every expert file reached the goal: r_ep includes r_g = 100
    assert e["r_ep_mean"] > 100.0 - 2.0 * max(len(d) for d in demos)


def test_l2():
    ref = np.stack([np.linspace(0, 5, 51), np.zeros(51)], axis=1)
    assert l2_to_path(ref, ref) == 0.0
    assert l2_to_path(ref + [0.0, 0.5], ref) == pytest.approx(0.5 * 51)
    assert l2_to_path(np.array([[0.0, 3.0], [5.0, -4.0]]), ref) == pytest.approx(7.0)


def test_l2_of_the_expert_itself_is_zero(setup):
    d = setup["demos"][0]
    xy = expert_positions(d)
    assert len(xy) == len(d) + 1  # + the pose the last command reached
    assert l2_to_path(xy, xy) == 0.0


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
    s2 = evaluate_run(run, setup["demos_dir"], episodes=4, policy=_actor_policy(setup["actor"]),
                      out_dir=setup["root"] / "again", scenarios=False, figures=False, verbose=False)
    assert s2["table4"] == s["table4"]
    assert s2["table5"]["policy"] == s["table5"]["policy"]
    assert s2["generalization"] == s["generalization"]


def test_layout_groups_and_unknown_worlds(setup):
    demos = setup["demos"]
    box = {"type": "box", "center": [19.0, 11.0], "size": [0.4, 0.4], "yaw": 0.0, "height": 0.5}
    moved = dataclasses.replace(demos[0], layout=[box])
    real = dataclasses.replace(demos[1], world="real")
    runs, skipped = rollout_demos(go_to_goal, [demos[0], moved, real, demos[2]])
    assert runs[2] is None and len(skipped) == 1 and "real" in skipped[0]["reason"]
    # a far-away box does not change the path (same seed, same start and goal)
    np.testing.assert_allclose(runs[0]["path"], runs[1]["path"])
    assert len(runs[1]["world"].obstacles) == len(runs[0]["world"].obstacles) + 1
    assert runs[3]["steps"] > 0


def test_pick_examples_includes_failures():
    eps = [{"end": "goal", "l2": float(i)} for i in range(12)] + [{"end": "collision", "l2": 1.0},
                                                                 {"end": "timeout", "l2": 2.0}]
    idx = pick_examples(eps, 9)
    assert len(idx) == 9 and len(set(idx)) == 9 and {12, 13} <= set(idx)
    assert pick_examples(eps[:2], 9) == [0, 1]


def test_default_generalization_world():
    assert default_generalization_world("training_arena") == "expert_hall"
    assert default_generalization_world(None) == "expert_hall"
    assert default_generalization_world("expert_hall") == "training_arena"
