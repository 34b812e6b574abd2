"""MixedVectorEnv: several worlds in one vector env, row for row the NavVectorEnvs it concatenates."""

import numpy as np
import pytest

from expertnav.core.config import ConfigError, SimConfig, load_config
from expertnav.core.env import NavVectorEnv
from expertnav.core.env.mixed import MixedVectorEnv, make_vector_env

SIM = SimConfig(max_steps=25)  # short episodes: every env autoresets several times in a test


@pytest.fixture
def small_floors(tmp_path):
    """A new 10 m x 10 m generated floor per reset (quick to draw)."""
    p = tmp_path / "floors.yaml"
    p.write_text("name: small_floors\ngenerated: {per_reset: true, size: [10, 10]}\n")
    return str(p)


def _parts(floors):
    return [NavVectorEnv(2, "training_arena", sim_config=SIM), NavVectorEnv(3, floors, sim_config=SIM)]


def _actions(rng, n):
    return rng.uniform(-1, 1, (n, 2))


def _same_step(mixed_out, part_outs, slices):
    obs, rew, term, trunc, info = mixed_out
    for (o, r, te, tr, inf), sl in zip(part_outs, slices):
        assert np.array_equal(obs[sl], o) and np.array_equal(rew[sl], r)
        assert np.array_equal(term[sl], te) and np.array_equal(trunc[sl], tr)
        for key in ("pose", "l_min", "v", "w", "goal"):
            assert np.array_equal(info[key][sl], inf[key]), key
        assert ("final_obs" in inf) <= ("final_obs" in info)
        if "final_obs" in inf:
            assert np.array_equal(info["_final_obs"][sl], inf["_final_obs"])
            for a, b in zip(info["final_obs"][sl], inf["final_obs"]):
                assert (a is None and b is None) or np.array_equal(a, b)
            for key, v in inf["final_info"].items():
                assert np.array_equal(info["final_info"][key][sl], v), key
        elif "final_obs" in info:  # another part finished: this one's rows are empty
            assert not info["_final_obs"][sl].any()
            assert all(x is None for x in info["final_obs"][sl])
            assert not info["final_info"]["end"][sl].any()


def test_the_mix_equals_its_worlds_stepped_apart(small_floors):
    mixed, apart = MixedVectorEnv(_parts(small_floors)), _parts(small_floors)
    slices = [slice(0, 2), slice(2, 5)]
    obs, info = mixed.reset(seed=7)
    for p, sl, s in zip(apart, slices, (7, 9)):  # env k of the mix is seeded 7 + k
        o, inf = p.reset(seed=s)
        assert np.array_equal(obs[sl], o) and np.array_equal(info["pose"][sl], inf["pose"])
    rng = np.random.default_rng(0)
    finished = np.zeros(5, dtype=bool)
    for _ in range(60):
        a = _actions(rng, 5)
        out = mixed.step(a)
        _same_step(out, [p.step(a[sl]) for p, sl in zip(apart, slices)], slices)
        finished |= out[2] | out[3]
    assert finished.all()  # every env of both worlds went through an autoreset
    assert (mixed.parts[1].sim.floors.seed >= 0).all()  # the second world drew floors


def test_a_masked_reset_with_fixed_starts_reaches_the_right_part(small_floors):
    mixed = MixedVectorEnv(_parts(small_floors))
    mixed.reset(seed=0)
    before = mixed.parts[1].sim.pose.copy()
    mask = np.array([False, True, False, False, False])
    start = np.array([[2.0, 2.0, 0.5]])
    obs, info = mixed.reset(options={"reset_mask": mask, "start": start})
    assert np.allclose(info["pose"][1], start[0])
    assert np.array_equal(mixed.parts[1].sim.pose, before)  # the floors' part was left as it was
    assert obs.shape == (5, 24)


def test_resume_from_state_dict_is_exact(small_floors):
    env = MixedVectorEnv(_parts(small_floors))
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(30):
        env.step(_actions(rng, 5))
    st = env.state_dict()
    acts = [_actions(rng, 5) for _ in range(30)]
    ref = [env.step(a) for a in acts]
    again = MixedVectorEnv(_parts(small_floors))
    again.load_state_dict(st)
    for a, r in zip(acts, ref):
        _same_step(again.step(a), [r], [slice(0, 5)])
    with pytest.raises(ValueError, match="not of a mix of"):
        MixedVectorEnv([NavVectorEnv(5, "training_arena", sim_config=SIM)]).load_state_dict(st)


def test_actions_are_checked_with_the_mix_rows(small_floors):
    env = MixedVectorEnv(_parts(small_floors))
    env.reset(seed=0)
    a = np.zeros((5, 2))
    a[3, 0] = np.nan
    with pytest.raises(ValueError, match="env row"):
        env.step(a)


def test_goal_distance_is_one_range_for_every_part(small_floors):
    env = MixedVectorEnv(_parts(small_floors))
    env.goal_distance = (1.0, 2.0)
    assert all(tuple(p.sim.goal_distance) == (1.0, 2.0) for p in env.parts)
    with pytest.raises(ValueError, match="different start-goal ranges"):
        MixedVectorEnv([NavVectorEnv(1, "training_arena"), NavVectorEnv(1, "expert_hall")])


def _env_cfg(env):
    return load_config(None, {"env": env}).env


def test_config_of_a_mix_is_checked():
    bad = [({"num_envs": 4, "worlds": {"training_arena": 2, "generated": 1}}, "sum to 3, not num_envs 4"),
           ({"num_envs": 2, "worlds": {"training_arena": 2, "generated": 0}}, "worlds.generated"),
           ({"num_envs": 2, "world": "expert_hall", "worlds": {"training_arena": 2}}, "periodic evaluation"),
           ({"num_envs": 2, "worlds": {}}, "at least one world")]
    for env, match in bad:
        with pytest.raises(ConfigError, match=match):
            _env_cfg(env)
    with pytest.raises(ConfigError, match="env.worlds.no_such_world"):
        make_vector_env(_env_cfg({"num_envs": 2, "worlds": {"training_arena": 1, "no_such_world": 1}}))
    with pytest.raises(ConfigError, match="set env.goal_distance"):
        make_vector_env(_env_cfg({"num_envs": 2, "worlds": {"training_arena": 1, "expert_hall": 1}}))


def test_one_world_builds_the_plain_env():
    env = make_vector_env(_env_cfg({"num_envs": 3}))
    assert isinstance(env, NavVectorEnv) and env.num_envs == 3
    mixed = make_vector_env(_env_cfg({"num_envs": 3, "goal_distance": [1.5, 3.5],
                                      "worlds": {"training_arena": 2, "expert_hall": 1}}))
    assert isinstance(mixed, MixedVectorEnv) and [p.num_envs for p in mixed.parts] == [2, 1]
