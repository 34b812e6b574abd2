"""Replay buffers (section 4.2): ring buffer H, expert buffer E, mixed batches, checkpoints."""

import numpy as np
import pytest

from expertnav.core.replay import FixedBuffer, MixedSampler, ReplayBuffer


def transitions(n, start=0):
    """n transitions whose reward is their index (start, start + 1, ...) and obs[:, 0] too."""
    idx = np.arange(start, start + n, dtype=np.float32)
    obs = np.zeros((n, 24), np.float32)
    obs[:, 0] = idx
    return {"obs": obs, "act": np.stack([idx / 1e6, -idx / 1e6], 1), "rew": idx,
            "next_obs": obs + 1, "done": (idx % 2 == 0).astype(np.float32)}


def test_add_and_sample_shapes_dtypes():
    h = ReplayBuffer(100)
    h.add(**transitions(10))
    assert len(h) == 10 and h.ptr == 10
    b = h.sample(7, np.random.default_rng(0))
    assert b["obs"].shape == (7, 24) and b["act"].shape == (7, 2)
    assert b["rew"].shape == (7,) and b["done"].shape == (7,) and b["next_obs"].shape == (7, 24)
    assert all(v.dtype == np.float32 for v in b.values())
    assert set(b["rew"]) <= set(range(10))
    # rows stay together: obs, next_obs, reward of one transition
    assert np.array_equal(b["obs"][:, 0], b["rew"]) and np.array_equal(b["next_obs"][:, 0], b["rew"] + 1)


def test_single_transition_and_column_shapes():
    h = ReplayBuffer(5)
    t = transitions(1)
    h.add(t["obs"][0], t["act"][0], 3.0, t["next_obs"][0], True)
    h.add(t["obs"], t["act"], t["rew"][:, None], t["next_obs"], t["done"][:, None])
    assert len(h) == 2 and h.data["rew"][0] == 3.0 and h.data["done"][0] == 1.0
    with pytest.raises(ValueError):
        h.add(t["obs"], t["act"], np.zeros(2), t["next_obs"], t["done"])  # 1 obs, 2 rewards
    with pytest.raises(ValueError):
        h.add(np.zeros((1, 23)), t["act"], t["rew"], t["next_obs"], t["done"])


def test_ring_wraps_keeping_the_most_recent():
    h = ReplayBuffer(10)
    h.add(**transitions(7))
    h.add(**transitions(6, start=7))  # 13 added in all: 3 wrap to rows 0..2
    assert len(h) == 10 and h.ptr == 3
    assert sorted(h.data["rew"].tolist()) == list(range(3, 13))
    assert h.chronological()["rew"].tolist() == list(range(3, 13))
    h.add(**transitions(25, start=13))  # more than the capacity at once
    assert h.chronological()["rew"].tolist() == list(range(28, 38))
    assert set(h.sample(500, np.random.default_rng(0))["rew"]) == set(range(28, 38))


def test_ring_matches_one_at_a_time_adds():
    a, b = ReplayBuffer(8), ReplayBuffer(8)
    t = transitions(21)
    a.add(**{k: v[:5] for k, v in t.items()})
    a.add(**{k: v[5:] for k, v in t.items()})
    for i in range(21):
        b.add(**{k: v[i:i + 1] for k, v in t.items()})
    for k in a.data:
        assert np.array_equal(a.data[k], b.data[k])
    assert a.ptr == b.ptr == 21 % 8


def test_expert_buffer_never_evicts_and_has_no_add():
    e = FixedBuffer.from_arrays(*transitions(5).values())
    assert len(e) == 5 and e.capacity == 5
    assert not hasattr(e, "add")
    assert set(e.sample(200, np.random.default_rng(1))["rew"]) == set(range(5))


def _mixed(h_batch, e_batch, seed=0):
    h = ReplayBuffer(1000)
    h.add(**transitions(300))  # rewards 0..299
    t = transitions(20)
    t["rew"] = -1.0 - np.arange(20, dtype=np.float32)  # expert rewards < 0 mark E's samples
    e = FixedBuffer.from_arrays(t["obs"], t["act"], t["rew"], t["next_obs"], t["done"])
    return MixedSampler(h, e, h_batch=h_batch, e_batch=e_batch, rng=seed)


def test_mixed_batch_is_40_from_h_and_2_from_e():
    s = _mixed(40, 2)
    for _ in range(20):
        b = s.sample()
        assert b["obs"].shape == (42, 24)
        assert np.all(b["rew"][:40] >= 0) and np.all(b["rew"][40:] < 0)
        assert b["extra"].tolist() == [False] * 40 + [True] * 2


def test_without_expert_buffer_draws_42_from_h():
    s = _mixed(42, 0)
    b = s.sample()
    assert b["rew"].shape == (42,) and np.all(b["rew"] >= 0) and not b["extra"].any()
    h = ReplayBuffer(10)
    h.add(**transitions(10))
    assert MixedSampler(h, None, 42, 0).sample()["obs"].shape == (42, 24)
    with pytest.raises(ValueError):
        MixedSampler(h, None, 40, 2)


def test_sampler_is_reproducible_and_resumable():
    a, b = _mixed(40, 2, seed=5), _mixed(40, 2, seed=5)
    assert np.array_equal(a.sample()["rew"], b.sample()["rew"])
    state = a.state_dict()
    first = a.sample()["rew"]
    c = _mixed(40, 2, seed=99)
    c.load_state_dict(state)
    assert np.array_equal(c.sample()["rew"], first)
    assert not np.array_equal(_mixed(40, 2, seed=6).sample()["rew"], _mixed(40, 2, seed=5).sample()["rew"])


def test_checkpoint_saves_only_the_filled_part(tmp_path):
    h = ReplayBuffer(1_000_000)
    h.add(**transitions(123))
    state = h.state_dict()
    assert state["obs"].shape == (123, 24) and state["size"] == 123
    path = h.save(tmp_path / "H.npz")
    assert path.stat().st_size < 100_000  # 123 rows, not 1e6
    g = ReplayBuffer(1_000_000)
    g.load(path)
    assert len(g) == 123 and g.ptr == 123
    r1, r2 = np.random.default_rng(4), np.random.default_rng(4)
    x, y = h.sample(64, r1), g.sample(64, r2)
    assert all(np.array_equal(x[k], y[k]) for k in x)


def test_checkpoint_of_a_wrapped_ring_continues_identically():
    h = ReplayBuffer(10)
    h.add(**transitions(14))
    g = ReplayBuffer(10)
    g.load_state_dict(h.state_dict())
    assert g.ptr == h.ptr == 4
    h.add(**transitions(3, start=100))
    g.add(**transitions(3, start=100))
    for k in h.data:
        assert np.array_equal(h.data[k], g.data[k])
    with pytest.raises(ValueError):
        ReplayBuffer(5).load_state_dict(h.state_dict())  # 10 rows do not fit


def test_expert_buffer_round_trip(tmp_path):
    e = FixedBuffer.from_arrays(*transitions(7).values())
    p = e.save(tmp_path / "E.npz")
    f = FixedBuffer.from_file(p)
    for k in e.data:
        assert np.array_equal(e.data[k], f.data[k])
    g = FixedBuffer.from_state_dict(e.state_dict())
    assert np.array_equal(g.data["rew"], e.data["rew"])


def test_horizon_defaults_to_one_step_and_old_checkpoints_load():
    h = ReplayBuffer(10)
    h.add(**transitions(3))
    h.add(**transitions(2, start=3), horizon=np.array([4, 2]))
    assert h.data["horizon"][:5].tolist() == [1, 1, 1, 4, 2]
    assert h.sample(5, np.random.default_rng(0))["horizon"].dtype == np.float32
    state = h.state_dict()
    del state["horizon"]  # a checkpoint written before n-step returns
    g = ReplayBuffer(10)
    g.load_state_dict(state)
    assert g.data["horizon"][:5].tolist() == [1] * 5
    e = FixedBuffer.from_arrays(**transitions(4))
    assert e.data["horizon"].tolist() == [1] * 4
