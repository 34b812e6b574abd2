import numpy as np
import pytest
import torch

from expertnav.core.constants import PAPER_COEFFICIENTS, command_to_action
from expertnav.experiments.evaluate import table4, table5

from ._policies import actor_policy, replay_policy


def test_table4_matches_direct_computation(setup):
    demos, actor = setup["demos"], setup["actor"]
    t4 = table4(actor_policy(actor), demos)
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

    t5, runs = table5(replay_policy(demos), demos)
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
