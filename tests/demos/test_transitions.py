import numpy as np

from expertnav.demos.collect import collect
from expertnav.demos.io import load_demo_dir
from expertnav.demos.transitions import demo_transitions
from expertnav.rewards import make_reward


def test_expert_transitions(tmp_path):
    collect(expert="scripted", world="expert_hall", n=4, seed=1, out=tmp_path)
    demos = load_demo_dir(tmp_path)
    t = demo_transitions(demos, make_reward("expert"))
    n = sum(len(d) for d in demos)
    assert t["obs"].shape == (n, 24) and t["act"].shape == (n, 2)
    assert t["done"].sum() == len(demos)  # one terminal (goal) transition per file
    ends = np.cumsum([len(d) for d in demos]) - 1
    assert (t["rew"][ends] == 100.0).all() and (t["done"][ends] == 1.0).all()
    others = np.setdiff1d(np.arange(n), ends)
    assert (np.abs(t["rew"][others]) <= 1.0).all()
    # next state of a transition is the following sample; its v_{t-1}, w_{t-1} is the command
    np.testing.assert_array_equal(t["next_obs"][0], t["obs"][1])
    v0 = (t["act"][0, 0] + 1) / 2
    assert np.isclose(t["obs"][1, 22], v0, atol=1e-6) and np.isclose(t["obs"][1, 23], t["act"][0, 1], atol=1e-6)
    assert (np.abs(t["act"]) <= 1.0).all()
    # the final next state is the goal state: delta < 0.3
    assert (t["next_obs"][ends, 20] < 0.3).all()
