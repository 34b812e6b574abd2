import pytest

from expertnav.sim import BatchSim
from expertnav.worlds import WorldError, list_worlds, load_world, parse_world, scenario_names


def test_bundled_worlds_load_and_spawn():
    names = list_worlds()
    assert {"expert_hall", "training_arena"} <= set(names) and len(scenario_names()) == 5
    for n in names:
        w = load_world(n)
        assert w.obstacles
        sim = BatchSim(w, 2)
        sim.reset(seeds=[0, 1])
        assert (sim.scan.min(axis=1) > 0.3).all()  # no start inside a collision
    hall = load_world("expert_hall")
    assert 19 <= hall.size[0] <= 21 and 11 <= hall.size[1] <= 13
    arena = load_world("training_arena")
    assert {o.type for o in arena.obstacles} >= {"box", "circle", "polygon"} and sum(m.count for m in arena.movers) == 4
    for s in scenario_names():
        assert load_world(s).start is not None and load_world(s).goal is not None


@pytest.mark.parametrize("data, match", [
    ({"size": [1, 1]}, r"missing key.*name"),
    ({"name": "x", "size": [1]}, r"size: expected a list of 2"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "blob"}]}, r"obstacles\[0\].type: expected one of"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "circle", "center": [1, 1]}]}, r"obstacles\[0\].*radius"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "box", "center": [1, 1], "size": [1, -1]}]},
     r"obstacles\[0\].size\[1\].*positive"),
    ({"name": "x", "size": [5, 5], "spawn": {"goal_distance": [3, 1]}}, r"goal_distance"),
    ({"name": "x", "size": [5, 5], "colour": "red"}, r"unknown key.*colour"),
])
def test_validation_errors_name_file_and_key(data, match):
    with pytest.raises(WorldError, match=match):
        parse_world(data, source="myworld.yaml")
    with pytest.raises(WorldError, match="myworld.yaml"):
        parse_world(data, source="myworld.yaml")


def test_unknown_world_name():
    with pytest.raises(WorldError, match="no world named"):
        load_world("atlantis")
