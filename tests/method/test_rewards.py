import numpy as np
import pytest

from expertnav.core.constants import PAPER_COEFFICIENTS
from expertnav.method.rewards import CANDIDATES, REGISTRY, make_reward


def _batch(n, rng):
    obs = np.zeros((n, 24), dtype=np.float32)
    obs[:, :20] = rng.uniform(0.0, 10.0, (n, 20))
    obs[:, 20] = rng.uniform(0.0, 8.0, n)
    obs[:, 21] = rng.uniform(-np.pi, np.pi, n)
    nxt = obs.copy()
    nxt[:, 20] = np.maximum(0.0, obs[:, 20] - rng.uniform(-0.1, 0.1, n))
    vw = np.stack([rng.uniform(0, 1, n), rng.uniform(-1, 1, n)], 1)
    return obs, vw, nxt


def test_registry_has_all_methods():
    assert {"expert", "expert_nonlinear", "hc", "hc_obs", "r1", "r2"} <= set(REGISTRY) and set(CANDIDATES) <= set(REGISTRY)
    with pytest.raises(ValueError, match="unknown reward"):
        make_reward("nope")


def test_expert_reward_in_range_and_extremes():
    rng = np.random.default_rng(0)
    r = make_reward("expert", PAPER_COEFFICIENTS)
    obs, vw, nxt = _batch(20000, rng)
    no = np.zeros(len(obs), bool)
    x = r(obs, vw, nxt, no, no)
    assert x.min() >= -1.0 and x.max() <= 1.0
    assert x.max() > 0.5 and x.min() < -0.2  # the range is used, not collapsed
    # the expert-predicted action itself earns the maximum where the four predictions agree
    o = np.zeros((1, 24), np.float32)
    o[0, :20] = 10.0
    o[0, 20] = 5.0
    best = r(o, np.array([[1.0, 0.0]]), o, np.zeros(1, bool), np.zeros(1, bool))
    # at l_min = 10: predicted v = 1, |w| = o_w / 10; theta = 0: v = 1, w = 0
    assert best[0] == pytest.approx(1.0 - 2.0 * (0.04445) / 5.0)


def test_terminal_rewards_eq18():
    rng = np.random.default_rng(1)
    obs, vw, nxt = _batch(6, rng)
    goal = np.array([1, 0, 0, 1, 0, 0], bool)
    coll = np.array([0, 1, 0, 1, 1, 0], bool)
    from expertnav.method.nonlinear import NonlinearExpert

    model = NonlinearExpert([0.0, 0.0], [1.0, 1.0], [np.zeros((2, 2))], [[0.5, 0.1]])
    for name in REGISTRY:
        x = make_reward(name, model=model)(obs, vw, nxt, goal, coll)
        assert x[0] == 100.0 and x[3] == 100.0  # goal wins over collision
        assert x[1] == -100.0 and x[4] == -100.0
        assert abs(x[2]) < 100.0 and abs(x[5]) < 100.0


def test_shift_moves_only_the_immediate_reward():
    rng = np.random.default_rng(2)
    obs, vw, nxt = _batch(5000, rng)
    goal = np.zeros(len(obs), bool)
    coll = np.zeros(len(obs), bool)
    goal[:3], coll[3:6] = True, True
    base = make_reward("expert", PAPER_COEFFICIENTS)(obs, vw, nxt, goal, coll)
    shifted = make_reward("expert", PAPER_COEFFICIENTS, shift=-1.0)(obs, vw, nxt, goal, coll)
    np.testing.assert_array_equal(shifted[:6], base[:6])  # eq 18's r_g and r_c stay as they are
    np.testing.assert_allclose(shifted[6:], base[6:] - 1.0)
    assert shifted[6:].max() <= 0.0  # never positive: no state pays for being in it
    # standing still near a wall, where the expert drives on, now costs about a step of -1
    o = np.zeros((1, 24), np.float32)
    o[0, :20], o[0, 20], o[0, 21] = 0.7, 2.5, 0.3
    stand = make_reward("expert", PAPER_COEFFICIENTS, shift=-1.0)(o, np.zeros((1, 2)), o, goal[6:7], coll[6:7])
    assert -1.4 < stand[0] < -0.8


def test_shift_comes_from_the_config():
    from expertnav.method.config import RewardConfig
    from expertnav.method.rewards import reward_from_config

    rng = np.random.default_rng(3)
    obs, vw, nxt = _batch(50, rng)
    no = np.zeros(len(obs), bool)
    a = reward_from_config(RewardConfig(name="hc"))(obs, vw, nxt, no, no)
    b = reward_from_config(RewardConfig(name="hc", shift=-0.5))(obs, vw, nxt, no, no)
    np.testing.assert_allclose(b, a - 0.5)


def test_baselines_formulas():
    obs = np.zeros((3, 24), np.float32)
    obs[:, :20] = np.array([[0.5], [2.0], [0.9]])
    obs[:, 20] = [3.0, 2.0, 1.0]
    obs[:, 21] = [0.0, np.pi, -np.pi / 4]
    nxt = obs.copy()
    nxt[:, 20] = [2.9, 2.1, 1.0]
    vw = np.array([[0.5, 0.2], [1.0, -1.0], [0.0, 0.0]])
    no = np.zeros(3, bool)
    np.testing.assert_allclose(make_reward("hc")(obs, vw, nxt, no, no), [0.3, 0.0, 0.0])
    np.testing.assert_allclose(make_reward("hc_obs")(obs, vw, nxt, no, no), [0.3 - 0.5, 0.0, -0.1], atol=1e-6)
    np.testing.assert_allclose(make_reward("r1")(obs, vw, nxt, no, no), [1.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(make_reward("r2")(obs, vw, nxt, no, no), [3.0, -3.0, 0.0], atol=1e-4)


def test_expert_actions_beat_random_and_constant(tmp_path):
    """On scripted expert demonstrations, the expert's own actions earn a higher mean expert
    reward than random actions and than a constant action."""
    from expertnav.method.demos.collect import collect
    from expertnav.method.demos.io import load_demo_dir
    from expertnav.method.features import fit_coefficients

    collect(expert="scripted", world="expert_hall", n=12, seed=3, out=tmp_path)
    demos = load_demo_dir(tmp_path)
    coeffs = fit_coefficients(demos)["ratio_mean"]
    r = make_reward("expert", coeffs)
    obs = np.concatenate([d.observations() for d in demos])
    a = [d.arrays() for d in demos]
    vw = np.stack([np.concatenate([x["v"] for x in a]), np.concatenate([x["w"] for x in a])], 1)
    no = np.zeros(len(obs), bool)
    rng = np.random.default_rng(0)
    expert = r(obs, vw, obs, no, no).mean()
    rand = r(obs, np.stack([rng.uniform(0, 1, len(obs)), rng.uniform(-1, 1, len(obs))], 1), obs, no, no).mean()
    const = max(r(obs, np.tile(c, (len(obs), 1)), obs, no, no).mean()
                for c in ([0.5, 0.0], [1.0, 0.0], [0.0, 0.0], [0.5, 0.5]))
    assert expert > rand + 0.1
    assert expert > const
