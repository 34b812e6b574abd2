import numpy as np

from expertnav.method.demos import Demo
from expertnav.method.demos.collect import collect
from expertnav.method.demos.io import load_demo_dir
from expertnav.method.demos.transitions import demo_transitions
from expertnav.core.nstep import nstep_episodes
from expertnav.method.rewards import make_reward

from ._synth import synthetic_demo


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


def test_a_collision_inside_a_file_ends_its_n_step_sums():
    d = synthetic_demo(T=8)
    a = d.arrays()
    scan = a["scan"].copy()
    scan[3] = 0.2  # sample 3 is too close to an obstacle: the step into it collides (eq 18)
    d = Demo.from_arrays(world=d.world, source=d.source, goal=d.goal, pose=a["pose"], scan=scan, v=a["v"],
                         w=a["w"], world_seed=d.world_seed, start=d.start, layout=d.layout)
    t = demo_transitions([d], make_reward("hc"))
    assert t["done"][2] == 1.0 and t["rew"][2] == -100.0 and t["episode_end"][2]  # the step into it
    gamma = 0.99
    nt = nstep_episodes(t, t["episode_end"], 5, gamma)
    r = t["rew"].astype(np.float64)
    assert nt["horizon"][0] == 3 and nt["done"][0] == 1.0  # stops at the collision, not 5 steps on
    assert np.isclose(nt["rew"][0], r[0] + gamma * r[1] + gamma ** 2 * r[2])
    assert nt["rew"][2] == -100.0 and nt["horizon"][2] == 1
    assert list(nt["horizon"][3:]) == [5, 4, 3, 2, 1]  # the rest of the file: new sums after it
