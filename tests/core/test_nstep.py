"""n-step transitions: the online accumulator against a direct sum, n = 1 is the one-step data,
episode ends (terminal vs truncated), and the offline builder used for the expert buffer E."""

import numpy as np
import pytest

from expertnav.core.nstep import NStepAccumulator, nstep_episodes

GAMMA = 0.9


def _run(num_envs, n, steps, seed=0):
    """Drive an accumulator with random rewards and episode ends; returns (emitted rows, per-env logs)."""
    rng = np.random.default_rng(seed)
    acc = NStepAccumulator(num_envs, n, GAMMA, obs_dim=1, act_dim=1)
    logs = {e: [] for e in range(num_envs)}
    rows = []
    for t in range(steps):
        obs = (t * 100 + np.arange(num_envs, dtype=np.float32))[:, None]  # unique id per (t, env)
        r = rng.normal(size=num_envs)
        term = rng.random(num_envs) < 0.1
        trunc = (rng.random(num_envs) < 0.05) & ~term
        for e in range(num_envs):
            logs[e].append((float(obs[e, 0]), r[e], bool(term[e]), bool(trunc[e])))
        out = acc.push(obs, -obs, r, obs + 0.5, term, trunc)
        rows += [{k: v[i] for k, v in out.items()} for i in range(len(out["obs"]))]
    return rows, logs


def _expected(log, i, n):
    """Direct definition for the step i of one env's log: R, id of the next state, done, m."""
    ret, m = 0.0, 0
    for k in range(n):
        _, r, term, trunc = log[i + k]
        ret += GAMMA ** k * r
        m += 1
        if term or trunc:
            return ret, log[i + k][0] + 0.5, float(term), m
        if i + k + 1 == len(log) and k + 1 < n:
            return None  # still open at the end of the log
    return ret, log[i + n - 1][0] + 0.5, 0.0, n


@pytest.mark.parametrize("n", [1, 3, 7])
def test_accumulator_matches_direct_sums(n):
    rows, logs = _run(num_envs=4, n=n, steps=80)
    by_id = {float(r["obs"][0]): r for r in rows}
    assert len(by_id) == len(rows)  # every step leaves at most once
    checked = 0
    for e, log in logs.items():
        for i in range(len(log)):
            exp = _expected(log, i, n)
            row = by_id.get(log[i][0])
            if exp is None:
                assert row is None
                continue
            assert row is not None, (e, i)
            assert row["act"][0] == -row["obs"][0]
            assert row["rew"] == pytest.approx(exp[0], abs=1e-5)
            assert (row["next_obs"][0], row["done"], row["horizon"]) == (exp[1], exp[2], exp[3])
            checked += 1
    assert checked > 250
    assert {float(r["horizon"]) for r in rows} <= set(range(1, n + 1))


def test_one_step_is_the_plain_transition_in_env_order():
    acc = NStepAccumulator(3, 1, 0.99)
    obs = np.arange(72, dtype=np.float32).reshape(3, 24)
    act = np.ones((3, 2), np.float32)
    out = acc.push(obs, act, np.array([1.0, 2.0, 3.0]), obs + 1, np.array([False, True, False]),
                   np.array([False, False, True]))
    assert np.array_equal(out["obs"], obs) and np.array_equal(out["next_obs"], obs + 1)
    assert out["rew"].tolist() == [1.0, 2.0, 3.0] and out["done"].tolist() == [0.0, 1.0, 0.0]
    assert out["horizon"].tolist() == [1.0, 1.0, 1.0]
    assert all(v.dtype == np.float32 for v in out.values())


def test_state_dict_round_trip_continues_identically():
    a = NStepAccumulator(2, 4, GAMMA, obs_dim=1, act_dim=1)
    rng = np.random.default_rng(3)
    steps = [(rng.normal(size=(2, 1)).astype(np.float32), rng.normal(size=2), rng.random(2) < 0.2) for _ in range(9)]
    for o, r, d in steps[:5]:
        a.push(o, o, r, o, d, np.zeros(2, bool))
    b = NStepAccumulator(2, 4, GAMMA, obs_dim=1, act_dim=1)
    b.load_state_dict(a.state_dict())
    for o, r, d in steps[5:]:
        x, y = (acc.push(o, o, r, o, d, np.zeros(2, bool)) for acc in (a, b))
        assert all(np.array_equal(x[k], y[k]) for k in x)


def test_offline_episodes_match_online():
    n = 4
    rows, logs = _run(num_envs=1, n=n, steps=60, seed=5)
    log = logs[0]
    last_end = max(i for i, x in enumerate(log) if x[2] or x[3])
    log = log[: last_end + 1]  # whole episodes only
    t = {"obs": np.array([[x[0]] for x in log], np.float32), "act": np.zeros((len(log), 1), np.float32),
         "rew": np.array([x[1] for x in log], np.float32),
         "next_obs": np.array([[x[0] + 0.5] for x in log], np.float32),
         "done": np.array([float(x[2]) for x in log], np.float32)}
    ends = np.array([x[2] or x[3] for x in log])
    off = nstep_episodes(t, ends, n, GAMMA)
    online = {float(r["obs"][0]): r for r in rows}
    for i in range(len(log)):
        r = online[log[i][0]]
        assert off["rew"][i] == pytest.approx(r["rew"], abs=1e-5)
        assert (off["next_obs"][i, 0], off["done"][i], off["horizon"][i]) == (r["next_obs"][0], r["done"], r["horizon"])


def test_offline_rejects_unterminated_rows_and_bad_n():
    t = {k: np.zeros((3, 1), np.float32) for k in ("obs", "act", "next_obs")}
    t.update(rew=np.zeros(3, np.float32), done=np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="last row"):
        nstep_episodes(t, np.array([True, False, False]), 2, GAMMA)
    with pytest.raises(ValueError, match=">= 1"):
        nstep_episodes(t, np.array([False, False, True]), 0, GAMMA)
