"""Tasks on generated floors (expertnav.core.buildings): a clear planned path, and the category
rules on paths whose answers are known. The larger check (500 tasks) is benchmarks/bench_buildings.py."""

import math

import numpy as np
import pytest

from expertnav.core.buildings import CATEGORIES, TaskSampler, sample_task
from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.worlds import generate_building, parse_world


def test_sampled_tasks_have_a_clear_path_of_the_asked_distance():
    rng = np.random.default_rng(5)
    for seed in (0, 70, 140):
        w = generate_building(seed)
        prims = obstacles_to_primitives(w.obstacles)
        sampler = TaskSampler(w)
        for task in [sampler.sample(rng) for _ in range(3)] + [sample_task(w, rng, goal_distance=(1.5, 6.0))]:
            s, g = np.array(task.start[:2]), np.array(task.goal)
            assert 1.5 <= np.hypot(*(g - s)) <= 6.0 and -math.pi <= task.start[2] <= math.pi
            assert clearance(np.stack([s, g]), prims).min() >= w.spawn.clearance
            assert np.allclose(task.path[0], s) and np.allclose(task.path[-1], g)
            dense = np.concatenate([np.linspace(a, b, 10) for a, b in zip(task.path[:-1], task.path[1:])])
            assert clearance(dense, prims).min() >= ROBOT_RADIUS - 0.05  # within a cell of the radius
            assert task.length >= np.hypot(*(g - s)) - 1e-9
            assert task.category in CATEGORIES and task.category in task.tags
        assert sampler.unplannable == 0  # every pair drawn on the floor could be planned


def test_every_category_occurs():
    rng = np.random.default_rng(0)
    sampler = TaskSampler(generate_building(3))
    for category in CATEGORIES:
        task = sampler.sample(rng, category=category, max_tries=400)
        assert task.category == category
    with pytest.raises(ValueError, match="category"):
        sampler.sample(rng, category="stairs")


# the rules on a hand-drawn floor whose answers are known: a room (0-6) with a door (x = 6,
# y 2.5-3.5) onto a corridor (6-7.5) that turns at its top into a corridor along y 8.5-10
RULES = parse_world({
    "name": "rules", "size": [12.0, 10.0], "boundary": {"thickness": 0.15},
    "obstacles": [
        {"type": "wall", "from": [6.0, 0.0], "to": [6.0, 2.5]}, {"type": "wall", "from": [6.0, 3.5], "to": [6.0, 8.5]},
        {"type": "wall", "from": [7.5, 0.0], "to": [7.5, 7.0]}, {"type": "wall", "from": [0.0, 8.5], "to": [6.0, 8.5]},
        {"type": "wall", "from": [7.5, 7.0], "to": [12.0, 7.0]},
        {"type": "box", "center": [2.0, 6.0], "size": [0.6, 0.6], "height": 0.8},   # 0.85 m from the box below
        {"type": "box", "center": [2.0, 4.55], "size": [0.6, 0.6], "height": 0.8},
        {"type": "circle", "center": [4.5, 1.0], "radius": 0.2, "height": 0.6},
    ],
    "building": {"rooms": [[0, 0, 6, 8.5], [7.5, 0, 12, 7]], "corridors": [[6, 0, 7.5, 10], [7.5, 7, 12, 10]],
                 "doors": [[5.925, 2.5, 6.075, 3.5]]},
})


@pytest.mark.parametrize("path, category, tags", [
    ([[3.0, 3.0], [6.75, 3.0], [6.75, 5.5]], "doorway", {"doorway"}),  # its turn is the door's, not a corner
    ([[6.75, 4.5], [6.75, 8.5], [10.0, 8.5]], "corridor_corner", {"corridor_corner"}),
    ([[1.0, 5.275], [3.0, 5.275]], "narrow_gap", {"narrow_gap", "clutter"}),
    ([[3.5, 2.0], [5.0, 2.0]], "clutter", {"clutter"}),
    ([[0.8, 7.5], [4.0, 7.6]], "open_room", {"open_room"}),
    ([[6.75, 0.8], [6.75, 6.0]], "open_room", {"open_room"}),  # straight along a 1.35 m corridor
])
def test_category_rules_on_known_paths(path, category, tags):
    got, got_tags = TaskSampler(RULES).categorize(np.array(path))
    assert (got, set(got_tags)) == (category, tags)
